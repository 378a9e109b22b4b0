"""Local replanning of one robot after its map changed.

Two repairs, cheapest first:
- splice: keep the remaining route and reroute only around the cells that became inadmissible,
  one capability-constrained A* per blocked run (the rest of the plan is untouched);
- regional: re-order the robot's own remaining targets from its current cell with the greedy
  coverage walk (used when targets were gained or a splice cannot reconnect).
Neither touches the other robots.

Dynamic feasibility: `dynamics_path_check(session)` turns the run's motion-grounding session
(`dynamics.feasibility.GroundingSession`: one scene, cache and set of grounders for the whole run)
into the check every replanned path passes.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from semcov.planning.proposed.coverage import coverage_path
from semcov.core.gridsearch import astar_path


class PathCheck(Protocol):
    """The check every replanned path passes: `check(index, robot, cells, classes)` returns the
    (K, 2) cells of the path `cells` ((L, 2) [row, col], the robot's cell first) refused for robot
    `index` (a `semcov.core.team.Robot`) on its map `classes` (R, C)."""

    def __call__(self, index: int, robot: Any, cells: np.ndarray, classes: np.ndarray) -> np.ndarray:
        """The refused (K, 2) cells."""
        ...


def splice_route(allowed: np.ndarray, pos: tuple[int, int], route: np.ndarray) -> np.ndarray | None:
    """Remove inadmissible cells from `route` (the (L, 2) cells still to visit after `pos`) and
    reconnect the pieces with A* through `allowed` (a piece that starts on the cell before it loses
    that repeated cell, so the route never waits in place); None if a piece cannot be reached."""
    if route.size == 0:
        return route
    ok = allowed[route[:, 0], route[:, 1]]
    if ok.all():
        return route
    n_cols = allowed.shape[1]
    pieces = []
    prev = np.asarray(pos)
    i = 0
    n = len(route)
    while i < n:
        if ok[i]:
            j = i
            while j < n and ok[j]:
                j += 1
            first = route[i]
            gap = abs(int(first[0]) - int(prev[0])) + abs(int(first[1]) - int(prev[1]))
            if gap == 0:  # the piece starts where the robot already is: no move, no repeated cell
                i += 1
                if i == j:
                    continue
            elif gap != 1:
                link = astar_path(allowed, int(prev[0]), int(prev[1]), int(first[0]), int(first[1]))
                if link.size == 0:
                    return None
                pieces.append(np.stack([link[1:-1] // n_cols, link[1:-1] % n_cols], axis=1))
            pieces.append(route[i:j])
            prev = route[j - 1]
            i = j
        else:
            i += 1
    return np.concatenate(pieces) if pieces else np.zeros((0, 2), dtype=np.int64)


def regional_route(allowed: np.ndarray, targets: np.ndarray, pos: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Greedy coverage walk over `targets` from `pos`: (route after pos (L, 2), unreachable (K, 2))."""
    allowed = allowed.copy()
    allowed[pos] = True  # the robot may leave the cell it stands on even if it just became blocked
    path, missed = coverage_path(allowed, targets & allowed, pos)
    return path[1:], missed


def dynamics_path_check(session) -> tuple[PathCheck, str]:
    """The motion-grounding check applied to every replanned path, and a note saying which.

    `check(index, robot, cells, classes)` returns the (K, 2) path cells refused for robot `index`:
    a cell whose stand/hover verdict, or whose entering 4-neighbour step verdict (from a cell not
    itself refused), is not accepted (undecided counts as refused unless the world opts into
    optimism), judged on the geometry of the robot's map `classes`: where it differs from the
    perceived grid (corrections), on the scene patched for those cells
    (`GroundingSession.grounders_on`). Verdicts are memoised per scene and robot.
    `check.cell_ok()` gives the (N, R, C) cells grounding lets each robot reach on the perceived
    grid (cells its class set does not admit are left to the capability check), shared by the
    team so ownership and routing avoid the others from the start.
    """
    return GroundingCheck(session), "the run's grounding session (cell and step verdicts, on scenes patched for corrections)"


class GroundingCheck:
    """The `PathCheck` of a motion-grounding session (`dynamics_path_check`), with `cell_ok`."""

    def __init__(self, session) -> None:
        self.session = session
        self._memos: dict[int, list[dict]] = {}

    def _usable(self, v) -> bool:
        return v.ok or (v.undecided and self.session.optimistic)

    def cell_ok(self) -> np.ndarray:
        """(N, R, C) bool: cells grounding admits each robot on the perceived grid (True where its
        class set does not admit the cell: that is the capability check's)."""
        return self.session.admitted() | ~self.session.base

    def __call__(self, index: int, robot: Any, cells: np.ndarray, classes: np.ndarray) -> np.ndarray:
        """The (K, 2) cells of the path `cells` refused for robot `index` on its map `classes`."""
        grounders = self.session.grounders_on(np.asarray(classes))
        g = grounders[index]
        if g is None:
            return np.zeros((0, 2), dtype=np.int64)
        seen = self._memos.setdefault(id(grounders), [dict() for _ in grounders])[index]
        bad = []
        steps = [tuple(map(int, c)) for c in cells]
        refused = False
        for k, b in enumerate(steps):
            # a step out of a refused cell is moot (the route will avoid that cell), unless the robot stands there
            after_refused = refused and k > 1
            if b not in seen:
                seen[b] = not self._usable(g.cell(b))
            refused = seen[b]
            if k and not refused and not after_refused:
                key = (steps[k - 1], b)
                if key not in seen:
                    seen[key] = not self._usable(g.edge(*key))
                refused = seen[key]
            if refused:
                bad.append(b)
        return np.array(bad, dtype=np.int64).reshape(-1, 2)
