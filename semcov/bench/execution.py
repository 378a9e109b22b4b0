"""Execution of grounded plans in Drake: how many accepted steps stay within tolerance when run.

    python -m semcov.bench execution [--world W ...] [--max-steps 40] [--workers 2] [--out out/bench]

For each world, `semcov.run.execute.execute_world` grounds the plan (with the verdict cache) and
executes its accepted steps: the quadruped walks each OMPL trajectory with the crawl gait in a
Drake contact simulation, the UAV re-flies each recorded trajectory closed-loop. Also executed:
the validation suite's accepted trajectories. Reported per platform: steps executed, how many
left the tolerance and why, and the walk's speed (simulated seconds per wall second, median).
Writes execution.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
from collections import Counter
from pathlib import Path

from semcov.run.execute import execute_world
from dynamics.validation import run_suite

DEFAULT_WORLDS = (Path("worlds/dynamics_rubble_gap.yaml"), Path("worlds/default.yaml"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", type=Path, action="append", help="world file (repeatable; default: "
                        + ", ".join(str(w) for w in DEFAULT_WORLDS) + ")")
    parser.add_argument("--max-steps", type=int, default=40, help="steps per world, spread along the paths (default 40)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="worker processes (default: all cores)")
    parser.add_argument("--no-suite", action="store_true", help="skip the validation suite")
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="directory for execution.json")


def _summary(rows: list[dict]) -> dict:
    out = {}
    for plat in sorted({r["platform"] for r in rows}):
        mine = [r for r in rows if r["platform"] == plat]
        failed = [r for r in mine if not r["ok"]]
        entry = {"executed": len(mine), "failures": len(failed), "by_reason": dict(Counter(r["reason"] for r in failed))}
        if plat == "quadruped":
            entry["sim_per_wall_median"] = statistics.median(r["sim_s"] / r["wall_s"] for r in mine if r["wall_s"] > 0)
            entry["wall_s_median"] = statistics.median(r["wall_s"] for r in mine)
            entry["max_tracking_error_m_median"] = statistics.median(r["max_tracking_error_m"] for r in mine)
        out[plat] = entry
    return out


def _print(label: str, summary: dict) -> None:
    for plat, s in summary.items():
        extra = (f"; walk {s['sim_per_wall_median']:.1f}x real time, {s['wall_s_median']:.1f} s wall per step (medians)"
                 if plat == "quadruped" else "")
        print(f"{label:<38} {plat:<10} {s['executed']:>4} executed, {s['failures']:>3} out of tolerance "
              f"{s['by_reason'] or ''}{extra}")


def main(args: argparse.Namespace) -> int:
    machine = f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}"
    print(f"machine: {machine}")
    doc: dict = {"machine": machine, "worlds": {}}
    for world in args.world or DEFAULT_WORLDS:
        report = execute_world(world, max_steps=args.max_steps, workers=args.workers)
        summary = _summary(report["rows"])
        _print(f"{world} ({report['executed']} of {report['steps']})", summary)
        doc["worlds"][str(world)] = {"summary": summary, **report}
    if not args.no_suite:
        suite = run_suite()
        rows = [r["execution"] for r in suite["rows"] if r["execution"]]
        summary = _summary(rows)
        _print("validation suite", summary)
        doc["suite"] = {"summary": summary, "rows": [{"case": r["case"], **r["execution"]} for r in suite["rows"] if r["execution"]]}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "execution.json").write_text(json.dumps(doc, indent=1, default=float))
    print(f"wrote {args.out / 'execution.json'}")
    return 0
