"""Drake contact simulation of the quadruped walking a planned base path with a crawl gait.

Gait. Statically stable, one leg in the air at a time: RL, FL, RR, FR walking forwards, the mirror
order (FL, RL, FR, RR) where the path runs backwards relative to the heading. The path is followed
by progress (arc length with turning counted as the travel of a foot 0.25 m from the centre, so
turns on the spot are strided like straight walking). Before each swing, with four feet down, the
trunk advances a quarter stride and shifts sideways part of the way (`sway`) towards the centroid
of the three feet that will carry it, and further if needed so that its centre lies 4 cm inside
their support triangle (less deep, down to 2 cm, where that keeps it within 8 cm of the path).
A swing foot rises to the swing apex (highest ground under its path plus the motion's swing
clearance), crosses and lands on the next foothold: `QuadrupedModel.footholds` at the trunk pose
half a stride ahead, moved by up to 6 cm to ground that is flat under the foot with room for the
shank beside any obstacle. The trunk's height, roll and pitch follow the plane through the feet
that carry it (`QuadrupedModel.body_frame`).

Control, every 10 ms. Joint targets are the legs' analytic inverse kinematics (dimensions read
from the plant's joint frames) of foot targets in the trunk frame: stance feet placed from the
reference trunk pose (so the stance legs carry the trunk to its reference), the swing foot from
the measured trunk pose (so a sagging or turning trunk does not drag it along the ground), with a
smooth hand-over after lift-off and after landing, once the landed leg has taken its load.
Reference joint velocities are differences of the reference itself. A foot that touches the
ground in the second half of its swing is latched there (early touchdown); one that lands is
latched where it is. Feed-forward torques hold the robot up: vertical foot forces balancing
gravity on the floating base, shared by a weighted least-norm rule that unloads a leg before it
lifts and loads it after landing, mapped through the foot Jacobians. The plant's PD actuators (kp
400 N m/rad, kd 8 N m s/rad) add feedback; the sum is clamped at the URDF effort limits. Plant: a
discrete MultibodyPlant (2 ms; Drake's SAP solver, lagged contact approximation) on a half-space
at the lowest ground of the walked corridor and one box per rectangle of equal-height terrain
cells above it (Coulomb friction 0.9). Speed: a 0.16 m stride per 3 s gait cycle (~0.05 m/s).

Verdict: `fall` if the trunk's height above the terrain drops below `floor_m` or its tilt from the
reference attitude exceeds `max_tilt_rad` (the simulation stops there); `torque` if a joint's
torque demand (feed-forward + PD), averaged over 30 ms, exceeds its effort limit; `tracking` if
the trunk leaves the gait's reference position by more than `max_error_m`, or the planned path
point (same progress) by more than `max_deviation_m`. Frames: world x east, y north, z up,
metres; the trunk frame is x forward, y left, z up.
"""

from __future__ import annotations

import bisect
import itertools
import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from dynamics.quadruped import FOOT_RADIUS, LEGS, MODELS, HeightFn, QuadrupedModel
from semcov.core.errors import SemcovError

ORDER = ("RL", "FL", "RR", "FR")  # crawl sequence walking forwards
ORDER_BACKWARDS = ("FL", "RL", "FR", "RR")  # its mirror image, front and hind swapped
JOINTS = ("hip", "thigh", "calf")
LOG_DT = 0.01  # s, reference knots and state log period


@dataclass
class WalkResult:
    """Outcome of a simulated walk. Errors in metres / radians, torque as |demand| / effort limit
    (30 ms mean), `distance_m` the planned arc length the gait had reached when the simulation
    ended (the whole path unless it fell), times in seconds."""

    ok: bool
    reason: str
    detail: str
    max_tracking_error_m: float  # trunk xy from the gait's reference trunk position
    max_path_deviation_m: float  # trunk xy from the planned path point at the same arc length
    max_tilt_rad: float
    max_torque_ratio: float
    min_height_m: float
    distance_m: float
    sim_time_s: float
    wall_s: float
    swings: int
    times: np.ndarray | None = None  # (N,) s, log times
    trunk_xyz: np.ndarray | None = None  # (N, 3) world m, simulated trunk positions
    reference_xy: np.ndarray | None = None  # (N, 2) world m, planned path points at the same progress
    gait_xy: np.ndarray | None = None  # (N, 2) world m, the gait's reference trunk positions (path + sway)
    tilt_rad: np.ndarray | None = None  # (N,) trunk tilt from the reference attitude
    torque_ratio: np.ndarray | None = None  # (N, A) |torque demand| / effort limit per actuator
    actuators: tuple[str, ...] = ()  # joint names of torque_ratio's columns


