"""Core planner speed: decomposition and coverage ordering on seeded scenes.

Cases (issue targets in brackets): 20x20 with 2 robots, decomposition + coverage [< 2 ms median];
200x200 with 8 robots, decomposition + coverage [< 2 s]; 1000x1000 with 16 robots, decomposition
alone [< 1 s]; plus mask aggregation of a 1920x1080 mask into 200x200 cells. Each case is timed
`--repeats` times after one warm-up call (which also loads the compiled kernels); the median and
the spread are reported with the machine it ran on.

Growth table (issue 16): planning time (decomposition + coverage ordering) against the number of
cells on 85 %-open random grids (`open_grid`), 100x100 to 2000x2000 (`GROWTH_SIDES`), with two
robots (one quadruped, one UAV) and with sixteen (`random_team`), and the exponent of a log-log
least-squares fit of time against cells between 200x200 and 2000x2000 [700x700 two robots < 3 s,
2000x2000 two robots < 30 s, exponent <= 1.3]. `--growth-max-side` drops the larger sizes (0 drops
the table); the default runs all of them.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from semcov.planning.proposed.decompose import geodesic_voronoi
from semcov.core.grid import SemanticGrid, grid_from_mask
from semcov.planning.registry import plan_capability_aware
from semcov.maps.scenes import generate_grid, generate_mask
from semcov.core.taxonomy import DEFAULT_PROFILES
from semcov.core.team import Robot


def random_team(grid, n_robots: int, seed: int) -> list[Robot]:
    """Alternate ground and UAV robots, each started on a random cell its own set admits."""
    rng = np.random.default_rng(seed)
    team = []
    for i in range(n_robots):
        profile = "ground" if i % 2 == 0 else "uav"
        cells = np.argwhere(grid.admitted(DEFAULT_PROFILES[profile]))
        r, c = cells[rng.integers(len(cells))]
        team.append(Robot(f"r{i}", "quadruped" if profile == "ground" else "uav", (int(r), int(c)), DEFAULT_PROFILES[profile]))
    return team


GROWTH_SIDES = (100, 200, 400, 700, 1000, 1400, 2000)
GROWTH_TEAMS = (2, 16)
FIT_SIDES = (200, 2000)  # sides (cells) bounding the exponent fit, inclusive


def open_grid(rows: int, cols: int, seed: int, open_share: float = 0.85) -> SemanticGrid:
    """An i.i.d. random grid: each cell is clear road/open land (class 6, admitted by both default
    profiles) with probability `open_share`, else one of the other nine classes or unknown, drawn
    uniformly. With the default profiles about 88 % of cells admit the ground robot and 97 % the UAV.
    """
    rng = np.random.default_rng(seed)
    others = np.array([-1, 0, 1, 2, 3, 4, 5, 7, 8, 9], dtype=np.int16)
    classes = np.where(rng.random((rows, cols)) < open_share, np.int16(6), others[rng.integers(len(others), size=(rows, cols))])
    return SemanticGrid(classes.astype(np.int16))


def fit_exponent(cells: list[float], seconds: list[float]) -> float:
    """Slope of the least-squares line through (log cells, log seconds): time ~ cells ** slope."""
    slope, _ = np.polyfit(np.log(np.asarray(cells, float)), np.log(np.asarray(seconds, float)), 1)
    return float(slope)


def growth_table(max_side: int, repeats: int, seed: int) -> dict:
    """Median planning time of `plan_capability_aware` per grid side and team size (see module
    docstring); each size is timed `repeats` times after a warm-up on a 100x100 grid that loads
    the compiled kernels. Returns {"rows": [...], "exponents": {team size: slope}} in seconds."""
    sides = [s for s in GROWTH_SIDES if s <= max_side]
    rows_out = []
    exponents = {}
    for n_robots in GROWTH_TEAMS:
        warm = open_grid(100, 100, seed)
        plan_capability_aware(warm, random_team(warm, n_robots, seed))
        for side in sides:
            grid = open_grid(side, side, seed + side)
            team = random_team(grid, n_robots, seed)
            samples = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                plan = plan_capability_aware(grid, team)
                samples.append(time.perf_counter() - t0)
            steps = sum(len(p) - 1 for p in plan.paths)
            row = {"side": side, "cells": side * side, "robots": n_robots, "median_s": statistics.median(samples),
                   "min_s": min(samples), "max_s": max(samples), "runs": repeats, "walk_steps": steps}
            rows_out.append(row)
            print(f"  {side}x{side}, {n_robots} robots: {_fmt(row['median_s'])} (min {_fmt(row['min_s'])}, max {_fmt(row['max_s'])}, {steps:,} steps)", flush=True)
        fit = [r for r in rows_out if r["robots"] == n_robots and FIT_SIDES[0] <= r["side"] <= FIT_SIDES[1]]
        if len(fit) >= 2:
            exponents[n_robots] = fit_exponent([r["cells"] for r in fit], [r["median_s"] for r in fit])
    return {"rows": rows_out, "exponents": exponents}


def _growth_report(growth: dict) -> list[str]:
    """Markdown lines: the growth table, the fitted exponents and the issue-16 targets."""
    by = {(r["side"], r["robots"]): r for r in growth["rows"]}
    sides = sorted({r["side"] for r in growth["rows"]})
    lines = ["| grid | cells | 2 robots: median | min - max | 16 robots: median | min - max |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for side in sides:
        cols = []
        for n_robots in GROWTH_TEAMS:
            r = by.get((side, n_robots))
            cols += [_fmt(r["median_s"]), f"{_fmt(r['min_s'])} - {_fmt(r['max_s'])}"] if r else ["-", "-"]
        lines.append(f"| {side}x{side} | {side * side:,} | " + " | ".join(cols) + " |")
    lines.append("")
    for n_robots, slope in growth["exponents"].items():
        span = [r["side"] for r in growth["rows"] if r["robots"] == n_robots and FIT_SIDES[0] <= r["side"] <= FIT_SIDES[1]]
        lines.append(f"fitted exponent (time ~ cells^k, {min(span)}x{min(span)} to {max(span)}x{max(span)}), {n_robots} robots: k = {slope:.2f}")
    checks = []
    for side, target in ((700, 3.0), (2000, 30.0)):
        r = by.get((side, 2))
        if r:
            checks.append(f"{side}x{side} two robots {_fmt(r['median_s'])} [< {target:g} s] {'yes' if r['median_s'] < target else 'NO'}")
    if 2 in growth["exponents"]:
        k = growth["exponents"][2]
        checks.append(f"exponent two robots {k:.2f} [<= 1.3] {'yes' if k <= 1.3 else 'NO'}")
    if checks:
        lines.append("targets: " + "; ".join(checks))
    return lines


def time_samples(fn: Callable[[], Any], repeats: int, clock: Callable[[], float] = time.perf_counter) -> list[float]:
    """Times (s, by `clock`: wall by default, `time.process_time` for this process's CPU time) of
    `repeats` runs of `fn` after one untimed warm-up run."""
    fn()
    samples = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        samples.append(clock() - t0)
    return samples


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=21, help="timed runs per case (default 21)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="directory for core.json")
    parser.add_argument("--growth-max-side", type=int, default=max(GROWTH_SIDES),
                        help=f"largest grid side of the growth table (default {max(GROWTH_SIDES)}: all of {list(GROWTH_SIDES)}; 0 skips it)")
    parser.add_argument("--growth-repeats", type=int, default=3, help="timed runs per growth-table size (default 3)")


def main(args: argparse.Namespace) -> int:
    cases = []
    for rows, n_robots, what, target in ((20, 2, "plan", 2e-3), (200, 8, "plan", 2.0), (1000, 16, "decompose", 1.0)):
        grid, _ = generate_grid(rows, rows, seed=args.seed, pixels_per_cell=2 if rows > 200 else 4)
        team = random_team(grid, n_robots, args.seed)
        fn = (lambda g=grid, t=team: plan_capability_aware(g, t)) if what == "plan" else (lambda g=grid, t=team: geodesic_voronoi(g, t))
        repeats = args.repeats if rows <= 200 else max(5, args.repeats // 3)
        cases.append((f"{what} {rows}x{rows}, {n_robots} robots", time_samples(fn, repeats), target))
    mask = generate_mask(108, 192, seed=args.seed, pixels_per_cell=10)  # 1080 x 1920 pixels
    cases.append(("aggregate 1920x1080 mask -> 200x200", time_samples(lambda: grid_from_mask(mask, 200, 200), args.repeats), 1.0))

    machine = f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}"
    print(f"machine: {machine}")
    print(f"{'case':<40}{'median':>12}{'min':>12}{'max':>12}{'target':>10}  ok")
    rows_out = []
    for name, samples, target in cases:
        med = statistics.median(samples)
        ok = med < target
        print(f"{name:<40}{_fmt(med):>12}{_fmt(min(samples)):>12}{_fmt(max(samples)):>12}{_fmt(target):>10}  {'yes' if ok else 'NO'}")
        rows_out.append({"case": name, "median_s": med, "min_s": min(samples), "max_s": max(samples), "runs": len(samples), "target_s": target, "ok": ok})
    result: dict[str, Any] = {"machine": machine, "cases": rows_out}
    if args.growth_max_side >= min(GROWTH_SIDES):
        load_before = os.getloadavg()
        print(f"growth: 85 %-open random grids, decomposition + coverage, median of {args.growth_repeats}")
        growth = growth_table(args.growth_max_side, args.growth_repeats, args.seed)
        load_after = os.getloadavg()
        growth["load_average_1_5_15_min"] = {"before": load_before, "after": load_after}
        print(f"load average (1, 5, 15 min) before {_load(load_before)}, after {_load(load_after)}")
        print("\n".join(_growth_report(growth)))
        result["growth"] = growth
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "core.json").write_text(json.dumps(result, indent=1))
    return 0


def _load(values) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


def _fmt(seconds: float) -> str:
    return f"{seconds * 1e3:.3f} ms" if seconds < 1 else f"{seconds:.3f} s"
