"""Shortcutting of a quadruped's OMPL segment by Dubins curves, and its time law.

A kinodynamic RRT reaches the goal with random controls, so its unicycle trajectories wiggle and
spin on the spot (on the default world the median accepted 2 m step turned ~5 rad in total, and
the walks that fell were spins beside debris). `shortcut` replaces stretches between two states
of the path by the shortest forward path of bounded curvature between them (OMPL's
`DubinsStateSpace`) whenever every pose along it lies in the footprint C-space and it is shorter.
The goal heading is free (a segment's goal is a position), so a piece that reaches the goal may
arrive at whichever of the RRT's final heading and the straight line's heading is nearer.
`retime` then gives the path the platform's limits again: forward speed up to max_speed
(backwards half of it, where RRT stretches are kept), the acceleration limit, and on curves no
faster than max_yaw_rate times the radius. Seeded, so equal inputs give equal output. Frames and
units as in `dynamics.kinodynamic` (local metres, radians, seconds).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from semcov.config.motion import QuadrupedMotion

STEP_M = 0.02  # pose spacing along a piece (m)
TURN_COST_M_PER_RAD = 0.25  # what a radian turned costs against a metre walked


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


class DubinsPieces:
    """Forward curves of turning radius `radius_m` (m) between planar poses (x, y, yaw)."""

    def __init__(self, radius_m: float):
        from ompl import base as ob

        self.space = ob.DubinsStateSpace(radius_m, False)
        self._a, self._b, self._c = (self.space.allocState() for _ in range(3))

    def _set(self, s, p) -> None:
        s.setX(float(p[0]))
        s.setY(float(p[1]))
        s.setYaw(float(p[2]))

    def length(self, a: np.ndarray, b: np.ndarray) -> float:
        """Length (m) of the shortest forward curve from pose a to pose b."""
        self._set(self._a, a)
        self._set(self._b, b)
        return float(self.space.distance(self._a, self._b))

    def poses(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(K, 3) poses along the curve a -> b, spaced at most STEP_M apart, both ends included;
        yaw continuous with a's."""
        n = max(2, int(math.ceil(self.length(a, b) / STEP_M)))
        out = np.empty((n + 1, 3))
        for k in range(n + 1):
            self.space.interpolate(self._a, self._b, k / n, self._c)
            out[k] = self._c.getX(), self._c.getY(), self._c.getYaw()
        out[0], out[-1, :2] = a[:3], b[:2]
        out[:, 2] = a[2] + np.concatenate([[0.0], np.cumsum(_wrap(np.diff(out[:, 2])))])
        return out


def _cumulative_cost(poses: np.ndarray) -> np.ndarray:
    """(K,) cost from the first pose to each pose: metres walked plus TURN_COST_M_PER_RAD per
    radian turned."""
    walked = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    turned = np.abs(_wrap(np.diff(poses[:, 2])))
    return np.concatenate([[0.0], np.cumsum(walked + TURN_COST_M_PER_RAD * turned)])


def shortcut(poses: np.ndarray, valid: Callable[[np.ndarray], np.ndarray], seed: int, radius_m: float,
             rounds: int = 60) -> np.ndarray:
    """Shortcut a (K, 3) pose path: `rounds` times, pick two poses (first the two ends, then
    seeded random pairs) and replace what lies between them by the Dubins curve of `radius_m` if
    it costs less (metres walked plus TURN_COST_M_PER_RAD per radian turned) and `valid` ((M, 3)
    poses -> (M,) bool) holds along it. Returns the new (K', 3) path with the same start pose and
    end position."""
    rng = np.random.default_rng(seed)
    dubins = DubinsPieces(radius_m)
    path = np.asarray(poses, dtype=float)[:, :3].copy()
    cum = _cumulative_cost(path)
    for r in range(rounds):
        if len(path) < 3:
            break
        i, j = (0, len(path) - 1) if r == 0 else sorted(rng.integers(0, len(path), 2).tolist())
        if j - i < 2:
            continue
        a, b = path[i], path[j].copy()
        if j == len(path) - 1:  # free goal heading: the RRT's or the straight line's
            line = b.copy()
            line[2] = math.atan2(b[1] - a[1], b[0] - a[0])
            b = min((b, line), key=lambda g: dubins.length(a, g))
        if dubins.length(a, b) >= cum[j] - cum[i] - 1e-9:
            continue
        piece = dubins.poses(a, b)
        if _cumulative_cost(piece)[-1] >= cum[j] - cum[i] - 1e-9 or not np.all(valid(piece[1:])):
            continue
        path = np.vstack([path[:i], piece, path[j + 1:]])
        cum = _cumulative_cost(path)
    return path


