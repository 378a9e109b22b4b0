"""One robot of a closed-loop mission: its route, what it has covered, its sharing endpoint, and
the rules that decide when it replans.

Ownership after a correction is a function of the map and of where the robots stand: a cell stays
with its planned owner while the owner can still reach it from its current cell through cells its
capability set admits; otherwise it goes to the robot with the shortest such geodesic distance from
its current cell (ties: team order), or to nobody.

With a `TeamBelief` (`semcov.mission.safety`) a robot steps onto a cell it has not stood on before
only when the belief that the cell admits it passes the entry threshold (a cell it has stood on,
and its map still admits, it may go back over). Otherwise it holds: the cell is deferred (routed
around, kept as a target), the robot takes its next target, and once nothing else is left it goes
to a cell from which it has not yet read the deferred one (a new viewpoint); a deferred cell that
no new viewpoint can settle waits for a scout (a UAV, `semcov.mission.scouting`) to read it; with
none to come, a cell whose admission probability passes the threshold (held only because a
surprising reading lacked its confirming viewpoints) is entered on the probability alone, and the
rest is given up and reported. Each hold is logged (`Hold`). A robot whose
map says that it stands on a cell it may not occupy takes the shortest way out over cells it may
enter, or holds and reports itself stranded when there is none.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import ClassVar, Sequence

import numpy as np
from scipy.ndimage import label

from semcov.core.gridsearch import astar_path, bfs_distance
from semcov.mission.replan import PathCheck, regional_route, splice_route
from semcov.mission.safety import TeamBelief
from semcov.mission.scouting import ScoutBoard
from semcov.mission.sensing import CellReader, SensorModel
from semcov.sharing.sync import RobotEndpoint
from semcov.core.team import Robot


def ownership(local: np.ndarray, owner0: np.ndarray, lut: np.ndarray, origins: np.ndarray, dyn_ok: np.ndarray | None = None) -> np.ndarray:
    """(R*C,) owner per cell on the map `local` (R, C) under the ownership rule (module docstring).

    Args:
        local: (R, C) current classes; owner0: (R*C,) planned owner (-1 none); lut: capability_lut;
        origins: (N, 2) cells (row, col) each robot's search starts from: where it stands now (its
            start cell before the mission moves it).
        dyn_ok: optional (N, R, C) bool, False where motion grounding refused a cell for a robot.
    """
    n = lut.shape[0]
    dist = np.empty((n, local.size), dtype=np.int64)
    for i in range(n):
        allowed = lut[i][local + 1]
        if dyn_ok is not None:
            allowed = allowed & dyn_ok[i]
        allowed = np.ascontiguousarray(allowed)
        allowed[tuple(origins[i])] = True
        dist[i] = bfs_distance(allowed, int(origins[i, 0]), int(origins[i, 1])).reshape(-1)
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
    """One local replan: time (s), robot, kind ("splice", "regional", "dynamics" when a changed cell
    still admitted by class failed the dynamics check, or "safety" for the entry rule's routes: its
    trigger "hold", "confirmed", "viewpoint", "way out", "scout request" or "scouted"), duration
    (s), route length, trigger, and the route: [row, col] cells from the robot's cell at replan
    time, then the cells still to visit. Every change of a robot's route is one."""

    t: float
    robot: int
    kind: str
    seconds: float
    route_len: int
    trigger: str
    route: list = field(default_factory=list)


@dataclass
class Hold:
    """One time a robot did not step onto the next cell of its route: time (s), robot, the cell
    (row, col), its admission probability then, and what the robot did: "detour" (took its next
    target), "viewpoint" (went to read a deferred cell from a new cell), "wait" (for a scout to read
    it), "accept" (no viewpoint and no scout: cells whose probability passes the threshold are
    entered on it alone), "give up" (no viewpoint left: the deferred cells it owned are reported unconfirmed),
    "escape" (left a cell it may not occupy) or "stranded" (on such a cell with no way out)."""

    t: float
    robot: int
    cell: tuple[int, int]
    admission: float
    decision: str