class LegIK:
    """Closed-form inverse kinematics of the model's legs (trunk frame), dimensions read from a
    finalized MultibodyPlant of the model (hip, thigh and knee joint frames, foot frame)."""

    def __init__(self, plant):
        ctx = plant.CreateDefaultContext()  # zero joint angles: legs straight down
        trunk = plant.GetBodyByName("trunk").body_frame()

        def at(frame):
            return plant.CalcRelativeTransform(ctx, trunk, frame).translation()

        self.hip, self.offset, self.l1, self.l2 = {}, {}, {}, {}
        for leg in LEGS:
            hip, thigh, calf = (plant.GetJointByName(f"{leg}_{j}_joint") for j in JOINTS)
            self.hip[leg] = at(hip.frame_on_child()).copy()
            t = at(thigh.frame_on_child()) - self.hip[leg]
            self.offset[leg] = (float(t[0]), float(t[1]))
            self.l1[leg] = float(np.linalg.norm(at(calf.frame_on_child()) - at(thigh.frame_on_child())))
            self.l2[leg] = float(np.linalg.norm(at(plant.GetFrameByName(f"{leg}_foot")) - at(calf.frame_on_child())))
        self._stacked = (np.array([self.hip[lg] for lg in LEGS]), np.array([self.offset[lg][0] for lg in LEGS]),
                         np.array([self.offset[lg][1] for lg in LEGS]), np.array([self.l1[lg] for lg in LEGS]),
                         np.array([self.l2[lg] for lg in LEGS]))

    def solve(self, leg: str, p_b: np.ndarray) -> np.ndarray:
        """(K, 3) joint angles (abduction, hip, knee; rad) putting the foot centre at (K, 3) trunk-
        frame points `p_b`; targets out of reach are clamped to the reachable workspace."""
        return _leg_angles(np.atleast_2d(p_b) - self.hip[leg], *self.offset[leg], self.l1[leg], self.l2[leg])

    def solve_all(self, p_b: np.ndarray) -> np.ndarray:
        """(4, 3) joint angles of the four legs (LEGS order) for their feet at the (4, 3) trunk-frame
        points `p_b`: `solve` of each leg, in one vectorised pass."""
        hip, ox, d, l1, l2 = self._stacked
        return _leg_angles(p_b - hip, ox, d, l1, l2)


def _leg_angles(p, ox, d, l1, l2) -> np.ndarray:
    """Closed-form leg IK on hip-relative trunk-frame foot points p (K, 3); the leg dimensions are
    scalars or (K,) arrays (abduction offsets ox, d and link lengths l1, l2, metres)."""
    r = np.maximum(np.hypot(p[:, 1], p[:, 2]), abs(d) + 1e-6)
    q1 = np.arctan2(p[:, 2], p[:, 1]) + np.arccos(np.clip(d / r, -1, 1))
    q1 = (q1 + math.pi) % (2 * math.pi) - math.pi
    x = p[:, 0] - ox
    z = -np.sin(q1) * p[:, 1] + np.cos(q1) * p[:, 2]
    c3 = np.clip((x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    q3 = -np.arccos(c3)
    q2 = np.arctan2(-x, -z) - np.arctan2(l2 * np.sin(q3), l1 + l2 * np.cos(q3))
    return np.column_stack([q1, q2, q3])


def _smooth(u):
    """Smoothstep 3u^2 - 2u^3 of u clamped to [0, 1] (a float, or elementwise on an array)."""
    if isinstance(u, float):
        u = min(max(u, 0.0), 1.0)
    else:
        u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


class _Path:
    """Planar path (x, y, yaw) parametrised by its progress s = integral of sqrt(ds^2 + (R dyaw)^2):
    arc length with turning counted as the distance a foot `R` metres from the trunk centre moves,
    so a stride bounds the feet's displacement on straight stretches and in turns alike (turns on
    the spot included). Without a yaw column, the heading is the direction of travel."""

    def __init__(self, path: np.ndarray, turn_radius_m: float = 0.25):
        p = np.asarray(path, dtype=float)
        if p.ndim != 2 or p.shape[1] not in (2, 3) or len(p) < 2 or not np.isfinite(p).all():
            raise SemcovError(f"walk trajectory: expected a finite (K, 2|3) array of (x, y[, yaw]) with K >= 2, got shape {p.shape}")
        if p.shape[1] == 2:
            seg = np.hypot(*np.diff(p[:, :2], axis=0).T)
            p = p[np.concatenate([[True], seg > 1e-6])]
            if len(p) < 2:
                raise SemcovError("walk trajectory: all points coincide; nothing to walk")
            d = np.gradient(p[:, :2], np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p[:, :2], axis=0).T))]), axis=0)
            p = np.column_stack([p, np.arctan2(d[:, 1], d[:, 0])])
        p[:, 2] = np.unwrap(p[:, 2])
        step = np.hypot(np.hypot(*np.diff(p[:, :2], axis=0).T), turn_radius_m * np.diff(p[:, 2]))
        p = p[np.concatenate([[True], step > 1e-6])]
        if len(p) < 2:
            raise SemcovError("walk trajectory: all poses coincide; nothing to walk")
        self.s = np.concatenate([[0.0], np.cumsum(np.hypot(np.hypot(*np.diff(p[:, :2], axis=0).T),
                                                           turn_radius_m * np.diff(p[:, 2])))])
        self.xy, self.yaw = p[:, :2], p[:, 2]
        self.length = float(self.s[-1])
        self.arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.xy, axis=0).T))])  # m, at each s

    def pose(self, s) -> np.ndarray:
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        return np.stack([np.interp(s, self.s, self.xy[:, 0]), np.interp(s, self.s, self.xy[:, 1]),
                         np.interp(s, self.s, self.yaw)], axis=-1)

    def arc_length(self, s: float) -> float:
        """Metres of translation walked by progress s."""
        return float(np.interp(s, self.s, self.arc))


