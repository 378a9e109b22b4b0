"""Table II: the proposed and balanced planners (mission time; `balanced_steps`: makespan) against DARP, modified boustrophedon, LS-MCPP and MFC.

Runs every planner on seeded 20 x 20 configurations (`semcov.bench.configs`), stores each
configuration's record in `results.jsonl` as it arrives (a rerun with the same --out resumes and
skips finished configurations), then summarises the common set (configurations where every planner
produced a plan): mean coverage as the paper defines it, strict coverage (also reachable by the
robot through its own admitted cells), capability-infeasible allocation, makespan, and median
runtime per planner, mean mission time in seconds and the mean ratios of mission time and makespan
to a per-configuration lower bound (`semcov.planning.balanced.bound.lower_bound`: the simple one, and
for mission time also the turn-aware one, "seconds_turns"), with the exclusions counted by planner
and reason; records written before a column existed show nan there. Writes table2.md,
results.csv, results.json and table2.png into --out and prints the table beside the paper's.

    python -m semcov.bench table2 [--configs 900] [--seed 0] [--workers N]
                                  [--executor local|ray] [--address ADDR] [--out DIR]

Users' own maps: `--worlds DIR` runs the selected planners on every world file (`*.yaml`, `*.yml`)
in DIR instead of the seeded configurations, each loaded with `semcov.maps.sources.load_world` (any map
source a world may name: inline, npy, mask, scene, image, movingai), planned on the world's grid
and team with the world's `seed`, and writes the same files, with one row per world named by its
file; the paper's columns are left out. Only the map, team and seed of a world are used: its
planner, output, truth, sharing, faults, geometry and grounding sections are not, and no motion
grounding runs (robots' `motion` limits do set the mission-time cost model). Records are keyed by
the world file's name and a SHA-256 of its content (`world_digest`), so a rerun recomputes only
worlds that are new or changed. `--configs` and `--seed` do not apply to it and are refused.

    python -m semcov.bench table2 --worlds DIR [--planners ...] [--workers N] [--executor ...] [--out DIR]
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import os
import platform
import time
from collections import Counter
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from semcov.bench.configs import BENCH_SCENE, GRID_SIZE
from semcov.bench.executors import WorldJob, run_jobs
from semcov.core.errors import SemcovError

PLANNERS = ("proposed", "balanced", "balanced_steps", "darp", "boustrophedon", "lsmcpp", "mfc")
LABELS = {"proposed": "Proposed (capability-aware)", "balanced": "Balanced (capability-aware, mission time)",
          "balanced_steps": "Balanced, steps (capability-aware, makespan in moves)", "darp": "DARP", "boustrophedon": "Modified boustrophedon",
          "lsmcpp": "LS-MCPP", "mfc": "MFC rooted-tree cover"}
PAPER = {"proposed": (91.5, 0.0), "darp": (74.2, 21.0), "boustrophedon": (71.9, 22.6), "lsmcpp": (78.8, 21.5), "mfc": (79.1, 21.5)}
RESULTS = "results.jsonl"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--configs", type=int, default=None, help="configurations attempted (default 900)")
    parser.add_argument("--seed", type=int, default=None, help="sweep seed (default 0)")
    parser.add_argument("--worlds", type=Path, default=None, metavar="DIR",
                        help="plan every world file (*.yaml) in DIR instead of the seeded configurations")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="parallel workers (default: all cores)")
    parser.add_argument("--executor", choices=("local", "ray"), default="local", help="local process pool (default) or Ray")
    parser.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray instance)")
    parser.add_argument("--out", type=Path, default=Path("out/table2"), help="output directory (default out/table2)")
    parser.add_argument("--planners", default=",".join(PLANNERS), help="comma-separated planners (default: all seven)")
    parser.add_argument("--lsmcpp-iterations", type=int, default=2000, help="LS-MCPP iterations M (default 2000)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def sweep_meta(args: argparse.Namespace, planners: list[str], params: dict) -> dict:
    """What a results file must share with a run for it to be resumed."""
    return {"seed": args.seed, "planners": planners, "params": params, "grid": GRID_SIZE, "scene": repr(BENCH_SCENE)}


def worlds_meta(planners: list[str], params: dict) -> dict:
    """What a `--worlds` results file must share with a run for it to be resumed (the worlds
    themselves are matched record by record, by file name and content digest)."""
    return {"mode": "worlds", "planners": planners, "params": params}


def _record_key(rec: dict) -> int | tuple[str, str]:
    """A record's resume key: its configuration index, or (world file name, content digest)."""
    return (str(rec["world"]), str(rec["sha256"])) if "world" in rec else int(rec["config"])


