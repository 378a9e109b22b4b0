"""Safe coverage with an imperfect map: the closed loop in labelled aerial worlds, with and without the entry rule.

For each segmenter model and style family, `--worlds` scenes are rendered and written as world
files with their truth masks (`semcov.bench.perception_worlds.write_world`: a quadruped "spot"
and a UAV "hawk" on a 20 x 20 grid), segmented and planned as `python -m semcov.run WORLD
--no-dynamics` would, and run in the closed loop of the labelled world under each sensing
setting (perfect, or misreadings at rate P with K confirming viewpoints) with the world's safety
policy on (the entry rule and scouting, `semcov.mission.safety`, `semcov.mission.scouting`) and
off. Per row:

- violations: steps onto a cell the truth forbids the robot, also per 1,000 cells entered, and
  the worlds with none;
- covered: truly reachable cells (from a start or where a robot ended) that some robot covered;
- mission time (simulated s), its ratio to the same missions with the policy off, waiting time
  (move slots a robot had work but held or waited), converged missions (settled with every truly
  reachable cell covered and nobody stranded), stranded robots.

    python -m semcov.bench safety [--styles grid,organic] [--worlds 4] [--size 512] [--seed0 S]
        [--model LABEL=WEIGHTS[:FAMILY]]... [--no-shipped] [--settings perfect,0.05/1,0.05/2,0.05/3] [--out DIR]

`--model` adds a model (e.g. a leave-one-style-out one, scored on its held-out FAMILY only); the
shipped weights are scored on every style of `--styles` unless `--no-shipped`. Writes DIR/results.json and
DIR/table.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from semcov.core.errors import SemcovError


def _settings(text: str) -> list[tuple[float, int]]:
    """[(error, confirmations)] from "perfect,0.05/2,...", refused naming the bad item."""
    out = []
    for item in text.split(","):
        item = item.strip()
        if item == "perfect":
            out.append((0.0, 1))
            continue
        try:
            p, k = item.split("/")
            error, confirmations = float(p), int(k)
        except ValueError:
            raise SemcovError(f"--settings: expected 'perfect' or ERROR/CONFIRMATIONS (e.g. 0.05/2), got {item!r}") from None
        if not 0.0 <= error <= 1.0 or confirmations < 1:
            raise SemcovError(f"--settings: {item!r}: error must be 0..1 and confirmations at least 1")
        out.append((error, confirmations))
    return out


def _models(specs: list[str], styles: list[str], shipped: bool = True) -> list[tuple[str, Path | None, list[str]]]:
    """[(label, weights or None for the shipped ones, styles scored)]; the shipped weights first
    unless `shipped` is False."""
    out: list[tuple[str, Path | None, list[str]]] = [("shipped", None, styles)] if shipped else []
    for spec in specs:
        label, sep, rest = spec.partition("=")
        weights, _, family = rest.partition(":")
        if not sep or not label or not weights:
            raise SemcovError(f"--model: expected LABEL=WEIGHTS[:FAMILY], got {spec!r}")
        if not Path(weights).is_file():
            raise SemcovError(f"--model: no such weights file {weights}")
        out.append((label, Path(weights), [family] if family else styles))
    return out


def run_world(path: Path, settings: list[tuple[float, int]]) -> list[dict]:
    """Load, segment and plan one world file, then run its closed loop per sensing setting with
    the safety policy on and off; one record per (setting, policy)."""
    from semcov.mission.loop import run_world_mission
    from semcov.pipeline import load_world, plan_world

    world = load_world(path)
    plan = plan_world(world, dynamics=False).plan
    out = []
    for error, confirmations in settings:
        for policy in ("on", "off"):
            extra: dict[str, Any] = {} if policy == "on" else {"safety": None, "scout": False}
            m = run_world_mission(world, plan, use_dynamics=False, sensor_error=error, sensor_confirmations=confirmations,
                                  **extra).summary()
            out.append({"world": path.name, "error": error, "confirmations": confirmations, "policy": policy,
                        "violations": m["violations"], "entered": m["safety"]["cells_entered"],
                        "covered_pct": m["coverage_of_all_reachable_truth_pct"], "duration_s": m["duration_s"],
                        "waiting_s": m["safety"]["waiting_s"], "converged": m["converged"], "status": m["end"]["status"],
                        "stranded": len(m["end"]["stranded"]), "reasons": m["end"]["reasons"],
                        "scouting": m.get("scouting")})
    return out


def summarise(records: list[dict]) -> dict:
    """One row's figures over its records (module docstring)."""
    entered = sum(r["entered"] for r in records)
    violations = sum(r["violations"] for r in records)
    return {"worlds": len(records), "violations": violations, "entered": entered,
            "violations_per_1000": 1000.0 * violations / max(1, entered),
            "worlds_without_violation": sum(r["violations"] == 0 for r in records),
            "covered_pct_mean": float(np.mean([r["covered_pct"] for r in records])),
            "covered_pct_min": float(np.min([r["covered_pct"] for r in records])),
            "duration_s_mean": float(np.mean([r["duration_s"] for r in records])),
            "waiting_s_mean": float(np.mean([r["waiting_s"] for r in records])),
            "converged": sum(r["converged"] for r in records), "stranded": sum(r["stranded"] for r in records)}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `python -m semcov.bench safety` (module docstring)."""
    from semcov.perception.styles import FAMILIES

    p.add_argument("--styles", default=",".join(FAMILIES), help="comma-separated style families (default all)")
    p.add_argument("--worlds", type=int, default=4, help="scenes per style family (default 4)")
    p.add_argument("--size", type=int, default=512, help="scene edge in pixels (default 512)")
    p.add_argument("--seed0", type=int, default=6_000_000, help="first scene seed (default 6000000, outside training)")
    p.add_argument("--model", action="append", default=[], metavar="LABEL=WEIGHTS[:FAMILY]",
                   help="another U-Net to score (e.g. a leave-one-style-out model on its held-out FAMILY); repeatable")
    p.add_argument("--settings", default="perfect,0.05/1,0.05/2,0.05/3",
                   help="sensing settings: 'perfect' or ERROR/CONFIRMATIONS, comma-separated (default perfect,0.05/1,0.05/2,0.05/3)")
    p.add_argument("--no-shipped", action="store_true",
                   help="score only the --model weights (e.g. a held-out model, the shipped rows run apart)")
    p.add_argument("--out", type=Path, default=Path("out/bench/safety"))


def main(args: argparse.Namespace) -> int:
    """Run the benchmark (module docstring); 0 on success."""
    from semcov.bench.perception_worlds import write_world
    from semcov.perception.styles import FAMILIES

    styles = [s.strip() for s in args.styles.split(",") if s.strip()]
    bad = [s for s in styles if s not in FAMILIES]
    if bad or not styles:
        raise SemcovError(f"--styles: expected families from {', '.join(FAMILIES)}, got {args.styles!r}")
    if args.worlds < 1:
        raise SemcovError(f"--worlds: expected at least 1, got {args.worlds}")
    settings = _settings(args.settings)
    models = _models(args.model, styles, shipped=not args.no_shipped)
    if not models:
        raise SemcovError("--no-shipped: give at least one --model to score")
    t0 = time.perf_counter()
    records = []
    jobs = [(label, weights, style) for label, weights, scored in models for style in scored]
    for j, (label, weights, style) in enumerate(jobs):
        out = Path(args.out) / label / style
        out.mkdir(parents=True, exist_ok=True)
        for seed in range(args.seed0, args.seed0 + args.worlds):
            path = write_world(out, seed, style, args.size, weights, None)
            try:
                rows = run_world(path, settings)
            except SemcovError as e:  # a world the pipeline refuses is reported, not scored
                print(f"[{j + 1}/{len(jobs)}] {label} {style} {path.name}: refused: {e}", flush=True)
                continue
            for r in rows:
                records.append({"model": label, "style": style, **r})
            on2 = [r for r in rows if r["policy"] == "on"]
            print(f"[{j + 1}/{len(jobs)}] {label} {style} {path.name}: violations on/off "
                  + ", ".join(f"{r['error']:g}/{r['confirmations']}: {r['violations']}/{o['violations']}"
                              for r, o in zip(on2, [r for r in rows if r["policy"] == "off"])), flush=True)
    table_rows = []
    keys = sorted({(r["model"], r["style"], r["error"], r["confirmations"]) for r in records},
                  key=lambda k: (k[0] != "shipped", k[0], k[1], k[2], k[3]))
    for key in keys:
        group = [r for r in records if (r["model"], r["style"], r["error"], r["confirmations"]) == key]
        on = summarise([r for r in group if r["policy"] == "on"])
        off = summarise([r for r in group if r["policy"] == "off"])
        table_rows.append({"model": key[0], "style": key[1], "error": key[2], "confirmations": key[3], "on": on, "off": off,
                           "time_ratio": on["duration_s_mean"] / max(1e-9, off["duration_s_mean"])})
    summary = {"rows": table_rows, "seconds": time.perf_counter() - t0, "worlds_per_style": args.worlds, "size": args.size,
               "seed0": args.seed0, "machine": f"{platform.machine()}, {os.cpu_count()} cores", "load_average": os.getloadavg()}
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "results.json").write_text(json.dumps({"summary": summary, "records": records}, indent=1))
    lines = ["| model | style | sensing | violations on (off) | per 1,000 entered on (off) | worlds without violation on "
             "| covered % on mean / min (off) | mission s on (off) | time ratio | waiting s on | converged on (off) | stranded on (off) |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for row in table_rows:
        on, off = row["on"], row["off"]
        sensing = "perfect" if row["error"] == 0 and row["confirmations"] == 1 else f"{row['error']:g} / {row['confirmations']}"
        lines.append(f"| {row['model']} | {row['style']} | {sensing} | {on['violations']} ({off['violations']}) | "
                     f"{on['violations_per_1000']:.2f} ({off['violations_per_1000']:.2f}) | {on['worlds_without_violation']}/{on['worlds']} | "
                     f"{on['covered_pct_mean']:.1f} / {on['covered_pct_min']:.1f} ({off['covered_pct_mean']:.1f}) | "
                     f"{on['duration_s_mean']:.0f} ({off['duration_s_mean']:.0f}) | {row['time_ratio']:.2f} | {on['waiting_s_mean']:.1f} | "
                     f"{on['converged']}/{on['worlds']} ({off['converged']}) | {on['stranded']} ({off['stranded']}) |")
    table = "\n".join(lines) + "\n"
    (Path(args.out) / "table.md").write_text(table)
    print(table)
    print(f"wrote {args.out}/results.json and table.md ({summary['seconds']:.0f} s, load {os.getloadavg()[0]:.1f})")
    return 0
