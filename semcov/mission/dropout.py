"""A robot lost mid-mission: liveliness, handing its cells to the survivors, and rejoining.

Liveliness (in the in-process loop). A live robot announces itself every `heartbeat_s` (seconds of
the mission clock; in-process this is a model of the transport's liveliness, not a wire message); a
robot not heard from for more than `timeout_s` is declared lost. A scripted loss (`Loss`: the robot,
when it falls silent, when it is heard again) stands for a quadruped that fell or a UAV whose link
died: from then on it neither moves, reads, sends nor receives.

Handover (`hand_over`, a pure function of plain values). When robot L is declared lost, the cells
it owned that nobody has visited are re-decomposed among the survivors whose capability sets (and
motion grounding) admit them: each goes to the survivor with the shortest geodesic distance from
where it stands now through cells it may occupy on the current map (ties: team order), the
capability-constrained geodesic Voronoi rule of the plan, restricted to these cells. Every survivor
that gained cells re-orders its remaining targets from its current cell with the mission's
regional replanning (`semcov.mission.replan.regional_route`, the same capability-constrained
coverage walk and dynamics check as any replan); cells no survivor can reach are reported
uncovered with their classes.

Rejoin (`rejoin`). A lost robot heard again takes, from where it stands, every unvisited cell it
may occupy that it reaches strictly sooner (geodesic steps) than the cell's current owner, and the
cells nobody could take that it reaches; the robots that lost or gained cells replan.

A robot heard again before it was declared lost goes on from its cell with the cells it held.

`Liveliness` keeps the state, `apply_handover` applies a handover to the mission's robots and
`Dropouts` is what the in-process loop (`semcov.mission.loop`) calls; a transport that has its own
liveliness (Zenoh tokens) needs only `hand_over` and `rejoin`, whose capability table is
`semcov.core.team.capability_lut(team, num_classes)`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.gridsearch import bfs_distance
from semcov.mission.replan import regional_route
from semcov.mission.robot import MissionRobot, Replan


@dataclass(frozen=True)
class Loss:
    """Robot `robot` (team index) falls silent at `t_s` and, unless `back_s` is None, is heard again at `back_s` (s)."""

    robot: int
    t_s: float
    back_s: float | None = None


@dataclass(frozen=True)
class Handover:
    """A re-decomposition after a loss or a rejoin.

    Attributes:
        owner: (R*C,) owner per cell after it (-1: none).
        moved: flat cells whose owner changed.
        uncovered: (K, 2) cells (row, col) handed over that no robot can take.
        uncovered_classes: (K,) their classes on the map.
    """

    owner: np.ndarray
    moved: np.ndarray
    uncovered: np.ndarray
    uncovered_classes: np.ndarray


def _distances(classes: np.ndarray, lut: np.ndarray, positions: np.ndarray, robots: Sequence[int],
               dyn_ok: np.ndarray | None) -> np.ndarray:
    """(len(robots), R*C) geodesic steps from each robot's cell through the cells it may occupy on
    `classes` (-1: unreachable)."""
    out = np.full((len(robots), classes.size), -1, dtype=np.int64)
    for k, i in enumerate(robots):
        allowed = lut[i][classes + 1]
        if dyn_ok is not None:
            allowed = allowed & dyn_ok[i]
        allowed = np.ascontiguousarray(allowed)
        allowed[tuple(positions[i])] = True
        d = bfs_distance(allowed, int(positions[i][0]), int(positions[i][1])).reshape(-1)
        d[~allowed.reshape(-1)] = -1
        out[k] = d
    return out


def _check(classes: np.ndarray, lut: np.ndarray, owner: np.ndarray, visited: np.ndarray, robot: int,
           positions: np.ndarray, alive: np.ndarray) -> None:
    n = lut.shape[0]
    if classes.ndim != 2 or owner.shape != (classes.size,) or visited.shape != classes.shape:
        raise SemcovError(f"dropout: expected classes (R, C), owner (R*C,) and visited (R, C); got {classes.shape}, "
                          f"{owner.shape}, {visited.shape}")
    if positions.shape != (n, 2) or alive.shape != (n,):
        raise SemcovError(f"dropout: expected positions ({n}, 2) and alive ({n},) for {n} robots; got {positions.shape}, {alive.shape}")
    if not 0 <= robot < n:
        raise SemcovError(f"dropout: robot {robot} is not one of the {n} robots")


def hand_over(classes: np.ndarray, lut: np.ndarray, owner: np.ndarray, visited: np.ndarray, lost: int,
              positions: np.ndarray, alive: np.ndarray, dyn_ok: np.ndarray | None = None) -> Handover:
    """Hand robot `lost`'s unvisited cells to the survivors (module docstring).

    Args:
        classes: (R, C) the current map (-1 unknown); lut: (N, K + 1) capability table
            (`semcov.mission.robot.capability_lut`); owner: (R*C,) owner per cell; visited: (R, C)
            cells some robot has stood on; positions: (N, 2) each robot's cell (row, col); alive:
            (N,) bool, the survivors (`lost` is excluded whatever it says); dyn_ok: optional
            (N, R, C) cells motion grounding lets each robot occupy.
    """
    classes, owner, visited = np.asarray(classes), np.asarray(owner), np.asarray(visited, dtype=bool)
    positions, alive = np.asarray(positions, dtype=np.int64), np.asarray(alive, dtype=bool).copy()
    _check(classes, lut, owner, visited, lost, positions, alive)
    alive[lost] = False
    cells = np.flatnonzero((owner == lost) & ~visited.reshape(-1) & (classes.reshape(-1) >= 0))
    new = owner.copy()
    new[cells] = -1
    survivors = np.flatnonzero(alive).tolist()
    if survivors and cells.size:
        d = _distances(classes, lut, positions, survivors, dyn_ok)[:, cells]
        big = np.iinfo(np.int64).max
        d = np.where(d < 0, big, d)
        best = np.argmin(d, axis=0)
        ok = d[best, np.arange(cells.size)] < big
        new[cells[ok]] = np.asarray(survivors)[best[ok]]
    left = cells[new[cells] < 0]
    n_cols = classes.shape[1]
    return Handover(new, cells, np.stack([left // n_cols, left % n_cols], axis=1).reshape(-1, 2),
                    classes.reshape(-1)[left].copy())


def rejoin(classes: np.ndarray, lut: np.ndarray, owner: np.ndarray, visited: np.ndarray, back: int,
           positions: np.ndarray, alive: np.ndarray, dyn_ok: np.ndarray | None = None) -> Handover:
    """Robot `back` rejoins from its cell (module docstring); arguments as for `hand_over`, `alive`
    the robots live before it came back."""
    classes, owner, visited = np.asarray(classes), np.asarray(owner), np.asarray(visited, dtype=bool)
    positions, alive = np.asarray(positions, dtype=np.int64), np.asarray(alive, dtype=bool).copy()
    _check(classes, lut, owner, visited, back, positions, alive)
    alive[back] = False
    open_cells = np.flatnonzero(~visited.reshape(-1) & (classes.reshape(-1) >= 0) & ((owner < 0) | alive[np.maximum(owner, 0)]))
    mine = _distances(classes, lut, positions, [back], dyn_ok)[0, open_cells]
    new = owner.copy()
    take = mine >= 0
    held = owner[open_cells] >= 0
    if held.any():
        holders = np.flatnonzero(alive).tolist()
        if holders:
            theirs = _distances(classes, lut, positions, holders, dyn_ok)
            index = {r: k for k, r in enumerate(holders)}
            rows = np.array([index.get(int(o), 0) for o in owner[open_cells]], dtype=np.int64)
            d_owner = theirs[rows, open_cells]
            take &= ~held | (d_owner < 0) | (mine < d_owner)
    new[open_cells[take]] = back
    moved = open_cells[take & (owner[open_cells] != back)]
    return Handover(new, moved, np.zeros((0, 2), dtype=np.int64), np.zeros(0, dtype=classes.dtype))


@dataclass
class Liveliness:
    """Liveliness of a team of `n` robots: scripted `losses`, heartbeat and timeout (s).

    `silent(i, t)` says whether robot i is down at t (it does nothing); `update(t)` returns the
    robots declared lost and the lost robots heard again at t; `lost` holds the robots declared
    lost now, `log` every declaration (t, robot, "lost" | "back")."""

    n: int
    losses: tuple[Loss, ...] = ()
    heartbeat_s: float = 1.0
    timeout_s: float = 3.0
    lost: set[int] = field(default_factory=set)
    log: list[tuple[float, int, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not 0 < self.heartbeat_s < self.timeout_s:
            raise SemcovError(f"dropout: expected 0 < heartbeat_s < timeout_s, got {self.heartbeat_s} and {self.timeout_s}")
        for loss in self.losses:
            if not 0 <= loss.robot < self.n:
                raise SemcovError(f"dropout: loss of robot {loss.robot}, but the team has {self.n} robots")
        self.heard = np.zeros(self.n)  # the last heartbeat heard from each robot (s)

    def silent(self, i: int, t: float) -> bool:
        """Whether robot `i` is down at `t` (s) by the scripted losses."""
        return any(loss.robot == i and loss.t_s <= t and (loss.back_s is None or t < loss.back_s) for loss in self.losses)

    def went_silent(self, i: int, t: float, dt: float) -> bool:
        """Whether robot `i` fell silent in the tick (t - dt, t]."""
        return any(loss.robot == i and t - dt < loss.t_s <= t for loss in self.losses)

    def update(self, t: float) -> tuple[list[int], list[int]]:
        """Heartbeats due at `t` from the live robots; (declared lost now, heard again now)."""
        if not self.losses:
            return [], []
        beat = np.floor(t / self.heartbeat_s + 1e-9) * self.heartbeat_s
        lost, back = [], []
        for i in range(self.n):
            if not self.silent(i, beat) and not self.silent(i, t):
                if i in self.lost:
                    self.lost.discard(i)
                    back.append(i)
                    self.log.append((t, i, "back"))
                self.heard[i] = beat
            elif i not in self.lost and t - self.heard[i] > self.timeout_s:
                self.lost.add(i)
                lost.append(i)
                self.log.append((t, i, "lost"))
        return lost, back


def apply_handover(robots: Sequence[MissionRobot], handover: Handover, owner0: np.ndarray, t: float, trigger: str,
                   down: set[int] | frozenset[int] = frozenset()) -> list[int]:
    """Give every robot of `robots` (the mission's, in team order) the handover's ownership and
    write it into `owner0` (the planned owners later ownership updates keep); each robot not in
    `down` (robots lost now) that gained or lost unvisited cells re-orders its remaining targets
    from its cell (a "dropout" replan with `trigger`, passed through its dynamics check). Returns
    the robots that replanned."""
    changed = set(handover.owner[handover.moved].tolist())
    for mr in robots:
        was = mr.owner[handover.moved] == mr.index
        if was.any():
            changed.add(mr.index)
        mr.owner = handover.owner.copy()
    owner0[handover.moved] = handover.owner[handover.moved]
    out = []
    for mr in robots:
        if mr.index in changed and mr.index not in down:
            replan_robot(mr, t, trigger)
            out.append(mr.index)
    return out


def replan_robot(mr: MissionRobot, t: float, trigger: str) -> None:
    """Re-order robot `mr`'s remaining targets from its cell (regional replanning, its dynamics
    check), logged as a "dropout" replan with `trigger`."""
    t0 = time.perf_counter()
    allowed = mr.allowed()
    route, missed = regional_route(allowed, mr.targets(), mr.pos)
    mr.unreachable.update(tuple(m) for m in missed.tolist())
    mr.route = mr.grounded(route, allowed)
    mr.replans.append(Replan(t, mr.index, "dropout", time.perf_counter() - t0, len(mr.route), trigger,
                             route=[[int(v) for v in mr.pos]] + mr.route.tolist()))


@dataclass(frozen=True)
class DropoutPlan:
    """The closed loop's liveliness settings: scripted `losses`, heartbeat and timeout (s)."""

    losses: tuple[Loss, ...] = ()
    heartbeat_s: float = 1.0
    timeout_s: float = 3.0


