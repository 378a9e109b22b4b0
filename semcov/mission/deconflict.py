"""Time-deconfliction of executed timelines: no two ground robots in one cell at once, UAVs kept
apart horizontally.

Input: one track per robot, its cell (row, col) at every step k = 0, 1, ..., L of a common clock
(one step is one move period; the adapter that reads a run's timeline gives its length in
seconds), and whether the robot flies. A robot occupies during step k (the interval [k, k + 1))
both the cell it stands on at k and the cell it stands on at k + 1 (a robot on the way between two
cells is in both), and after its last step a ground robot stays on its last cell for good. Two robots of the
same layer conflict in step k when a cell one occupies lies within the layer's separation of a
cell the other occupies, in cells, Chebyshev: ground robots (`Separation.ground_cells`, default 0:
never in one cell) and UAVs (`Separation.air_cells`, default 1: never in one cell or in two
cells that touch, edge or corner). UAVs fly above the ground robots (their grounded altitudes), so a
UAV and a ground robot never conflict. A UAV whose timeline has ended leaves the coverage altitude
(it climbs to a transit layer to fly home and land, which this model leaves out), so its last cell
is not held after its end. Following a robot into the cell it is leaving in the same
step is a conflict too: a robot keeps one cell between itself and the one ahead.

Method: prioritised planning with a reservation table of cells over steps. Robots are placed one at
a time in a priority order; a placed robot reserves every cell its layer's separation puts around
what it occupies, at every step, and (a ground robot) the cell it ends on from then on. The next
robot keeps its own cell sequence (so it covers the same cells in the same order) and only waits,
except that a ground robot that has finished may back off along the way it came (its own cells,
latest first) to the first cell no robot placed before it needs later, instead of standing for
good on a cell another robot still has to enter (`retreats` counts those cells); and that when no timeline of a ground robot
ends on its track's last cells, it may stop before those of them another ground robot stands on
too (they are covered by that one; `trimmed` counts them). Its earliest
timeline is found by a safe-interval search (SIPP) over (index along the track, safe interval of
that cell), where a safe interval is a maximal run of steps in which the cell is not reserved.
The search is exact for one robot against the reservations (the earliest end among every
timeline that only waits and backs off). Orders tried: the longest track first, then the reverse, then seeded shuffles,
`orders` in all; kept is the order that places most robots, then trims fewest cells, then ends
the last robot earliest, then has the least total delay. A robot no order can place (it would have to pass through a cell where another
robot stands for good, or two robots start too close) keeps its own timing and the result says
`resolved` False and counts the conflicts left.

Example:
    >>> street = [(0, c) for c in range(4)]
    >>> r = deconflict([Track("a", street), Track("b", street[::-1])], Separation())
    >>> r.resolved  # a head-on meeting in a one-lane street cannot be solved by waiting alone
    False
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from semcov.core.errors import SemcovError

INF = 1 << 62  # the end of an interval that never ends (a cell free for good)

Cell = tuple[int, int]


@dataclass(frozen=True)
class Separation:
    """Least separation in cells (Chebyshev) between two robots of one layer: 0 keeps them out of
    one cell, 1 out of touching cells too."""

    ground_cells: int = 0
    air_cells: int = 1

    def __post_init__(self) -> None:
        for name in ("ground_cells", "air_cells"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 10:
                raise SemcovError(f"deconfliction.{name}: expected an integer 0..10 (cells), got {v!r}")


@dataclass(frozen=True)
class Track:
    """One robot's executed timeline: its name, its cell at every step (step 0 first), and whether it flies."""

    name: str
    cells: Sequence[Cell]
    air: bool = False


