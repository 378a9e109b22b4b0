"""python -m semcov.run.execute world.yaml [--robot NAME] [--max-steps N] [--workers 2] [--seed N] [--out DIR]

Grounds the world as `python -m semcov.run` does (`semcov.pipeline.plan_world`, with the verdict
cache), then executes its accepted path steps in Drake (`dynamics.execute`): every accepted
quadruped step is walked in a contact simulation, every accepted UAV step re-flown closed-loop.

Exit status 0 when every executed step stayed within tolerance, 1 when one did not, 2 on bad
input, 3 when the planner cannot plan the world.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Callable

from dynamics.execute import ExecutionOptions, execute_grounding
from semcov.core.errors import SemcovError
from semcov.pipeline import plan_world
from semcov.core.plans import PlannerFailure
from semcov.pipeline import load_world


def execute_world(world_path: str | Path, robots: list[str] | None = None, max_steps: int | None = None,
                  workers: int = 1, sample_seed: int = 0, progress: Callable[[int, int, dict], None] | None = None) -> dict:
    """Ground the world at `world_path` and execute its accepted steps (`execute_grounding`);
    returns its report (`ExecutionReport.to_json`) with the world's path under "world"."""
    world = load_world(str(world_path))
    planned = plan_world(world)
    if planned.grounding is None or planned.session is None:
        raise SemcovError(f"this world is not grounded ({planned.note}); nothing to execute")
    options = ExecutionOptions(tuple(robots) if robots else None, max_steps, workers, sample_seed, progress)
    report = execute_grounding(planned.grounding, world.team, world.seed, options, cache=planned.session.cache)
    return {"world": str(world_path), **report.to_json()}


def _print_row(done: int, total: int, row: dict) -> None:
    mark = "ok " if row["ok"] else "FAIL"
    extra = (f"err {row['max_tracking_error_m']:.3f} m tilt {row['max_tilt_rad']:.3f} rad torque {row['max_torque_ratio']:.2f}"
             if row["platform"] == "quadruped" else
             f"err {row['max_tracking_error_m']:.3f} m peak thrust {row['peak_thrust_n']:.2f} N")
    why = f"  {row['reason']}: {row['detail']}" if not row["ok"] else ""
    print(f"[{done:>4}/{total}] {mark} {row['robot']:<10} step {row['step']:>4} {tuple(row['from'])}->{tuple(row['to'])}  {extra}{why}",
          flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m semcov.run.execute", description=__doc__.split("\n\n")[0])
    parser.add_argument("world", help="world YAML file")
    parser.add_argument("--robot", action="append", help="only this robot (repeatable)")
    parser.add_argument("--max-steps", type=int, default=None, help="execute at most N steps, spread along each path")
    parser.add_argument("--workers", type=int, default=1, help="parallel worker processes (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the step sampling (default 0)")
    parser.add_argument("--out", default=None, help="write execution.json into this directory")
    args = parser.parse_args(argv)
    try:
        if args.max_steps is not None and args.max_steps < 0:
            raise SemcovError(f"--max-steps: expected a non-negative integer, got {args.max_steps}")
        if args.workers < 1:
            raise SemcovError(f"--workers: expected a positive integer, got {args.workers}")
        if not Path(args.world).is_file():
            raise SemcovError(f"world file not found: {args.world}")
        report = execute_world(args.world, args.robot, args.max_steps, args.workers, args.seed, _print_row)
    except PlannerFailure as e:
        print(f"error: {e}", file=sys.stderr)
        return 3
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"executed {report['executed']} of {report['steps']} accepted steps in {report['wall_s']:.1f} s: "
          f"{report['failures']} left the tolerance {report['by_reason'] or ''}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        tmp = out / f".execution.json.{os.getpid()}"
        tmp.write_text(json.dumps(report, indent=1))
        os.replace(tmp, out / "execution.json")
    return 0 if report["failures"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