def dropout_plan(world) -> DropoutPlan | None:
    """The `DropoutPlan` of a loaded world's `operations.dropout` section (robot names to team
    indices), or None when it scripts no loss."""
    spec = world.operations.dropout
    if not spec.lost:
        return None
    names = [r.name for r in world.team]
    return DropoutPlan(tuple(Loss(names.index(x.robot), float(x.t), None if x.back is None else float(x.back)) for x in spec.lost),
                       float(spec.heartbeat_s), float(spec.timeout_s))


@dataclass
class _Event:
    """One declaration: time (s), robot, "lost" or "back", the cells handed over, the robots that
    replanned, and the handed-over cells no robot could take."""

    t: float
    robot: int
    kind: str
    cells: int
    replanned: list[int]
    uncovered: np.ndarray


class Dropouts:
    """The mission side of a `DropoutPlan`: who is down, declarations by liveliness, handovers
    and rejoins applied to the mission's robots, and the figures (module docstring).

    The loop calls `tick` once per tick before anything else, skips the robots `down` at t in
    every other step (no delivery, reading, sending or move), leaves the robots declared lost
    (`out`) out of its settling test and does not settle while a silent robot is not yet declared
    lost (`unheard`), and asks `figures` and `amend_ending` for the report. A robot that falls silent keeps
    standing where it is: its route is cleared (a "dropout" replan with trigger "silent", so the
    replayed timeline keeps it there). While a robot is declared lost, motion grounding's
    `dyn_ok` row of it is empty (ownership updates give it nothing); it is restored when it is
    heard again."""

    def __init__(self, plan: DropoutPlan, n: int, dt: float) -> None:
        self.live = Liveliness(n, plan.losses, plan.heartbeat_s, plan.timeout_s)
        self.dt = dt
        self.events: list[_Event] = []
        self._saved: dict[int, np.ndarray] = {}
        self.snapshots: dict[float, dict] = {}  # loss time -> positions and covered cells then

    def down(self, i: int, t: float) -> bool:
        """Whether robot `i` is silent at `t` (s)."""
        return self.live.silent(i, t)

    def out(self, i: int, t: float) -> bool:
        """Whether robot `i` is declared lost at `t` (s): the mission no longer waits for it."""
        return i in self.live.lost

    def unheard(self, t: float) -> bool:
        """Whether some robot is silent at `t` but not declared lost yet: the team, which cannot
        tell, still counts on it (the mission does not settle)."""
        return any(self.live.silent(i, t) and i not in self.live.lost for i in range(self.live.n))

    def tick(self, t: float, robots: Sequence[MissionRobot], owner0: np.ndarray) -> None:
        """Robots falling silent at `t`, then liveliness declarations and their handovers."""
        for mr in robots:
            if self.live.went_silent(mr.index, t, self.dt):
                self.snapshots[t] = {"positions": [tuple(int(v) for v in r.pos) for r in robots],
                                     "visited": np.logical_or.reduce([r.visited for r in robots]), "robot": mr.index}
                mr.route = np.zeros((0, 2), dtype=np.int64)
                mr.replans.append(Replan(t, mr.index, "dropout", 0.0, 0, "silent", route=[[int(v) for v in mr.pos]]))
                if mr.board is not None:
                    mr.board.drop(mr.index)
            elif any(x.robot == mr.index and x.back_s is not None and t - self.dt < x.back_s <= t for x in self.live.losses) \
                    and mr.index not in self.live.lost:  # back before it was declared lost: it goes on from its cell
                replan_robot(mr, t, "back")
        lost, back = self.live.update(t)
        for i in lost:
            self._lose(i, t, robots, owner0)
        for i in back:
            self._rejoin(i, t, robots, owner0)

    def _shared(self, robots: Sequence[MissionRobot]) -> np.ndarray:
        """The team's `dyn_ok` (N, R, C), made (all True) and shared when the mission had none."""
        dyn = robots[0].dyn_ok
        if dyn is None:
            dyn = np.ones((len(robots), *robots[0].covered.shape), dtype=bool)
        else:
            dyn = dyn.copy()
        for mr in robots:
            mr.dyn_ok = dyn
        return dyn

    def _state(self, robots: Sequence[MissionRobot], i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(map, team owner view, visited, positions): the map and owners of the first live robot
        (of robot `i` when none is)."""
        ref = next((mr for mr in robots if mr.index not in self.live.lost), robots[i])
        visited = np.logical_or.reduce([mr.visited for mr in robots])
        return ref.endpoint.local, ref.owner, visited, np.array([mr.pos for mr in robots], dtype=np.int64)

    def _alive(self, n: int) -> np.ndarray:
        return np.array([i not in self.live.lost for i in range(n)], dtype=bool)

    def _lose(self, i: int, t: float, robots: Sequence[MissionRobot], owner0: np.ndarray) -> None:
        dyn = self._shared(robots)
        self._saved[i] = dyn[i].copy()
        classes, owner, visited, positions = self._state(robots, i)
        owner = owner.copy()
        owner[np.flatnonzero(robots[i].owner == i)] = i  # what the lost robot still held, as it saw it
        h = hand_over(classes, robots[0].lut, owner, visited, i, positions, self._alive(len(robots)), dyn)
        dyn[i] = False
        down = {k for k in range(len(robots)) if self.live.silent(k, t) or k in self.live.lost}
        replanned = apply_handover(robots, h, owner0, t, "lost", down)
        self.events.append(_Event(t, i, "lost", int(h.moved.size), replanned, h.uncovered))

    def _rejoin(self, i: int, t: float, robots: Sequence[MissionRobot], owner0: np.ndarray) -> None:
        mr = robots[i]
        if i in self._saved:
            mr.dyn_ok[i] = self._saved.pop(i)  # type: ignore[index]
        classes, owner, visited, positions = self._state(robots, i)
        alive = self._alive(len(robots))
        h = rejoin(classes, mr.lut, owner, visited, i, positions, alive, mr.dyn_ok)
        down = {k for k in range(len(robots)) if self.live.silent(k, t) or k in self.live.lost}
        replanned = apply_handover(robots, h, owner0, t, "back", down)
        if i not in replanned:  # it rejoins from its cell with what it holds
            replan_robot(mr, t, "back")
            replanned.append(i)
        self.events.append(_Event(t, i, "back", int(h.moved.size), replanned, h.uncovered))

    def still_uncovered(self, robots: Sequence[MissionRobot]) -> np.ndarray:
        """(K, 2) handed-over cells no robot could take that nobody covered by the end (while their robot is still lost)."""
        covered = np.logical_or.reduce([mr.covered | mr.visited for mr in robots])
        cells = [c for e in self.events if e.kind == "lost" and e.robot in self.live.lost for c in e.uncovered.tolist()
                 if not covered[c[0], c[1]]]
        return np.array(sorted(set(map(tuple, cells))), dtype=np.int64).reshape(-1, 2)

    def figures(self, robots: Sequence[MissionRobot], names: Sequence[str], final_map: np.ndarray) -> dict:
        """JSON-ready: the liveliness settings, each declaration, and the cells no survivor could take with their classes."""
        left = self.still_uncovered(robots)
        classes = final_map[left[:, 0], left[:, 1]] if left.size else np.zeros(0, dtype=np.int64)
        return {"heartbeat_s": self.live.heartbeat_s, "timeout_s": self.live.timeout_s,
                "losses": [{"robot": names[x.robot], "t_s": x.t_s, "back_s": x.back_s} for x in self.live.losses],
                "declared": [{"t_s": e.t, "robot": names[e.robot], "kind": e.kind, "cells_handed_over": e.cells,
                              "replanned": [names[k] for k in e.replanned], "cells_no_robot_can_take": int(len(e.uncovered))}
                             for e in self.events],
                "lost_at_end": sorted(names[i] for i in self.live.lost),
                "uncovered_cells": left.tolist(), "uncovered_classes": {int(c): int((classes == c).sum()) for c in np.unique(classes)}}

    def amend_ending(self, end: dict, robots: Sequence[MissionRobot], names: Sequence[str]) -> dict:
        """The mission's ending (`semcov.mission.outcome.mission_ending`) with the dropout's reasons:
        cells no survivor could take that stayed uncovered make a complete mission incomplete."""
        left = self.still_uncovered(robots)
        lost = sorted(names[i] for i in self.live.lost)
        if lost:
            end = {**end, "lost": lost}
        if left.size:
            end = {**end, "reasons": [*end["reasons"], f"{len(left)} cells of {', '.join(lost)} (lost) no surviving robot "
                                      "can take: left uncovered"], "dropout_uncovered_cells": int(len(left))}
            if end["status"] == "complete":
                end["status"] = "incomplete"
        return end
