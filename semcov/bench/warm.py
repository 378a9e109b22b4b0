"""Warm numba's on-disk cache: plan small benchmark instances with every registered planner.

The planners' inner loops are numba kernels compiled on first call and cached on disk
(`@njit(cache=True)`: beside the sources in `__pycache__`, or in `NUMBA_CACHE_DIR`). Without a warm
cache, the first plan of each process after a fresh install or a source change pays the compile
(seconds). `make setup` runs this once, so that no user-facing plan or benchmark compiles.

It plans Table II configurations (`semcov.bench.configs`, sweep seed 0) through the same scoring as
`table2` (`semcov.bench.executors.evaluate_config`: planner, metrics, strict coverage, mission time,
lower bound), from index 0 on, until every planner has produced one plan (a planner may refuse an
instance, e.g. DARP on disconnected free space; it is then tried on the next one), and prints the
seconds each planner's first plan took (compile included on a cold cache).

    python -m semcov.bench warm [--planners NAMES] [--max-configs 20]
"""

from __future__ import annotations

import argparse
import os
import time

from semcov.core.errors import SemcovError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--planners", default=None, help="comma-separated planners (default: every registered planner)")
    parser.add_argument("--max-configs", type=int, default=20, help="configurations tried at most (default 20)")


def warm(planners: list[str], max_configs: int = 20) -> dict[str, float]:
    """Plan configurations 0, 1, ... of sweep seed 0 until each of `planners` planned one.

    Returns seconds (wall, this process) of each planner's first successful plan, scoring included.
    Raises SemcovError naming the planners that planned none of the first `max_configs`.
    """
    from semcov.bench.executors import evaluate_config

    params = {"lsmcpp": {"iterations": 50}}
    seconds: dict[str, float] = {}
    todo = list(planners)
    for index in range(max_configs):
        if not todo:
            break
        for name in list(todo):
            t0 = time.perf_counter()
            rec = evaluate_config(index, 0, [name], params)
            if any(row["ok"] for row in rec["rows"]):
                seconds[name] = time.perf_counter() - t0
                todo.remove(name)
    if todo:
        raise SemcovError(f"warm: planners {todo} planned none of configurations 0..{max_configs - 1}")
    return seconds


def main(args: argparse.Namespace) -> int:
    from semcov.planning.registry import planner_names

    names = planner_names() if args.planners is None else [p.strip() for p in args.planners.split(",") if p.strip()]
    unknown = sorted(set(names) - set(planner_names()))
    if unknown or not names:
        raise SemcovError(f"--planners: unknown planners {unknown or names}; expected some of {planner_names()}")
    if args.max_configs < 1:
        raise SemcovError(f"--max-configs: expected at least 1, got {args.max_configs}")
    t0 = time.perf_counter()
    seconds = warm(names, args.max_configs)
    where = os.environ.get("NUMBA_CACHE_DIR") or "__pycache__ beside the sources"
    for name, s in seconds.items():
        print(f"  {name}: first plan {s:.2f} s")
    print(f"warm: numba cache ({where}) holds every planner's kernels; {time.perf_counter() - t0:.1f} s")
    return 0