@dataclass
class MissionRobot:
    """Execution state of robot `index`."""

    RETRIES: ClassVar[int] = 3  # holds one move slot may take before the robot stays put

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
    path_check: PathCheck | None = None
    dynamics_rejections: int = 0
    dyn_ok: np.ndarray | None = None  # (N, R, C) cells motion grounding did not refuse, shared by the team
    sensor: SensorModel = SensorModel()
    belief: TeamBelief | None = None  # the entry rule's belief (None: the robot enters what its map admits)
    board: ScoutBoard | None = None  # the team's scouting requests (None: no scouting)

    def __post_init__(self) -> None:
        self.dyn_refused: set = set()  # cells a replanned route's step check refused (this robot only)
        self._seen = self.endpoint.local.reshape(-1).astype(np.int64).copy()  # classes the ownership was computed on
        self.reader = CellReader(self.sensor, self.index, self.covered.shape, self.lut.shape[1] - 1)
        self.holds: list[Hold] = []
        self.deferred: set[int] = set()  # flat cells the entry rule keeps it out of for now
        # deferred cells no new viewpoint could settle (shared with the team's belief: ownership
        # hands the cells behind them to robots that can reach them)
        self.unconfirmed: set[int] = self.belief.gave_up[self.index] if self.belief is not None else set()
        self.stranded = False
        self.entered = 0  # steps taken (cells entered)
        self.waited_moves = 0  # move slots it had work but did not move (held or waited)
        self.is_scout = self.robot.platform == "uav"
        self.waiting_for: set[int] = set()  # deferred cells it waits for a scout to read
        self.asked: set[int] = set()  # deferred cells it has asked a scout to read (once each)
        self.checked: set[int] = set()  # suspects (see `suspects`) it found no new viewpoint for
        self.accepted: set[int] = set()  # cells it may enter on their probability alone (`_accept_probable`)

    def observe(self, truth_classes: np.ndarray, t: float, owner0: np.ndarray, origins: np.ndarray):
        """Read the cells around the robot (`self.sensor`, `semcov.mission.sensing`), add the
        readings to the team's belief (deferred cells that now pass the entry rule are routed
        again); on confirmed contradictions of its map record the correction, replan if affected
        and return (delta bytes, cells, classes), else None. `origins`: (N, 2) the team's cells."""
        cells, read = self.reader.read(truth_classes, self.pos)
        if self.belief is not None:
            self.belief.add(self.index, self._flat(self.pos), cells, read)
            cleared = [c for c in self.deferred.intersection(cells.tolist()) if self.may_enter(c)]
            if cleared:
                self.deferred.difference_update(cleared)
                self.unconfirmed.difference_update(cleared)
                self._reroute(t, "confirmed", cleared)
        cells, cls = self.reader.confirmed(cells, read, self.pos, self.endpoint.local)
        if cells.size == 0:
            return None
        cls = cls.astype(truth_classes.dtype)
        msg = self.endpoint.correct(cells, cls, t)
        self.integrate(cells, owner0, origins, t, "observation")
        return msg, cells, cls

    def step(self, truth_classes: np.ndarray, t: float = 0.0) -> bool:
        """Move one cell along the route (if any); returns whether it moved. Entering a cell the
        truth does not admit counts as a violation; coverage counts only admitted cells. With a
        belief, a next cell that fails the entry rule is not entered (`hold`); with an empty
        route the robot leaves a cell its map forbids, or goes to read a deferred cell anew."""
        if self.board is not None and self.is_scout:
            errand = self.board.errand(self, t)
            if errand is not None and errand.size:
                self._set_route(errand, t, "scout request")
            elif errand is not None:
                self.route = errand  # at the viewpoint: the next reading serves the request
        if self.route.size == 0 and not self._idle(t):
            return False
        nxt = (int(self.route[0, 0]), int(self.route[0, 1]))
        for _ in range(self.RETRIES):
            if self.belief is None or self.visited[nxt] or self.may_enter(self._flat(nxt)):
                break
            self.hold(nxt, t)  # a detour (or a new viewpoint) starts in the same move slot
            if self.route.size == 0:
                return False
            nxt = (int(self.route[0, 0]), int(self.route[0, 1]))
        else:
            return False
        self.route = self.route[1:]
        self.entered += 1
        ok = bool(self.lut[self.index, truth_classes[nxt] + 1])
        self.violations += 0 if ok else 1
        self.pos = nxt
        self.visited[nxt] = True
        self.covered[nxt] |= ok
        return True

    def hold(self, cell: tuple[int, int], t: float) -> None:
        """Do not step onto `cell`: defer it and take the next target (or a new viewpoint); logged."""
        flat = self._flat(cell)
        p = 0.0
        if self.belief is not None:
            p = float(self.belief.admission(self.index, np.array([flat]), self.endpoint.local.reshape(-1)[[flat]])[0])
        self.deferred.add(flat)
        if self.board is not None:
            self.board.drop(self.index)  # a scout that holds drops its errand (the request stays)
        self._reroute(t, "hold", held=flat)
        decision = "detour"
        if self.route.size == 0:
            decision = "viewpoint" if self._to_viewpoint(t) else self._wait_or_give_up(flat, t)
        if decision == "give up" and self._accept_probable(t):
            decision = "accept"
        self.holds.append(Hold(t, self.index, cell, p, decision))

    def _accept_probable(self, t: float) -> bool:
        """Last resort before giving cells up: deferred cells whose admission probability reaches
        the entry threshold, held only because a surprising reading lacked its confirming
        viewpoints, are accepted on the probability alone (the risk per entry stays below
        1 - threshold); True when that gave the robot a route."""
        assert self.belief is not None
        cells = np.array(sorted(self.deferred), dtype=np.int64)
        if cells.size == 0:
            return False
        p = self.belief.admission(self.index, cells, self.endpoint.local.reshape(-1)[cells])
        accept = set(cells[p >= self.belief.rule.entry_threshold].tolist())
        if not accept:
            return False
        self.accepted |= accept
        self.deferred -= accept
        self.unconfirmed -= accept
        self._reroute(t, "accept")
        return self.route.size > 0

    def _wait_or_give_up(self, flat: int, t: float) -> str:
        """With no detour and no viewpoint of its own: wait for a scout to read `flat` and the other
        deferred cells without a viewpoint (each asked for once), or give them up."""
        self.unconfirmed.add(flat)
        if self.board is None or self.is_scout:
            return "give up"
        ask = (self.unconfirmed & self.deferred) - self.asked
        for c in sorted(ask):
            self.board.post_waiting(c, self.index, t)
        self.asked |= ask
        self.waiting_for |= ask
        return "wait" if self.waiting() else "give up"

    def has_work(self) -> bool:
        """Whether the robot still has something to do: a route, a scout's reading to wait for, a
        deferred cell to read anew, or a cell its map forbids to leave."""
        if self.route.size or self.waiting():
            return True
        if self.belief is not None and (self.deferred - self.unconfirmed or self.suspects()):
            return True
        return not self.allowed()[self.pos] and not self.stranded

    def suspects(self) -> set[int]:
        """Flat cells its map forbids it that its own latest reading says it may enter, not yet
        confirmed by enough viewpoints to correct the map (a way the map may have closed wrongly),
        less those it found no new viewpoint for; empty with one confirmation (readings correct
        the map at once)."""
        k = self.reader.model.confirmations
        if k == 1:
            return set()
        last, agree = self.reader._last, self.reader._agree
        cand = (last >= 0) & (agree < k) & self.lut[self.index][np.maximum(last, -1) + 1] & ~self.allowed().reshape(-1)
        return set(np.flatnonzero(cand).tolist()) - self.checked - self.deferred

    def waiting(self) -> bool:
        """Whether the robot waits for a scout's reading that a scout may still bring."""
        if self.board is not None:
            failed = {c for c in self.waiting_for if self.board.failed(c)}
            self.unconfirmed |= failed & self.deferred
            self.waiting_for -= failed
        self.waiting_for &= self.deferred
        return bool(self.waiting_for)

    def _idle(self, t: float) -> bool:
        """With nothing left on the route: leave a cell the map forbids, else go to read a deferred
        target from a new viewpoint; True when that gave the robot a route."""
        allowed = self.allowed()
        if not allowed[self.pos] and not self.stranded:
            out = self._way_out(allowed, t)
            self.holds.append(Hold(t, self.index, self.pos, 0.0, "escape" if out else "stranded"))
            self.stranded = not out
            return out
        if self.belief is None or self.waiting():
            return False
        if self._to_viewpoint(t):
            self.holds.append(Hold(t, self.index, self.pos, 0.0, "viewpoint"))
            return True
        if self.board is not None and (self.unconfirmed & self.deferred) - self.asked:
            if self._wait_or_give_up(next(iter(self.unconfirmed & self.deferred - self.asked)), t) == "wait":
                self.holds.append(Hold(t, self.index, self.pos, 0.0, "wait"))
                return False
        if self._accept_probable(t):
            self.holds.append(Hold(t, self.index, self.pos, 0.0, "accept"))
            return True
        return False

    def _way_out(self, allowed: np.ndarray, t: float) -> bool:
        """Route to the nearest `allowed` cell over allowed cells, preferring the connected piece of
        allowed cells that holds most of its targets (else the largest piece), so that it does not
        escape into a pocket; False if there is no way out."""
        ok = np.ascontiguousarray(allowed.copy())
        ok[self.pos] = True
        dist = bfs_distance(ok, *self.pos)
        dist[self.pos] = -1
        if (dist < 0).all():
            return False
        pieces, n = label(allowed)  # 4-connected pieces of the cells it may enter
        targets = self.targets() & allowed
        weight = np.bincount(pieces[targets], minlength=n + 1) * (allowed.size + 1) + np.bincount(pieces.reshape(-1), minlength=n + 1)
        weight[0] = -1
        near = np.unique(pieces[dist > 0])
        best = near[np.argmax(weight[near])]
        goal = np.unravel_index(int(np.argmin(np.where((dist > 0) & (pieces == best), dist, np.iinfo(np.int64).max))), dist.shape)
        self._set_route(self._path_to(ok, (int(goal[0]), int(goal[1]))), t, "way out")
        return self.route.size > 0

    def _to_viewpoint(self, t: float) -> bool:
        """Route to the nearest reachable cell from which this robot has not yet read one of its
        deferred cells or suspects (`suspects`); deferred cells without one are marked
        `unconfirmed` (waiting for a scout or given up), suspects without one `checked`."""
        assert self.belief is not None
        shape = self.covered.shape
        deferred = [c for c in sorted(self.deferred) if c not in self.unconfirmed]
        pending = deferred + sorted(self.suspects())
        if not pending:
            return False
        allowed = self.allowed()
        ok = np.ascontiguousarray(allowed.copy())
        ok[self.pos] = True
        dist = bfs_distance(ok, *self.pos).reshape(-1)
        best, best_d = -1, np.iinfo(np.int64).max
        for c in pending:
            found = False
            for v in self.reader.window((c // shape[1], c % shape[1])).tolist():
                if v == c or dist[v] <= 0 or self.belief.read_from(self.index, v, c):
                    continue
                if not self.may_enter(v) and not self.visited.reshape(-1)[v]:
                    continue
                found = True
                if dist[v] < best_d:
                    best, best_d = v, int(dist[v])
            if not found:
                (self.unconfirmed if c in self.deferred else self.checked).add(c)
        if best < 0:
            return False
        self._set_route(self._path_to(ok, (best // shape[1], best % shape[1])), t, "viewpoint")
        return self.route.size > 0

    def _set_route(self, route: np.ndarray, t: float, trigger: str, seconds: float = 0.0) -> None:
        """Take `route` and log it as a "safety" replan (its `trigger` says why; `seconds` it took)."""
        self.route = route
        self.replans.append(Replan(t, self.index, "safety", seconds, len(route), trigger,
                                   route=[[int(v) for v in self.pos]] + route.tolist()))

    def _path_to(self, ok: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
        """(L, 2) cells after the robot's cell to `goal` through `ok` (A*)."""
        n_cols = ok.shape[1]
        link = astar_path(np.ascontiguousarray(ok), self.pos[0], self.pos[1], goal[0], goal[1])
        return np.stack([link[1:] // n_cols, link[1:] % n_cols], axis=1).astype(np.int64)

    def _reroute(self, t: float, trigger: str, cleared: Sequence[int] = (), held: int | None = None) -> None:
        """Re-route the robot's remaining targets around its deferred cells (a "safety" replan):
        the shorter of the greedy re-ordering of every target and a repair of the current route
        (after a hold, the route spliced around the deferred cell; after deferred cells were
        `cleared` (flat), the route with each inserted where it adds the fewest steps). After a
        hold on the flat cell `held`, the route then passes a cell from which the robot has not yet
        read it (`_with_viewpoint`), so that its second look comes while it is near."""
        t0 = time.perf_counter()
        allowed = self.allowed()
        route, missed = regional_route(allowed, self.targets(), self.pos)
        self._note_missed(missed)
        repaired = None
        if self.route.size and trigger == "hold":
            repaired = splice_route(allowed, self.pos, self.route)
        elif self.route.size and cleared:
            repaired = self._insert(allowed, self.route, cleared)
        if repaired is not None and len(repaired) <= len(route):
            route = repaired
        if held is not None and route.size:
            route = self._with_viewpoint(allowed, route, held)
        self._set_route(self.grounded(route, allowed), t, trigger, time.perf_counter() - t0)

    def _with_viewpoint(self, allowed: np.ndarray, route: np.ndarray, cell: int) -> np.ndarray:
        """`route` if it passes a cell from which this robot has not yet read the flat `cell` (and
        may stand on), else the route with the one such cell inserted that adds the fewest steps
        (`_insert`); `route` unchanged when there is none. A cell read as unknown needs none (its
        reading is the same from everywhere)."""
        assert self.belief is not None
        if self.belief.read_unknown(cell):
            return route
        n_cols = allowed.shape[1]
        fresh = [v for v in self.reader.window((cell // n_cols, cell % n_cols)).tolist()
                 if v != cell and v != self._flat(self.pos) and allowed.reshape(-1)[v]
                 and not self.belief.read_from(self.index, v, cell)]
        on_route = set((route[:, 0] * n_cols + route[:, 1]).tolist())
        if not fresh or on_route.intersection(fresh):
            return route
        best = route
        for v in fresh:
            cand = self._insert(allowed, route, [v])
            if cand is not None and (best is route or len(cand) < len(best)):
                best = cand
        return best

    def _insert(self, allowed: np.ndarray, route: np.ndarray, cells: Sequence[int]) -> np.ndarray | None:
        """`route` ((L, 2) cells after the robot's) with each flat cell of `cells` inserted, one
        after the other, between the two consecutive cells (the robot's own cell first) where the
        way there and back through `allowed` adds the fewest steps; None if one cannot be reached."""
        n_cols = allowed.shape[1]
        ok = np.ascontiguousarray(allowed.copy())
        ok[self.pos] = True
        for c in cells:
            cell = (c // n_cols, c % n_cols)
            if route.size and any(int(r) * n_cols + int(q) == c for r, q in route.tolist()):
                continue  # already on the route
            dist = bfs_distance(ok, *cell)
            stops = np.vstack([np.asarray(self.pos, dtype=np.int64)[None], route])
            d = dist[stops[:, 0], stops[:, 1]]
            if (d < 0).all():
                return None
            # insert after stop j: go from stop j to the cell, then back to stop j + 1 (or end there)
            there, back = np.where(d < 0, np.iinfo(np.int32).max, d), np.append(np.where(d[1:] < 0, np.iinfo(np.int32).max, d[1:]), 0)
            j = int(np.argmin(there + back))
            go = astar_path(ok, int(stops[j, 0]), int(stops[j, 1]), *cell)
            if go.size == 0:
                return None
            way = [np.stack([go[1:] // n_cols, go[1:] % n_cols], axis=1)]
            if j + 1 < len(stops):
                ret = astar_path(ok, *cell, int(stops[j + 1, 0]), int(stops[j + 1, 1]))
                if ret.size == 0:
                    return None
                way.append(np.stack([ret[1:-1] // n_cols, ret[1:-1] % n_cols], axis=1))
            route = np.concatenate([route[:j], *way, route[j:]]).astype(np.int64)
        return route

    def _note_missed(self, missed: np.ndarray) -> None:
        """Record targets a route could not reach, except deferred ones (they are retried)."""
        n_cols = self.covered.shape[1]
        self.unreachable.update(tuple(m) for m in missed.tolist() if m[0] * n_cols + m[1] not in self.deferred)

    def _may_own(self) -> np.ndarray | None:
        """(N, R, C) cells each robot may own (motion grounding and the entry rule's give-ups), or None."""
        return self.dyn_ok if self.belief is None else self.belief.reachable_mask(self.dyn_ok, self.covered.shape)

    def reassign(self, owner0: np.ndarray, origins: np.ndarray, t: float) -> None:
        """Recompute ownership after a robot of the team gave cells up; replan if this robot
        gained targets or lost some on its route."""
        origins = np.array(origins, dtype=np.int64)
        origins[self.index] = self.pos
        before = self.owner
        self.owner = ownership(self.endpoint.local, owner0, self.lut, origins, self._may_own())
        mine, was = self.owner == self.index, before == self.index
        if np.any((mine != was) & ~self.visited.reshape(-1)):
            self._reroute(t, "handover")

    def may_enter(self, flat: int) -> bool:
        """Whether the entry rule lets this robot step onto the flat cell (True without a belief;
        an accepted cell needs its probability only)."""
        if self.belief is None:
            return True
        cells, mapped = np.array([flat]), self.endpoint.local.reshape(-1)[[flat]]
        if flat in self.accepted:
            return bool(self.belief.admission(self.index, cells, mapped)[0] >= self.belief.rule.entry_threshold)
        return bool(self.belief.may_enter(self.index, cells, mapped)[0])

    def _flat(self, cell: tuple[int, int]) -> int:
        return int(cell[0]) * self.covered.shape[1] + int(cell[1])

    def allowed(self) -> np.ndarray:
        """(R, C) cells this robot may occupy on its local map (deferred cells excepted)."""
        allowed = self.lut[self.index][self.endpoint.local + 1]
        allowed = allowed if self.dyn_ok is None else allowed & self.dyn_ok[self.index]
        if self.deferred:
            allowed = allowed.copy()
            allowed.reshape(-1)[list(self.deferred)] = False
        return allowed

    def targets(self) -> np.ndarray:
        """(R, C) cells it owns and has not yet visited."""
        shape = self.covered.shape
        return (self.owner.reshape(shape) == self.index) & ~self.visited

    def integrate(self, changed: np.ndarray, owner0: np.ndarray, origins: np.ndarray, t: float, trigger: str) -> Replan | None:
        """React to local-map changes at flat `changed` cells: update ownership (searched from
        `origins`, (N, 2) the team's cells, this robot's own cell in its row), replan if this
        robot's route or region is affected (else nothing)."""
        if changed.size == 0:
            return None
        gained = False
        if (self.lut[:, self._seen[changed] + 1] != self.lut[:, self.endpoint.local.reshape(-1)[changed] + 1]).any():
            before = self.owner
            origins = np.array(origins, dtype=np.int64)
            origins[self.index] = self.pos
            self.owner = ownership(self.endpoint.local, owner0, self.lut, origins, self._may_own())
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
        spliced = None if gained else splice_route(allowed, self.pos, self.route)
        if spliced is None:
            kind = "regional"
            spliced, missed = regional_route(allowed, self.targets(), self.pos)
            self._note_missed(missed)
        route = self.grounded(spliced, allowed)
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
            self._note_missed(missed)
        return route