def _speed_caps(p: np.ndarray, limits: QuadrupedMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per interval: length d (m) and forward flag; per pose: the speed it may pass at (m/s): 0 at
    the ends, where the robot turns on the spot and where it changes between forward and backward;
    on curves at most max_yaw_rate times the radius of the adjacent intervals."""
    step = np.diff(p[:, :2], axis=0)
    d = np.hypot(*step.T)
    moving = d > 1e-9
    forward = ~moving | (step[:, 0] * np.cos(p[:-1, 2]) + step[:, 1] * np.sin(p[:-1, 2]) >= 0)
    rot = np.abs(_wrap(np.diff(p[:, 2])))
    curve = np.where(rot > 1e-12, limits.max_yaw_rate_rps * d / np.maximum(rot, 1e-12), np.inf)
    vcap = np.minimum(np.where(forward, limits.max_speed_mps, 0.5 * limits.max_speed_mps), curve)
    cap = np.zeros(len(p))
    through = moving[:-1] & moving[1:] & (forward[:-1] == forward[1:])
    cap[1:-1] = np.where(through, np.minimum(vcap[:-1], vcap[1:]), 0.0)
    return d, forward, cap


def _split_isolated_moves(p: np.ndarray, limits: QuadrupedMotion) -> np.ndarray:
    """Insert a midpoint into every moving interval that must start and end at rest, so that the
    time law can accelerate and brake inside it."""
    d, _, cap = _speed_caps(p, limits)
    isolated = np.flatnonzero((d > 1e-9) & (cap[:-1] == 0) & (cap[1:] == 0))
    if len(isolated) == 0:
        return p
    mid = 0.5 * (p[isolated] + p[isolated + 1])
    mid[:, 2] = p[isolated, 2] + 0.5 * _wrap(p[isolated + 1, 2] - p[isolated, 2])
    return np.insert(p, isolated + 1, mid, axis=0)


def retime(poses: np.ndarray, limits: QuadrupedMotion) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time law of a pose path under the unicycle's limits (speed, acceleration, yaw rate),
    starting and ending at rest. Returns (times (K,) s, states (K, 4) x, y, yaw, v with v signed
    (negative walking backwards), controls (K-1, 2) (acceleration m/s^2, yaw rate rad/s) held over
    each interval). K may exceed the input's length by the midpoints of intervals that start and
    end at rest."""
    p = _split_isolated_moves(np.asarray(poses, dtype=float)[:, :3], limits)
    d, forward, cap = _speed_caps(p, limits)
    moving = d > 1e-9
    acc = limits.max_accel_mps2
    v = np.zeros(len(p))
    for k in range(1, len(p)):  # forward pass: accelerate no faster than the limit
        v[k] = min(cap[k], math.sqrt(v[k - 1] ** 2 + 2 * acc * d[k - 1])) if moving[k - 1] else 0.0
    for k in range(len(p) - 2, -1, -1):  # backward pass: brake no harder than the limit
        if moving[k]:
            v[k] = min(v[k], math.sqrt(v[k + 1] ** 2 + 2 * acc * d[k]))
    rot = _wrap(np.diff(p[:, 2]))
    walk = np.where(moving, 2 * d / np.maximum(v[:-1] + v[1:], 1e-9), 0.0)
    dt = np.maximum(np.maximum(walk, np.abs(rot) / limits.max_yaw_rate_rps), 1e-6)
    times = np.concatenate([[0.0], np.cumsum(dt)])
    signed = v * np.append(np.where(forward, 1.0, -1.0), 1.0)
    states = np.column_stack([p[:, 0], p[:, 1], _wrap(p[:, 2]), signed])
    controls = np.column_stack([np.diff(signed) / dt, rot / dt])
    return times, states, controls