@dataclass
class Phase:
    """One keyframe interval of the crawl. `kind` is "shift" (four feet down, the trunk moves
    from arc length `s_from` to `s_to` and its sideways offset from `sway_from` to `sway_to`),
    "swing" (leg `leg` moves from `feet_from[leg]` to `feet_to[leg]` over the apex height `apex`)
    or "hold". `unload` is the leg whose load a shift hands over to the other three before it
    swings, `load` the leg that landed just before and takes its share back (-1: none).
    Metres, seconds, world frame."""

    duration: float
    kind: str
    s_from: float
    s_to: float
    sway_from: np.ndarray
    sway_to: np.ndarray
    feet_from: np.ndarray
    feet_to: np.ndarray
    leg: int = -1
    apex: float = 0.0
    unload: int = -1
    load: int = -1


def plan_crawl(model: QuadrupedModel, path: _Path, height: HeightFn, s_end: float, stride_m: float,
               shift_s: float, swing_s: float, sway: float, margin_m: float = 0.04,
               max_offset_m: float = 0.08) -> tuple[list[Phase], int]:
    """Phases of the crawl along `path` up to progress `s_end` (m, see `_Path`), ending squared up.
    Returns (phases, number of swings)."""
    feet = model.footholds(path.pose(0.0), height)
    s_b, off = 0.0, np.zeros(2)
    phases: list[Phase] = []
    swings = 0
    landed = -1
    clearance = model.motion.swing_clearance_m

    def step(leg: str, s_next: float, s_land: float):
        nonlocal s_b, off, feet, swings, landed
        i = LEGS.index(leg)
        others = [j for j in range(4) if j != i]
        yaw = path.pose(s_next)[2]
        lateral = np.array([-math.sin(yaw), math.cos(yaw)])
        centre = path.pose(s_next)[:2]
        new_off = sway * float((feet[others, :2].mean(axis=0) - centre) @ lateral) * lateral
        # the centre of mass goes margin_m inside the support triangle, or less deep (down to half
        # of it) where that keeps the trunk within max_offset_m of the planned path
        for m in (margin_m, 0.75 * margin_m, 0.5 * margin_m):
            placed = _into_support(centre + new_off, feet[others, :2], m) - centre
            if np.linalg.norm(placed) <= max_offset_m:
                break
        new_off = placed
        land = _flat_foothold(model.footholds(path.pose(s_land), height)[i], path.pose(s_land)[2], height)
        moves = np.linalg.norm(land - feet[i]) > 1e-3
        phases.append(Phase(shift_s, "shift", s_b, s_next, off.copy(), new_off.copy(), feet.copy(), feet.copy(),
                            unload=i if moves else -1, load=landed))
        s_b, off, landed = s_next, new_off, -1
        if moves:
            a = feet[i]
            t = np.linspace(0, 1, 9)
            line = a[None, :2] + t[:, None] * (land[:2] - a[:2])[None]
            apex = float(height(line[:, 0], line[:, 1]).max()) + clearance + FOOT_RADIUS
            apex = max(apex, a[2] + 0.5 * clearance, land[2] + 0.5 * clearance)
            new = feet.copy()
            new[i] = land
            phases.append(Phase(swing_s, "swing", s_b, s_b, off.copy(), off.copy(), feet.copy(), new, leg=i, apex=apex))
            feet, landed = new, i
            swings += 1

    guard = 0
    while s_b < s_end - 1e-9 and guard < 10000:
        a, b = path.pose(s_b), path.pose(min(s_b + stride_m, s_end))
        backwards = float((b[:2] - a[:2]) @ np.array([math.cos(a[2]), math.sin(a[2])])) < -0.25 * stride_m
        for leg in ORDER_BACKWARDS if backwards else ORDER:
            s_next = min(s_b + stride_m / 4, s_end)
            step(leg, s_next, min(s_next + stride_m / 2, s_end))
        guard += 1
    for leg in ORDER:  # square up at the end of the horizon
        step(leg, s_end, s_end)
    phases.append(Phase(shift_s, "shift", s_b, s_b, off.copy(), np.zeros(2), feet.copy(), feet.copy(), load=landed))
    phases.append(Phase(shift_s, "hold", s_b, s_b, np.zeros(2), np.zeros(2), feet.copy(), feet.copy()))
    return phases, swings