def load_records(path: Path, meta: dict) -> dict:
    """Finished records of a results file (first line: its meta), keyed by configuration index
    (a sweep) or by (world file name, sha256) (`--worlds`)."""
    if not path.exists():
        return {}
    records: dict = {}
    with path.open() as fh:
        lines = fh.read().splitlines()
    if not lines:
        return {}
    head = json.loads(lines[0])
    if head.get("meta") != meta:
        raise SemcovError(f"--out: {path} holds a sweep with other settings ({head.get('meta')}); expected {meta}; use another --out")
    for k, line in enumerate(lines[1:], start=2):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as e:
            if k == len(lines):  # a line cut off by an interruption: recompute that configuration
                continue
            raise SemcovError(f"--out: {path} line {k} is not valid JSON") from e
        records[_record_key(rec)] = rec
    return records


def _run_todo(args: argparse.Namespace, meta: dict, records: dict, todo: list, total: int) -> float:
    """Append the records of `todo` jobs to the results file as they arrive (into `records` too);
    returns the seconds spent."""
    path = args.out / RESULTS
    if not path.exists() or path.stat().st_size == 0:
        path.write_text(json.dumps({"meta": meta}) + "\n")
    else:
        _drop_partial_line(path)
    t0 = time.perf_counter()
    if todo:
        bar = None
        if not args.no_progress:
            from tqdm import tqdm

            bar = tqdm(total=total, initial=total - len(todo), desc="table2", unit="world" if "mode" in meta else "config")
        with path.open("a") as fh:
            for rec in run_jobs(todo, args.executor, args.workers, args.address):
                fh.write(json.dumps(rec) + "\n")
                fh.flush()
                records[_record_key(rec)] = rec
                if bar is not None:
                    bar.update(1)
        if bar is not None:
            bar.close()
    return time.perf_counter() - t0


def run_sweep(args: argparse.Namespace, planners: list[str], params: dict) -> tuple[dict[int, dict], float]:
    """Run (or resume) the sweep; returns (records by configuration, seconds spent computing).
    `args.seed` None (arguments parsed by a caller, as in notebook 02) is the default sweep seed 0."""
    if args.seed is None:
        args.seed = 0
    args.out.mkdir(parents=True, exist_ok=True)
    meta = sweep_meta(args, planners, params)
    records = load_records(args.out / RESULTS, meta)
    todo = [(k, args.seed, planners, params) for k in range(args.configs) if k not in records]
    spent = _run_todo(args, meta, records, todo, args.configs)
    return {k: records[k] for k in sorted(records) if k < args.configs}, spent


WORLD_SUFFIXES = (".yaml", ".yml")


def world_digest(path: Path, grid) -> str:
    """SHA-256 (hex) of a world file's bytes and of the grid it loaded to (shape, cell size in
    metres, class ids), so that editing the world file or a map file it names (.map, .npy, a mask)
    changes the digest."""
    h = hashlib.sha256(Path(path).read_bytes())
    classes = np.ascontiguousarray(grid.classes, dtype=np.int64)
    h.update(repr((classes.shape, float(grid.cell_size_m))).encode())
    h.update(classes.tobytes())
    return h.hexdigest()


def load_world_jobs(folder: Path, planners: list[str], params: dict) -> list[WorldJob]:
    """Load every world file (*.yaml, *.yml; not in subfolders) of `folder`, sorted by name, into
    jobs. Raises SemcovError naming the folder (missing, not a folder, no world file) or the first
    world file that fails to load, with load_world's reason."""
    from semcov.pipeline import load_world

    folder = Path(folder)
    if not folder.exists():
        raise SemcovError(f"--worlds: {folder}: no such directory")
    if not folder.is_dir():
        raise SemcovError(f"--worlds: {folder}: not a directory")
    files = sorted(f for f in folder.iterdir() if f.suffix in WORLD_SUFFIXES and f.is_file())
    if not files:
        raise SemcovError(f"--worlds: {folder}: no world files (*.yaml, *.yml) in this directory")
    jobs = []
    for f in files:
        try:
            world = load_world(f)
        except SemcovError as e:
            msg = str(e)
            raise SemcovError(f"--worlds: {msg if str(f) in msg else f'{f}: {msg}'}") from None
        jobs.append(WorldJob(f.name, world_digest(f, world.grid), world.grid, tuple(world.team), int(world.seed),
                             tuple(planners), params))
    return jobs


