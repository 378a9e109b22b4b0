"""One robot of a closed-loop mission: its route, what it has covered, its sharing endpoint, and
the rules that decide when it replans.

Ownership after a correction is a pure function of the map, so every robot whose map agrees
computes the same answer without extra messages: a cell stays with its planned owner while the
owner can still reach it from its start through cells its capability set admits; otherwise it goes
to the robot with the shortest such geodesic distance (ties: team order), or to nobody.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from semcov.gridsearch import bfs_distance
from semcov.mission.replan import regional_route, splice_route
from semcov.mission.sensing import CellReader, SensorModel
from semcov.sharing.sync import RobotEndpoint
from semcov.team import Robot


def capability_lut(team, num_classes: int) -> np.ndarray:
    """(N, K + 1) bool: lut[i, cls + 1] is True where robot i admits class cls (index 0 = unknown)."""
    lut = np.zeros((len(team), num_classes + 1), dtype=bool)
    for i, robot in enumerate(team):
        for c in robot.capabilities:
            if 0 <= c < num_classes:
                lut[i, c + 1] = True
    return lut


def ownership(local: np.ndarray, owner0: np.ndarray, lut: np.ndarray, starts: np.ndarray, dyn_ok: np.ndarray | None = None) -> np.ndarray:
    """(R*C,) owner per cell on the map `local` (R, C) under the ownership rule (module docstring).

    Args:
        local: (R, C) current classes; owner0: (R*C,) planned owner (-1 none); lut: capability_lut;
        starts: (N, 2) start cells (row, col).
        dyn_ok: optional (N, R, C) bool, False where motion grounding refused a cell for a robot.
    """
    n = lut.shape[0]
    dist = np.empty((n, local.size), dtype=np.int64)
    for i in range(n):
        allowed = lut[i][local + 1]
        if dyn_ok is not None:
            allowed = allowed & dyn_ok[i]
        allowed = np.ascontiguousarray(allowed)
        allowed[tuple(starts[i])] = True
        dist[i] = bfs_distance(allowed, int(starts[i, 0]), int(starts[i, 1])).reshape(-1)
    big = np.iinfo(np.int64).max
    d = np.where(dist < 0, big, dist)
    best = np.argmin(d, axis=0)
    out = np.where((d < big).any(axis=0), best, -1)
    keep = owner0 >= 0
    keep[keep] = dist[owner0[keep], np.flatnonzero(keep)] >= 0
    out[keep] = owner0[keep]
    out[local.reshape(-1) < 0] = -1
    return out


@dataclass
class Replan:
    """One local replan: time (s), robot, kind ("splice", "regional", or "dynamics" when a changed cell
    still admitted by class failed the dynamics check), duration (s), route length, trigger, and the
    route: [row, col] cells from the robot's cell at replan time, then the cells still to visit."""

    t: float
    robot: int
    kind: str
    seconds: float
    route_len: int
    trigger: str
    route: list = field(default_factory=list)


