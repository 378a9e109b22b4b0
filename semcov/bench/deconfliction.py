"""Deconfliction: robot-robot conflicts in executed timelines, before and after, and the delay it costs.

Seeded 20 x 20 configurations of the Table II scene generator (`semcov.bench.configs.BENCH_SCENE`)
with four quadrupeds and two UAVs: configuration k of sweep seed s draws, from a generator seeded
[s, k], the scene seed and each robot's start among the cells its profile admits (no two robots on
one cell, the two UAVs out of each other's separation). Each is a world planned as `python -m
semcov.run WORLD --no-dynamics` plans it (planner `--planner`), and with `--closed-loop` (default)
run in the closed loop against a truth that misreads `--misread` of the known cells (seeded by the
configuration), so the executed timeline holds the replans; then its `deconfliction` section is
built (`semcov.run.deconfliction`) and the timeline re-checked by a separate scan of the schedule
(`scan_conflicts`, which reads only the section's schedules). Reports conflicts before and after,
configurations resolved, those where a finished robot backed off or left its last cells to another
robot, mission end before and after and the delay (s, mean and max), the mean delay per robot, and
the seconds the deconfliction took. Exit 1 unless every configuration is resolved and the scan finds
no ground conflict.

    python -m semcov.bench deconfliction [--configs 200] [--seed 0] [--planner proposed]
                                         [--closed-loop | --no-closed-loop] [--misread 0.02] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from semcov.bench.configs import BENCH_SCENE, GRID_SIZE
from semcov.core.errors import SemcovError

TEAM = (("quadruped", "ground"),) * 4 + (("uav", "uav"),) * 2


def world_doc(index: int, seed: int = 0, planner: str = "proposed", misread: float | None = 0.02,
              uav_separation: int = 1, team: tuple[tuple[str, str], ...] = TEAM) -> dict[str, Any] | None:
    """The world document of configuration `index` of sweep `seed` (module docstring; `team`:
    (platform, profile) per robot); None when a profile admits too few cells for its robots."""
    from semcov.core.taxonomy import DEFAULT_PROFILES
    from semcov.maps.scenes import generate_grid

    rng = np.random.default_rng([int(seed), int(index)])
    scene_seed = int(rng.integers(2**31 - 1))
    grid, _ = generate_grid(GRID_SIZE, GRID_SIZE, seed=scene_seed, params=BENCH_SCENE)
    robots: list[dict[str, Any]] = []
    taken: list[tuple[int, int, bool]] = []
    for k, (plat, profile) in enumerate(team):
        cells = [tuple(int(v) for v in c) for c in np.argwhere(grid.admitted(DEFAULT_PROFILES[profile]))]
        air = plat == "uav"
        cells = [c for c in cells if all(c != (r, q) and (not (air and a) or max(abs(c[0] - r), abs(c[1] - q)) > uav_separation)
                                          for r, q, a in taken)]
        if not cells:
            return None
        r, c = cells[int(rng.integers(len(cells)))]
        taken.append((r, c, air))
        robots.append({"name": f"{plat}{k}", "platform": plat, "start": [r, c], "capabilities": profile})
    doc: dict[str, Any] = {"name": f"deconfliction-{seed}-{index}", "seed": int(index), "cell_size_m": 2.0,
                           "map": {"inline": grid.classes.tolist()}, "robots": robots, "planner": {"name": planner},
                           "output": {"figures": False}}
    if misread is not None:
        doc["truth"] = {"misclassified": {"share": misread, "seed": int(index)}}
    return doc


def run_config(doc: dict[str, Any], uav_separation: int = 1) -> dict[str, Any]:
    """Plan (and run the closed loop of) one world document; its deconfliction figures."""
    from semcov.mission.deconflict import Separation
    from semcov.mission.report import closed_loop_section
    from semcov.pipeline import plan_world, world_from_dict
    from semcov.pipeline.api import evaluate
    from semcov.run.deconfliction import deconfliction_section
    from semcov.run.report import plan_document

    world = world_from_dict(doc)
    plan = plan_world(world, dynamics=False).plan
    extra = closed_loop_section(world, plan, None, figures=False, dynamics=False) or {}
    pdoc = plan_document(world, plan, evaluate(world, plan), extra=extra)
    t0 = time.perf_counter()
    sec = deconfliction_section(pdoc, Separation(0, uav_separation))
    seconds = time.perf_counter() - t0
    air = {r["name"]: r["platform"] == "uav" for r in pdoc["robots"]}
    return {"name": doc["name"], "timeline": sec["timeline"], "resolved": sec["resolved"],
            "conflicts_before": sec["conflicts_before"], "conflicts_after": sec["conflicts_after"],
            "ground_conflicts_before": sec["conflicts_before_by_layer"]["ground"], "air_conflicts_before": sec["conflicts_before_by_layer"]["air"],
            "scan_after": scan_conflicts(sec, air, uav_separation),
            "end_before_s": sec["end_before_s"], "end_after_s": sec["end_after_s"], "delay_s": sec["delay_s"],
            "mean_robot_delay_s": sec["mean_robot_delay_s"], "seconds": seconds,
            "retreat_cells": sum(r["retreat_cells"] for r in sec["robots"]), "trimmed_cells": sum(r["trimmed_cells"] for r in sec["robots"]),
            "mission_status": (extra.get("mission") or {}).get("end", {}).get("status")}


def scan_conflicts(sec: dict[str, Any], air: dict[str, bool], uav_separation: int = 1) -> dict[str, int]:
    """Conflicts in a deconfliction section's schedules, read from them alone: per step of
    `step_s`, each robot occupies the cell it stands on and the cell it stands on one step later;
    ground robots conflict sharing a cell (and stay on their last cell after their end), UAVs
    coming within `uav_separation` cells (Chebyshev) until one has ended."""
    step = float(sec["step_s"])
    pos: dict[str, list[tuple[int, int]]] = {}
    for r in sec["robots"]:
        cells: list[tuple[int, int]] = []
        for t_s, row, col in r["schedule"]:
            k = int(round(t_s / step))
            while len(cells) < k:
                cells.append(cells[-1])
            cells.append((row, col))
        pos[r["name"]] = cells
    horizon = max(len(c) for c in pos.values())
    out = {"ground": 0, "air": 0}
    names = sorted(pos)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if air[a] != air[b]:
                continue
            sep = uav_separation if air[a] else 0
            for k in range(horizon):
                if air[a] and (k >= len(pos[a]) - 1 or k >= len(pos[b]) - 1):
                    continue  # a UAV that has ended has left the coverage altitude
                occ_a = {pos[a][min(k, len(pos[a]) - 1)], pos[a][min(k + 1, len(pos[a]) - 1)]}
                occ_b = {pos[b][min(k, len(pos[b]) - 1)], pos[b][min(k + 1, len(pos[b]) - 1)]}
                if any(max(abs(p[0] - q[0]), abs(p[1] - q[1])) <= sep for p in occ_a for q in occ_b):
                    out["air" if air[a] else "ground"] += 1
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `python -m semcov.bench deconfliction` (module docstring)."""
    p.add_argument("--configs", type=int, default=200, help="configurations (default 200)")
    p.add_argument("--seed", type=int, default=0, help="sweep seed (default 0)")
    p.add_argument("--planner", default="proposed", help="planner (default proposed)")
    p.add_argument("--closed-loop", action=argparse.BooleanOptionalAction, default=True,
                   help="run the closed loop and deconflict its executed timeline (default); else the planned paths")
    p.add_argument("--misread", type=float, default=0.02, help="share of known cells the truth misreads (default 0.02)")
    p.add_argument("--uav-separation", type=int, default=1, help="UAV separation in cells, Chebyshev (default 1)")
    p.add_argument("--out", type=Path, default=Path("out/deconfliction"), help="output directory")


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Headline figures over the configurations' rows."""
    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in rows])) if rows else float("nan")

    return {"configs": len(rows), "resolved": sum(r["resolved"] for r in rows),
            "conflicts_before": sum(r["conflicts_before"] for r in rows), "conflicts_after": sum(r["conflicts_after"] for r in rows),
            "ground_conflicts_before": sum(r["ground_conflicts_before"] for r in rows),
            "air_conflicts_before": sum(r["air_conflicts_before"] for r in rows),
            "scan_ground_after": sum(r["scan_after"]["ground"] for r in rows), "scan_air_after": sum(r["scan_after"]["air"] for r in rows),
            "configs_with_conflicts_before": sum(r["conflicts_before"] > 0 for r in rows),
            "configs_with_retreats": sum(r["retreat_cells"] > 0 for r in rows), "configs_with_trims": sum(r["trimmed_cells"] > 0 for r in rows),
            "trimmed_cells": sum(r["trimmed_cells"] for r in rows),
            "end_before_s_mean": mean("end_before_s"), "end_after_s_mean": mean("end_after_s"),
            "delay_s_mean": mean("delay_s"), "delay_s_max": max((r["delay_s"] for r in rows), default=float("nan")),
            "delay_pct_mean": float(np.mean([100.0 * r["delay_s"] / max(r["end_before_s"], 1e-9) for r in rows])) if rows else float("nan"),
            "mean_robot_delay_s_mean": mean("mean_robot_delay_s"), "seconds_median": float(np.median([r["seconds"] for r in rows])) if rows else float("nan")}


def main(args: argparse.Namespace) -> int:
    if args.configs < 1:
        raise SemcovError(f"--configs: expected a positive integer, got {args.configs}")
    if not 0.0 <= args.misread < 1.0:
        raise SemcovError(f"--misread: expected a share 0 <= p < 1, got {args.misread}")
    t0 = time.perf_counter()
    rows, skipped = [], 0
    for k in range(args.configs):
        doc = world_doc(k, args.seed, args.planner, args.misread if args.closed_loop else None, args.uav_separation)
        if doc is None:
            skipped += 1
            continue
        rows.append(run_config(doc, args.uav_separation))
    summary = {**summarise(rows), "skipped": skipped, "wall_s": time.perf_counter() - t0, "seed": args.seed,
               "planner": args.planner, "closed_loop": args.closed_loop, "misread": args.misread,
               "uav_separation_cells": args.uav_separation, "machine": platform.platform()}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))
    print(json.dumps(summary, indent=1))
    return 0 if summary["scan_ground_after"] == 0 and summary["resolved"] == summary["configs"] else 1