def load_shares(ph: Phase, u: float) -> np.ndarray:
    """(4,) share of the trunk's weight each leg (LEGS order) is asked to carry at phase fraction
    u: 0 for the swing leg, ramping down over the second half of the shift before a swing and
    back up over the first half of the shift after a landing (relative weights, 1 = full)."""
    c = np.ones(4)
    if ph.kind == "swing":
        c[ph.leg] = 0.0
    if ph.unload >= 0:
        c[ph.unload] = 1.0 - _smooth((u - 0.5) / 0.5)
    if ph.load >= 0:
        c[ph.load] = _smooth(u / 0.5)
    return c


def _support_margin(p: np.ndarray, tri: np.ndarray) -> float:
    """Signed distance (m) of point p from the nearest edge of triangle `tri` (3, 2); > 0 inside."""
    out = math.inf
    for i in range(3):
        a, b, c = tri[i], tri[(i + 1) % 3], tri[(i + 2) % 3]
        n = np.array([a[1] - b[1], b[0] - a[0]]) / max(float(np.linalg.norm(b - a)), 1e-9)
        n = n if (c - a) @ n >= 0 else -n
        out = min(out, float((p - a) @ n))
    return out


def _into_support(p: np.ndarray, tri: np.ndarray, margin_m: float) -> np.ndarray:
    """p moved the least distance along the line to the triangle's incentre so that it lies at
    least `margin_m` inside the support triangle `tri` (3, 2), or the incentre if none does."""
    side = np.array([np.linalg.norm(tri[1] - tri[2]), np.linalg.norm(tri[2] - tri[0]), np.linalg.norm(tri[0] - tri[1])])
    inc = side @ tri / side.sum()
    if _support_margin(p, tri) >= margin_m:
        return p
    lo, hi = 0.0, 1.0  # the margin is concave along the segment: bisect its first crossing
    if _support_margin(inc, tri) < margin_m:
        return inc
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if _support_margin(p + mid * (inc - p), tri) >= margin_m else (mid, hi)
    return p + hi * (inc - p)


_OFFSETS = sorted(((dx, dy) for dx in np.arange(-0.06, 0.061, 0.01) for dy in np.arange(-0.06, 0.061, 0.01)),
                  key=lambda o: (round(math.hypot(*o), 6), abs(o[1])))  # nearest first, along the heading first


