"""Scouting ahead: robots that can look at a cell before the ground robots reach it (UAVs) read
the cells the entry rule would stop a ground robot on, in time.

Requests are cells that the entry rule (`semcov.mission.safety`) would not let a ground robot enter:

- ahead: a cell among the next `horizon` steps of a ground robot's route that even the robot's
  own agreeing look would not clear (the map was unsure of it: `TeamBelief.one_look_enough`), with
  its deadline (the time the robot will step onto it at its speed);
- waiting: a cell a ground robot holds on and cannot route around (it waits for the reading).

Before each of its moves a scout without an errand takes the request it can serve best: a waiting
one first (nearest), else the ahead request whose viewpoint (a cell within sensor range of it
that the scout may enter and has not yet read it from) it reaches soonest before the deadline. It
flies there, its reading joins the team's belief, and it goes back to its own coverage (a regional
replan). A waiting request no scout can serve is dropped and its robot gives the cell up.

Each served request is logged (`Scouted`): lead time (the deadline minus the time of the reading,
for ahead requests) and the waiting it ended (for waiting requests).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semcov.core.gridsearch import bfs_distance


@dataclass(frozen=True)
class Request:
    """A cell (flat) a ground robot (`robot`) needs read: posted at `t` (s); `deadline` (s) when the
    robot will step onto it (None: the robot is waiting for it)."""

    cell: int
    robot: int
    t: float
    deadline: float | None


@dataclass(frozen=True)
class Scouted:
    """One request served: the scout, the request, the time (s) of the reading, and the lead
    time (deadline - reading, s; None for a waiting request) or the waiting it ended (s)."""

    scout: int
    request: Request
    t_read: float
    lead_s: float | None
    waited_s: float | None


@dataclass
class ScoutBoard:
    """The team's scouting requests and the errands that serve them (module docstring).

    Args:
        horizon: steps of a ground robot's route that ahead requests look at.
        move_s: seconds per move (one cell).
    """

    horizon: int
    move_s: float
    waiting: dict[int, Request] = field(default_factory=dict)
    ahead: dict[int, Request] = field(default_factory=dict)
    errands: dict[int, Request] = field(default_factory=dict)  # scout index -> the request it flies to
    viewpoints: dict[int, int] = field(default_factory=dict)  # scout index -> the flat cell it reads it from
    served: list[Scouted] = field(default_factory=list)
    dropped: int = 0

    def post_ahead(self, ground: list, t: float) -> None:
        """Ahead requests from the ground robots' routes (those with a belief, `MissionRobot`)."""
        self.ahead = {}
        for mr in ground:
            if mr.belief is None or mr.route.size == 0:
                continue
            cells = mr.route[: self.horizon, 0] * mr.covered.shape[1] + mr.route[: self.horizon, 1]
            mapped = mr.endpoint.local.reshape(-1)[cells]
            ok = (mr.belief.may_enter(mr.index, cells, mapped) | mr.belief.one_look_enough(mr.index, cells, mapped)
                  | mr.visited.reshape(-1)[cells])
            for k in np.flatnonzero(~ok).tolist():
                c = int(cells[k])
                if c not in self.ahead:
                    self.ahead[c] = Request(c, mr.index, t, t + (k + 1) * self.move_s)

    def post_waiting(self, cell: int, robot: int, t: float) -> None:
        """Robot `robot` waits for `cell` to be read."""
        self.waiting.setdefault(cell, Request(cell, robot, t, None))

    def resolve(self, cell: int, scout: int, t: float) -> None:
        """`cell` was read by `scout` on an errand at `t`: log and clear its requests."""
        req = self.errands.get(scout)
        if req is None or req.cell != cell:
            return
        self.drop(scout)
        self.waiting.pop(cell, None)
        self.ahead.pop(cell, None)
        lead = None if req.deadline is None else req.deadline - t
        waited = t - req.t if req.deadline is None else None
        self.served.append(Scouted(scout, req, t, lead, waited))

    def drop(self, scout: int) -> None:
        """`scout` ends its errand (served, or it cannot go on); an unserved request stays posted."""
        self.errands.pop(scout, None)
        self.viewpoints.pop(scout, None)

    def errand(self, scout, t: float) -> np.ndarray | None:
        """A route (L, 2) for `scout` (a `MissionRobot`) to the viewpoint of its errand (kept across
        the scout's own replans), else to that of the request it serves best, or None (its route
        already leads there, or there is nothing it can serve)."""
        if scout.belief is None:
            return None
        shape = scout.covered.shape
        ok = np.ascontiguousarray(scout.allowed().copy())
        ok[scout.pos] = True
        here = scout.pos[0] * shape[1] + scout.pos[1]
        if scout.index in self.viewpoints:
            v = self.viewpoints[scout.index]
            if v == here:
                return np.zeros((0, 2), dtype=np.int64)  # there: the next reading serves it
            if scout.route.size and int(scout.route[-1, 0]) * shape[1] + int(scout.route[-1, 1]) == v:
                return None
            path = scout._path_to(ok, (v // shape[1], v % shape[1]))
            if path.size == 0:
                self.drop(scout.index)
                return None
            return path
        taken = {r.cell for r in self.errands.values()}
        dist = bfs_distance(ok, *scout.pos).reshape(-1)
        best = None
        for req in sorted(self.waiting.values(), key=lambda r: r.t) + sorted(self.ahead.values(), key=lambda r: r.deadline or 0.0):
            if req.cell in taken:
                continue
            views = [v for v in scout.reader.window((req.cell // shape[1], req.cell % shape[1])).tolist()
                     if dist[v] >= 0 and not scout.belief.read_from(scout.index, v, req.cell)]
            if not views:
                if req.deadline is None:
                    self.waiting.pop(req.cell, None)
                    self.dropped += 1
                continue
            v = min(views, key=lambda u: dist[u])
            arrive = t + dist[v] * self.move_s
            if req.deadline is not None and arrive >= req.deadline:
                continue
            key = (0 if req.deadline is None else 1, dist[v])
            if best is None or key < best[0]:
                best = (key, req, v)
            if req.deadline is None:
                break  # waiting requests first, oldest first
        if best is None:
            return None
        _, req, v = best
        self.errands[scout.index] = req
        self.viewpoints[scout.index] = v
        if dist[v] == 0:
            return np.zeros((0, 2), dtype=np.int64)
        return scout._path_to(ok, (v // shape[1], v % shape[1]))

    def failed(self, cell: int) -> bool:
        """Whether the waiting request for `cell` was dropped (no scout could serve it)."""
        return cell not in self.waiting and cell not in {r.cell for r in self.errands.values()}
