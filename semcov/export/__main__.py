"""python -m semcov.export mcap RUN_DIR [--out FILE] | replay RUN_DIR [--out FILE] [--fps N]
                          | live RUN_DIR [--endpoint LOCATOR] [--domain N] [--rate R]
                          | nav2 RUN_DIR [--out DIR] | layout RUN_DIR [--out FILE]

`mcap` writes the run in RUN_DIR (output directory of `python -m semcov.run`) as ROS 2 messages in
an MCAP file (default RUN_DIR/mission.mcap) and prints the message count per topic. `replay` writes
a grounded run as one self-contained 3D replay page (Drake's Meshcat, default RUN_DIR/replay.html)
and prints the keyframes per robot. `live` publishes the run's ROS 2 messages over Zenoh in rmw_zenoh's
key-expression layout (`semcov.export.live`) and prints the messages per topic. `nav2` writes each
robot's occupancy (free where the plan admits it) as Nav2 map_server files `<robot>.yaml` +
`<robot>.pgm` (default folder RUN_DIR/nav2, `semcov.export.occupancy`). `layout` writes a Foxglove
layout for the run's MCAP (default RUN_DIR/foxglove_layout.json; `mcap` writes it beside the MCAP
file too, `semcov.export.foxglove`). Exit statuses: 0 success; 2 bad input (no plan.json,
unreadable files, a message that does not fit its type, a run without grounded trajectories, a bad
or unreachable Zenoh endpoint).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from semcov.core.errors import SemcovError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m semcov.export", description="Export a semcov run for robotics tools.")
    sub = parser.add_subparsers(dest="format", required=True)
    mcap = sub.add_parser("mcap", help="ROS 2 messages (CDR) in MCAP, for Foxglove and ros2 bag")
    mcap.add_argument("run_dir", type=Path, help="output directory of python -m semcov.run (holds plan.json)")
    mcap.add_argument("--out", type=Path, help="MCAP file to write (default RUN_DIR/mission.mcap)")
    replay = sub.add_parser("replay", help="3D replay of a grounded run: one self-contained HTML page (Drake's Meshcat)")
    replay.add_argument("run_dir", type=Path, help="output directory of python -m semcov.run (holds plan.json)")
    replay.add_argument("--out", type=Path, help="HTML file to write (default RUN_DIR/replay.html)")
    replay.add_argument("--fps", type=float, default=64.0, help="keyframes per second of the animation (default 64)")
    nav2 = sub.add_parser("nav2", help="per-robot occupancy as Nav2 map_server files: <robot>.yaml + <robot>.pgm")
    nav2.add_argument("run_dir", type=Path, help="output directory of python -m semcov.run (holds plan.json)")
    nav2.add_argument("--out", type=Path, help="folder to write into (default RUN_DIR/nav2)")
    layout = sub.add_parser("layout", help="a Foxglove layout for the run's MCAP export (its robots, topics and map size)")
    layout.add_argument("run_dir", type=Path, help="output directory of python -m semcov.run (holds plan.json)")
    layout.add_argument("--out", type=Path, help="layout JSON to write (default RUN_DIR/foxglove_layout.json)")
    live = sub.add_parser("live", help="publish the run's ROS 2 messages over Zenoh, as rmw_zenoh does (ROS 2 nodes on rmw_zenoh_cpp can subscribe)")
    live.add_argument("run_dir", type=Path, help="output directory of python -m semcov.run (holds plan.json)")
    live.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="Zenoh router or peer to connect to (default tcp/127.0.0.1:7447, rmw_zenohd's port)")
    live.add_argument("--domain", type=int, default=0, help="ROS domain id, 0..232 (default 0)")
    live.add_argument("--rate", type=float, default=1.0, help="mission seconds per wall second (default 1; 0 = as fast as possible)")
    live.add_argument("--wait", type=float, default=2.0, help="seconds to wait for a subscriber before the first message (default 2)")
    live.add_argument("--linger", type=float, default=1.0, help="seconds to stay connected after the last message, serving latched topics (default 1)")
    return parser


def main_live(args) -> int:
    """The `live` subcommand."""
    from semcov.export.live import publish_run

    t0 = time.perf_counter()
    try:
        counts = publish_run(args.run_dir, endpoint=args.endpoint, domain=args.domain, rate=args.rate,
                             wait_s=args.wait, linger_s=args.linger)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    width = max((len(t) for t in counts), default=0)
    for topic in sorted(counts):
        print(f"{topic:<{width}}  {counts[topic]:>7}")
    print(f"published {sum(counts.values())} messages on {len(counts)} topics to {args.endpoint} "
          f"(domain {args.domain}), {time.perf_counter() - t0:.2f} s wall")
    return 0


def main_replay(args) -> int:
    """The `replay` subcommand."""
    from semcov.export.replay import write_replay

    t0 = time.perf_counter()
    try:
        out, summary = write_replay(args.run_dir, args.out, fps=args.fps)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for name, n in summary["keyframes"].items():
        print(f"{name}: {n} keyframes, {summary['duration_s'][name]:.1f} s")
    print(f"wrote {out}: scene {summary['scene']} ({summary['scene_triangles']} triangles), "
          f"{summary['removed_cells']} refused/undecided cells, {out.stat().st_size} bytes, {time.perf_counter() - t0:.2f} s")
    return 0


def main_nav2(args) -> int:
    """The `nav2` subcommand."""
    from semcov.export.occupancy import write_nav2

    try:
        out, summary = write_nav2(args.run_dir, args.out)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for name, n in summary.items():
        print(f"{out / (name + '.yaml')}: {n['free']} free, {n['not_admitted']} not admitted, {n['unknown']} unknown cells")
    return 0


def main_layout(args) -> int:
    """The `layout` subcommand."""
    from semcov.export.foxglove import write_layout

    try:
        out = write_layout(args.run_dir, args.out)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.format == "nav2":
        return main_nav2(args)
    if args.format == "layout":
        return main_layout(args)
    if args.format == "replay":
        return main_replay(args)
    if args.format == "live":
        return main_live(args)
    from semcov.export.mcap_io import export_run

    t0, c0 = time.perf_counter(), time.process_time()
    try:
        out, counts = export_run(args.run_dir, args.out)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    width = max(len(t) for t in counts)
    for topic in sorted(counts):
        print(f"{topic:<{width}}  {counts[topic]:>7}")
    print(f"wrote {out}: {sum(counts.values())} messages on {len(counts)} topics, {out.stat().st_size} bytes, "
          f"{seconds:.2f} s wall, {cpu:.2f} s CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