@dataclass(frozen=True)
class Deconfliction:
    """The deconflicted timelines (per robot, in track order).

    Attributes:
        cells: per robot its cell at every step (waits inserted), step 0 first.
        waits: per robot (index along its track, steps waited there before moving on).
        priority: the order robots were placed in (track indices).
        resolved: every robot placed: the result has no conflict.
        unplaced: robots no order could place (they keep their own timing).
        conflicts_before, conflicts_after: (robot pair, step) conflicts before and after.
        orders_tried: priority orders searched.
        retreats: per robot, cells it backed off along its own way after it finished.
        trimmed: per robot, cells left off the end of its track (another robot stands on them).
    """

    cells: list[list[Cell]]
    waits: list[list[tuple[int, int]]]
    priority: tuple[int, ...]
    resolved: bool
    unplaced: tuple[int, ...]
    conflicts_before: int
    conflicts_after: int
    orders_tried: int
    retreats: list[int] = field(default_factory=list)
    trimmed: list[int] = field(default_factory=list)

    def delays(self, tracks: Sequence[Track]) -> list[int]:
        """Per robot: steps its timeline ends later than its track did."""
        return [len(c) - len(t.cells) for c, t in zip(self.cells, tracks)]


@dataclass
class _Table:
    """Reservations of one layer: cell -> steps reserved, and cell -> the step from which it is reserved for good."""

    radius: int
    shape: tuple[int, int]
    steps: dict[Cell, set[int]] = field(default_factory=dict)
    park: dict[Cell, int] = field(default_factory=dict)

    def around(self, cell: Cell) -> list[Cell]:
        r0, c0 = cell
        rows, cols = self.shape
        k = self.radius
        return [(r, c) for r in range(max(0, r0 - k), min(rows, r0 + k + 1)) for c in range(max(0, c0 - k), min(cols, c0 + k + 1))]

    def reserve(self, cells: Sequence[Cell], holds_end: bool = True) -> None:
        """Reserve a placed robot's timeline (its cell at every step; with `holds_end`, its last
        cell from then on)."""
        steps = self.steps
        for k in range(len(cells) - 1):
            a, b = cells[k], cells[k + 1]
            for cell in (a,) if a == b else (a, b):
                for c in (cell,) if self.radius == 0 else self.around(cell):
                    if c in steps:
                        steps[c].add(k)
                    else:
                        steps[c] = {k}
        end = len(cells) - 1
        for c in self.around(cells[-1]) if holds_end else ():
            self.park[c] = min(self.park.get(c, INF), end)

    def intervals(self, cell: Cell, at_start: frozenset[Cell] | set[Cell] = frozenset()) -> list[tuple[int, int]]:
        """Safe intervals (first step, last step; INF: for good) of `cell`, earliest first; cells
        of `at_start` are also taken at step 0."""
        park = self.park.get(cell, INF)
        taken = sorted(s for s in self.steps.get(cell, set()) | ({0} if cell in at_start else set()) if s < park)
        out = []
        start = 0
        for s in taken:
            if s > start:
                out.append((start, s - 1))
            start = s + 1
        if start < park:
            out.append((start, INF if park == INF else park - 1))
        return out


def _earliest(cells: Sequence[Cell], table: _Table, at_start: set[Cell], holds_end: bool = True,
              done_at: int | None = None) -> tuple[list[Cell], list[tuple[int, int]]] | None:
    """The earliest-ending timeline that keeps `cells` in order and only waits, against `table`
    and the cells `at_start` taken at step 0 (SIPP over (index, safe interval)), and ends at an
    index from `done_at` on (default: the last); with `holds_end` it must be able to stay on the
    cell it ends on for good. None when there is none."""
    n = len(cells)
    done_at = n - 1 if done_at is None else done_at
    memo: dict[Cell, list[tuple[int, int]]] = {}
    ivs = [memo[c] if c in memo else memo.setdefault(c, table.intervals(c, at_start)) for c in cells]
    first = next((j for j, (s, e) in enumerate(ivs[0]) if s <= 0 <= e), None)
    if first is None:
        return None
    best: dict[tuple[int, int], int] = {(0, first): 0}
    parent: dict[tuple[int, int], tuple[tuple[int, int], int] | None] = {(0, first): None}
    heap = [(done_at, 0, 0, first)]
    done = set()
    goal = None
    while heap:
        _, g, k, j = heapq.heappop(heap)
        if (k, j) in done:
            continue
        done.add((k, j))
        if k >= done_at and (ivs[k][j][1] == INF or not holds_end):
            goal = (k, j)
            break
        if k == n - 1:
            continue
        _, end = ivs[k][j]
        for jj, (s2, e2) in enumerate(ivs[k + 1]):
            t = max(g, s2)  # the step it moves in: in both cells' intervals, and it stands on the next at t + 1
            if s2 > end:
                break
            if t > end or t + 1 > e2 or (k + 1, jj) in done:
                continue
            if t + 1 < best.get((k + 1, jj), INF):
                best[(k + 1, jj)] = t + 1
                parent[(k + 1, jj)] = ((k, j), t)
                heapq.heappush(heap, (t + 1 + max(0, done_at - k - 1), t + 1, k + 1, jj))
    if goal is None:
        return None
    moves: list[int] = []  # step in which it leaves index k, for k = 0 .. n-2
    node = goal
    while parent[node] is not None:
        prev, t = parent[node]  # type: ignore[misc]
        moves.append(t)
        node = prev
    moves.reverse()
    out: list[Cell] = [cells[0]]
    waits = []
    for k, t in enumerate(moves):
        wait = t - (len(out) - 1)
        if wait > 0:
            waits.append((k, wait))
            out.extend([cells[k]] * wait)
        out.append(cells[k + 1])
    return out, waits