def run_worlds(args: argparse.Namespace, jobs: list[WorldJob], planners: list[str], params: dict) -> tuple[dict[str, dict], float]:
    """Run (or resume) `jobs`; returns (records by world file name, in job order, seconds spent).
    A world whose file name and digest match a stored record is not recomputed."""
    args.out.mkdir(parents=True, exist_ok=True)
    meta = worlds_meta(planners, params)
    records = load_records(args.out / RESULTS, meta)
    todo = [job for job in jobs if (job.name, job.sha256) not in records]
    spent = _run_todo(args, meta, records, todo, len(jobs))
    return {job.name: records[(job.name, job.sha256)] for job in jobs}, spent


def _drop_partial_line(path: Path) -> None:
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])


def summarise(records: Mapping[Any, dict], planners: list[str]) -> dict:
    """Common set, exclusions by planner and reason, and per-planner means/medians."""
    skipped = [k for k, r in records.items() if "skipped" in r]
    exclusions: Counter = Counter()
    common = []
    for k, rec in records.items():
        if "skipped" in rec:
            continue
        by_planner = {row["planner"]: row for row in rec["rows"]}
        failed = [p for p in planners if not by_planner.get(p, {}).get("ok")]
        for p in failed:
            exclusions[(p, by_planner.get(p, {}).get("reason") or "missing")] += 1
        if not failed:
            common.append(k)
    table = {}
    for p in planners:
        rows = [next(r for r in records[k]["rows"] if r["planner"] == p) for k in common]
        runtimes = [r["runtime_s"] for k in records for r in records[k]["rows"] if r["planner"] == p and r["ok"]]
        col = lambda key, rows=rows: np.array([r[key] for r in rows], dtype=float)  # noqa: E731
        table[p] = {
            "coverage_pct": float(col("coverage_pct").mean()) if rows else float("nan"),
            "strict_coverage_pct": float(col("strict_coverage_pct").mean()) if rows else float("nan"),
            "infeasible_allocation_pct": float(col("infeasible_allocation_pct").mean()) if rows else float("nan"),
            "max_infeasible_allocation_pct": float(col("infeasible_allocation_pct").max()) if rows else float("nan"),
            "makespan": float(col("makespan").mean()) if rows else float("nan"),
            "mission_time_s": _mean_of(rows, "mission_time_s"),
            "mission_time_over_bound": _mean_ratio(rows, [records[k].get("lower_bound") for k in common], "mission_time_s", "seconds"),
            "mission_time_over_turn_bound": _mean_ratio(rows, [records[k].get("lower_bound") for k in common], "mission_time_s",
                                                        "seconds_turns"),
            "makespan_over_bound": _mean_ratio(rows, [records[k].get("lower_bound") for k in common], "makespan", "steps"),
            "median_runtime_s": float(np.median(runtimes)) if runtimes else float("nan"),
            "paper_coverage_pct": PAPER.get(p, (None, None))[0],
            "paper_infeasible_allocation_pct": PAPER.get(p, (None, None))[1],
        }
    counts = np.sum([r["class_counts"] for r in records.values() if "class_counts" in r], axis=0)
    shares = (100.0 * counts / counts.sum()).tolist() if np.size(counts) > 1 else []
    return {
        "class_shares_pct": dict(zip(["unknown"] + [str(k) for k in range(10)], shares)),
        "attempted": len(records),
        "skipped_no_start_cell": len(skipped),
        "common": len(common),
        "common_configs": common,
        "exclusions": [{"planner": p, "reason": r, "count": n} for (p, r), n in sorted(exclusions.items())],
        "table": table,
    }


def _mean_of(rows: list[dict], key: str) -> float:
    """Mean of `key` over rows (nan if any row lacks it, e.g. records from before it was recorded)."""
    vals = [r.get(key) for r in rows]
    return float(np.mean([float(v) for v in vals if v is not None])) if vals and None not in vals else float("nan")


def _mean_ratio(rows: list[dict], bounds: list[dict | None], key: str, bound_key: str) -> float:
    """Mean over rows of row[key] / bound[bound_key] (nan if any is missing or a bound is 0)."""
    vals = [r.get(key) / b[bound_key] if b and b.get(bound_key) and r.get(key) is not None else None for r, b in zip(rows, bounds)]
    return float(np.mean([float(v) for v in vals if v is not None])) if vals and None not in vals else float("nan")


