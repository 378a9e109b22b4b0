"""Head to head with the public LS-MCPP code on its own benchmark (issue 27 item 2): tours in its own cost, wall time per instance.

The public code (GPL-3.0) is never imported: it runs as a separate program,
`scripts/lsmcpp_public.py` under the Python of its own virtual environment (`--python`, with the
public repository installed there) in its repository (`--repo`), which talks JSON on stdout. Its
instances are read here from the same repository's data/ (`load_mcpp`): a MovingAI-style map
(`.` free, any other character an obstacle) and a `.mcpp` file (map name, roots as [x, y] =
[column, row] or as vertex indices x * height + y, weighted, incomplete); free cells become road
(class 6), obstacles unknown (-1, which no robot enters), each root a quadruped robot of the
"ground" profile (a homogeneous team, as the instances are), and cells in no root's component are
left out as the public loader leaves them out.

Per instance: the public LS-MCPP (MFC initial solution, then its local search, `--iterations`,
`--seed`, the demo notebook's other settings; see the driver) gives its makespan tau in its own cost
(edge weights, plus 0.5 per 90 degree turn and 1 per reversal) and its wall time; the project's
`balanced_steps` in tours mode (every walk back to its root) and `balanced` in tours mode with step
costs equal to the public cost's unit weights (`StepCost(1, 0.5, 1)`) plan the same instance; their
tours are scored by the public code's own path cost (`score`, which also checks that the tours
visit every vertex of its graph and return to their roots; weighted instances with their weights).

    python -m semcov.bench lsmcpp-public --repo DIR --python PATH [--instances NAME,...] [--iterations 2000] [--seed 0] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.team import Robot

DRIVER = Path(__file__).resolve().parents[2] / "scripts" / "lsmcpp_public.py"
SMALL = ("real", "floor_small", "terrain_small", "floor_medium", "terrain_medium")
"""The complete instances run by default (the larger ones take the public code many minutes each)."""
LSMCPP_COST = (1.0, 0.5, 1.0)  # the public path cost per unit-weight move, 90 degree turn, reversal


@dataclass(frozen=True)
class McppInstance:
    """One public instance read into the project's types.

    Attributes:
        name: the `.mcpp` file's stem (mutants: "map/ratio-seed").
        path: the `.mcpp` file.
        grid: free cells road (6), the rest unknown (-1); 1 m cells.
        team: one ground robot per root, in the file's order.
        weighted: whether the public cost weighs edges (our planners do not see the weights).
    """

    name: str
    path: Path
    grid: SemanticGrid
    team: tuple[Robot, ...]
    weighted: bool


def load_mcpp(repo: Path, instance: Path) -> McppInstance:
    """Read `instance` (a `.mcpp` file of the public repository `repo`) and its map (module docstring).

    Raises:
        SemcovError: a missing file, or a map or instance field not as the format has it.
    """
    import yaml

    from semcov.core.gridsearch import bfs_distance
    from semcov.core.taxonomy import DEFAULT_PROFILES

    try:
        doc = yaml.safe_load(Path(instance).read_text())
        map_path = Path(repo) / "data" / "gridmaps" / f"{doc['map']}.map"
        lines = map_path.read_text().splitlines()
    except (OSError, KeyError, TypeError, yaml.YAMLError) as e:
        raise SemcovError(f"lsmcpp-public: cannot read instance {instance} or its map: {e}") from None
    try:
        height, width = int(lines[1].split()[1]), int(lines[2].split()[1])
        rows = [lines[4 + r][:width].ljust(width, "@") for r in range(height)]
    except (IndexError, ValueError):
        raise SemcovError(f"lsmcpp-public: {map_path}: expected 'type', 'height H', 'width W', 'map' and H rows") from None
    free = np.array([[ch == "." for ch in row] for row in rows], dtype=bool)
    roots = []
    for r in doc.get("root") or []:
        x, y = (int(r) // height, int(r) % height) if isinstance(r, int) else (int(r[0]), int(r[1]))
        if not (0 <= y < height and 0 <= x < width and free[y, x]):
            raise SemcovError(f"lsmcpp-public: {instance}: root {r} is not a free cell of {map_path.name}")
        roots.append((y, x))
    if not roots:
        raise SemcovError(f"lsmcpp-public: {instance}: field 'root' must list at least one root")
    reached = np.zeros_like(free)
    for y, x in roots:
        reached |= bfs_distance(free, y, x) >= 0
    classes = np.where(reached, 6, -1).astype(np.int16)
    caps = DEFAULT_PROFILES["ground"]
    team = tuple(Robot(f"r{i}", "quadruped", root, caps) for i, root in enumerate(roots))
    name = Path(instance).stem if Path(instance).parent.name == "instances" else f"{Path(instance).parent.name}/{Path(instance).stem}"
    return McppInstance(name, Path(instance), SemanticGrid(classes, cell_size_m=1.0), team, bool(doc.get("weighted")))


def _driver(python: Path, repo: Path, args: list[str], timeout_s: float) -> dict:
    """Run the public-code driver; its JSON answer."""
    try:
        done = subprocess.run([str(python), str(DRIVER), *args], cwd=repo, capture_output=True, text=True, timeout=timeout_s,
                              check=False)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout_s:.0f} s"}
    if done.returncode != 0:
        return {"error": f"exit {done.returncode}: {done.stderr.strip().splitlines()[-1:] }"}
    return json.loads(done.stdout)


def _warm_up() -> None:
    """Plan a 4 x 4 instance once in both tours modes, so that no timed plan pays numba's compile or cache load."""
    from semcov.core.taxonomy import DEFAULT_PROFILES
    from semcov.planning.balanced.cost import StepCost
    from semcov.planning.balanced.search import plan_balanced, plan_balanced_steps

    grid = SemanticGrid(np.full((4, 4), 6, dtype=np.int16), cell_size_m=1.0)
    team = [Robot(f"r{i}", "quadruped", (0, i), DEFAULT_PROFILES["ground"]) for i in range(2)]
    plan_balanced_steps(grid, team, tours=True)
    plan_balanced(grid, team, tours=True, step_costs=[StepCost(*LSMCPP_COST)] * 2)


