"""Co-located starts: a team deployed from one 3 x 3 staging area against the same team spread out (issue 27 item 3).

Configuration k of seed s (`staging_instance`): the Table II scene of configuration k
(`semcov.bench.configs.make_config`, 20 x 20 cells, 1 m), a team of four robots (quadruped,
UAV, quadruped, UAV; profiles "ground", "uav") and two starts for it:
- staged: a generator seeded [s, k, 3] visits the 3 x 3 windows of the grid in a random order
  and takes the first in which every robot gets its own cell that its profile admits (ground
  robots first, each on a uniformly drawn free cell of the window);
- spread: each robot then draws its start uniformly from the cells it reaches from its staged
  start through its admitted cells (so every robot reaches the same cells from both starts, and the
  two plans cover the same cells: only the starts differ).
A configuration with no such window is skipped (counted). Each planner plans both; per
configuration the table reports the ratio of the staged makespan (moves) to the spread one, and
checks the plan: every cell some robot reaches is visited (`semcov.bench.exact.check_walks`), no
cell is allocated to a robot that does not reach it, and no robot is idle (0 moves) while a
shared cell (reached by several robots) exists and another robot moves.

    python -m semcov.bench staging [--configs 200] [--seed 0] [--planners balanced_steps,proposed] [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.team import Robot

KINDS = (("ground", "quadruped"), ("uav", "uav"), ("ground", "quadruped"), ("uav", "uav"))
"""(profile, platform) of the four robots, in team order."""
AREA = 3  # side of the staging area in cells
DEFAULT_PLANNERS = ("balanced_steps", "proposed")


@dataclass(frozen=True)
class StagingInstance:
    """One configuration: the grid, the team started in the staging area and the same team spread.

    Attributes:
        index, seed: the configuration and sweep seed.
        grid: the Table II scene.
        staged: the team, every start inside `area`.
        spread: the same robots, starts drawn over their reach (module docstring).
        area: (row, col) of the staging area's top-left cell.
    """

    index: int
    seed: int
    grid: SemanticGrid
    staged: tuple[Robot, ...]
    spread: tuple[Robot, ...]
    area: tuple[int, int]


def _staged_starts(grid: SemanticGrid, rng: np.random.Generator) -> tuple[tuple[int, int], list[tuple[int, int]]] | None:
    """(top-left of the window, one start per robot of KINDS) or None where no window fits."""
    from semcov.core.taxonomy import DEFAULT_PROFILES

    ok = {name: grid.admitted(DEFAULT_PROFILES[name]) for name in {k for k, _ in KINDS}}
    rows, cols = grid.shape
    windows = [(r, c) for r in range(rows - AREA + 1) for c in range(cols - AREA + 1)]
    order = [k for _, k in sorted((name != "ground", k) for k, (name, _) in enumerate(KINDS))]  # ground robots first
    for w in rng.permutation(len(windows)):
        r0, c0 = windows[int(w)]
        taken: set[tuple[int, int]] = set()
        starts: dict[int, tuple[int, int]] = {}
        for k in order:
            free = [(r, c) for r in range(r0, r0 + AREA) for c in range(c0, c0 + AREA)
                    if ok[KINDS[k][0]][r, c] and (r, c) not in taken]
            if not free:
                break
            starts[k] = free[int(rng.integers(len(free)))]
            taken.add(starts[k])
        if len(starts) == len(KINDS):
            return (r0, c0), [starts[k] for k in range(len(KINDS))]
    return None


def staging_instance(index: int, seed: int = 0) -> StagingInstance | None:
    """Configuration `index` of the sweep seeded `seed` (module docstring); None where the scene has
    no staging area that fits the team (or a profile admits no cell)."""
    from semcov.bench.configs import NoStartCell, make_config
    from semcov.core.gridsearch import bfs_distance
    from semcov.core.taxonomy import DEFAULT_PROFILES

    try:
        grid = make_config(index, seed).grid
    except NoStartCell:
        return None
    rng = np.random.default_rng([int(seed), int(index), AREA])
    found = _staged_starts(grid, rng)
    if found is None:
        return None
    area, starts = found
    staged, spread = [], []
    for k, ((name, platform_), start) in enumerate(zip(KINDS, starts)):
        caps = DEFAULT_PROFILES[name]
        staged.append(Robot(f"{name}{k}", platform_, start, caps))
        reach = np.argwhere(bfs_distance(np.ascontiguousarray(grid.admitted(caps)), *start) >= 0)
        r, c = reach[int(rng.integers(len(reach)))]
        spread.append(Robot(f"{name}{k}", platform_, (int(r), int(c)), caps))
    return StagingInstance(int(index), int(seed), grid, tuple(staged), tuple(spread), area)


def check_plan(grid: SemanticGrid, team: tuple[Robot, ...], plan) -> dict:
    """{"makespan" (moves), "moves" per robot, "idle" (robots with 0 moves while a shared cell
    exists and another robot moves), "infeasible_cells" (allocated to a robot that does not reach
    them)}; SemcovError if the walks miss a reached cell or leave a robot's admitted cells."""
    from semcov.bench.exact import check_walks, reach_distances
    from semcov.core.team import admitted_masks

    admitted = admitted_masks(grid, team)
    starts = [r.start for r in team]
    makespan = check_walks(admitted, starts, plan.paths)
    reach = reach_distances(admitted, starts) >= 0
    moves = [len(p) - 1 for p in plan.paths]
    shared = bool((reach.sum(axis=0) > 1).any())
    idle = [team[i].name for i, m in enumerate(moves) if m == 0 and shared and max(moves) > 0 and reach[i].sum() > 1]
    return {"makespan": int(makespan), "moves": moves, "idle": idle,
            "infeasible_cells": int((np.asarray(plan.allocation, dtype=bool) & ~reach).sum())}


