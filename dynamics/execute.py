"""Execute a grounded plan's accepted trajectories in Drake, step by step.

`python -m semcov.run` accepts a path step when its OMPL trajectory passes the platform's Drake
checks. This module goes one step further and *runs* those trajectories: every accepted
quadruped step is walked with the crawl gait of `dynamics.walk` in a contact simulation of its
local terrain, and every accepted UAV step is re-flown closed-loop (`UAVModel.track`) from its
recorded positions alone (velocities and accelerations re-derived by cubic splines, so the
flight does not reuse what the planner knew). Rows report per step whether the robot stayed
within tolerance and by how much.

    python -m dynamics.execute world.yaml [--robot NAME] [--max-steps N] [--workers 2] [--out DIR]

Exit status 0 when every executed step stayed within tolerance, 1 when one did not, 2 on bad
input. Frames: world x east, y north, z up, metres; times in seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from semcov.errors import SemcovError


def walk_transition(grounder, a, b, verdict, **walk_kw):
    """Walk the accepted quadruped step a -> b (grid cells) of `grounder`'s scene along the
    verdict's OMPL trajectory, on the patch's ground height field (patch-local metres).
    Keyword arguments go to `dynamics.walk.simulate_walk`. Returns its `WalkResult`."""
    from dynamics.walk import simulate_walk

    patch = grounder._patch(tuple(a), tuple(b))
    traj = verdict.trajectory
    xy = np.asarray(traj["xyz"], dtype=float)[:, :2] + np.asarray(patch.a_xy)
    if "yaw" in traj:
        yaw = np.asarray(traj["yaw"], dtype=float)
    else:
        d = np.gradient(xy, axis=0)
        yaw = np.arctan2(d[:, 1], d[:, 0])
    walk_kw.setdefault("terrain_res", float(patch.res))
    return simulate_walk(grounder.model, np.column_stack([xy, yaw]),
                         lambda x, y: patch.height_at("ground", x, y), **walk_kw)


def fly_transition(grounder, verdict):
    """Re-fly the accepted UAV step's recorded trajectory (times, positions) closed-loop in
    Drake, with velocities and accelerations from a cubic spline through the positions.
    Returns the `dynamics.uav.TrackingResult`."""
    from scipy.interpolate import CubicSpline

    t = np.asarray(verdict.trajectory["t"], dtype=float)
    pos = np.asarray(verdict.trajectory["xyz"], dtype=float)
    keep = np.concatenate([[True], np.diff(t) > 1e-6])
    t, pos = t[keep], pos[keep]
    spline = CubicSpline(t, pos)  # not-a-knot: a segment may start and end at cruise speed
    return grounder.model.track(t, pos, spline(t, 1), spline(t, 2))


def execute_transition(grounder, a, b, verdict) -> dict:
    """Execute one accepted step a -> b in Drake: walk it (quadruped) or re-fly it (UAV).
    Returns {"platform", "ok", "reason", "detail", "max_tracking_error_m", ...}: for a walk also
    path deviation, tilt, torque ratio, distance, simulated and wall seconds and swings; for a
    flight the rotor saturation time and peak thrust."""
    if grounder.platform == "quadruped":
        r = walk_transition(grounder, a, b, verdict)
        return {"platform": "quadruped", "ok": bool(r.ok), "reason": r.reason, "detail": r.detail,
                "max_tracking_error_m": round(r.max_tracking_error_m, 4),
                "max_path_deviation_m": round(r.max_path_deviation_m, 4),
                "max_tilt_rad": round(r.max_tilt_rad, 4), "max_torque_ratio": round(r.max_torque_ratio, 3),
                "distance_m": round(r.distance_m, 3), "sim_s": round(r.sim_time_s, 2),
                "wall_s": round(r.wall_s, 2), "swings": r.swings}
    t0 = time.perf_counter()
    r = fly_transition(grounder, verdict)
    return {"platform": "uav", "ok": bool(r.ok), "reason": r.reason, "detail": r.note,
            "max_tracking_error_m": round(r.max_error_m, 4), "saturated_s": round(r.saturated_s, 3),
            "peak_thrust_n": round(r.peak_thrust_n, 3), "wall_s": round(time.perf_counter() - t0, 2)}


def accepted_steps(grounding, robots: list[str] | None = None) -> list[tuple[int, int]]:
    """(robot index, step index) of every final-path step with an accepted trajectory (planner
    time-outs and refusals have none to execute), optionally only for the named robots."""
    names = [rg.name for rg in grounding.robots]
    unknown = sorted(set(robots or ()) - set(names))
    if unknown:
        raise SemcovError(f"--robot: no robot named {', '.join(unknown)} in this world (robots: {', '.join(names)})")
    out = []
    for i, rg in enumerate(grounding.robots):
        if robots and rg.name not in robots:
            continue
        for k, (_, _, v) in enumerate(rg.transitions):
            if v.ok and not v.reason and v.trajectory is not None:
                out.append((i, k))
    return out


_WORKER: dict = {}  # per worker process: the grounding and its grounders


def _init_worker(world_path: str, grounding) -> None:
    from dynamics.feasibility import GroundingCache, grounders_for
    from semcov.world import load_world

    world = load_world(world_path)
    _WORKER["state"] = grounding, grounders_for(world.team, grounding.scene, GroundingCache(), seed=world.seed)


def _execute_one(job: tuple[int, int]) -> dict:
    return _execute(*_WORKER["state"], *job)


def _execute(grounding, grounders, i: int, k: int) -> dict:
    rg = grounding.robots[i]
    a, b, v = rg.transitions[k]
    return {"robot": rg.name, "step": k, "from": list(a), "to": list(b), **execute_transition(grounders[i], a, b, v)}


def execute_world(world_path: str | Path, robots: list[str] | None = None, max_steps: int | None = None,
                  workers: int = 1, sample_seed: int = 0, progress=None) -> dict:
    """Ground the world at `world_path` (as `python -m semcov.run` does, with its verdict cache)
    and execute its accepted path steps in Drake: all of them, or `max_steps` drawn evenly along
    each robot's path (every robot keeps its share; `sample_seed` only breaks ties). `progress`
    is called with (done, total, row) after each step. Returns {"world", "steps", "executed",
    "failures", "by_reason", "wall_s", "rows"}."""
    from dynamics.feasibility import GroundingCache, default_cache_path, ground_world, grounders_for
    from semcov.world import load_world

    t0 = time.perf_counter()
    world = load_world(str(world_path))
    cache_path = default_cache_path()
    try:
        cache = GroundingCache.load(cache_path) if cache_path is not None and cache_path.exists() else None
    except Exception:  # noqa: BLE001 - a damaged cache only costs time
        cache = None
    grounding = ground_world(world, cache=cache)
    if grounding is None:
        raise SemcovError("this world's planner is not grounded (only the proposed planner is); nothing to execute")
    steps = accepted_steps(grounding, robots)
    chosen = _spread(steps, max_steps, sample_seed)
    rows: list[dict] = []
    if workers > 1 and len(chosen) > 1:
        with ProcessPoolExecutor(workers, initializer=_init_worker, initargs=(str(world_path), grounding)) as pool:
            for row in pool.map(_execute_one, chosen):
                rows.append(row)
                if progress:
                    progress(len(rows), len(chosen), row)
    else:
        grounders = grounders_for(world.team, grounding.scene, cache or GroundingCache(), seed=world.seed)
        for i, k in chosen:
            rows.append(_execute(grounding, grounders, i, k))
            if progress:
                progress(len(rows), len(chosen), rows[-1])
    failures = [r for r in rows if not r["ok"]]
    by_reason: dict[str, int] = {}
    for r in failures:
        by_reason[r["reason"]] = by_reason.get(r["reason"], 0) + 1
    return {"world": str(world_path), "steps": len(steps), "executed": len(rows), "failures": len(failures),
            "by_reason": by_reason, "wall_s": round(time.perf_counter() - t0, 2), "rows": rows}


def _spread(steps: list[tuple[int, int]], max_steps: int | None, seed: int) -> list[tuple[int, int]]:
    """At most `max_steps` of `steps`, shared among the robots in proportion to their steps and
    spread evenly along each robot's path (a seeded jitter picks within each stretch)."""
    if max_steps is None or max_steps >= len(steps):
        return list(steps)
    if max_steps <= 0:
        return []
    rng = np.random.default_rng(seed)
    robots = sorted({i for i, _ in steps})
    out = []
    for i in robots:
        mine = [s for s in steps if s[0] == i]
        n = max(1, round(max_steps * len(mine) / len(steps)))
        edges = np.linspace(0, len(mine), n + 1)
        for lo, hi in zip(edges[:-1], edges[1:]):
            j = int(lo) + int(rng.integers(0, max(1, int(math.ceil(hi)) - int(lo))))
            out.append(mine[min(j, len(mine) - 1)])
    return sorted(set(out))[:max_steps]


def _print_row(done: int, total: int, row: dict) -> None:
    mark = "ok " if row["ok"] else "FAIL"
    extra = (f"err {row['max_tracking_error_m']:.3f} m tilt {row['max_tilt_rad']:.3f} rad torque {row['max_torque_ratio']:.2f}"
             if row["platform"] == "quadruped" else
             f"err {row['max_tracking_error_m']:.3f} m peak thrust {row['peak_thrust_n']:.2f} N")
    why = f"  {row['reason']}: {row['detail']}" if not row["ok"] else ""
    print(f"[{done:>4}/{total}] {mark} {row['robot']:<10} step {row['step']:>4} {tuple(row['from'])}->{tuple(row['to'])}  {extra}{why}",
          flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m dynamics.execute", description=__doc__.split("\n\n")[0])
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
