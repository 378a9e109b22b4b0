"""Speed of the MFC and LS-MCPP baselines and of loading small inline worlds (issue 27 item 6).

`python -m semcov.bench speed [--instances N] [--repeats K] [--seed S] [--out DIR]`

- MFC (`plan_mfc`, mapping "cell") and LS-MCPP (`plan_lsmcpp`, its defaults: 2000 iterations,
  half-cell operators) on the Table II configurations 0..N-1 of sweep seed S (20 x 20 scenes, a
  ground robot and a UAV): per instance the median of K warm runs (one untimed run first, so
  compilation is left out), then the median and 90th percentile over the instances; also the
  tree cover alone (`rooted_tree_cover`) and the local search alone (`local_search`).
- Loading: a seeded 20 x 20 inline world written to a YAML file in block style (one value a line,
  the worst case) and in flow style (one row a line), read with `load_world`; and the same
  document through `world_from_dict` (schema validation and grid construction without YAML).

Prints one line per case and writes `speed.json` (machine, load average before and after, every
per-instance median) into `--out`.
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
from typing import Any, Callable

import numpy as np
import yaml

from semcov.bench.configs import Config, make_config
from semcov.bench.core import time_samples
from semcov.maps.sources import load_world, world_from_dict
from semcov.planning.baselines.common import rooted_part, roots, terrain_graph
from semcov.planning.baselines.lsmcpp import SearchParams, half_cell_search, plan_lsmcpp
from semcov.planning.baselines.mfc import plan_mfc, rooted_tree_cover


def _median_s(fn: Callable[[], Any], repeats: int, clock: Callable[[], float]) -> float:
    """Median time (s, by `clock`) of `repeats` runs of `fn` after one untimed warm-up run."""
    return statistics.median(time_samples(fn, repeats, clock))


def inline_world(rows: int, cols: int, seed: int) -> dict[str, Any]:
    """A seeded inline world document: classes drawn from road (6), rubble (0) and water (1), a
    quadruped at the top-left corner and a UAV at the bottom-right (both on road)."""
    rng = np.random.default_rng(seed)
    classes = rng.choice([0, 1, 6], size=(rows, cols)).tolist()
    classes[0][0] = classes[rows - 1][cols - 1] = 6
    return {"name": "speed", "seed": seed, "map": {"inline": classes},
            "robots": [{"name": "ground", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
                       {"name": "air", "platform": "uav", "start": [rows - 1, cols - 1], "capabilities": "uav"}]}


def _summary(values: list[float]) -> dict[str, float]:
    ordered = sorted(values)
    return {"median_ms": 1e3 * statistics.median(ordered), "p90_ms": 1e3 * ordered[int(0.9 * (len(ordered) - 1))],
            "max_ms": 1e3 * ordered[-1]}


def _instance_medians(cfg: Config, k: int, repeats: int, clock: Callable[[], float]) -> dict[str, float]:
    """The four planner cases on one configuration (LS-MCPP seeded with k): median seconds."""
    grid, team = cfg.grid, list(cfg.team)
    graph = rooted_part(terrain_graph(grid), team)
    starts = roots(team)
    cover, _ = rooted_tree_cover(graph, starts)
    search = SearchParams(iterations=2000, forced_dedup_every=100, t0=1.0, t_final=0.1, gamma=0.01, seed=k)
    return {"mfc": _median_s(lambda: plan_mfc(grid, team), repeats, clock),
            "mfc tree cover": _median_s(lambda: rooted_tree_cover(graph, starts), repeats, clock),
            "lsmcpp": _median_s(lambda: plan_lsmcpp(grid, team, seed=k), repeats, clock),
            "lsmcpp local search": _median_s(lambda: half_cell_search(cover, graph, starts, search), repeats, clock)}


def run(instances: int, repeats: int, seed: int, clock: Callable[[], float] = time.perf_counter) -> dict[str, Any]:
    """Every case of the module docstring; per-instance medians in seconds, summaries in ms; times
    by `clock` (wall by default; `time.process_time`: this process's CPU time, which other load on
    the machine inflates far less)."""
    per: dict[str, list[float]] = {"mfc": [], "mfc tree cover": [], "lsmcpp": [], "lsmcpp local search": []}
    for k in range(instances):
        for name, seconds in _instance_medians(make_config(k, seed), k, repeats, clock).items():
            per[name].append(seconds)
    doc = inline_world(20, 20, seed)
    with tempfile.TemporaryDirectory(prefix="semcov-speed-") as tmp:
        block, flow = Path(tmp) / "block.yaml", Path(tmp) / "flow.yaml"
        block.write_text(yaml.safe_dump(doc, default_flow_style=False))
        flow.write_text(yaml.safe_dump(doc, default_flow_style=None))
        loads = {"load 20x20 inline world (YAML, block style)": [_median_s(lambda: load_world(block), 5 * repeats, clock)],
                 "load 20x20 inline world (YAML, flow rows)": [_median_s(lambda: load_world(flow), 5 * repeats, clock)],
                 "world_from_dict 20x20 (no YAML)": [_median_s(lambda: world_from_dict(doc), 5 * repeats, clock)]}
    per.update(loads)
    return {"per_instance_s": per, "summary": {name: _summary(v) for name, v in per.items()}}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--instances", type=int, default=20, help="Table II configurations 0..N-1 (default 20)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per instance and case (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed of the configurations (default 0)")
    parser.add_argument("--cpu", action="store_true", help="time this process's CPU time instead of wall time")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="directory for speed.json")


def main(args: argparse.Namespace) -> int:
    load_before = os.getloadavg()
    result = run(args.instances, args.repeats, args.seed, time.process_time if args.cpu else time.perf_counter)
    load_after = os.getloadavg()
    result["machine"] = f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}"
    result["load_average_1_5_15_min"] = {"before": load_before, "after": load_after}
    result["arguments"] = {"instances": args.instances, "repeats": args.repeats, "seed": args.seed, "cpu": args.cpu}
    result["clock"] = "CPU time of this process" if args.cpu else "wall time"
    print(f"{'case':<46}{'median':>10}{'p90':>10}{'max':>10}  (ms of {result['clock']}; per-instance medians of {args.repeats} warm runs)")
    for name, s in result["summary"].items():
        print(f"{name:<46}{s['median_ms']:>10.2f}{s['p90_ms']:>10.2f}{s['max_ms']:>10.2f}")
    print(f"machine: {result['machine']}; load average (1, 5, 15 min) before "
          f"{', '.join(f'{x:.1f}' for x in load_before)}, after {', '.join(f'{x:.1f}' for x in load_after)}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "speed.json").write_text(json.dumps(result, indent=1))
    return 0
