"""Reading a run's output directory, and the names and samples every export shares.

`load_run` reads a `python -m semcov.run` output directory (plan.json, wire_log.csv);
`class_table` its class table; `ros_name` a robot name made a ROS name token;
`trajectory_samples` a robot's grounded steps on the grounded clock (one after another from
t = 0). Frames: `map`, x east, y north, z up, metres (`semcov.core.frames`).
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

from semcov.core.errors import SemcovError
from semcov.core.taxonomy import DEFAULT_CLASSES, TerrainClass


def ros_name(name: str) -> str:
    """A robot name made a valid ROS name token: characters other than [A-Za-z0-9_] become `_`,
    repeated underscores collapse, a leading digit gets the prefix `r`."""
    token = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9_]", "_", name)).strip("_")
    if not token:
        token = "robot"
    if token[0].isdigit():
        token = "r" + token
    return token


def class_table(doc: dict[str, Any]) -> tuple[TerrainClass, ...]:
    """The class table of the run's world (its `classes:` section, else the default 10 classes)."""
    spec = (doc.get("world") or {}).get("spec") or {}
    if spec.get("classes"):
        return tuple(
            TerrainClass(int(c["id"]), str(c["name"]), str(c.get("description", "")), tuple(c.get("color", (128, 128, 128))))
            for c in spec["classes"]
        )
    return DEFAULT_CLASSES


def read_wire_log(path: Path) -> list[dict[str, Any]]:
    """Rows of a run's wire_log.csv: t_s (s), src, dst, type, nbytes, copies, data (bytes)."""
    rows = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            rows.append({"t_s": float(row["t_s"]), "src": row["src"], "dst": row["dst"], "type": row["type"],
                         "nbytes": int(row["nbytes"]), "copies": int(row["copies"]), "data": bytes.fromhex(row["hex"])})
    return rows


def load_run(run_dir: Path) -> tuple[dict[str, Any], list[dict[str, Any]] | None]:
    """(plan.json document, wire-log rows or None) of a `python -m semcov.run` output directory."""
    run_dir = Path(run_dir)
    plan = run_dir / "plan.json"
    if not plan.is_file():
        raise SemcovError(f"export: {run_dir} has no plan.json (expected the output directory of python -m semcov.run)")
    try:
        doc = json.loads(plan.read_text())
    except (OSError, ValueError) as e:
        raise SemcovError(f"export: cannot read {plan}: {e}") from None
    for key in ("grid", "robots", "assignment"):
        if key not in doc:
            raise SemcovError(f"export: {plan} has no {key!r} section")
    wire = run_dir / "wire_log.csv"
    return doc, (read_wire_log(wire) if wire.is_file() else None)


def trajectory_samples(transitions: list[dict[str, Any]]) -> list[tuple[float, tuple[float, float, float], float]]:
    """(t s, (x, y, z) m, yaw rad) of a robot's grounded steps played one after another from t = 0.

    Each step's `trajectory.t` starts at 0; it is shifted to start where the previous step ended
    (that step's last t). A sample at or before the previous sample's time (the shared endpoint of
    two steps) is dropped, so times strictly increase. Steps without a trajectory (refused) add
    no samples and no time. Without a recorded `yaw` (UAV steps record none) the heading is that
    of the horizontal motion towards the next sample (atan2(dy, dx), rad from east), kept while
    the robot does not move horizontally (0 before its first horizontal move)."""
    raw: list[tuple[float, tuple[float, float, float], float | None]] = []
    offset = 0.0
    last = -math.inf
    for tr in transitions:
        traj = tr.get("trajectory")
        if not traj or not traj.get("t"):
            continue
        yaws = traj.get("yaw") or [None] * len(traj["t"])
        for t, xyz, yaw in zip(traj["t"], traj["xyz"], yaws):
            tt = offset + float(t)
            if tt <= last + 1e-9:
                continue
            raw.append((tt, (float(xyz[0]), float(xyz[1]), float(xyz[2])), None if yaw is None else float(yaw)))
            last = tt
        offset += float(traj["t"][-1])
    return [(t, xyz, yaw if yaw is not None else h) for (t, xyz, yaw), h in zip(raw, _travel_headings([p for _, p, _ in raw]))]


def _travel_headings(points: list[tuple[float, float, float]], eps_m: float = 1e-6) -> list[float]:
    """Heading (rad from east, counter-clockwise) of the horizontal move from each point to the
    next; a point with no horizontal move after it keeps the previous heading (the first ones:
    the first heading found, 0 if the robot never moves horizontally)."""
    heads: list[float | None] = []
    for (x0, y0, _), (x1, y1, _) in zip(points, points[1:]):
        dx, dy = x1 - x0, y1 - y0
        heads.append(math.atan2(dy, dx) if math.hypot(dx, dy) > eps_m else None)
    heads.append(None)
    first = next((h for h in heads if h is not None), 0.0)
    out, cur = [], first
    for h in heads:
        cur = cur if h is None else h
        out.append(cur)
    return out
