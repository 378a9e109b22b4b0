"""One clock for a run's ROS 2 messages: where each robot was at every instant the MCAP shows.

Clock. A closed-loop run (plan.json has a `mission` section) is stamped on the mission
simulator's clock, the one its corrections, relays and replans were logged on (`wire_log.csv`,
`mission.replan_log[i].t_s`): the executed timeline. The simulator (`semcov.mission.loop`)
ticks at `sharing.f_hz`; on every tick that is a multiple of P = round(f_hz /
speed_cells_per_s) (tick 0 included) every robot moves one cell along its route, after that
tick's replans. A robot's route is plan.json's coverage path (after its start) until its first
replan, then the route each replan logged (`route[0]` the cell it stood on, then the cells left to
visit), and it stands still when its route is done. A replan logged with trigger "hold" on a move
tick is the entry rule keeping the robot off its next cell (`semcov.mission.robot.MissionRobot
.hold`): it takes no step on that tick. Route changes the mission does not log (a way out of a
forbidden cell, a walk to a new viewpoint with an empty route) cannot be replayed: the next logged
replan then finds the robot elsewhere (a mismatch, below). `executed_moves` replays that: move k of a
robot starts at t_k = k P / f_hz seconds, from its cell to the next one.

Poses. During move k the robot travels from its cell to the next over [t_k, t_k + P / f_hz]
(the simulator's period of one move): along the grounded trajectory of that step where
plan.json's `dynamics` section has one (`from`/`to` the same cells, accepted), re-timed linearly
onto the move's period (the grounded shape and heading; the grounded durations are not the
executed ones and are not used) and shifted to run from cell centre to cell centre (a grounded
step starts and ends within its goal tolerance of them: the shift blends linearly from the start
offset to the end offset), else along the straight line between the cell centres, sampled every
`SAMPLE_S`. So at a replan's stamp the robot is on the way into, or standing on, the cell the
replan starts from: within one cell of it. Where a replan's first cell is not where this replay
put the robot (the simulator re-routed it without a log entry), the robot is placed on that cell
at the replan's stamp and the mismatch is counted (`Timeline.mismatches`).

A run without a mission has one clock already: each robot's grounded steps one after another
from t = 0 (`ros2.trajectory_samples`).

Heights (frame `map`, z up, metres). A ground robot's pose is its base_link: the quadruped's
stands `robot_model.stance_height_m` above the mean ground height (`Scene3D.ground`, the surface
with debris, rubble and buildings) under its four feet in the standing posture, rotated by its
heading; platform "other" half its box above the ground under its centre. A UAV keeps its
grounded altitude; on a step without a grounded trajectory it flies at its `flight_altitude_m`
(default 20 m). The scene is rebuilt from plan.json (grid, world geometry, seed), as the run
built it (`dynamics.scene3d.build_scene`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from semcov.core.errors import SemcovError

SAMPLE_S = 0.2  # pose spacing (s) on a step without a grounded trajectory
DEFAULT_FLIGHT_ALTITUDE_M = 20.0


@dataclass(frozen=True)
class Move:
    """One executed move: start time (s, mission clock), duration (s), from and to cells (row, col)."""

    t_s: float
    duration_s: float
    a: tuple[int, int]
    b: tuple[int, int]


@dataclass
class Timeline:
    """The executed timeline of one robot: its moves, its poses (t s, (x, y, z) m, yaw rad) with
    strictly increasing t, and the replans whose first cell differed from the replayed cell."""

    moves: list[Move] = field(default_factory=list)
    poses: list[tuple[float, tuple[float, float, float], float]] = field(default_factory=list)
    mismatches: int = 0
    replans_without_route: int = 0


def mission_clock(doc: dict[str, Any]) -> tuple[float, int]:
    """(f_hz, P ticks per move) of a run's closed loop, from its world's `sharing` section
    (`semcov.config.mission.SharingSpec` defaults where absent)."""
    from pydantic import ValidationError

    from semcov.config.mission import SharingSpec

    spec = ((doc.get("world") or {}).get("spec") or {}).get("sharing") or {}
    try:
        s = SharingSpec.model_validate(dict(spec))
    except ValidationError as e:
        raise SemcovError(f"export: plan.json world.spec.sharing is not a valid sharing section: {e.errors()[0]['msg']}") from None
    return float(s.f_hz), max(1, int(round(s.f_hz / s.speed_cells_per_s)))


def _cell(v: Any, where: str) -> tuple[int, int]:
    try:
        r, c = (int(x) for x in v)
    except (TypeError, ValueError):
        raise SemcovError(f"export: {where} must be a [row, col] cell, got {v!r}") from None
    return r, c


def executed_moves(doc: dict[str, Any]) -> dict[str, Timeline]:
    """Per robot name: its executed moves on the mission clock (see the module docstring), with
    the count of replans whose first cell was not the replayed one; {} without a mission."""
    mission = doc.get("mission")
    if not mission:
        return {}
    f_hz, period = mission_clock(doc)
    move_s = period / f_hz
    duration = float(mission.get("duration_s", 0.0) or 0.0)
    last_tick = int(round(duration * f_hz))
    log = mission.get("replan_log", [])
    out: dict[str, Timeline] = {}
    for i, robot in enumerate(doc["robots"]):
        name = robot["name"]
        path = [_cell(c, f"plan.json robots[{i}].path[{k}]") for k, c in enumerate(robot.get("path", []))]
        pos = _cell(robot["start"], f"plan.json robots[{i}].start")
        route = path[1:] if path and path[0] == pos else path
        mine = [(int(round(float(e["t_s"]) * f_hz)), e) for e in log if e.get("robot") == name]
        tl = Timeline()
        j = 0
        tick = 0
        while tick <= last_tick:
            held = False
            while j < len(mine) and mine[j][0] <= tick:
                e = mine[j][1]
                j += 1
                held = held or (mine[j - 1][0] == tick and e.get("trigger") == "hold")
                if not e.get("route"):
                    tl.replans_without_route += 1
                    continue
                cells = [_cell(c, f"plan.json mission.replan_log route of {name}") for c in e["route"]]
                if cells[0] != pos:
                    tl.mismatches += 1
                    pos = cells[0]
                    tl.moves.append(Move(float(e["t_s"]), 0.0, pos, pos))  # placed there at the replan
                route = cells[1:]
            if held:  # the entry rule kept it off its next cell: it rerouted in place of this move
                pass
            elif route:
                nxt = route.pop(0)
                tl.moves.append(Move(tick / f_hz, move_s, pos, nxt))
                pos = nxt
            elif j >= len(mine):
                break
            tick += period
        out[name] = tl
    return out


def rebuild_scene(doc: dict[str, Any]):
    """The run's `Scene3D`, rebuilt from plan.json: grid, world geometry, seed, class table."""
    from dynamics.scene3d import build_scene
    from semcov.config.motion import geometry_spec
    from semcov.export.runfiles import class_table
    from semcov.core.grid import SemanticGrid
    from semcov.core.taxonomy import Taxonomy

    spec = (doc.get("world") or {}).get("spec") or {}
    grid = SemanticGrid(np.asarray(doc["grid"]["classes"], dtype=np.int16), float(doc["grid"]["cell_size_m"]))
    taxonomy = Taxonomy(classes=tuple(class_table(doc)), profiles={})
    return build_scene(grid, geometry_spec(spec.get("geometry")), seed=int(doc.get("seed", 0)), taxonomy=taxonomy)


