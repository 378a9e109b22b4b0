"""Planning only what the segmenter is sure of: the closed loop in labelled aerial worlds at several
`safety.planning_threshold` values (issue 24 item 1).

Each world is written and segmented as `python -m semcov.bench safety` does (a quadruped "spot" and
a UAV "hawk" on a 20 x 20 grid, `semcov.bench.perception_worlds.write_world`); for each threshold
it is planned (`--no-dynamics`) with the threshold set, judged against the truth (cells assigned to
a robot the truth forbids there, `semcov.pipeline.perception.plan_truth_figures`), and run in the
closed loop with the entry rule on under one sensing setting. Per threshold: violations (per 1,000
cells entered), cells a robot was planned onto that the truth forbids it, covered truly reachable
cells, mission time and its ratio to threshold 0 (the class masks alone), converged missions.

    python -m semcov.bench planning-threshold [--styles grid,organic] [--worlds 2] [--size 512]
        [--seed0 S] [--thresholds 0,0.5,0.7,0.9] [--setting 0.05/2] [--model LABEL=WEIGHTS[:FAMILY]]...
        [--no-shipped] [--out DIR]

Writes DIR/results.json and DIR/table.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from semcov.core.errors import SemcovError


def _thresholds(text: str) -> list[float]:
    """'0,0.5,0.9' -> [0.0, 0.5, 0.9] (each 0 <= t < 1)."""
    try:
        values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise SemcovError(f"--thresholds: expected comma-separated numbers in [0, 1), got {text!r}") from None
    if not values or any(not 0 <= t < 1 for t in values):
        raise SemcovError(f"--thresholds: expected comma-separated numbers in [0, 1), got {text!r}")
    return values


def run_world(path: Path, thresholds: list[float], error: float, confirmations: int) -> list[dict]:
    """Load and segment one world file once, then plan it and run its closed loop (entry rule on)
    at each planning threshold; one record per threshold."""
    from semcov.mission.loop import run_world_mission
    from semcov.pipeline import load_world, plan_world
    from semcov.pipeline.perception import plan_truth_figures

    world = load_world(path)
    out = []
    for t in thresholds:
        w = replace(world, safety=world.safety.model_copy(update={"planning_threshold": t}))
        plan = plan_world(w, dynamics=False).plan
        truth = plan_truth_figures(w, plan)
        m = run_world_mission(w, plan, use_dynamics=False, sensor_error=error, sensor_confirmations=confirmations).summary()
        out.append({"world": path.name, "threshold": t, "planned_pairs": int(np.asarray(plan.allocation, bool).sum()),
                    "unsafe_planned_cells": truth.unsafe_assigned_cells if truth is not None else None,
                    "violations": m["violations"], "entered": m["safety"]["cells_entered"],
                    "covered_pct": m["coverage_of_all_reachable_truth_pct"], "duration_s": m["duration_s"],
                    "waiting_s": m["safety"]["waiting_s"], "converged": m["converged"], "status": m["end"]["status"]})
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `python -m semcov.bench planning-threshold` (module docstring)."""
    from semcov.perception.styles import FAMILIES

    p.add_argument("--styles", default=",".join(FAMILIES), help="comma-separated style families (default all)")
    p.add_argument("--worlds", type=int, default=2, help="scenes per style family (default 2)")
    p.add_argument("--size", type=int, default=512, help="scene edge in pixels (default 512)")
    p.add_argument("--seed0", type=int, default=6_000_000, help="first scene seed (default 6000000, as `bench safety`)")
    p.add_argument("--thresholds", default="0,0.5,0.7,0.9", help="planning thresholds, comma-separated (default 0,0.5,0.7,0.9)")
    p.add_argument("--setting", default="0.05/2", help="sensing: ERROR/CONFIRMATIONS or 'perfect' (default 0.05/2)")
    p.add_argument("--model", action="append", default=[], metavar="LABEL=WEIGHTS[:FAMILY]",
                   help="another U-Net (e.g. a leave-one-style-out one on its held-out FAMILY); repeatable")
    p.add_argument("--no-shipped", action="store_true", help="score only the --model weights, not the shipped ones")
    p.add_argument("--out", type=Path, default=Path("out/bench/planning_threshold"))


