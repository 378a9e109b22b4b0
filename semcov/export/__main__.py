"""python -m semcov.export mcap RUN_DIR [--out FILE] | replay RUN_DIR [--out FILE] [--fps N]
                          | live RUN_DIR [--endpoint LOCATOR] [--domain N] [--rate R]
                          | nav2 RUN_DIR [--out DIR] | layout RUN_DIR [--out FILE]
                          | bridge WORLD --operator NAME [--keys FILE] [--endpoint L] [--ros-endpoint L]
                          | operator-key KEYS NAME

`mcap` writes the run in RUN_DIR (output directory of `python -m semcov.run`) as ROS 2 messages in
an MCAP file (default RUN_DIR/mission.mcap) and prints the message count per topic. `replay` writes
a grounded run as one self-contained 3D replay page (Drake's Meshcat, default RUN_DIR/replay.html)
and prints the keyframes per robot. `live` publishes the run's ROS 2 messages over Zenoh in rmw_zenoh's
key-expression layout (`semcov.export.live`) and prints the messages per topic. `nav2` writes each
robot's occupancy (free where the plan admits it) as Nav2 map_server files `<robot>.yaml` +
`<robot>.pgm` (default folder RUN_DIR/nav2, `semcov.export.occupancy`). `layout` writes a Foxglove
layout for the run's MCAP (default RUN_DIR/foxglove_layout.json; `mcap` writes it beside the MCAP
file too, `semcov.export.foxglove`). `bridge` joins a running mission of WORLD as an operator and
applies the maps and corrections ROS 2 publishes on /semcov/in/* (`semcov.export.bridge`);
`operator-key` adds a fresh key for such an operator to the mission's key file. Exit statuses:
0 success; 2 bad input (no plan.json, unreadable files, a message that does not fit its type, a run
without grounded trajectories, a bad or unreachable Zenoh endpoint, a bad key file).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from semcov.config.cli import exit_status
from semcov.export.bridge import DEFAULT_FREE, DEFAULT_OCCUPIED

RUN_DIR_HELP = "output directory of python -m semcov.run (holds plan.json)"
# subcommand -> (help, help of --out); every one takes RUN_DIR and --out
FORMATS: dict[str, tuple[str, str]] = {
    "mcap": ("ROS 2 messages (CDR) in MCAP, for Foxglove and ros2 bag", "MCAP file to write (default RUN_DIR/mission.mcap)"),
    "replay": ("3D replay of a grounded run: one self-contained HTML page (Drake's Meshcat)",
               "HTML file to write (default RUN_DIR/replay.html)"),
    "nav2": ("per-robot occupancy as Nav2 map_server files: <robot>.yaml + <robot>.pgm", "folder to write into (default RUN_DIR/nav2)"),
    "layout": ("a Foxglove layout for the run's MCAP export (its robots, topics and map size)",
               "layout JSON to write (default RUN_DIR/foxglove_layout.json)"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m semcov.export", description="Export a semcov run for robotics tools.")
    sub = parser.add_subparsers(dest="format", required=True)
    for name, (help_, out_help) in FORMATS.items():
        cmd = sub.add_parser(name, help=help_)
        cmd.add_argument("run_dir", type=Path, help=RUN_DIR_HELP)
        cmd.add_argument("--out", type=Path, help=out_help)
        if name == "replay":
            cmd.add_argument("--fps", type=float, default=64.0, help="keyframes per second of the animation (default 64)")
    live = sub.add_parser("live", help="publish the run's ROS 2 messages over Zenoh, as rmw_zenoh does (ROS 2 nodes on rmw_zenoh_cpp can subscribe)")
    live.add_argument("run_dir", type=Path, help=RUN_DIR_HELP)
    live.add_argument("--endpoint", default="tcp/127.0.0.1:7447", help="Zenoh router or peer to connect to (default tcp/127.0.0.1:7447, rmw_zenohd's port)")
    live.add_argument("--domain", type=int, default=0, help="ROS domain id, 0..232 (default 0)")
    live.add_argument("--rate", type=float, default=1.0, help="mission seconds per wall second (default 1; 0 = as fast as possible)")
    live.add_argument("--wait", type=float, default=2.0, help="seconds to wait for a subscriber before the first message (default 2)")
    live.add_argument("--linger", type=float, default=1.0, help="seconds to stay connected after the last message, serving latched topics (default 1)")
    bridge = sub.add_parser("bridge", help="join a running mission as an operator: apply maps and corrections ROS 2 publishes (semcov.export.bridge)")
    bridge.add_argument("world", type=Path, help="the mission's world file")
    bridge.add_argument("--operator", required=True, help="the bridge's participant name: its key is robots.NAME of the key file")
    bridge.add_argument("--operators", help="comma-separated: every --operator the server was started with, in its order (default: --operator)")
    bridge.add_argument("--keys", type=Path, help="key file (default: the world's sharing.auth)")
    bridge.add_argument("--key", default="mission", help="mission key, as the server's --key (default mission)")
    bridge.add_argument("--endpoint", help="the mission server's Zenoh locator (default: the world's sharing.endpoint)")
    bridge.add_argument("--ros-endpoint", default="tcp/127.0.0.1:7447", help="Zenoh router of the ROS 2 graph (default tcp/127.0.0.1:7447, rmw_zenohd's)")
    bridge.add_argument("--domain", type=int, default=0, help="ROS domain id, 0..232 (default 0)")
    bridge.add_argument("--via", choices=["zenoh", "rclpy"], default="zenoh", help="rmw_zenoh key expressions (default) or a ROS 2 node")
    bridge.add_argument("--occupied-class", help=f"class (name or id) an occupied cell of /semcov/in/map becomes (default {DEFAULT_OCCUPIED})")
    bridge.add_argument("--free-class", help=f"class (name or id) a free cell of /semcov/in/map becomes (default {DEFAULT_FREE})")
    bridge.add_argument("--free-for", help="robot whose capabilities say what is free in /semcov/in/map (default: the team's first)")
    bridge.add_argument("--no-zenoh-auth", action="store_true", help="no Zenoh login to the server (wire tags still checked)")
    bridge.add_argument("--max-wall-s", type=float, default=600.0, help="seconds to run (default 600); SIGINT/SIGTERM end it sooner")
    opkey = sub.add_parser("operator-key", help="add a fresh key for an operator (the bridge) to a mission's key file")
    opkey.add_argument("keys", type=Path, help="key file (python -m semcov.sharing.auth), rewritten with mode 0600")
    opkey.add_argument("operator", help="the operator's participant name")
    return parser


def _counts_table(counts: dict[str, int]) -> list[str]:
    width = max((len(t) for t in counts), default=0)
    return [f"{topic:<{width}}  {counts[topic]:>7}" for topic in sorted(counts)]


def main_live(args: argparse.Namespace) -> int:
    """The `live` subcommand."""
    from semcov.export.live import publish_run

    t0 = time.perf_counter()
    try:
        counts = publish_run(args.run_dir, endpoint=args.endpoint, domain=args.domain, rate=args.rate,
                             wait_s=args.wait, linger_s=args.linger)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    print("\n".join(_counts_table(counts)))
    print(f"published {sum(counts.values())} messages on {len(counts)} topics to {args.endpoint} "
          f"(domain {args.domain}), {time.perf_counter() - t0:.2f} s wall")
    return 0


def main_replay(args: argparse.Namespace) -> int:
    """The `replay` subcommand."""
    from semcov.export.replay import write_replay

    t0 = time.perf_counter()
    out, summary = write_replay(args.run_dir, args.out, fps=args.fps)
    for name, n in summary["keyframes"].items():
        print(f"{name}: {n} keyframes, {summary['duration_s'][name]:.1f} s")
    print(f"wrote {out}: scene {summary['scene']} ({summary['scene_triangles']} triangles), "
          f"{summary['removed_cells']} refused/undecided cells, {out.stat().st_size} bytes, {time.perf_counter() - t0:.2f} s")
    return 0


def main_nav2(args: argparse.Namespace) -> int:
    """The `nav2` subcommand."""
    from semcov.export.occupancy import write_nav2

    out, summary = write_nav2(args.run_dir, args.out)
    for name, n in summary.items():
        print(f"{out / (name + '.yaml')}: {n.free} free, {n.not_admitted} not admitted, {n.unknown} unknown cells")
    return 0


def main_layout(args: argparse.Namespace) -> int:
    """The `layout` subcommand."""
    from semcov.export.foxglove import write_layout

    print(f"wrote {write_layout(args.run_dir, args.out)}")
    return 0


def main_mcap(args: argparse.Namespace) -> int:
    """The `mcap` subcommand."""
    from semcov.export.mcap_io import export_run

    t0, c0 = time.perf_counter(), time.process_time()
    out, counts = export_run(args.run_dir, args.out)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    print("\n".join(_counts_table(counts)))
    print(f"wrote {out}: {sum(counts.values())} messages on {len(counts)} topics, {out.stat().st_size} bytes, "
          f"{seconds:.2f} s wall, {cpu:.2f} s CPU")
    return 0


def main_bridge(args: argparse.Namespace) -> int:
    """The `bridge` subcommand: runs until --max-wall-s or a signal, then prints what it applied."""
    import signal
    import threading

    from semcov.export.bridge import BridgeOptions, run_bridge
    from semcov.pipeline import load_world

    operators = tuple(n.strip() for n in args.operators.split(",")) if args.operators else ()
    options = BridgeOptions(args.operator, operators, args.key, args.keys, args.endpoint, args.ros_endpoint, args.domain, args.via,
                            not args.no_zenoh_auth, args.occupied_class, args.free_class, args.free_for, args.max_wall_s)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    report = run_bridge(load_world(args.world), options, log=lambda line: print(line, flush=True), stop=stop)
    print(f"bridge: {report.applied} messages applied, {report.refused} refused, {report.dropped} dropped; "
          f"{report.corrections} corrections of {report.cells_sent} cells sent, {report.accepted} accepted, {report.wall_s:.1f} s", flush=True)
    return 0


def main_operator_key(args: argparse.Namespace) -> int:
    """The `operator-key` subcommand."""
    from semcov.export.bridge import add_operator_key

    add_operator_key(args.keys, args.operator)
    print(f"wrote {args.keys}: a key robots.{args.operator} for the operator (give the server --operator {args.operator})")
    return 0


COMMANDS = {"mcap": main_mcap, "replay": main_replay, "nav2": main_nav2, "layout": main_layout, "live": main_live,
            "bridge": main_bridge, "operator-key": main_operator_key}


def main(argv: list[str] | None = None) -> int:
    """`python -m semcov.export FORMAT RUN_DIR ...`: parse, call the subcommand; its exit status
    (SemcovError -> 2 with one `error:` line, `semcov.config.cli.exit_status`)."""
    args = build_parser().parse_args(argv)
    return exit_status(lambda: COMMANDS[args.format](args))


if __name__ == "__main__":
    sys.exit(main())