def _flat_foothold(p: np.ndarray, yaw: float, height: HeightFn, radius: float = 0.03, room: float = 0.07) -> np.ndarray:
    """Move a foothold (foot centre, world m) by up to 6 cm (nearest first) to a spot whose ground
    within `radius` m is flat to 5 mm (a foot is not put on an edge) and rises no more than 3 cm
    within `room` m (the shank has room beside an obstacle); failing that, to the nearest flat
    spot; failing that, it stays."""
    c, s = math.cos(yaw), math.sin(yaw)
    ang = np.linspace(0, 2 * math.pi, 8, endpoint=False)
    circle = np.column_stack([np.cos(ang), np.sin(ang)])
    foot = np.concatenate([[[0.0, 0.0]], radius * circle])
    near = room * circle
    flat = None
    for dx, dy in _OFFSETS:
        xy = p[:2] + np.array([c * dx - s * dy, s * dx + c * dy])
        h = np.asarray(height(xy[0] + foot[:, 0], xy[1] + foot[:, 1]), dtype=float)
        if h.max() - h.min() >= 0.005:
            continue
        here = np.array([xy[0], xy[1], float(h.max()) + FOOT_RADIUS])
        if float(np.max(height(xy[0] + near[:, 0], xy[1] + near[:, 1]))) <= h.max() + 0.03:
            return here
        flat = here if flat is None else flat
    return p if flat is None else flat


class _Schedule:
    """The crawl's phases on the time axis: each starts where the one before it ends (s, from 0)."""

    def __init__(self, phases: list[Phase]):
        self.phases = phases
        self.ends = list(itertools.accumulate(ph.duration for ph in phases))

    def at(self, t: float) -> tuple[Phase, float]:
        """(phase, u in [0, 1)) of the crawl at time t (s); past the end, the last phase at u = 1."""
        i = bisect.bisect_right(self.ends, t)
        if i == len(self.phases):
            return self.phases[-1], 1.0
        t0 = self.ends[i - 1] if i else 0.0
        return self.phases[i], (t - t0) / self.phases[i].duration

    def progress(self, t: float) -> float:
        """The trunk reference's progress along the path (m, see `_Path`) at time t (s)."""
        ph, u = self.at(t)
        return ph.s_from + (ph.s_to - ph.s_from) * float(_smooth(u))


def _swing_point(a: np.ndarray, b: np.ndarray, apex: float, u: float) -> np.ndarray:
    """Swing foot position at phase u: rise, cross, land (up before crossing an edge, down after)."""
    wx = _smooth((u - 0.3) / 0.4)
    up, down = _smooth(u / 0.3), _smooth((u - 0.7) / 0.3)
    p = a + (b - a) * wx
    p[2] = a[2] + (apex - a[2]) * up + (b[2] - apex) * down
    return p

def _terrain_boxes(height: HeightFn, lo: np.ndarray, hi: np.ndarray, res: float):
    """Ground of the corridor [lo, hi] (world x, y): lowest height and boxes (centre, size) for
    runs along x of equal-height cells above it; cells are [k res, (k+1) res) squares."""
    ix = np.arange(math.floor(lo[0] / res), math.ceil(hi[0] / res))
    iy = np.arange(math.floor(lo[1] / res), math.ceil(hi[1] / res))
    cx, cy = (ix + 0.5) * res, (iy + 0.5) * res
    gx, gy = np.meshgrid(cx, cy, indexing="ij")
    h = np.asarray(height(gx, gy), dtype=np.float64)
    ground = float(h.min())
    # runs of equal height along x in each row, then identical runs of consecutive rows merged
    # into one rectangle (few anchored geometries keep SceneGraph's broadphase small)
    open_runs: dict[tuple, list] = {}
    boxes = []
    for j in range(len(iy)):
        row = h[:, j]
        runs = set()
        k = 0
        while k < len(ix):
            if row[k] <= ground + 1e-3:
                k += 1
                continue
            e = k
            while e + 1 < len(ix) and abs(row[e + 1] - row[k]) < 1e-4:
                e += 1
            runs.add((int(ix[k]), int(ix[e]), round(float(row[k]), 4)))
            k = e + 1
        for key in list(open_runs):
            if key not in runs:
                boxes.append((key, open_runs.pop(key)))
        for key in runs:
            open_runs.setdefault(key, [int(iy[j]), int(iy[j])])[1] = int(iy[j])
    boxes.extend(open_runs.items())
    out = []
    for (k0, k1, top), (j0, j1) in boxes:
        x0, x1, y0, y1 = k0 * res, (k1 + 1) * res, j0 * res, (j1 + 1) * res
        out.append(((0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (ground + top)), (x1 - x0, y1 - y0, top - ground)))
    boxes = out
    return ground, boxes