def main(args: argparse.Namespace) -> int:
    """Run the benchmark (module docstring); 0 on success."""
    from semcov.bench.perception_worlds import write_world
    from semcov.bench.safety import _models, _settings
    from semcov.perception.styles import FAMILIES

    styles = [s.strip() for s in args.styles.split(",") if s.strip()]
    if not styles or any(s not in FAMILIES for s in styles):
        raise SemcovError(f"--styles: expected families from {', '.join(FAMILIES)}, got {args.styles!r}")
    if args.worlds < 1:
        raise SemcovError(f"--worlds: expected at least 1, got {args.worlds}")
    thresholds = _thresholds(args.thresholds)
    (error, confirmations), *more = _settings(args.setting)
    if more:
        raise SemcovError(f"--setting: expected one sensing setting, got {args.setting!r}")
    t0 = time.perf_counter()
    records = []
    models = _models(args.model, styles)[1 if args.no_shipped else 0:]
    if not models:
        raise SemcovError("--no-shipped: name at least one --model")
    for label, weights, scored in models:
        for style in scored:
            out = Path(args.out) / label / style
            out.mkdir(parents=True, exist_ok=True)
            for seed in range(args.seed0, args.seed0 + args.worlds):
                path = write_world(out, seed, style, args.size, weights, None)
                try:
                    rows = run_world(path, thresholds, error, confirmations)
                except SemcovError as e:
                    print(f"{label} {style} {path.name}: refused: {e}", flush=True)
                    continue
                records += [{"model": label, "style": style, **r} for r in rows]
                print(f"{label} {style} {path.name}: " + ", ".join(
                    f"t={r['threshold']:g}: {r['violations']} violations, {r['unsafe_planned_cells']} unsafe planned, "
                    f"{r['covered_pct']:.1f} % covered, {r['duration_s']:.0f} s" for r in rows), flush=True)
    table = summarise(records, thresholds)
    doc = {"rows": table, "seconds": time.perf_counter() - t0, "setting": [error, confirmations], "worlds_per_style": args.worlds,
           "size": args.size, "seed0": args.seed0, "machine": f"{platform.machine()}, {os.cpu_count()} cores",
           "load_average": os.getloadavg()}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "results.json").write_text(json.dumps({"summary": doc, "records": records}, indent=1))
    lines = ["| model | threshold | worlds | violations (per 1,000 entered) | unsafe cells planned | covered % mean / min "
             "| mission s | time ratio to 0 | converged |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in table:
        lines.append(f"| {r['model']} | {r['threshold']:g} | {r['worlds']} | {r['violations']} ({r['violations_per_1000']:.2f}) | "
                     f"{r['unsafe_planned_cells']} | {r['covered_pct_mean']:.1f} / {r['covered_pct_min']:.1f} | "
                     f"{r['duration_s_mean']:.0f} | {r['time_ratio']:.2f} | {r['converged']} |")
    (Path(args.out) / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


def summarise(records: list[dict], thresholds: list[float]) -> list[dict]:
    """One row per (model, threshold) over its worlds; `time_ratio` against the same model's
    first threshold (0: the class masks alone, when listed first)."""
    rows = []
    for model in sorted({r["model"] for r in records}, key=lambda m: (m != "shipped", m)):
        base = None
        for t in thresholds:
            g = [r for r in records if r["model"] == model and r["threshold"] == t]
            if not g:
                continue
            entered, violations = sum(r["entered"] for r in g), sum(r["violations"] for r in g)
            row = {"model": model, "threshold": t, "worlds": len(g), "violations": violations,
                   "violations_per_1000": 1000.0 * violations / max(1, entered),
                   "unsafe_planned_cells": sum(r["unsafe_planned_cells"] or 0 for r in g),
                   "planned_pairs": sum(r["planned_pairs"] for r in g),
                   "covered_pct_mean": float(np.mean([r["covered_pct"] for r in g])),
                   "covered_pct_min": float(np.min([r["covered_pct"] for r in g])),
                   "duration_s_mean": float(np.mean([r["duration_s"] for r in g])), "converged": sum(r["converged"] for r in g)}
            base = base or row["duration_s_mean"]
            row["time_ratio"] = row["duration_s_mean"] / max(1e-9, base)
            rows.append(row)
    return rows
