"""python -m semcov.export mcap RUN_DIR [--out FILE]

Writes the run in RUN_DIR (output directory of `python -m semcov.run`) as ROS 2 messages in an
MCAP file (default RUN_DIR/mission.mcap) and prints the message count per topic. Exit statuses:
0 success; 2 bad input (no plan.json, unreadable files, a message that does not fit its type).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from semcov.errors import SemcovError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m semcov.export", description="Export a semcov run for robotics tools.")
    sub = parser.add_subparsers(dest="format", required=True)
    mcap = sub.add_parser("mcap", help="ROS 2 messages (CDR) in MCAP, for Foxglove and ros2 bag")
    mcap.add_argument("run_dir", type=Path, help="output directory of python -m semcov.run (holds plan.json)")
    mcap.add_argument("--out", type=Path, help="MCAP file to write (default RUN_DIR/mission.mcap)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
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