def run_instance(index: int, seed: int, planners: tuple[str, ...]) -> dict:
    """Plan configuration `index` staged and spread with each planner; the record of one row per planner."""
    from semcov.planning.registry import make_plan

    inst = staging_instance(index, seed)
    if inst is None:
        return {"index": index, "skipped": True}
    rows = []
    for name in planners:
        row: dict = {"planner": name}
        for label, team in (("staged", inst.staged), ("spread", inst.spread)):
            t0 = time.perf_counter()
            plan = make_plan(inst.grid, list(team), name, seed=seed)
            row[f"{label}_s"] = time.perf_counter() - t0
            row[label] = check_plan(inst.grid, team, plan)
        row["ratio"] = row["staged"]["makespan"] / max(row["spread"]["makespan"], 1)
        rows.append(row)
    return {"index": index, "area": list(inst.area), "starts": [list(r.start) for r in inst.staged], "rows": rows}


def summarise(records: list[dict], planners: tuple[str, ...]) -> dict:
    """Per planner over the configurations planned: mean / p90 / max of staged over spread makespan,
    the share within 1.10, configurations with an idle robot, infeasible cells, median planning s."""
    done = [r for r in records if not r.get("skipped")]
    table: dict[str, dict] = {}
    out = {"configurations": len(records), "skipped": len(records) - len(done), "planners": table}
    for p in planners:
        rows = [next(x for x in r["rows"] if x["planner"] == p) for r in done]
        ratio = np.array([x["ratio"] for x in rows], dtype=float)
        table[p] = {
            "mean": float(ratio.mean()) if len(ratio) else float("nan"),
            "p90": float(np.percentile(ratio, 90)) if len(ratio) else float("nan"),
            "max": float(ratio.max()) if len(ratio) else float("nan"),
            "within_1_10": int((ratio <= 1.10 + 1e-12).sum()),
            "idle_staged": sum(bool(x["staged"]["idle"]) for x in rows),
            "idle_spread": sum(bool(x["spread"]["idle"]) for x in rows),
            "infeasible_cells": sum(x["staged"]["infeasible_cells"] + x["spread"]["infeasible_cells"] for x in rows),
            "staged_makespan_mean": float(np.mean([x["staged"]["makespan"] for x in rows])) if rows else float("nan"),
            "spread_makespan_mean": float(np.mean([x["spread"]["makespan"] for x in rows])) if rows else float("nan"),
            "median_planning_s": float(np.median([x["staged_s"] for x in rows])) if rows else float("nan"),
        }
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--configs", type=int, default=200, help="configurations (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed (default 0)")
    parser.add_argument("--planners", default=",".join(DEFAULT_PLANNERS), help="comma-separated planners")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--worst", type=int, default=0, help="also list this many worst configurations of the first planner")
    parser.add_argument("--out", type=Path, default=None, help="also write staging.json here")


def main(args: argparse.Namespace) -> int:
    from semcov.planning.registry import planner_names

    planners = tuple(p.strip() for p in args.planners.split(",") if p.strip())
    unknown = sorted(set(planners) - set(planner_names()))
    if unknown or not planners:
        raise SemcovError(f"--planners: unknown {unknown or 'none given'}; expected some of {planner_names()}")
    if args.configs < 1:
        raise SemcovError(f"--configs: expected a positive count, got {args.configs}")
    if args.workers < 1:
        raise SemcovError(f"--workers: expected at least 1, got {args.workers}")
    t0 = time.perf_counter()
    indices = list(range(args.configs))
    if args.workers == 1:
        records = [run_instance(k, args.seed, planners) for k in indices]
    else:
        with ProcessPoolExecutor(args.workers) as pool:
            records = list(pool.map(run_instance, indices, [args.seed] * len(indices), [planners] * len(indices)))
    wall = time.perf_counter() - t0
    summary = summarise(records, planners)
    machine = f"{platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end"
    print(f"staging: {args.configs} configurations (seed {args.seed}), {summary['skipped']} skipped; "
          f"4 robots in one {AREA} x {AREA} area against the same robots spread ({wall:.0f} s; {machine})")
    print("| planner | staged / spread mean | p90 | max | within 1.10 | idle (staged / spread) | infeasible cells | "
          "makespan staged / spread | median planning (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for p, s in summary["planners"].items():
        print(f"| {p} | {s['mean']:.3f} | {s['p90']:.3f} | {s['max']:.3f} | {s['within_1_10']} | {s['idle_staged']} / "
              f"{s['idle_spread']} | {s['infeasible_cells']} | {s['staged_makespan_mean']:.1f} / {s['spread_makespan_mean']:.1f} | "
              f"{s['median_planning_s']:.3f} |")
    if args.worst:
        done = [r for r in records if not r.get("skipped")]
        done.sort(key=lambda r: -r["rows"][0]["ratio"])
        for r in done[: args.worst]:
            x = r["rows"][0]
            print(f"  #{r['index']}: {x['ratio']:.3f} (staged {x['staged']['moves']}, spread {x['spread']['moves']})")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "staging.json").write_text(json.dumps({"summary": summary, "records": records, "machine": machine,
                                                           "wall_s": wall}, indent=1))
    return 0
