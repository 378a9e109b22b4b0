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
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.team import Robot


def walk_transition(grounder: Any, a: tuple[int, int], b: tuple[int, int], verdict: Any, config: Any = None) -> Any:
    """Walk the accepted quadruped step a -> b (grid cells) of `grounder`'s scene along the
    verdict's OMPL trajectory, on the patch's ground height field (patch-local metres).
    `config` is a `dynamics.walk.WalkConfig` (default: the defaults at the patch's sample
    spacing). Returns the `dynamics.walk.WalkResult`."""
    from dynamics.walk import WalkConfig, simulate_walk

    patch = grounder._patch(tuple(a), tuple(b))
    traj = verdict.trajectory
    xy = np.asarray(traj["xyz"], dtype=float)[:, :2] + np.asarray(patch.a_xy)
    if "yaw" in traj:
        yaw = np.asarray(traj["yaw"], dtype=float)
    else:
        d = np.gradient(xy, axis=0)
        yaw = np.arctan2(d[:, 1], d[:, 0])
    config = config if config is not None else WalkConfig(terrain_res=float(patch.res))
    return simulate_walk(grounder.model, np.column_stack([xy, yaw]),
                         lambda x, y: patch.height_at("ground", x, y), config)


def fly_transition(grounder: Any, verdict: Any) -> Any:
    """Re-fly the accepted UAV step's recorded trajectory (times, positions) closed-loop in
    Drake, with velocities and accelerations from a cubic spline through the positions.
    Returns the `dynamics.uav.TrackingResult`."""
    from dynamics.uav import refly

    return refly(grounder.model, verdict.trajectory["t"], verdict.trajectory["xyz"])


def execute_transition(grounder: Any, a: tuple[int, int], b: tuple[int, int], verdict: Any) -> dict:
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


def accepted_steps(grounding: Any, robots: Sequence[str] | None = None) -> list[tuple[int, int]]:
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


@dataclass(frozen=True)
class ExecutionOptions:
    """Which accepted steps `execute_grounding` runs, and how.

    Attributes:
        robots: only these robots' steps (all when None).
        max_steps: at most this many steps, spread evenly along each robot's path (all when None).
        workers: parallel worker processes (1: in this process).
        sample_seed: breaks ties of the spread sampling.
        progress: called with (done, total, row) after each step.
    """

    robots: tuple[str, ...] | None = None
    max_steps: int | None = None
    workers: int = 1
    sample_seed: int = 0
    progress: Callable[[int, int, dict], None] | None = None


@dataclass
class ExecutionReport:
    """What executing a grounding's accepted steps found: `steps` accepted, `executed` run,
    `failures` out of tolerance (by reason), the wall time (s) and one row per executed step
    (robot, step, from, to and `execute_transition`'s numbers)."""

    steps: int
    executed: int
    failures: int
    by_reason: dict[str, int]
    wall_s: float
    rows: list[dict] = field(default_factory=list)

    def to_json(self) -> dict:
        """{"steps", "executed", "failures", "by_reason", "wall_s", "rows"} (execution.json)."""
        return {"steps": self.steps, "executed": self.executed, "failures": self.failures, "by_reason": dict(self.by_reason),
                "wall_s": self.wall_s, "rows": self.rows}


_WORKER: dict = {}  # per worker process: the grounding and its grounders


def _init_worker(team: Sequence[Robot], seed: int, grounding: Any) -> None:
    from dynamics.cache import GroundingCache
    from dynamics.grounders import grounders_for

    _WORKER["state"] = grounding, grounders_for(team, grounding.scene, GroundingCache(), seed=seed)


def _execute_one(job: tuple[int, int]) -> dict:
    grounding, grounders = _WORKER["state"]
    return _execute(grounding, grounders, *job)


def _execute(grounding: Any, grounders: Sequence[Any], i: int, k: int) -> dict:
    rg = grounding.robots[i]
    a, b, v = rg.transitions[k]
    return {"robot": rg.name, "step": k, "from": list(a), "to": list(b), **execute_transition(grounders[i], a, b, v)}


def execute_grounding(grounding: Any, team: Sequence[Robot], seed: int = 0, options: ExecutionOptions = ExecutionOptions(),
                      cache: Any = None) -> ExecutionReport:
    """Execute the accepted path steps of `grounding` (a `dynamics.feasibility.Grounding` of
    `team`, grounded with world seed `seed`) in Drake: those `options` choose (all of them, or
    `max_steps` drawn evenly along each robot's path: every robot keeps its share), in
    `options.workers` processes; `cache` (a GroundingCache) serves the grounders' models in this
    process. Returns an `ExecutionReport`."""
    from dynamics.cache import GroundingCache
    from dynamics.grounders import grounders_for

    t0 = time.perf_counter()
    steps = accepted_steps(grounding, options.robots)
    chosen = _spread(steps, options.max_steps, options.sample_seed)
    progress = options.progress
    rows: list[dict] = []
    if options.workers > 1 and len(chosen) > 1:
        with ProcessPoolExecutor(options.workers, initializer=_init_worker, initargs=(tuple(team), seed, grounding)) as pool:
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
    return ExecutionReport(len(steps), len(rows), len(failures), by_reason, round(time.perf_counter() - t0, 2), rows)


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