@dataclass
class MissionRobot:
    """Execution state of robot `index`."""

    index: int
    robot: Robot
    endpoint: RobotEndpoint
    route: np.ndarray  # (L, 2) cells still to visit, next first
    owner: np.ndarray  # (R*C,) current owner per cell as this robot sees it
    lut: np.ndarray
    pos: tuple[int, int]
    covered: np.ndarray  # (R, C) bool cells visited where the truth admitted the robot
    visited: np.ndarray  # (R, C) bool cells visited
    replans: list[Replan] = field(default_factory=list)
    unreachable: set = field(default_factory=set)
    violations: int = 0
    path_check: object = None
    dynamics_rejections: int = 0
    dyn_ok: np.ndarray | None = None  # (N, R, C) cells motion grounding did not refuse, shared by the team
    sensor: SensorModel = SensorModel()

    def __post_init__(self) -> None:
        self.dyn_refused: set = set()  # cells a replanned route's step check refused (this robot only)
        self._seen = self.endpoint.local.reshape(-1).astype(np.int64).copy()  # classes the ownership was computed on
        self.reader = CellReader(self.sensor, self.index, self.covered.shape, self.lut.shape[1] - 1)

    def observe(self, truth_classes: np.ndarray, t: float, owner0: np.ndarray, starts: np.ndarray):
        """Read the cells around the robot (`self.sensor`, `semcov.mission.sensing`); on confirmed
        contradictions of its map record the correction, replan if affected and return (delta bytes,
        cells, classes), else None."""
        cells, cls = self.reader.contradictions(truth_classes, self.pos, self.endpoint.local)
        if cells.size == 0:
            return None
        cls = cls.astype(truth_classes.dtype)
        msg = self.endpoint.correct(cells, cls, t)
        self.integrate(cells, owner0, starts, t, "observation")
        return msg, cells, cls

    def step(self, truth_classes: np.ndarray) -> bool:
        """Move one cell along the route (if any); returns whether it moved. Entering a cell the
        truth does not admit counts as a violation; coverage counts only admitted cells."""
        if self.route.size == 0:
            return False
        nxt = (int(self.route[0, 0]), int(self.route[0, 1]))
        self.route = self.route[1:]
        ok = bool(self.lut[self.index, truth_classes[nxt] + 1])
        self.violations += 0 if ok else 1
        self.pos = nxt
        self.visited[nxt] = True
        self.covered[nxt] |= ok
        return True

    def allowed(self) -> np.ndarray:
        """(R, C) cells this robot may occupy on its local map."""
        allowed = self.lut[self.index][self.endpoint.local + 1]
        return allowed if self.dyn_ok is None else allowed & self.dyn_ok[self.index]

    def targets(self) -> np.ndarray:
        """(R, C) cells it owns and has not yet visited."""
        shape = self.covered.shape
        return (self.owner.reshape(shape) == self.index) & ~self.visited

    def integrate(self, changed: np.ndarray, owner0: np.ndarray, starts: np.ndarray, t: float, trigger: str) -> Replan | None:
        """React to local-map changes at flat `changed` cells: update ownership, replan if this
        robot's route or region is affected (else nothing)."""
        if changed.size == 0:
            return None
        gained = False
        if (self.lut[:, self._seen[changed] + 1] != self.lut[:, self.endpoint.local.reshape(-1)[changed] + 1]).any():
            before = self.owner
            self.owner = ownership(self.endpoint.local, owner0, self.lut, starts, self.dyn_ok)
            gained = bool(np.any((self.owner == self.index) & (before != self.index) & ~self.visited.reshape(-1)))
        self._seen[changed] = self.endpoint.local.reshape(-1)[changed]
        allowed = self.allowed()
        blocked = self.route.size and not allowed[self.route[:, 0], self.route[:, 1]].all()
        t0 = time.perf_counter()
        if not gained and not blocked:
            # still drivable by class (e.g. clear road -> blocked road): the new geometry of a
            # changed cell on the remaining route must still pass the dynamics check
            n_cols = self.endpoint.local.shape[1]
            on_route = self.route.size and np.isin(self.route[:, 0] * n_cols + self.route[:, 1], changed).any()
            if self.path_check is None or not on_route:
                return None
            route = self.grounded(self.route, allowed)
            if route is self.route:
                return None
            self.route = route
            rp = Replan(t, self.index, "dynamics", time.perf_counter() - t0, len(route), trigger,
                        route=[[int(v) for v in self.pos]] + route.tolist())
            self.replans.append(rp)
            return rp
        kind = "splice"
        route = None if gained else splice_route(allowed, self.pos, self.route)
        if route is None:
            kind = "regional"
            route, missed = regional_route(allowed, self.targets(), self.pos)
            self.unreachable.update(map(tuple, missed.tolist()))
        route = self.grounded(route, allowed)
        self.route = route
        rp = Replan(t, self.index, kind, time.perf_counter() - t0, len(route), trigger, route=[[int(v) for v in self.pos]] + route.tolist())
        self.replans.append(rp)
        return rp

    def grounded(self, route: np.ndarray, allowed: np.ndarray) -> np.ndarray:
        """Pass a replanned route through the dynamics check (if any); cells it rejects become
        inadmissible for this robot and the region is re-ordered without them (at most 3 rounds)."""
        if self.path_check is None or route.size == 0:
            return route
        allowed = allowed.copy()
        if self.dyn_refused:
            cells = np.array(sorted(self.dyn_refused))
            allowed[cells[:, 0], cells[:, 1]] = False
        for _ in range(3):
            bad = self.path_check(self.index, self.robot, np.vstack([np.asarray(self.pos)[None], route]), self.endpoint.local)
            if len(bad) == 0:
                return route
            self.dynamics_rejections += len(bad)
            allowed[bad[:, 0], bad[:, 1]] = False
            self.dyn_refused.update(map(tuple, bad.tolist()))
            route, missed = regional_route(allowed, self.targets(), self.pos)
            self.unreachable.update(map(tuple, missed.tolist()))
        return route
