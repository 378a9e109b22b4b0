"""Motion-grounding speed: cold (empty cache) versus warm (cached) grounding of a world's plan,
what dominates the cold run, the shape of the quadruped's trajectories (medians of length, turn
and duration per step), and the validation suite's false accepts / rejects.

    python -m semcov.bench grounding [--world worlds/default.yaml] [--repeats 5] [--out out/bench]

Cold: a fresh GroundingCache, so every distinct local situation runs OMPL and Drake once (the Drake
models are built, and the quadruped's step limit derived, inside the cold time). Warm: the same
plan rechecked with the filled cache, `--repeats` times (median reported). Also timed: a warm
recheck from a cache saved to disk and loaded in a fresh GroundingCache.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from dynamics.cache import GroundingCache
from dynamics.feasibility import Grounding
from dynamics.validation import run_suite, suite_table
from semcov.pipeline import plan_world
from semcov.pipeline import load_world
from semcov.config.world import World
from semcov.core.errors import SemcovError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", type=Path, default=Path("worlds/default.yaml"), help="world file (default worlds/default.yaml)")
    parser.add_argument("--repeats", type=int, default=5, help="warm rechecks (default 5)")
    parser.add_argument("--no-suite", action="store_true", help="skip the validation suite")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="directory for grounding.json")


def _grounded(world: World, cache: GroundingCache) -> Grounding:
    """The grounding of `world` planned with `cache` (SemcovError when the world is not grounded)."""
    got = plan_world(world, cache=cache).grounding
    if got is None:
        raise SemcovError("bench grounding: the world's plan was not grounded (its planner takes no grounding feedback)")
    return got


def trajectory_shape(grounding: Grounding) -> dict:
    """Per quadruped robot, medians over its path steps with a trajectory: length walked (m),
    total turn (rad, summed |yaw change|) and duration (s)."""
    out = {}
    for rg in grounding.robots:
        if rg.platform != "quadruped":
            continue
        rows = []
        for _, _, v in rg.transitions:
            if v.trajectory is None or "yaw" not in v.trajectory:
                continue
            xy, yaw = np.asarray(v.trajectory["xyz"])[:, :2], np.unwrap(np.asarray(v.trajectory["yaw"]))
            rows.append((np.hypot(*np.diff(xy, axis=0).T).sum(), np.abs(np.diff(yaw)).sum(), v.trajectory["t"][-1]))
        if rows:
            med = np.median(np.array(rows), axis=0)
            out[rg.name] = {"steps": len(rows), "length_m": float(med[0]), "turn_rad": float(med[1]), "duration_s": float(med[2])}
    return out


def main(args: argparse.Namespace) -> int:
    world = load_world(args.world)
    cache = GroundingCache()
    t0 = time.perf_counter()
    cold = _grounded(world, cache)
    t_cold = time.perf_counter() - t0
    warm = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        again = _grounded(world, cache)
        warm.append(time.perf_counter() - t0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "verdicts.pkl"
        cache.save(path)
        disk = GroundingCache.load(path)
        t0 = time.perf_counter()
        from_disk = _grounded(world, disk)
        t_disk = time.perf_counter() - t0
    s = cold.stats
    machine = f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}"
    print(f"machine: {machine}")
    print(f"world: {args.world} ({world.grid.shape[0]}x{world.grid.shape[1]}, {len(world.team)} robots)")
    print(f"cold grounding      {t_cold:8.2f} s   ({s['cache_misses']} verdicts computed, {s['cache_hits']} reused; {cold.rounds} rounds)")
    print(f"  of which: models+step limit {s['models_s']:.2f} s, OMPL {s.get('ompl_s', 0):.2f} s, Drake checks {s.get('drake_s', 0):.2f} s, "
          f"footprint C-space {s.get('geometry_s', 0):.2f} s")
    print(f"warm recheck        {statistics.median(warm):8.3f} s   median of {len(warm)} (min {min(warm):.3f}, max {max(warm):.3f}); "
          f"{again.stats['cache_misses']} misses")
    print(f"recheck from disk   {t_disk:8.3f} s   ({from_disk.stats['cache_misses']} misses; models rebuilt)")
    print(f"speed-up cold/warm  {t_cold / statistics.median(warm):8.1f} x")
    shape = trajectory_shape(cold)
    for name, m in shape.items():
        print(f"{name:<12} {m['steps']} steps with a trajectory: median {m['length_m']:.2f} m walked, "
              f"{m['turn_rad']:.2f} rad turned, {m['duration_s']:.1f} s")
    doc = {"machine": machine, "world": str(args.world), "cold_s": t_cold, "warm_s": warm, "disk_s": t_disk,
           "cold_stats": s, "warm_misses": again.stats["cache_misses"], "rounds": cold.rounds,
           "removed_cells": len(cold.removed_cells()), "quadruped_trajectories": shape}
    if not args.no_suite:
        suite = run_suite()
        print(f"validation suite    {suite['cases']} cases: {suite['false_accepts']} false accepts, "
              f"{suite['false_rejects']} false rejects, {suite['wrong_reasons']} wrong reasons, "
              f"{suite['execution_failures']} of {suite['executed']} accepted trajectories out of tolerance when executed in Drake")
        print(f"                    {suite['undecided']} undecided")
        doc["suite"] = {k: v for k, v in suite.items() if k != "rows"} | {
            "rows": [{k: r[k] for k in ("case", "truth", "status", "verdict", "value", "limit")} for r in suite["rows"]]}
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "validation.md").write_text(suite_table(suite) + "\n")
        print(f"wrote {args.out / 'validation.md'}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "grounding.json").write_text(json.dumps(doc, indent=1, default=float))
    print(f"wrote {args.out / 'grounding.json'}")
    return 0
