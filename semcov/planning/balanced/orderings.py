"""The 17 walk orderings of the balanced planner and the choice of the fastest under the cost model.

`ordered_walk` runs one ordering (a kernel of `walks` on the grid or one of its seven mirror images
/ transposes); `best_walk` scores them all (`WALK_ORDERINGS`) and keeps the fastest.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numba import njit

from semcov.planning.proposed.coverage import coverage_path, flat_to_cells
from semcov.core.gridsearch import greedy_coverage
from semcov.planning.balanced.cost import StepCost, walk_time_s
from semcov.core.gridsearch import bfs_fill
from semcov.planning.balanced.walks import (
    _lane_walk, _segment_walk, _segment_walk_cached, _tour_walk, _tour_walk_cached, close_flat,
)


# orderings: (kernel, transpose, flip rows, flip cols); the scorer uses SCORED_ORDERINGS
SKIP = {"lanes": 0, "lanes-skip": 3}  # cells a lane may run on through non-target cells to reach a target
_SYMMETRIES = tuple((t, fr, fc) for t in (False, True) for fr in (False, True) for fc in (False, True))
_SCORED_FIRST = (("greedy", False, False, False), ("lanes-skip", False, False, False), ("lanes-skip", True, False, False))
ORDERINGS = _SCORED_FIRST + tuple(
    o for o in ((k, *sym) for k in ("greedy", "lanes", "lanes-skip") for sym in _SYMMETRIES) if o not in _SCORED_FIRST)
PROPOSED_ORDERING = ORDERINGS[0]  # the proposed planner's coverage ordering (`coverage_path`)
# steps 3-4 (and step 6's boundary edits) score a partition with the two row-lane orderings only:
# on Table II configurations 0-99 that gave a lower mean mission time than adding the greedy
# ordering (214.3 s against 215.1 s) at less cost (docs/adr/0009-balanced-planner-mission-time.md)
SCORED_ORDERINGS = (("lanes-skip", False, False, False), ("lanes-skip", True, False, False))
SCORED = len(SCORED_ORDERINGS)
# step 5-6 walks (`_Walks`): all orderings but the greedy ordering's seven mirror images / transposes
# (the most expensive to walk; on configurations 0-299 dropping them raised the mean mission time by
# 0.07 % and cut the CPU time per plan by 15 %); the proposed ordering stays
WALK_ORDERINGS = tuple(o for o in ORDERINGS if o[0] != "greedy" or o == PROPOSED_ORDERING)
TOUR_MAX_ENTRIES = 20_000_000  # largest (region cells + 1) x grid cells `best_walk` reorders by 2-opt (4 bytes each)
TOUR_PASSES = 50
DIST_ROWS_MAX_ENTRIES = 20_000_000  # largest 2 x robots x (grid cells)^2 kept as per-robot distance rows (4 bytes each)


def ordered_walk(allowed: np.ndarray, region: np.ndarray, start: tuple[int, int], ordering: tuple) -> np.ndarray:
    """(L, 2) walk covering `region` from `start` through `allowed` cells with one `ORDERINGS` entry:
    the project's greedy coverage ordering ("greedy") or `_lane_walk` ("lanes"), run on the grid
    transposed and/or mirrored as the entry says (which changes their tie-breaks), mapped back."""
    kernel, transpose, flip_r, flip_c = ordering
    a, g, r, c = _frame(allowed, region, start, transpose, flip_r, flip_c)
    rows, cols = a.shape
    if kernel == "greedy":
        path, missed = coverage_path(a, g, (r, c))
        assert len(missed) == 0, "balanced: a region cell the robot cannot reach"
        path = path.copy()
    else:
        path = flat_to_cells(_lane_walk(a, g, r, c, SKIP[kernel]), cols)
    if flip_c:
        path[:, 1] = cols - 1 - path[:, 1]
    if flip_r:
        path[:, 0] = rows - 1 - path[:, 0]
    if transpose:
        path = path[:, ::-1]
    return np.ascontiguousarray(path)


def _covers(path: np.ndarray, region: np.ndarray) -> bool:
    seen = np.zeros_like(region)
    seen[path[:, 0], path[:, 1]] = True
    return bool((region <= seen).all())


def first_visits(path: np.ndarray, region: np.ndarray, n_cols: int) -> np.ndarray:
    """Flat indices of the walk's start and then of `region` cells in the order the walk first
    reaches them."""
    flat = path[:, 0] * n_cols + path[:, 1]
    _, first = np.unique(flat, return_index=True)
    first.sort()
    cells = flat[first]
    keep = region.ravel()[cells]
    keep[0] = True
    return np.ascontiguousarray(cells[keep])


@njit(cache=True)
def _flat_score(flat, targets, n_cols, move_s, turn90_s, turn180_s):
    """(seconds under the cost model, whether every target is visited) of a flat-index walk."""
    seen = np.zeros(targets.shape[0], dtype=np.bool_)
    seen[flat[0]] = True
    t = 0.0
    prev = 0
    for i in range(1, flat.shape[0]):
        step = flat[i] - flat[i - 1]
        seen[flat[i]] = True
        t += move_s
        if i >= 2:
            if step == -prev:
                t += turn180_s
            elif step != prev:
                t += turn90_s
        prev = step
    for i in range(targets.shape[0]):
        if targets[i] and not seen[i]:
            return t, False
    return t, True


def _frame(allowed: np.ndarray, region: np.ndarray, start: tuple[int, int], transpose: bool, flip_r: bool, flip_c: bool):
    """`allowed`, `region` (contiguous) and `start` transposed and/or mirrored."""
    a, g = allowed, region
    r, c = int(start[0]), int(start[1])
    if transpose:
        a, g, r, c = a.T, g.T, c, r
    rows, cols = a.shape
    if flip_r:
        a, g, r = a[::-1], g[::-1], rows - 1 - r
    if flip_c:
        a, g, c = a[:, ::-1], g[:, ::-1], cols - 1 - c
    return np.ascontiguousarray(a), np.ascontiguousarray(g & a), r, c


class _DistRows:
    """One robot's distance rows (`_fill_rows`) over its allowed grid, in the grid's own frame and
    transposed, kept for the whole plan so that every 2-opt and run-by-run walk of that robot
    reuses the BFS rows computed before (n x n int32 per frame, n = grid cells)."""

    def __init__(self, n_cells: int):
        self.n = n_cells
        self.frames: dict[bool, tuple[np.ndarray, np.ndarray]] = {}

    def get(self, transpose: bool) -> tuple[np.ndarray, np.ndarray]:
        if transpose not in self.frames:
            self.frames[transpose] = (np.full((self.n, self.n), -1, dtype=np.int32), np.zeros(self.n, dtype=np.bool_))
        return self.frames[transpose]


@njit(cache=True)
def _orderings_kernel(allowed, region, start_r, start_c, table, cost, closed):
    """(index of the fastest ordering that covers `region`, its seconds): ordering o, a row
    table[o] = (kind, sym, skip) of `_ordering_table`, runs kernel kind (0: `greedy_coverage`, 1:
    `_lane_walk` with `skip`) on the frame sym = 4 transpose + 2 flip rows + flip cols of the grid
    (`_frame`, built once per frame), scored by `_flat_score` with cost = (move_s, turn90_s,
    turn180_s) seconds, with `closed` plus move_s per move of a shortest way back to the start
    (its turns left out); the first strictly faster one (by more than 1e-9 s) wins, as in
    `_best_ordering`. (-1, inf) when none covers the region."""
    kinds = table[:, 0]
    syms = table[:, 1]
    skips = table[:, 2]
    move_s, turn90_s, turn180_s = cost[0], cost[1], cost[2]
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    fa = np.zeros((8, n), dtype=np.bool_)
    fg = np.zeros((8, n), dtype=np.bool_)
    have = np.zeros(8, dtype=np.bool_)
    home = np.full((8, n), -1, dtype=np.int32)  # per frame, with `closed`: grid steps back to the start
    queue = np.empty(n, dtype=np.int64)
    best = -1
    best_t = np.inf
    for o in range(kinds.shape[0]):
        key = syms[o]
        tr = key >= 4
        fr = (key // 2) % 2 == 1
        fc = key % 2 == 1
        rows = n_cols if tr else n_rows
        cols = n_rows if tr else n_cols
        if not have[key]:
            for i in range(rows):
                oi = rows - 1 - i if fr else i
                for j in range(cols):
                    oj = cols - 1 - j if fc else j
                    r0 = oj if tr else oi
                    c0 = oi if tr else oj
                    fa[key, i * cols + j] = allowed[r0, c0]
                    fg[key, i * cols + j] = region[r0, c0] and allowed[r0, c0]
            have[key] = True
        r = start_c if tr else start_r
        c = start_r if tr else start_c
        if fr:
            r = rows - 1 - r
        if fc:
            c = cols - 1 - c
        a = fa[key].reshape(rows, cols)
        g = fg[key].reshape(rows, cols)
        if kinds[o] == 0:
            flat, missed = greedy_coverage(a, g, r, c)
            if missed.shape[0] > 0:
                continue
        else:
            flat = _lane_walk(a, g, r, c, skips[o])
        t, covers = _flat_score(flat, fg[key], cols, move_s, turn90_s, turn180_s)
        if closed:
            if home[key, r * cols + c] < 0:
                bfs_fill(fa[key], rows, cols, r * cols + c, home[key], queue)
            t += move_s * home[key, flat[-1]]
        if covers and t < best_t - 1e-9:
            best = o
            best_t = t
    return best, best_t


def _ordering_table(orderings: tuple) -> np.ndarray:
    """(O, 3) int64 rows (kind: 0 greedy, 1 lanes; sym: 4 transpose + 2 flip rows + flip cols;
    cells a lane may skip) of `orderings`, for `_orderings_kernel`."""
    return np.array([(0 if o[0] == "greedy" else 1, 4 * bool(o[1]) + 2 * bool(o[2]) + bool(o[3]),
                      0 if o[0] == "greedy" else SKIP[o[0]]) for o in orderings], dtype=np.int64).reshape(-1, 3)


_ORDERING_TABLES: dict[tuple, np.ndarray] = {}


def _best_ordering(allowed: np.ndarray, region: np.ndarray, start: tuple[int, int], cost: StepCost,
                   orderings: Sequence[tuple], closed: bool = False) -> tuple[tuple, float]:
    """(the fastest of `orderings` that covers `region` (already & `allowed`), its seconds under
    `cost`; with `closed` plus a shortest way back to the start at cost.move_s a move, its turns
    left out), scored in each ordering's own frame (moves and turns do not change under mirroring
    or transposing) by one `_orderings_kernel` call; `ordered_walk` gives its walk."""
    key = tuple(orderings)
    table = _ORDERING_TABLES.get(key)
    if table is None:
        table = _ORDERING_TABLES[key] = _ordering_table(key)
    seconds = np.array([cost.move_s, cost.turn90_s, cost.turn180_s], dtype=np.float64)
    best, best_t = _orderings_kernel(np.ascontiguousarray(allowed, dtype=bool), np.ascontiguousarray(region, dtype=bool),
                                     int(start[0]), int(start[1]), table, seconds, bool(closed))
    assert best >= 0, "balanced: no ordering covers the region"
    return key[best], float(best_t)


def close_path(allowed: np.ndarray, path: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """(L, 2) `path` with a shortest way back to `start` through `allowed` cells appended
    (`semcov.planning.balanced.walks.close_flat`)."""
    cols = allowed.shape[1]
    flat = np.ascontiguousarray(path[:, 0] * cols + path[:, 1], dtype=np.int64)
    return flat_to_cells(close_flat(np.ascontiguousarray(allowed, dtype=bool), flat, int(start[0]) * cols + int(start[1])), cols)


def best_walk(allowed: np.ndarray, region: np.ndarray, start: tuple[int, int], cost: StepCost,
              orderings: Sequence[tuple] = ORDERINGS, tour: bool = False,
              dist: _DistRows | None = None, closed: bool = False) -> tuple[np.ndarray, float]:
    """The fastest walk (and its seconds under `cost`) over `orderings` that covers all of `region`;
    with `tour`, the run-by-run walks (`_segment_walk`, row runs and column runs) compete too, and
    the best one's first visits are then reordered by `_tour_walk` (twice, each time
    from the visits of the walk before) while that is faster, while (region cells + 1) x grid cells is
    at most TOUR_MAX_ENTRIES (the distance maps' memory). Times and coverage are scored in each
    ordering's own frame (moves and turns do not change under mirroring or transposing); only the
    best walk is mapped back (`ordered_walk` gives any one of them). `dist`, the robot's
    `_DistRows` for this `allowed` grid, lets the tour and run-by-run walks reuse its distance rows
    (the same walks, computed with fewer BFS). With `closed` every walk returns to `start` (each
    closed by `close_path`, the 2-opt tour closed in its own search) and is timed with its way back."""
    region = region & allowed
    best_order, best_t = _best_ordering(allowed, region, start, cost, orderings, closed)
    best_path = ordered_walk(allowed, region, start, best_order)
    if closed:
        best_path = close_path(allowed, best_path, start)
        best_t = walk_time_s(best_path, cost)
    if tour and (int(region.sum()) + 1) * 2 * region.size <= TOUR_MAX_ENTRIES:
        for transpose in (False, True):
            a, g, r, c = _frame(allowed, region, start, transpose, False, False)
            if dist is None:
                flat = _segment_walk(a, g, r, c, TOUR_PASSES)
            else:
                flat = _segment_walk_cached(a, g, r, c, TOUR_PASSES, *dist.get(transpose))
            if len(flat) == 0:
                continue
            if closed:
                flat = close_flat(a, flat, r * a.shape[1] + c)
            t, covers = _flat_score(flat, g.ravel(), a.shape[1], cost.move_s, cost.turn90_s, cost.turn180_s)
            if covers and t < best_t - 1e-9:
                path = flat_to_cells(flat, a.shape[1])
                best_path, best_t = (np.ascontiguousarray(path[:, ::-1]) if transpose else path), t
    if tour and 2 < int(region.sum()) + 1 and (int(region.sum()) + 1) * region.size <= TOUR_MAX_ENTRIES:
        a = np.ascontiguousarray(allowed)
        for _ in range(2):
            nodes = first_visits(best_path, region, allowed.shape[1])
            if dist is None:
                flat = _tour_walk(a, nodes, TOUR_PASSES, closed)
            else:
                flat = _tour_walk_cached(a, nodes, TOUR_PASSES, *dist.get(False), closed)
            path = flat_to_cells(flat, allowed.shape[1])
            t = walk_time_s(path, cost)
            if not (t < best_t - 1e-9 and _covers(path, region)):
                break
            best_path, best_t = path, t
    return best_path, best_t
