"""The crawl gait the Drake walk follows (`dynamics.walk`): its phases planned on the terrain.

Statically stable, one leg in the air at a time: RL, FL, RR, FR walking forwards, the mirror
order (FL, RL, FR, RR) where the path runs backwards relative to the heading. The path is followed
by progress (arc length with turning counted as the travel of a foot 0.25 m from the centre, so
turns on the spot are strided like straight walking). Before each swing, with four feet down, the
trunk advances a quarter stride and shifts sideways part of the way (`sway`) towards the centroid
of the three feet that will carry it, and further if needed so that its centre lies 4 cm inside
their support triangle (less deep, down to 2 cm, where that keeps it within 8 cm of the path).
A swing foot rises to the swing apex (highest ground under its path plus the motion's swing
clearance), crosses and lands on the next foothold: `QuadrupedModel.footholds` at the trunk pose
half a stride ahead, moved by up to 6 cm to ground that is flat under the foot with room for the
shank beside any obstacle. Frames: world x east, y north, z up, metres; seconds.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass

import numpy as np

from dynamics.quadruped import FOOT_RADIUS, LEGS, HeightFn, QuadrupedModel
from semcov.core.errors import SemcovError

ORDER = ("RL", "FL", "RR", "FR")  # crawl sequence walking forwards
ORDER_BACKWARDS = ("FL", "RL", "FR", "RR")  # its mirror image, front and hind swapped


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


@dataclass(frozen=True)
class GaitConfig:
    """The crawl gait (module docstring). Metres and seconds.

    Attributes:
        stride_m: progress (see `_Path`) per gait cycle of four swings.
        shift_s: duration of a four-feet-down trunk shift; swing_s: of one leg's swing.
        sway: share of the way towards the carrying feet's centroid the trunk shifts sideways.
        margin_m: depth of the centre of mass inside the support triangle (down to half of it
            where that keeps the trunk within `max_offset_m` of the planned path).
    """

    stride_m: float = 0.16
    shift_s: float = 0.4
    swing_s: float = 0.35
    sway: float = 0.8
    margin_m: float = 0.04
    max_offset_m: float = 0.08


def plan_crawl(model: QuadrupedModel, path: _Path, height: HeightFn, s_end: float,
               gait: GaitConfig = GaitConfig()) -> tuple[list[Phase], int]:
    """Phases of the crawl along `path` up to progress `s_end` (m, see `_Path`), ending squared up.
    Returns (phases, number of swings)."""
    stride_m, shift_s, swing_s, sway = gait.stride_m, gait.shift_s, gait.swing_s, gait.sway
    margin_m, max_offset_m = gait.margin_m, gait.max_offset_m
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