class Heights:
    """Ground height (m) of the run's scene at map points (nearest height-field sample, clipped to
    the map), and the base_link height of each robot over it."""

    def __init__(self, scene) -> None:
        self.ground = np.asarray(scene.ground, dtype=np.float64)
        self.res = float(scene.res_m)

    def at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Ground height (m) at map points x, y (m): the sample whose square contains the point."""
        h, w = self.ground.shape
        j = np.clip(np.floor(np.asarray(x) / self.res).astype(np.int64), 0, w - 1)
        i = np.clip(h - 1 - np.floor(np.asarray(y) / self.res).astype(np.int64), 0, h - 1)
        return self.ground[i, j]


def _feet(motion: dict[str, Any]) -> tuple[np.ndarray, float]:
    """(K, 2) trunk-frame foot x, y (m) of the quadruped's standing posture, and its stance height."""
    from semcov.export.robot_model import foot_points, parse_joints, quadruped_urdf_text, stance_height_m

    model = str(motion.get("model", "quadruped.urdf"))
    root, joints = parse_joints(quadruped_urdf_text(model))
    return foot_points(root, joints)[:, :2], stance_height_m(model)


def base_z(platform: str, motion: dict[str, Any], heights: Heights, x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """base_link z (m) of a ground robot at map points x, y (m) with headings yaw (rad)."""
    from semcov.export.robot_model import OTHER_BOX_M

    if platform == "quadruped":
        feet, stance = _feet(motion)
        c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        fx = x[:, None] + c * feet[None, :, 0] - s * feet[None, :, 1]
        fy = y[:, None] + s * feet[None, :, 0] + c * feet[None, :, 1]
        return heights.at(fx, fy).mean(axis=1) + stance
    return heights.at(x, y) + OTHER_BOX_M[2] / 2


def _grounded_steps(rd: dict[str, Any] | None) -> dict[tuple[tuple[int, int], tuple[int, int]], dict[str, Any]]:
    """(from, to) -> the step's trajectory, for the accepted grounded steps of a robot."""
    out = {}
    for tr in (rd or {}).get("transitions", []):
        traj = tr.get("trajectory")
        if traj and traj.get("t") and len(traj["t"]) == len(traj.get("xyz", [])) and float(traj["t"][-1]) > 0:
            out[(tuple(int(v) for v in tr["from"]), tuple(int(v) for v in tr["to"]))] = traj
    return out  # type: ignore[return-value]


def robot_poses(doc: dict[str, Any], heights: Heights | None = None) -> dict[str, Timeline]:
    """Per robot name with any pose: its timeline, poses on the run's one clock (module docstring)."""
    from semcov.export.runfiles import _travel_headings, trajectory_samples
    from semcov.core.frames import centre_m as cell_center

    n_rows = len(doc["grid"]["classes"])
    cell_m = float(doc["grid"]["cell_size_m"])
    spec_robots = {r.get("name"): r for r in ((doc.get("world") or {}).get("spec") or {}).get("robots", []) if isinstance(r, dict)}
    dyn = {rd["name"]: rd for rd in (doc.get("dynamics") or {}).get("robots", [])}
    platform = {r["name"]: r.get("platform", "other") for r in doc["robots"]}
    timelines = executed_moves(doc)
    out: dict[str, Timeline] = {}
    if timelines:
        for name, tl in timelines.items():
            motion = (spec_robots.get(name) or {}).get("motion") or {}
            steps = _grounded_steps(dyn.get(name))
            start = tuple(int(v) for v in next(r for r in doc["robots"] if r["name"] == name)["start"])
            x0, y0 = cell_center(start[0], start[1], n_rows, cell_m)
            alt = float(motion.get("flight_altitude_m", DEFAULT_FLIGHT_ALTITUDE_M))
            raw: list[tuple[float, tuple[float, float, float], float | None]] = [(0.0, (x0, y0, alt), None)]
            for mv in tl.moves:
                if mv.duration_s == 0.0:  # placed on a replan's cell: the replayed motion ends there
                    while raw and raw[-1][0] > mv.t_s:
                        raw.pop()
                    x, y = cell_center(mv.b[0], mv.b[1], n_rows, cell_m)
                    raw.append((mv.t_s, (x, y, alt), None))
                    continue
                if mv.a == mv.b:
                    continue
                traj = steps.get((mv.a, mv.b))
                if traj is not None:
                    t = np.asarray(traj["t"], dtype=np.float64)
                    xyz = np.asarray(traj["xyz"], dtype=np.float64).copy()
                    f = (t / t[-1])[:, None]
                    ca, cb = np.array(cell_center(*mv.a, n_rows, cell_m)), np.array(cell_center(*mv.b, n_rows, cell_m))
                    xyz[:, :2] += (1.0 - f) * (ca - xyz[0, :2]) + f * (cb - xyz[-1, :2])  # from centre to centre
                    yaws = traj.get("yaw") or [None] * len(t)
                    for tt, p, yw in zip(t, xyz, yaws):
                        raw.append((mv.t_s + mv.duration_s * float(tt) / float(t[-1]), (float(p[0]), float(p[1]), float(p[2])),
                                    None if yw is None else float(yw)))
                else:
                    (xa, ya), (xb, yb) = cell_center(*mv.a, n_rows, cell_m), cell_center(*mv.b, n_rows, cell_m)
                    n = max(1, int(math.ceil(mv.duration_s / SAMPLE_S - 1e-9)))
                    for k in range(n + 1):
                        f = k / n
                        raw.append((mv.t_s + f * mv.duration_s, (xa + f * (xb - xa), ya + f * (yb - ya), alt), None))
            kept: list[tuple[float, tuple[float, float, float], float | None]] = []
            for rec in raw:  # strictly increasing times: a later sample at the same instant wins
                if kept and rec[0] <= kept[-1][0] + 1e-9:
                    kept[-1] = rec
                else:
                    kept.append(rec)
            heads = _travel_headings([p for _, p, _ in kept])
            tl.poses = [(t, p, yw if yw is not None else h) for (t, p, yw), h in zip(kept, heads)]
            out[name] = tl
    else:
        for name, rd in dyn.items():
            samples = trajectory_samples(rd.get("transitions", []))
            if samples:
                out[name] = Timeline(poses=samples)
    ground = [n for n in out if platform.get(n, "other") != "uav"]
    if ground:
        if heights is None:
            heights = Heights(rebuild_scene(doc))
        for name in ground:
            tl = out[name]
            motion = (spec_robots.get(name) or {}).get("motion") or {}
            arr = np.array([[p[0], p[1], yw] for _, p, yw in tl.poses], dtype=np.float64)
            z = base_z(platform.get(name, "other"), motion, heights, arr[:, 0], arr[:, 1], arr[:, 2])
            tl.poses = [(t, (p[0], p[1], float(zz)), yw) for (t, p, yw), zz in zip(tl.poses, z)]
    return out