def count_conflicts(timelines: Sequence[Sequence[Cell]], air: Sequence[bool], separation: Separation = Separation(),
                    layer: bool | None = None) -> int:
    """(robot pair, step) conflicts among `timelines` (per robot its cell at every step, standing on
    its last cell after its end, unless it flies) under the occupancy rule of the module docstring,
    over the steps until the longest timeline ends; `layer` True / False counts only the UAVs' /
    the ground robots' pairs."""
    n = len(timelines)
    horizon = max((len(t) for t in timelines), default=0)
    arr = [np.asarray(t, dtype=np.int64).reshape(-1, 2) for t in timelines]
    total = 0
    for a in range(n):
        for b in range(a + 1, n):
            if air[a] != air[b] or (layer is not None and air[a] != layer):
                continue
            radius = separation.air_cells if air[a] else separation.ground_cells
            total += _pair_conflicts(arr[a], arr[b], radius, horizon, not air[a])
    return total


def _pair_conflicts(a: np.ndarray, b: np.ndarray, radius: int, horizon: int, hold: bool) -> int:
    """Steps in which timelines `a` and `b` ((L, 2) cells per step) come within `radius` cells;
    with `hold` each stays on its last cell after its end, else it is gone after its last move."""
    def occ(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ext = np.concatenate([t, np.repeat(t[-1:], horizon + 1 - len(t), axis=0)])
        there = np.ones(horizon, dtype=bool) if hold else np.arange(horizon) < len(t) - 1
        return ext[:-1], ext[1:], there

    a0, a1, ia = occ(a)
    b0, b1, ib = occ(b)
    hit = np.zeros(horizon, dtype=bool)
    for p in (a0, a1):
        for q in (b0, b1):
            hit |= np.abs(p - q).max(axis=1) <= radius
    return int((hit & ia & ib).sum())


def deconflict(tracks: Sequence[Track], separation: Separation = Separation(), orders: int = 8, seed: int = 0,
               shape: tuple[int, int] | None = None) -> Deconfliction:
    """Deconflict `tracks` (see the module docstring): try `orders` priority orders (seeded by
    `seed` past the first two), keep the resolved one that ends earliest. `shape` (rows, cols)
    bounds the cells a separation reserves (default: the tracks' extent). Times are steps."""
    if not tracks:
        raise SemcovError("deconfliction: expected at least one robot's track")
    if isinstance(orders, bool) or not isinstance(orders, int) or orders < 1:
        raise SemcovError(f"deconfliction.orders: expected an integer >= 1, got {orders!r}")
    for t in tracks:
        if len(t.cells) == 0:
            raise SemcovError(f"deconfliction: robot {t.name!r} has an empty track (expected its cell at step 0 at least)")
    cells = [[(int(r), int(c)) for r, c in t.cells] for t in tracks]
    air = [bool(t.air) for t in tracks]
    if shape is None:
        shape = (1 + max(r for cs in cells for r, _ in cs), 1 + max(c for cs in cells for _, c in cs))
    before = count_conflicts(cells, air, separation)
    n = len(tracks)
    candidates = [tuple(sorted(range(n), key=lambda i: (-len(cells[i]), i)))]
    candidates.append(candidates[0][::-1])
    rng = np.random.default_rng(seed)
    while len(candidates) < orders:
        candidates.append(tuple(int(i) for i in rng.permutation(n)))
    best = None
    tried = 0
    for order in candidates[:orders] if before else candidates[:1]:
        tried += 1
        placed = _place(cells, air, order, separation, shape)
        key = (len(placed[2]), sum(placed[3]), max(len(c) for c in placed[0]), sum(len(c) for c in placed[0]))
        if best is None or key < best[0]:
            best = (key, order, placed)
        if key == (0, 0, max(len(c) for c in cells), sum(len(c) for c in cells)):
            break  # placed with no wait: no order does better
    assert best is not None
    _, order, (out, waits, unplaced, trimmed) = best
    retreats = [len(_runs(o)) - len(_runs(c[:len(c) - m])) for o, c, m in zip(out, cells, trimmed)]
    return Deconfliction(out, waits, order, not unplaced, tuple(unplaced), before, count_conflicts(out, air, separation), tried,
                         retreats, trimmed)


def _place(cells: list[list[Cell]], air: list[bool], order: Sequence[int], separation: Separation,
           shape: tuple[int, int]) -> tuple[list[list[Cell]], list[list[tuple[int, int]]], list[int], list[int]]:
    """Place robots in `order` against the reservations of those placed before (one table per
    layer): (timelines, waits, unplaced robots, cells trimmed off each track's end)."""
    tables = {False: _Table(separation.ground_cells, shape), True: _Table(separation.air_cells, shape)}
    out: list[list[Cell]] = [list(c) for c in cells]
    waits: list[list[tuple[int, int]]] = [[] for _ in cells]
    trimmed = [0] * len(cells)
    unplaced = []
    for j, i in enumerate(order):
        table = tables[air[i]]
        # robots not placed yet stand on their starts at step 0
        waiting = {c for later in order[j + 1:] if air[later] == air[i] for c in table.around(cells[later][0])}
        found = _earliest(cells[i] if air[i] else cells[i] + _retreat(cells[i]), table, waiting, not air[i], len(cells[i]) - 1)
        if found is None and not air[i]:
            kept = _trim(cells, air, i)
            if len(kept) < len(cells[i]):
                found = _earliest(kept + _retreat(kept), table, waiting, True, len(kept) - 1)
                trimmed[i] = len(cells[i]) - len(kept) if found is not None else 0
        if found is None:
            unplaced.append(i)
            continue
        out[i], waits[i] = found
        tables[air[i]].reserve(out[i], holds_end=not air[i])
    return out, waits, sorted(unplaced), trimmed


def _trim(cells: list[list[Cell]], air: list[bool], i: int) -> list[Cell]:
    """Robot `i`'s track without the cells at its end that another robot of its layer also stands
    on (they are covered by that one): the last resort when no timeline ends on them."""
    others = {c for k, t in enumerate(cells) if k != i and air[k] == air[i] for c in t}
    m = len(cells[i])
    while m > 1 and cells[i][m - 1] in others:
        m -= 1
    return list(cells[i][:m])


def _retreat(cells: Sequence[Cell]) -> list[Cell]:
    """The way back along a ground robot's own track from its last cell (the cells it came by,
    latest first, without repeats): where a robot that has finished may back off to, so that it
    does not stand for good on a cell another robot still has to enter."""
    back: list[Cell] = []
    for c in reversed(cells[:-1]):
        if c != (back[-1] if back else cells[-1]):
            back.append(c)
    return back


def _runs(cells: Sequence[Cell]) -> list[Cell]:
    """`cells` without repeats of the cell before."""
    return [c for k, c in enumerate(cells) if k == 0 or c != cells[k - 1]]
