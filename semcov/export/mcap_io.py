"""Write semcov's ROS 2 records into an MCAP file (profile `ros2`, schemas `ros2msg`, messages CDR).

Messages are CDR-encoded by `mcap-ros2-support` from the shipped ROS 2 Jazzy `.msg` definitions
(`semcov.export.msgdefs`); the file is written with the `mcap` package's writer, zstd-compressed
chunks. Each channel carries rosbag2's `offered_qos_profiles` metadata (the YAML of rosbag2's
metadata version 9, Jazzy): reliable, keep-last depth 1 and durability `transient_local` for latched
topics (a late subscriber of a replayed bag still gets the class table and the map), `volatile`
otherwise. File-level metadata records: `semcov` (world, planner, version, frame and time
conventions) and `semcov.class_table` (class id -> name, description, RGB colour).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable

from semcov.core.errors import SemcovError
from semcov.export import msgdefs
from semcov.export.ros2 import Record, class_table, load_run, run_records

QOS_LATCHED = """- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: automatic
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false
"""
QOS_VOLATILE = QOS_LATCHED.replace("transient_local", "volatile").replace("depth: 1", "depth: 10")


def write_mcap(records: Iterable[Record], out: Path, metadata: dict[str, dict[str, str]] | None = None) -> dict[str, int]:
    """Write `records` (in the order given; `run_records` sorts them by time) into `out`.

    Returns the message count per topic. Raises SemcovError if a message does not fit its type.
    """
    from mcap.writer import CompressionType, Writer
    from mcap_ros2._dynamic import serialize_dynamic  # the CDR encoder mcap_ros2.writer.Writer uses

    out = Path(out)
    counts: dict[str, int] = {}
    schemas: dict[str, int] = {}
    encoders: dict[str, Any] = {}
    channels: dict[str, tuple[int, str]] = {}
    try:
        f = open(out, "wb")
    except OSError as e:
        raise SemcovError(f"export: cannot write {out} ({e.strerror})") from None
    with f:
        from semcov import __version__

        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library=f"semcov {__version__}")
        for rec in records:
            name = msgdefs.schema_name(rec.datatype)
            if name not in schemas:
                text = msgdefs.concatenated(name)
                schemas[name] = writer.register_schema(name=name, encoding="ros2msg", data=text.encode())
                encoders[name] = serialize_dynamic(name, text)[name]
            if rec.topic not in channels:
                cid = writer.register_channel(
                    topic=rec.topic, message_encoding="cdr", schema_id=schemas[name],
                    metadata={"offered_qos_profiles": QOS_LATCHED if rec.latched else QOS_VOLATILE},
                )
                channels[rec.topic] = (cid, name)
            cid, chan_type = channels[rec.topic]
            if chan_type != name:
                raise SemcovError(f"export: topic {rec.topic} carries {chan_type}, not {name}")
            try:
                data = encoders[name](rec.message)
            except (ValueError, TypeError, KeyError, OverflowError) as e:  # a message not fitting its type
                raise SemcovError(f"export: {rec.topic}: cannot encode {name}: {e}") from None
            seq = counts.get(rec.topic, 0)
            writer.add_message(channel_id=cid, log_time=rec.t_ns, publish_time=rec.t_ns, sequence=seq, data=data)
            counts[rec.topic] = seq + 1
        for key, value in (metadata or {}).items():
            writer.add_metadata(key, value)
        writer.finish()
    return counts


def run_metadata(doc: dict[str, Any]) -> dict[str, dict[str, str]]:
    """MCAP metadata records of a run: `semcov` and `semcov.class_table` (string maps)."""
    world = doc.get("world") or {}
    info = {
        "semcov_version": str(doc.get("semcov_version", "")),
        "world": str(world.get("name", "")),
        "world_source": str(world.get("source") or ""),
        "planner": str(doc.get("planner", "")),
        "seed": str(doc.get("seed", "")),
        "frame": "map: x east, y north, z up, metres, origin at the grid's south-west corner",
        "grid": "OccupancyGrid data row 0 is the SOUTH row; semcov cell (r, c) -> data[(R-1-r)*C + c]; class ids as int8 (read uint8, 255 unknown)",
        "time": ("one clock: closed-loop runs on the mission simulator's clock (poses replay the executed moves, replans and "
                 "corrections at their logged times); runs without a mission on the grounded clock (steps one after another)"),
        "frames": "REP 105: map -> R/odom (static, the robot's start) -> R/base_link (/tf); URDF links R/<link> on /tf_static",
        "executed_timeline": _timeline_note(doc),
        "replan_routes": "recorded" if any("route" in rp for rp in (doc.get("mission") or {}).get("replan_log", [])) else "not recorded in plan.json (replan Paths have no poses)",
    }
    table = {str(c.id): json.dumps({"name": c.name, "description": c.description, "color": list(c.color)}) for c in class_table(doc)}
    return {"semcov": info, "semcov.class_table": table}


def _timeline_note(doc: dict[str, Any]) -> str:
    """How the poses of a closed-loop run were replayed: replans whose first cell differed from
    the replayed cell, and replans without a recorded route, per robot."""
    from semcov.export.timeline import executed_moves

    tl = executed_moves(doc)
    if not tl:
        return "no mission: grounded steps one after another"
    return "; ".join(f"{name}: {t.mismatches} replans off the replayed cell, {t.replans_without_route} without a route" for name, t in tl.items())


def export_run(run_dir: Path, out: Path | None = None) -> tuple[Path, dict[str, int]]:
    """Export the run in `run_dir` (plan.json, wire_log.csv if any) as MCAP into `out` (default
    `run_dir/mission.mcap`), and a Foxglove layout for it beside it (`<out stem>.layout.json`,
    `semcov.export.foxglove`); returns (MCAP path written, messages per topic)."""
    from semcov.export.foxglove import run_layout

    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "mission.mcap"
    doc, wire_rows = load_run(run_dir)
    records = run_records(doc, wire_rows)
    layout = json.dumps(run_layout(doc, {r.topic for r in records}), indent=2) + "\n"
    counts = write_mcap(records, out, run_metadata(doc))
    try:
        out.with_name(out.stem + ".layout.json").write_text(layout)
    except OSError as e:
        raise SemcovError(f"export: cannot write the layout beside {out} ({e.strerror})") from None
    return out, counts
