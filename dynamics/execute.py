"""Execute a grounded plan's accepted trajectories in Drake, step by step.

`python -m semcov.run` accepts a path step when its OMPL trajectory passes the platform's Drake
checks. This module goes one step further and *runs* those trajectories: every accepted
quadruped step is walked with the crawl gait of `dynamics.walk` in a contact simulation of its
local terrain, and every accepted UAV step is re-flown closed-loop (`UAVModel.track`) from its
recorded positions alone (velocities and accelerations re-derived by cubic splines, so the
flight does not reuse what the planner knew). Rows report per step whether the robot stayed
within tolerance and by how much.

`execute_grounding` runs a grounding's accepted steps; the command line that grounds a world file
first is `python -m semcov.run.execute world.yaml` (planning lives above this package). Frames: world
x east, y north, z up, metres; times in seconds.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from semcov.core.errors import SemcovError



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
    from dynamics.uav import refly

    return refly(grounder.model, verdict.trajectory["t"], verdict.trajectory["xyz"])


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
    """(robot index, step index) of every final-path step with an accepted trajectory (undecided
    and refused steps have none to execute), optionally only for the named robots."""
    names = [rg.name for rg in grounding.robots]
    unknown = sorted(set(robots or ()) - set(names))
    if unknown:
        raise SemcovError(f"--robot: no robot named {', '.join(unknown)} in this world (robots: {', '.join(names)})")
    out = []
    for i, rg in enumerate(grounding.robots):
        if robots and rg.name not in robots:
            continue
        for k, (_, _, v) in enumerate(rg.transitions):
            if v.ok and v.trajectory is not None:
                out.append((i, k))
    return out


_WORKER: dict = {}  # per worker process: the grounding and its grounders


def _init_worker(team, seed: int, grounding) -> None:
    from dynamics.cache import GroundingCache
    from dynamics.grounders import grounders_for

    _WORKER["state"] = grounding, grounders_for(team, grounding.scene, GroundingCache(), seed=seed)


def _execute_one(job: tuple[int, int]) -> dict:
    return _execute(*_WORKER["state"], *job)


def _execute(grounding, grounders, i: int, k: int) -> dict:
    rg = grounding.robots[i]
    a, b, v = rg.transitions[k]
    return {"robot": rg.name, "step": k, "from": list(a), "to": list(b), **execute_transition(grounders[i], a, b, v)}


def execute_grounding(grounding, team, seed: int = 0, robots: list[str] | None = None, max_steps: int | None = None,
                      workers: int = 1, sample_seed: int = 0, progress=None, cache=None) -> dict:
    """Execute the accepted path steps of `grounding` (of `team`, grounded with world seed `seed`)
    in Drake: all of them, or `max_steps` drawn evenly along each robot's path (every robot keeps
    its share; `sample_seed` only breaks ties). `progress` is called with (done, total, row) after
    each step. Returns {"steps", "executed", "failures", "by_reason", "wall_s", "rows"}."""
    from dynamics.cache import GroundingCache
    from dynamics.grounders import grounders_for

    t0 = time.perf_counter()
    steps = accepted_steps(grounding, robots)
    chosen = _spread(steps, max_steps, sample_seed)
    rows: list[dict] = []
    if workers > 1 and len(chosen) > 1:
        with ProcessPoolExecutor(workers, initializer=_init_worker, initargs=(tuple(team), seed, grounding)) as pool:
            for row in pool.map(_execute_one, chosen):
                rows.append(row)
                if progress:
                    progress(len(rows), len(chosen), row)
    else:
        grounders = grounders_for(team, grounding.scene, cache or GroundingCache(), seed=seed)
        for i, k in chosen:
            rows.append(_execute(grounding, grounders, i, k))
            if progress:
                progress(len(rows), len(chosen), rows[-1])
    failures = [r for r in rows if not r["ok"]]
    by_reason: dict[str, int] = {}
    for r in failures:
        by_reason[r["reason"]] = by_reason.get(r["reason"], 0) + 1
    return {"steps": len(steps), "executed": len(rows), "failures": len(failures),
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
