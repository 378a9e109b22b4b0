"""The highest step the quadruped's crawl walks: bisection of Drake contact walks onto a slab.

    python -m semcov.bench walkable-step [--lo 0.10] [--hi 0.20] [--res 0.01] [--write]
    python -m semcov.bench walkable-step --debris 0.7,0.85,0.95

Each walk goes straight from one 2 m cell's centre to the next onto a slab whose edge crosses the
path (`dynamics.validation.walk_onto_step`), from each start offset of
`dynamics.validation.STEP_OFFSETS_M`; no grounding check runs first. `--write` stores the
result in `dynamics/models/<model>.walked.json`, which grounding then uses as the model's step
limit where it is below what the quasi-static checks allow. Each walk takes ~10-40 s of wall time.

`--debris F1,F2,...` instead walks a field of scattered debris (`dynamics.validation.walk_over_debris`:
0.25 m pieces at F x the 0.15 m step limit, bare ground between) and prints each walk beside the
grounding's verdict of the same step.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
from pathlib import Path

from dynamics.validation import measure_walked_step_limit
from semcov.core.errors import SemcovError

MODEL_FILE = Path(__file__).resolve().parents[2] / "dynamics" / "models" / "quadruped.walked.json"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--lo", type=float, default=0.10, help="lowest step tried, m (default 0.10)")
    parser.add_argument("--hi", type=float, default=0.20, help="highest step tried, m (default 0.20)")
    parser.add_argument("--res", type=float, default=0.01, help="grid of step heights, m (default 0.01)")
    parser.add_argument("--write", action="store_true", help=f"write the result to {MODEL_FILE.name}")
    parser.add_argument("--debris", default=None, help="walk scattered debris at these fractions of the step limit (e.g. 0.7,0.85)")


def _debris(spec: str) -> int:
    try:
        fractions = [float(v) for v in spec.split(",") if v.strip()]
    except ValueError:
        raise SemcovError(f"--debris: expected comma-separated fractions of the step limit, got {spec!r}") from None
    if not fractions or not all(0 < f <= 2 for f in fractions):
        raise SemcovError(f"--debris: expected fractions in (0, 2], got {spec!r}")
    from dynamics.validation import walk_over_debris

    for f in fractions:
        walk, verdict = walk_over_debris(f)
        print(f"debris {f:.2f} x step limit ({0.15 * f:.4f} m): walk {'ok' if walk.ok else walk.reason} "
              f"after {walk.distance_m:.2f} m (tilt {walk.max_tilt_rad:.2f} rad, torque {walk.max_torque_ratio:.2f} x, "
              f"{walk.wall_s:.0f} s wall){': ' + walk.detail if walk.detail else ''}; grounding {verdict.status}"
              f"{' ' + verdict.reason if verdict.reason else ''}", flush=True)
    return 0


def main(args: argparse.Namespace) -> int:
    if args.debris is not None:
        return _debris(args.debris)
    if not 0 < args.lo < args.hi or args.res <= 0:
        raise SemcovError(f"--lo/--hi/--res: expected 0 < lo < hi and res > 0, got {args.lo}, {args.hi}, {args.res}")

    def show(h, off, r):
        print(f"step {h:.3f} m from offset {off}: {'walked' if r.ok else 'FAILED ' + r.reason}, "
              f"torque {r.max_torque_ratio:.2f} x effort, {r.wall_s:.1f} s wall", flush=True)

    out = measure_walked_step_limit(args.lo, args.hi, args.res, show)
    machine = f"{platform.machine()}, {os.cpu_count()} cores"
    print(f"walked step limit: {out['walked_step_limit_m']} m (grid {args.res} m; {machine})")
    if args.write:
        if out["walked_step_limit_m"] is None:
            raise SemcovError(f"--write: even the lowest step ({args.lo} m) was not walked; nothing written")
        doc = json.loads(MODEL_FILE.read_text()) if MODEL_FILE.exists() else {"model": "quadruped.urdf"}
        doc.update({"walked_step_limit_m": out["walked_step_limit_m"], "resolution_m": args.res,
                    "measured": f"{datetime.date.today()}, {machine}: " + "; ".join(
                        f"{h:.2f} m from {off} {'walked' if ok else reason} (torque {t:.2f})"
                        for h, off, ok, reason, t in out["walks"])})
        tmp = MODEL_FILE.with_name(f".{MODEL_FILE.name}.{os.getpid()}")
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        os.replace(tmp, MODEL_FILE)
        print(f"wrote {MODEL_FILE}")
    return 0