def run_instance(inst: McppInstance, args: argparse.Namespace) -> dict:
    """The project's tours and the public LS-MCPP on one instance; one JSON-able record."""
    from semcov.planning.balanced.cost import StepCost
    from semcov.planning.balanced.search import plan_balanced, plan_balanced_steps

    rec: dict = {"instance": inst.name, "cells": int((inst.grid.classes >= 0).sum()), "robots": len(inst.team),
                 "weighted": inst.weighted, "ours": {}}
    variants = {
        "balanced_steps tours": lambda: plan_balanced_steps(inst.grid, list(inst.team), tours=True),
        "balanced tours (LS-MCPP unit costs)": lambda: plan_balanced(
            inst.grid, list(inst.team), tours=True, step_costs=[StepCost(*LSMCPP_COST)] * len(inst.team)),
    }
    with tempfile.TemporaryDirectory(prefix="semcov-lsmcpp-") as tmp:
        for label, plan_of in variants.items():
            t0 = time.perf_counter()
            plan = plan_of()
            wall = time.perf_counter() - t0
            tours = Path(tmp) / "tours.json"
            tours.write_text(json.dumps([np.asarray(p).tolist() for p in plan.paths]))
            scored = _driver(args.python, args.repo, ["score", str(inst.path.resolve()), str(tours)], args.timeout)
            rec["ours"][label] = {"wall_s": wall, "moves": int(max(len(p) - 1 for p in plan.paths)), **scored}
    rec["public"] = _driver(args.python, args.repo, ["solve", str(inst.path.resolve()), "--iterations", str(args.iterations),
                                                     "--seed", str(args.seed)], args.timeout)
    rec["public"].pop("paths", None)
    return rec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repo", type=Path, required=True, help="the public LS-MCPP repository (its data/ and working directory)")
    parser.add_argument("--python", type=Path, required=True, help="the Python of the public code's own virtual environment")
    parser.add_argument("--instances", default=",".join(SMALL),
                        help="comma-separated instance names under data/instances (mutants as MAP/RATIO-SEED)")
    parser.add_argument("--iterations", type=int, default=2000, help="the public local search's iterations M (default 2000)")
    parser.add_argument("--seed", type=int, default=0, help="the public local search's seed (default 0)")
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds per public-code call (default 1800)")
    parser.add_argument("--out", type=Path, default=None, help="also write lsmcpp_public.json here")


def main(args: argparse.Namespace) -> int:
    if not (args.repo / "data" / "instances").is_dir():
        raise SemcovError(f"--repo: expected the public LS-MCPP repository with data/instances, got {args.repo}")
    if not args.python.is_file():
        raise SemcovError(f"--python: expected the public code's virtualenv Python, got {args.python}")
    if args.iterations < 0:
        raise SemcovError(f"--iterations: expected a non-negative count, got {args.iterations}")
    names = [n.strip() for n in args.instances.split(",") if n.strip()]
    _warm_up()
    records = []
    for name in names:
        path = args.repo / "data" / "instances" / f"{name}.mcpp"
        if not path.is_file():
            raise SemcovError(f"--instances: no instance {name!r} ({path} missing)")
        records.append(run_instance(load_mcpp(args.repo, path), args))
        print(json.dumps(records[-1]), flush=True)
    machine = f"{platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end"
    print(f"LS-MCPP public code (M = {args.iterations}, seed {args.seed}) against the project's tours, makespan in the public cost "
          f"({machine})")
    labels = list(records[0]["ours"]) if records else []
    print("| instance | cells | robots | public tau | public s | " + " | ".join(f"{lb} tau | s" for lb in labels) + " |")
    print("|---|---:|---:|---:|---:|" + "---:|---:|" * len(labels))
    for r in records:
        pub = r["public"]
        cells = [f"{r['ours'][lb].get('tau', float('nan')):.1f}{'' if r['ours'][lb].get('covered') and r['ours'][lb].get('closed') else ' (!)'} | "
                 f"{r['ours'][lb]['wall_s']:.2f}" for lb in labels]
        print(f"| {r['instance']}{' (weighted)' if r['weighted'] else ''} | {r['cells']} | {r['robots']} | "
              f"{pub.get('tau', float('nan')):.1f} | {pub.get('wall_s', float('nan')):.1f} | " + " | ".join(cells) + " |")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "lsmcpp_public.json").write_text(json.dumps({"records": records, "machine": machine,
                                                                 "iterations": args.iterations, "seed": args.seed}, indent=1))
    return 0