def simulate_walk(model: QuadrupedModel, trajectory: np.ndarray, height: HeightFn, dt: float = 2e-3, *,
                  horizon_m: float | None = None, stride_m: float = 0.16, shift_s: float = 0.4,
                  swing_s: float = 0.35, sway: float = 0.8, gains: tuple[float, float] = (400.0, 8.0),
                  terrain_res: float = 0.05, max_error_m: float = 0.10, max_deviation_m: float = 0.15, max_tilt_rad: float = 0.3,
                  floor_m: float = 0.15, effort_scale: float = 1.0, trunk_mass_kg: float | None = None) -> WalkResult:
    """Walk the planned base path `trajectory` ((K, 2) world x, y or (K, 3) with yaw; metres,
    radians) over the ground `height(x, y)` in a discrete (`dt` s) Drake contact simulation with
    the crawl gait of the module docstring, up to `horizon_m` of progress (arc length with turns
    counted as the feet's travel, see `_Path`; whole path if None).
    `effort_scale` multiplies every actuator's effort limit and `trunk_mass_kg` replaces the
    trunk's mass (what-if checks). Stops early on a fall. Returns a `WalkResult`; ok when
    tracking, path deviation, tilt, height and torque stayed within the stated tolerances."""
    from pydrake.geometry import Box, HalfSpace
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
    from pydrake.multibody.tree import JacobianWrtVariable, JointActuatorIndex, PdControllerGains
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    if not (0 < dt <= 0.005):
        raise SemcovError(f"walk dt: expected 0 < dt <= 0.005 s, got {dt}")
    if effort_scale <= 0 or (trunk_mass_kg is not None and trunk_mass_kg <= 0):
        raise SemcovError("walk: effort_scale and trunk_mass_kg must be positive")
    logging.getLogger("drake").setLevel(logging.ERROR)
    wall0 = time.perf_counter()
    path = _Path(trajectory)
    s_end = path.length if horizon_m is None else min(path.length, float(horizon_m))
    phases, swings = plan_crawl(model, path, height, s_end, stride_m, shift_s, swing_s, sway)
    t_end = float(sum(ph.duration for ph in phases))
    schedule = _Schedule(phases)

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, dt)
    (instance,) = Parser(plant).AddModels(str(MODELS / model.motion.model))
    friction = CoulombFriction(0.9, 0.8)
    corridor = path.pose(np.linspace(0, s_end, 50))[:, :2]
    lo, hi = corridor.min(axis=0) - 0.45, corridor.max(axis=0) + 0.45
    ground, boxes = _terrain_boxes(height, lo, hi, terrain_res)
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, ground]), HalfSpace(), "ground", friction)
    for k, (c, size) in enumerate(boxes):
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(list(c)), Box(*size), f"terrain{k}", friction)
    acts = []
    for k in range(plant.num_actuators()):
        act = plant.get_joint_actuator(JointActuatorIndex(k))
        act.set_controller_gains(PdControllerGains(p=gains[0], d=gains[1]))
        if effort_scale != 1.0:
            act.set_effort_limit(act.effort_limit() * effort_scale)
        leg, joint = act.joint().name().split("_")[:2]
        acts.append((leg, JOINTS.index(joint), act))
    plant.Finalize()
    ik = LegIK(plant)
    act_leg = np.array([LEGS.index(leg) for leg, _, _ in acts])  # (leg, joint) of each actuator in solve_all's output
    act_joint = np.array([j for _, j, _ in acts])
    diagram = builder.Build()
    sim = Simulator(diagram)
    root = sim.get_mutable_context()
    ctx = plant.GetMyMutableContextFromRoot(root)
    trunk = plant.GetBodyByName("trunk")
    feet_frames = [plant.GetFrameByName(f"{leg}_foot") for leg in LEGS]
    if trunk_mass_kg is not None:
        trunk.SetMass(ctx, float(trunk_mass_kg))
    qpos = np.array([act.joint().position_start() for _, _, act in acts])
    vpos = np.array([act.joint().velocity_start() for _, _, act in acts])
    limits = np.array([act.effort_limit() for _, _, act in acts])
    port = plant.get_desired_state_input_port(instance)
    ff_port = plant.get_actuation_input_port(instance)

    def support_torques(shares: np.ndarray) -> np.ndarray:
        """Feed-forward actuator torques (N m, actuator order) holding the robot up quasi-statically
        at the simulated state: vertical foot forces balancing gravity on the floating base, split
        by the weighted least-norm rule f = C A^T (A C A^T)^+ b with C = diag(shares), pulling
        forces dropped; u = -(tau_g + sum_i f_i J_z,i) on the leg joints."""
        tau_g = plant.CalcGravityGeneralizedForces(ctx)
        jz = np.stack([plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, f, np.zeros(3),
                                                               plant.world_frame(), plant.world_frame())[2]
                       for f in feet_frames])  # (4, nv)
        a = jz[:, :6].T
        c = np.maximum(shares, 1e-3)
        f = c * (a.T @ np.linalg.pinv((a * c) @ a.T) @ -tau_g[:6])
        f = np.where(shares > 0, np.maximum(f, 0.0), 0.0)
        return -(tau_g + f @ jz)[vpos]

    def reference(t: float, stance_feet: np.ndarray, measured=None, down: bool = False):
        ph, u = schedule.at(t)
        w = _smooth(u)
        pose = path.pose(ph.s_from + (ph.s_to - ph.s_from) * float(w))
        pose_b = pose.copy()
        pose_b[:2] += ph.sway_from + (ph.sway_to - ph.sway_from) * w
        # trunk height, roll and pitch from the plane through the feet that carry it (the swing
        # foot's share moves from lift-off to landing), so the reference attitude never jumps
        support = stance_feet.copy()
        feet = stance_feet.copy()
        swinging = ph.leg >= 0 and not down
        if swinging:
            support[ph.leg] = stance_feet[ph.leg] + (ph.feet_to[ph.leg] - stance_feet[ph.leg]) * w
            feet[ph.leg] = _swing_point(stance_feet[ph.leg], ph.feet_to[ph.leg], ph.apex, u)
        rot, pos, _ = model.body_frame(pose_b, support)
        p_b = (feet - pos) @ rot
        if measured is not None:
            # the swing foot follows its world-frame path from where the trunk really is (a
            # sagging or pitching trunk must not drag it over the ground or push it into it);
            # a stance foot is placed from the reference trunk pose, so the stance legs carry the
            # trunk to its reference. Between the two, the weight `c` ramps after lift-off and
            # while a landed leg takes its load, so no joint target jumps.
            c = np.zeros(4)
            if ph.leg >= 0:
                c[ph.leg] = 1.0 if down else _smooth(u / 0.3)
            if ph.load >= 0:
                c[ph.load] = 1.0 - _smooth((u - 0.5) / 0.5)  # once it carries its share of the load
            p_b += c[:, None] * ((feet - measured[1]) @ measured[0] - p_b)
        return ik.solve_all(p_b)[act_leg, act_joint], rot, pos, pose, load_shares(ph, u)

    stance = model.footholds(path.pose(0.0), height)
    q0, rot0, pos0, _, _ = reference(0.0, stance)
    plant.SetFreeBodyPose(ctx, trunk, RigidTransform(RotationMatrix(rot0), pos0))
    for a, (_, _, act) in enumerate(acts):
        act.joint().set_angle(ctx, float(q0[a]))
    q_prev, qd_prev = q0, np.zeros(len(acts))
    port.FixValue(ctx, np.concatenate([q0, np.zeros(len(acts))]))
    u_ff = support_torques(np.ones(4))
    ff_port.FixValue(ctx, u_ff)
    sim.Initialize()
    n = int(math.ceil(t_end / LOG_DT))
    times, xyz, ref_xy, gait_xy, tilts, heights, ratios = [], [], [], [], [], [], []
    current, down = None, False
    reason = ""

    def latch(leg: int, only_on_ground: bool = False) -> bool:
        """Latch the foot of `leg` where the simulation has it (it is a stance foot from now on);
        with `only_on_ground`, only if it touches the ground (within 3 mm). Returns whether it did."""
        foot = plant.CalcPointsPositions(ctx, feet_frames[leg], np.zeros(3), plant.world_frame()).ravel()
        if only_on_ground:
            ring = FOOT_RADIUS * np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])
            ground_z = float(np.max(height(foot[0] + ring[:, 0], foot[1] + ring[:, 1])))
            if foot[2] - FOOT_RADIUS - ground_z > 0.003:
                return False
        stance[leg] = foot
        return True

    for k in range(1, n + 1):
        t = min(k * LOG_DT, t_end)
        sim.AdvanceTo(t)
        x_wb = plant.EvalBodyPoseInWorld(ctx, trunk)
        p = x_wb.translation()
        qv = plant.GetPositions(ctx)
        vv = plant.GetVelocities(ctx)
        # torque demand (feed-forward + PD) during the interval just simulated (inputs held over it)
        ratios.append(np.abs(u_ff + gains[0] * (q_prev - qv[qpos]) + gains[1] * (qd_prev - vv[vpos])) / limits)
        ph, u = schedule.at(t)
        if current is not None and ph is not current:
            if current.leg >= 0 and not down and not latch(current.leg, only_on_ground=True):
                stance[current.leg] = current.feet_to[current.leg]  # not down yet: it goes on to its foothold
            down = False
        elif ph.leg >= 0 and u > 0.5 and not down and latch(ph.leg, only_on_ground=True):
            down = True  # touched down early: the foot stays where it landed
        current = ph
        measured = (x_wb.rotation().matrix(), p)
        q_t, rot, pos, pose, shares = reference(t, stance, measured, down)
        # reference joint velocity from the reference itself (same footholds), so a touchdown
        # latch never turns into a velocity spike
        ahead = stance
        if current.leg >= 0 and not down and schedule.at(t + LOG_DT)[0] is not current:
            ahead = stance.copy()  # the swing ends within the step: its foot is down on its foothold
            ahead[current.leg] = current.feet_to[current.leg]
        qd_t = (reference(t + LOG_DT, ahead, measured, down)[0] - q_t) / LOG_DT
        times.append(t)
        xyz.append(p.copy())
        ref_xy.append(pose[:2])
        gait_xy.append(pos[:2])
        tilts.append(float(np.arccos(np.clip(x_wb.rotation().matrix()[:, 2] @ rot[:, 2], -1, 1))))
        heights.append(float(p[2] - float(np.asarray(height(np.array([p[0]]), np.array([p[1]])), dtype=float).ravel()[0])))
        port.FixValue(ctx, np.concatenate([q_t, qd_t]))
        u_ff = support_torques(shares)
        ff_port.FixValue(ctx, u_ff)
        q_prev, qd_prev = q_t, qd_t
        if heights[-1] < floor_m or tilts[-1] > max_tilt_rad:
            reason = "fall"
            break
    times, xyz, ref_xy, gait_xy = np.array(times), np.array(xyz), np.array(ref_xy), np.array(gait_xy)
    ratio = np.array(ratios).T  # (A, N)
    err = np.hypot(*(xyz[:, :2] - gait_xy).T)
    dev = np.hypot(*(xyz[:, :2] - ref_xy).T)
    w = max(1, int(round(0.03 / LOG_DT)))
    mean_ratio = np.array([np.convolve(r, np.ones(w) / w, mode="valid") for r in ratio]) if ratio.shape[1] >= w else ratio
    worst_torque = float(mean_ratio.max())
    max_err, max_tilt, min_h = float(err.max()), float(max(tilts)), float(min(heights))
    detail = ""
    if reason == "fall":
        detail = (f"fell at t = {times[-1]:.2f} s: trunk {min_h:.3f} m above the ground (floor {floor_m} m), "
                  f"tilt {max_tilt:.2f} rad (limit {max_tilt_rad})")
    elif worst_torque > 1.0:
        a = int(np.unravel_index(mean_ratio.argmax(), mean_ratio.shape)[0])
        reason = "torque"
        t_bad = float(times[int(np.unravel_index(mean_ratio.argmax(), mean_ratio.shape)[1]) + w - 1])
        detail = f"{acts[a][2].joint().name()} needs {worst_torque:.2f} x its effort limit at t = {t_bad:.2f} s"
    elif max_err > max_error_m:
        reason = "tracking"
        detail = f"trunk {max_err:.3f} m off the gait's reference (tolerance {max_error_m} m)"
    elif float(dev.max()) > max_deviation_m:
        reason = "tracking"
        detail = f"trunk {float(dev.max()):.3f} m off the planned path (tolerance {max_deviation_m} m)"
    return WalkResult(ok=not reason, reason=reason, detail=detail, max_tracking_error_m=max_err,
                      max_path_deviation_m=float(dev.max()), max_tilt_rad=max_tilt, max_torque_ratio=worst_torque,
                      min_height_m=min_h, distance_m=path.arc_length(schedule.progress(float(times[-1]))), sim_time_s=float(times[-1]),
                      wall_s=time.perf_counter() - wall0, swings=swings, times=times, trunk_xyz=xyz,
                      reference_xy=ref_xy, gait_xy=gait_xy, tilt_rad=np.array(tilts), torque_ratio=ratio.T,
                      actuators=tuple(act.joint().name() for _, _, act in acts))
