"""Coverage at city scale: a MovingAI-style street map with a large mixed team (issue 13's scale target).

The map (`city_grid`): N x N cells of clear road (class 6) with building blocks of 10-16 x 10-16
cells every 20 cells (classes 0-3, which only UAVs may enter), and 3 % of the remaining road cells
blocked (class 8, ground robots only), seeded. The team (`semcov.bench.core.random_team`)
alternates quadruped and UAV robots, each started on a random cell its own set admits. Each
selected planner plans it once; the table gives mission time (s, the cost model of
`semcov.planning.balanced`), makespan (moves), both over the instance's lower bound
(`semcov.planning.balanced.bound.lower_bound`), coverage, infeasible allocation and planning time.

    python -m semcov.bench city [--size 256] [--robots 100] [--seed 0] [--planners proposed,balanced] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid


def city_grid(size: int, seed: int) -> SemanticGrid:
    """The seeded size x size street map of the module docstring (1 m cells)."""
    if size < 24:
        raise SemcovError(f"--size: expected at least 24 cells (one building block), got {size}")
    rng = np.random.default_rng(seed)
    cls = np.full((size, size), 6, dtype=np.int64)
    for r0 in range(4, size, 20):
        for c0 in range(4, size, 20):
            h, w = rng.integers(10, 17, size=2)
            cls[r0:r0 + h, c0:c0 + w] = rng.integers(0, 4)
    cls[(rng.random((size, size)) < 0.03) & (cls == 6)] = 8
    return SemanticGrid(cls, cell_size_m=1.0)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--size", type=int, default=256, help="map side in cells (default 256)")
    parser.add_argument("--robots", type=int, default=100, help="team size, alternating quadruped / UAV (default 100)")
    parser.add_argument("--seed", type=int, default=0, help="map and team seed (default 0)")
    parser.add_argument("--planners", default="proposed,balanced", help="comma-separated planners (default proposed,balanced)")
    parser.add_argument("--out", type=Path, default=None, help="also write city.json here")


def main(args: argparse.Namespace) -> int:
    from semcov.bench.core import random_team
    from semcov.planning.metrics import evaluate
    from semcov.planning.registry import make_plan, planner_names
    from semcov.planning.balanced.bound import lower_bound
    from semcov.planning.balanced.cost import mission_time_s
    from semcov.core.team import admitted_masks

    names = [p.strip() for p in args.planners.split(",") if p.strip()]
    unknown = sorted(set(names) - set(planner_names()))
    if unknown or not names:
        raise SemcovError(f"--planners: unknown {unknown or 'none given'}; expected some of {planner_names()}")
    if args.robots < 1:
        raise SemcovError(f"--robots: expected at least 1, got {args.robots}")
    grid = city_grid(args.size, args.seed)
    team = random_team(grid, args.robots, args.seed)
    bound = lower_bound(grid, team, admitted_masks(grid, team))
    rows = []
    for name in names:
        t0 = time.perf_counter()
        plan = make_plan(grid, team, name, seed=args.seed)
        seconds = time.perf_counter() - t0
        m = evaluate(grid, team, plan)
        t = mission_time_s(grid, team, plan)
        rows.append({"planner": name, "mission_time_s": t, "mission_over_bound": t / bound["seconds"],
                     "makespan": int(m.makespan), "makespan_over_bound": m.makespan / bound["steps"],
                     "coverage_pct": m.coverage_pct, "infeasible_allocation_pct": m.infeasible_allocation_pct,
                     "planning_s": seconds})
    machine = f"{platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end"
    print(f"city {args.size} x {args.size}, {args.robots} robots, seed {args.seed}: "
          f"UAV-only cells {100 * float(np.isin(grid.classes, [0, 1, 2, 3]).mean()):.0f} %, "
          f"bound {bound['seconds']:.1f} s / {bound['steps']} moves ({machine})")
    print("| planner | mission time (s) | / bound | makespan (moves) | / bound | coverage % | infeasible % | planning (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['planner']} | {r['mission_time_s']:.1f} | {r['mission_over_bound']:.2f} | {r['makespan']} | "
              f"{r['makespan_over_bound']:.2f} | {r['coverage_pct']:.1f} | {r['infeasible_allocation_pct']:.1f} | {r['planning_s']:.2f} |")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "city.json").write_text(json.dumps({"size": args.size, "robots": args.robots, "seed": args.seed,
                                                        "bound": bound, "rows": rows, "machine": machine}, indent=1))
    return 0