def markdown(summary: dict, planners: list[str], machine: str, wall_s: float | None) -> str:
    """Table II as Markdown, ours beside the paper's (a `--worlds` run: without the paper's columns,
    with one row per world and planner)."""
    worlds = summary.get("mode") == "worlds"
    if worlds:
        lines = [
            f"# Table II on {summary['attempted']} worlds of {summary.get('worlds_dir')}: "
            f"{summary['common']} planned by every planner (the means below are over those)",
            "",
            "| Planner | Coverage % | Strict coverage % | Infeasible alloc. % | Mean makespan (moves) | Median runtime (ms) | Mean mission time (s) | Mission time / bound | Mission time / bound with turns | Makespan / bound |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
    else:
        lines = [
            f"# Table II reproduction: {summary['common']} common configurations of {summary['attempted']} attempted",
            "",
            "| Planner | Coverage % | Strict coverage % | Infeasible alloc. % | Paper coverage % | Paper infeasible % | Mean makespan (moves) | Median runtime (ms) | Mean mission time (s) | Mission time / bound | Mission time / bound with turns | Makespan / bound |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
    for p in planners:
        t = summary["table"][p]
        pc, pi = t["paper_coverage_pct"], t["paper_infeasible_allocation_pct"]
        paper = "" if worlds else f"{'' if pc is None else f'{pc:.1f}'} | {'' if pi is None else f'{pi:.1f}'} | "
        lines.append(
            f"| {LABELS.get(p, p)} | {t['coverage_pct']:.1f} | {t['strict_coverage_pct']:.1f} | {t['infeasible_allocation_pct']:.1f} | "
            f"{paper}{t['makespan']:.1f} | {1e3 * t['median_runtime_s']:.2f} | "
            f"{t.get('mission_time_s', float('nan')):.1f} | {t.get('mission_time_over_bound', float('nan')):.2f} | "
            f"{t.get('mission_time_over_turn_bound', float('nan')):.2f} | {t.get('makespan_over_bound', float('nan')):.2f} |"
        )
    if worlds:
        lines += ["", "Per world (file name; bound: the world's lower bounds, seconds / seconds with turns / moves):", "",
                  "| World | Grid | Planner | Coverage % | Strict coverage % | Infeasible alloc. % | Makespan (moves) | Mission time (s) | Bound (s / s with turns / moves) | Runtime (ms) |",
                  "|---|---|---|---:|---:|---:|---:|---:|---:|---:|"]
        for w in summary.get("per_world", []):
            head = f"| {w['world']} | {w['shape'][0]} x {w['shape'][1]} | {LABELS.get(w['planner'], w['planner'])} | "
            turns = w.get("bound_turns_s")
            bound = (f"{w['bound_s']:.1f} / {float('nan') if turns is None else turns:.1f} / {w['bound_steps']:.0f}"
                     if w.get("bound_s") is not None else "")
            if w["ok"]:
                lines.append(head + f"{w['coverage_pct']:.1f} | {w['strict_coverage_pct']:.1f} | {w['infeasible_allocation_pct']:.1f} | "
                             f"{w['makespan']:.0f} | {w['mission_time_s']:.1f} | {bound} | {1e3 * w['runtime_s']:.2f} |")
            else:
                lines.append(head + f"no plan: {w['reason']} | | | | | {bound} | |")
    if "proposed" in summary["table"]:
        lines += ["", f"Proposed, largest infeasible allocation over the common set: "
                  f"{summary['table']['proposed']['max_infeasible_allocation_pct']:.1f} %."]
    if summary.get("class_shares_pct") and not worlds:
        lines += ["", "Scene mix (share of cells per class id over all attempted configurations, %):", "",
                  "| " + " | ".join(summary["class_shares_pct"]) + " |",
                  "|" + "---:|" * len(summary["class_shares_pct"]),
                  "| " + " | ".join(f"{v:.1f}" for v in summary["class_shares_pct"].values()) + " |"]
    lines += ["", "Exclusions (planner: reason x count):", ""]
    if summary["exclusions"]:
        lines += [f"- {e['planner']}: {e['reason']} x {e['count']}" for e in summary["exclusions"]]
    else:
        lines.append("- none")
    if summary["skipped_no_start_cell"]:
        lines.append(f"- generator: no admitted start cell x {summary['skipped_no_start_cell']}")
    if worlds:
        lines += ["", "Worlds: each world file's map, team and seed (every planner gets the world's seed); its planner, "
                  "output, mission, geometry and grounding sections are not used and no motion grounding runs; robots' "
                  "motion limits set the mission-time cost model."]
    lines += ["", "Baselines: the modified boustrophedon gives its equal column bands to the robots in the order of their "
              "start columns (leftmost start, leftmost band); MFC and LS-MCPP use semcov's cell mapping (each semantic cell "
              "a terrain vertex with four sub-vertices, mapping=\"cell\"); the public reso1 / LS-MCPP code's mapping (each "
              "cell a sub-vertex, the 2x2 contraction as terrain graph) is mapping=\"subcell\" of plan_mfc / plan_lsmcpp."]
    lines += ["", "Coverage: known cells allocated to a robot whose capability set admits them (the paper's definition); "
              "strict: such cells the robot also reaches from its start through admitted cells.",
              "Mission time: the longest robot's walk in seconds under the cost model of semcov.planning.balanced (moves at "
              "each robot's speed, by default its platform's: quadruped 1.0 m/s, UAV 2.0 m/s, plus turn costs); bound: per configuration, "
              "the larger of each robot's forced work (cells only it reaches) and the team's reachable cells over its "
              "combined speed (semcov.planning.balanced.bound.lower_bound, turns left out); bound with turns: the same work plus the "
              "turns forced by the fewest straight stretches of reached cells covering each robot's exclusive cells and all reachable cells "
              "(a linear program; lower_bound's seconds_turns); ratios are means of per-configuration ratios.",
              "Balanced minimises the mission time in seconds (it gives the faster UAVs more cells); balanced_steps runs the "
              "same search minimising the makespan in moves (every move 1, turns 0); neither can minimise both.",
              "Runtime: planning time per instance measured around the planner call (semcov.planning.registry.make_plan), so it "
              "includes numba's compilation of the planners' kernels wherever their on-disk cache is cold (the first "
              "instance per worker process after a fresh install or a source change, seconds); `make setup` warms the "
              "cache (python -m semcov.bench warm), after which no instance compiles.",
              f"Machine: {machine}." + (f" Wall time of this invocation: {wall_s:.1f} s "
                                         f"({summary.get('computed', 0)} {'worlds' if worlds else 'configurations'} computed, the rest resumed)." if wall_s is not None else "")]
    return "\n".join(lines) + "\n"


BOUND_COLUMNS = {"lower_bound_steps": "steps", "lower_bound_s": "seconds", "lower_bound_turns_s": "seconds_turns"}


def write_csv(path: Path, records: Mapping[Any, dict]) -> None:
    """One row per (configuration, planner), or per (world file, planner) for `--worlds` records;
    the configuration's lower bounds (moves, seconds, seconds with turns) repeated on each of its
    rows (nan in records written before a bound was recorded)."""
    worlds = any("world" in rec for rec in records.values())
    ident = ["world", "sha256"] if worlds else ["config", "scene_seed"]
    keys = ident + ["planner", "ok", "reason", "coverage_pct", "strict_coverage_pct",
                    "infeasible_allocation_pct", "makespan", "mission_time_s", "runtime_s"] + list(BOUND_COLUMNS)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for k, rec in records.items():
            head = {"world": rec.get("world"), "sha256": rec.get("sha256")} if worlds else {"config": k, "scene_seed": rec.get("scene_seed")}
            bound = rec.get("lower_bound") or {}
            head.update({col: bound.get(key, float("nan")) for col, key in BOUND_COLUMNS.items()})
            for row in rec.get("rows", []):
                w.writerow({**head, **row})


def figure(path: Path, records: Mapping[Any, dict], summary: dict, planners: list[str]) -> None:
    """Mean coverage / strict coverage / infeasible allocation per planner beside the paper's, and
    per-configuration distributions on the common set."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    x = np.arange(len(planners))
    t = summary["table"]
    ax = axes[0]
    for off, key, label in ((-0.3, "coverage_pct", "coverage"), (-0.1, "strict_coverage_pct", "strict coverage"),
                            (0.1, "infeasible_allocation_pct", "infeasible alloc.")):
        ax.bar(x + off, [t[p][key] for p in planners], 0.2, label=label)
    paper = lambda key: [np.nan if t[p][key] is None else t[p][key] for p in planners]  # noqa: E731
    ax.scatter(x - 0.3, paper("paper_coverage_pct"), marker="_", s=300, c="k", label="paper")
    ax.scatter(x + 0.1, paper("paper_infeasible_allocation_pct"), marker="_", s=300, c="k")
    ax.set_xticks(x, planners, rotation=20)
    ax.set_ylabel("%")
    ax.set_title(f"means over {summary['common']} common {'worlds' if summary.get('mode') == 'worlds' else 'configurations'}")
    ax.legend(fontsize=8)
    common = summary["common_configs"]
    unit = "world" if summary.get("mode") == "worlds" else "configuration"
    for ax, key, title in ((axes[1], "coverage_pct", f"coverage per {unit}"),
                           (axes[2], "infeasible_allocation_pct", f"infeasible allocation per {unit}")):
        data = [[next(r for r in records[k]["rows"] if r["planner"] == p)[key] for k in common] for p in planners]
        ax.boxplot(data, tick_labels=planners) if common else None
        ax.set_title(title)
        ax.set_ylabel("%")
        ax.tick_params(axis="x", rotation=20)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def per_world_rows(records: Mapping[Any, dict], planners: list[str]) -> list[dict]:
    """One row per (world, planner) of `--worlds` records, in world order then `planners` order."""
    out = []
    for name, rec in records.items():
        bound = rec.get("lower_bound") or {}
        rows = {row["planner"]: row for row in rec["rows"]}
        for p in planners:
            row = rows.get(p, {"ok": False, "reason": "missing"})
            out.append({"world": name, "shape": rec.get("shape"), "planner": p, "ok": bool(row.get("ok")),
                        "reason": row.get("reason"), "bound_s": bound.get("seconds"), "bound_steps": bound.get("steps"),
                        "bound_turns_s": bound.get("seconds_turns"),
                        **{k: row.get(k) for k in ("coverage_pct", "strict_coverage_pct", "infeasible_allocation_pct",
                                                    "makespan", "mission_time_s", "runtime_s")}})
    return out


def main(args: argparse.Namespace) -> int:
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    from semcov.planning.registry import planner_names

    unknown = sorted(set(planners) - set(planner_names()))
    if unknown:
        raise SemcovError(f"--planners: unknown planners {unknown}; expected some of {planner_names()}")
    if not planners:
        raise SemcovError("--planners: expected at least one planner name")
    if args.workers < 1:
        raise SemcovError(f"--workers: expected at least 1, got {args.workers}")
    if args.address is not None and args.executor != "ray":
        raise SemcovError(f"--address: applies only with --executor ray (got --executor {args.executor})")
    worlds = getattr(args, "worlds", None)
    if worlds is not None:
        given = [f"--{k}" for k in ("configs", "seed") if getattr(args, k) is not None]
        if given:
            raise SemcovError(f"--worlds: {' and '.join(given)} cannot apply to a folder of worlds (they choose seeded "
                              "configurations; each world has its own seed); drop them")
    else:
        args.configs = 900 if args.configs is None else args.configs
        args.seed = 0 if args.seed is None else args.seed
        if args.configs < 1:
            raise SemcovError(f"--configs: expected a positive count, got {args.configs}")
    params = {"lsmcpp": {"iterations": args.lsmcpp_iterations}} if "lsmcpp" in planners else {}
    t0 = time.perf_counter()
    records: Mapping[Any, dict]
    if worlds is not None:
        jobs = load_world_jobs(worlds, planners, params)
        have = load_records(args.out / RESULTS, worlds_meta(planners, params))
        n_before = sum((job.name, job.sha256) in have for job in jobs)
        records, compute_s = run_worlds(args, jobs, planners, params)
    else:
        n_before = len(load_records(args.out / RESULTS, sweep_meta(args, planners, params))) if (args.out / RESULTS).exists() else 0
        records, compute_s = run_sweep(args, planners, params)
    summary = summarise(records, planners)
    summary["computed"] = len(records) - min(n_before, len(records))
    if worlds is not None:
        summary.update(mode="worlds", worlds_dir=str(worlds), per_world=per_world_rows(records, planners))
    wall = time.perf_counter() - t0
    machine = f"{platform.machine()}, {os.cpu_count()} cores, executor {args.executor}, {args.workers} workers"
    summary.update(machine=machine, wall_s=wall, compute_s=compute_s, command=vars(args) | {"out": str(args.out)})
    md = markdown(summary, planners, machine, wall)
    (args.out / "table2.md").write_text(md)
    write_csv(args.out / "results.csv", records)
    (args.out / "results.json").write_text(json.dumps({"summary": summary, "records": list(records.values())}, indent=1, default=str))
    figure(args.out / "table2.png", records, summary, planners)
    print(md)
    print(f"wrote {args.out}/table2.md, results.csv, results.json, table2.png ({wall:.1f} s)")
    return 0
