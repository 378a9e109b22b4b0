"""Compiled grid searches on 4-connected occupancy masks: BFS wavefronts, A*, greedy coverage.

All functions take an (R, C) bool mask `allowed` of cells the robot may occupy and cells as
(row, col). They are compiled with numba (cached on disk), so the first call in a fresh environment
pays a one-off compile.

Neighbour order: every search of the package visits the 4-neighbours of a cell in ONE order, up
(row - 1), down (row + 1), left (col - 1), right (col + 1): `NEIGHBOUR_DR`, `NEIGHBOUR_DC`.

One breadth-first search: `bfs_run` (and `bfs_fill`, its one-seed form) is the BFS of the
package (grid distances, connected components, connectivity tests); the planners' kernels (`semcov.planning.baselines`, the balanced
planner) call it rather than keep their own queue loops.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

NEIGHBOUR_DR = np.array([-1, 1, 0, 0], dtype=np.int64)  # row offsets: up, down, left, right
NEIGHBOUR_DC = np.array([0, 0, -1, 1], dtype=np.int64)  # column offsets, same order
_DR = NEIGHBOUR_DR
_DC = NEIGHBOUR_DC


@njit(cache=True)
def bfs_distance(allowed, start_r, start_c):
    """Grid-step distance from (start_r, start_c) to every cell through `allowed` cells.

    Returns an (R, C) int32 array, -1 where unreachable (and everywhere if the start itself is not
    allowed).
    """
    n_rows, n_cols = allowed.shape
    dist = np.full(n_rows * n_cols, -1, dtype=np.int32)
    if allowed[start_r, start_c]:
        queue = np.empty(n_rows * n_cols, dtype=np.int64)
        bfs_fill(allowed.ravel(), n_rows, n_cols, start_r * n_cols + start_c, dist, queue)
    return dist.reshape(n_rows, n_cols)


@njit(cache=True)
def bfs_fill(ok, n_rows, n_cols, src, dist, queue):
    """Breadth-first search from one cell (`bfs_run` with one seed): grid steps from the flat cell
    `src` (counted 0 whether or not it is `ok`) to every flat cell of an n_rows x n_cols grid
    through 4-neighbours whose flat `ok` is True, written into the flat int32 `dist` (which must
    hold -1 everywhere); `queue` is int64 scratch of n_rows * n_cols entries (callers that run many
    searches reuse both).

    Returns the number of cells reached, `src` included; `queue[:count]` holds them in the order
    visited (by nondecreasing distance), so the reached set is the 4-connected component of `src`
    in `ok`.

    Example: a 1 x 3 row with all cells ok from cell 0 gives dist [0, 1, 2] and returns 3.
    """
    dist[src] = 0
    queue[0] = src
    return bfs_run(ok, n_rows, n_cols, 1, dist, queue, queue[:0])  # no parents kept


@njit(cache=True)
def bfs_run(ok, n_rows, n_cols, n_seeds, dist, queue, parent):
    """The one breadth-first search of the package (module docstring), from several seeds at once.

    The seeds are the flat cells queue[:n_seeds], each already with dist 0; the search visits them
    in that order, then every flat cell reached through 4-neighbours whose flat `ok` is True, in
    the neighbour order `NEIGHBOUR_DR` / `NEIGHBOUR_DC` (up, down, left, right), writing grid steps
    to the nearest seed into the flat int32 `dist` (-1 elsewhere on entry) and, where `parent`
    (flat int64) is not empty, the cell each one was reached from (seeds keep their entry).
    Returns the number of cells in queue (seeds included), in the order visited.
    """
    head = 0
    tail = n_seeds
    tree = parent.shape[0] > 0
    while head < tail:
        idx = queue[head]
        head += 1
        r = idx // n_cols
        c = idx % n_cols
        for k in range(4):
            rr = r + _DR[k]
            cc = c + _DC[k]
            if 0 <= rr < n_rows and 0 <= cc < n_cols:
                nb = rr * n_cols + cc
                if ok[nb] and dist[nb] < 0:
                    dist[nb] = dist[idx] + 1
                    if tree:
                        parent[nb] = idx
                    queue[tail] = nb
                    tail += 1
    return tail


class AStarWork(NamedTuple):
    """Workspaces of `_astar` for an R x C grid (n = R * C): stamp, g, parent (n,) int64 and heap
    (4n + 1,) int64; an entry of g or parent is valid where stamp equals the call's id."""

    stamp: np.ndarray
    g: np.ndarray
    parent: np.ndarray
    heap: np.ndarray


class Pyramid(NamedTuple):
    """Count pyramid of pending targets (block comment before `_pyramid_build`): counts (int32, all
    levels), offsets, level_rows, level_cols (int64, one entry per level) and the grid's n_rows,
    n_cols."""

    counts: np.ndarray
    offsets: np.ndarray
    level_rows: np.ndarray
    level_cols: np.ndarray
    n_rows: int
    n_cols: int


@njit(cache=True)
def _heap_push(heap, size, key):
    i = size
    heap[i] = key
    while i > 0:
        parent = (i - 1) // 2
        if heap[parent] <= heap[i]:
            break
        heap[parent], heap[i] = heap[i], heap[parent]
        i = parent
    return size + 1


@njit(cache=True)
def _heap_pop(heap, size):
    top = heap[0]
    size -= 1
    heap[0] = heap[size]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= size:
            break
        child = left
        if left + 1 < size and heap[left + 1] < heap[left]:
            child = left + 1
        if heap[i] <= heap[child]:
            break
        heap[i], heap[child] = heap[child], heap[i]
        i = child
    return top, size


@njit(cache=True)
def _astar(allowed, src, dst, work, call_id, out):
    """A* from flat cell `src` to `dst`; writes dst, ..., first step (reversed) into `out`.

    Priority is the lexicographic (f, h, flat index) with f = g + h and h the Manhattan distance,
    packed into one int64. Returns the number of cells written (0 if unreachable or src == dst).
    `work` (an `AStarWork`) holds workspaces reused across calls (stamp == call_id marks the
    entries that belong to this call), so a call costs only what it explores.
    """
    stamp, g, parent, heap = work
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    span = n_rows + n_cols + 1
    dr = dst // n_cols
    dc = dst % n_cols
    sr = src // n_cols
    sc = src % n_cols
    h0 = abs(sr - dr) + abs(sc - dc)
    stamp[src] = call_id
    g[src] = 0
    parent[src] = -1
    size = _heap_push(heap, 0, (h0 * span + h0) * n + src)
    found = False
    while size > 0:
        key, size = _heap_pop(heap, size)
        idx = key % n
        f = key // n // span
        r = idx // n_cols
        c = idx % n_cols
        if f > g[idx] + abs(r - dr) + abs(c - dc):
            continue  # stale entry
        if idx == dst:
            found = True
            break
        ng = g[idx] + 1
        for k in range(4):
            rr = r + _DR[k]
            cc = c + _DC[k]
            if 0 <= rr < n_rows and 0 <= cc < n_cols and allowed[rr, cc]:
                nb = rr * n_cols + cc
                if stamp[nb] != call_id or ng < g[nb]:
                    stamp[nb] = call_id
                    g[nb] = ng
                    parent[nb] = idx
                    h = abs(rr - dr) + abs(cc - dc)
                    size = _heap_push(heap, size, ((ng + h) * span + h) * n + nb)
    if not found or src == dst:
        return 0
    return trace_back(parent, src, dst, out)


@njit(cache=True)
def room_for(path, length, count):
    """`path` (int64 cells, `length` of them in use) with room for `count` more: itself when they
    fit, else a copy of its first `length` cells in a buffer twice the size needed."""
    if length + count <= path.shape[0]:
        return path
    grown = np.empty(2 * (length + count), dtype=np.int64)
    grown[:length] = path[:length]
    return grown


@njit(cache=True)
def trace_back(parent, src, dst, out):
    """Follow `parent` (flat index -> the flat index it was reached from) from `dst` back to `src`;
    writes the cells passed, `dst` first and `src` left out, into `out` and returns how many."""
    count = 0
    idx = dst
    while idx != src:
        out[count] = idx
        count += 1
        idx = parent[idx]
    return count


@njit(cache=True)
def astar_path(allowed, start_r, start_c, goal_r, goal_c):
    """Shortest 4-connected path through `allowed` cells, as a flat-index array from start to goal
    inclusive; empty if the goal cannot be reached. Ties: see `_astar`."""
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    src = start_r * n_cols + start_c
    dst = goal_r * n_cols + goal_c
    if not (allowed[start_r, start_c] and allowed[goal_r, goal_c]):
        return np.empty(0, dtype=np.int64)
    if src == dst:
        return np.array([src], dtype=np.int64)
    work = AStarWork(np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64),
                     np.empty(4 * n + 1, dtype=np.int64))
    out = np.empty(n, dtype=np.int64)
    count = _astar(allowed, src, dst, work, 1, out)
    if count == 0:
        return np.empty(0, dtype=np.int64)
    path = np.empty(count + 1, dtype=np.int64)
    path[0] = src
    for i in range(count):
        path[i + 1] = out[count - 1 - i]
    return path


# ---------------------------------------------------------------------------------------------
# Pending-target index for the greedy walk: a count pyramid (quadtree of 2x2 blocks).
#
# Level 0 holds one count (0 or 1) per cell; level k holds the number of pending targets in each
# 2^k x 2^k block of cells (row-major, ceil(R / 2^k) x ceil(C / 2^k) blocks); the top level is a
# single block covering the grid. All levels live in one flat int32 array `counts`, level k starting
# at `offsets[k]` with `level_cols[k]` blocks per row. Removing a target touches one block per
# level; a nearest-target query prunes every block that is empty or whose lower bound on the
# (distance, index) key cannot beat the best target found so far.
# ---------------------------------------------------------------------------------------------

_RING_RADIUS = 4  # Manhattan radius (cells) scanned ring by ring before the pyramid search


@njit(cache=True)
def _pyramid_build(targets_flat, n_rows, n_cols):
    """Count pyramid of the True cells of `targets_flat` (row-major (R*C,) bool).

    Returns a `Pyramid` (see the block comment above); the number of levels is len(offsets).
    """
    n_levels = 1
    lr = n_rows
    lc = n_cols
    while lr > 1 or lc > 1:
        lr = (lr + 1) // 2
        lc = (lc + 1) // 2
        n_levels += 1
    offsets = np.empty(n_levels, dtype=np.int64)
    level_rows = np.empty(n_levels, dtype=np.int64)
    level_cols = np.empty(n_levels, dtype=np.int64)
    total = 0
    lr = n_rows
    lc = n_cols
    for k in range(n_levels):
        offsets[k] = total
        level_rows[k] = lr
        level_cols[k] = lc
        total += lr * lc
        lr = (lr + 1) // 2
        lc = (lc + 1) // 2
    counts = np.zeros(total, dtype=np.int32)
    for i in range(n_rows * n_cols):
        if targets_flat[i]:
            counts[i] = 1
    for k in range(1, n_levels):
        below = offsets[k - 1]
        below_rows = level_rows[k - 1]
        below_cols = level_cols[k - 1]
        here = offsets[k]
        here_cols = level_cols[k]
        for br in range(below_rows):
            row_here = here + (br >> 1) * here_cols
            row_below = below + br * below_cols
            for bc in range(below_cols):
                counts[row_here + (bc >> 1)] += counts[row_below + bc]
    return Pyramid(counts, offsets, level_rows, level_cols, n_rows, n_cols)


@njit(cache=True)
def _pyramid_remove(pyr, cell):
    """Remove pending target `cell` (flat index) from every level of the pyramid `pyr`."""
    counts, offsets, level_cols, n_cols = pyr.counts, pyr.offsets, pyr.level_cols, pyr.n_cols
    r = cell // n_cols
    c = cell % n_cols
    for k in range(offsets.shape[0]):
        counts[offsets[k] + (r >> k) * level_cols[k] + (c >> k)] -= 1


@njit(cache=True)
def _block_key(k, br, bc, cr, cc, n_rows, n_cols, n):
    """Lower bound of (Manhattan distance from (cr, cc)) * n + (row-major index) over the cells of
    block (br, bc) of level k; exact for a single cell (k = 0)."""
    r0 = br << k
    c0 = bc << k
    r1 = min(n_rows, (br + 1) << k) - 1
    c1 = min(n_cols, (bc + 1) << k) - 1
    d = 0
    if cr < r0:
        d += r0 - cr
    elif cr > r1:
        d += cr - r1
    if cc < c0:
        d += c0 - cc
    elif cc > c1:
        d += cc - c1
    return d * n + r0 * n_cols + c0


@njit(cache=True)
def _nearest_pending(pyr, cr, cc, stack_node, stack_key):
    """The pending target nearest to (cr, cc) in Manhattan distance, ties to the smallest row-major
    index; -1 if none is pending.

    Scans the rings of Manhattan radius 0.._RING_RADIUS cells directly (each ring in row-major
    order, so the first hit is the answer), then searches the pyramid depth first, closest block
    first, pruning blocks whose key lower bound (see `_block_key`) is not below the best found.
    `pyr` is the `Pyramid`; `stack_node`, `stack_key` are workspaces of at least
    4 * len(offsets) + 4 entries.
    """
    counts, offsets, level_rows, level_cols = pyr.counts, pyr.offsets, pyr.level_rows, pyr.level_cols
    n_rows, n_cols = pyr.n_rows, pyr.n_cols
    n = n_rows * n_cols
    top = offsets.shape[0] - 1
    if counts[offsets[top]] == 0:
        return -1
    for d in range(_RING_RADIUS + 1):
        for dr in range(-d, d + 1):
            r = cr + dr
            if r < 0 or r >= n_rows:
                continue
            w = d - abs(dr)
            c = cc - w
            if c >= 0 and counts[r * n_cols + c] != 0:
                return r * n_cols + c
            c = cc + w
            if w > 0 and c < n_cols and counts[r * n_cols + c] != 0:
                return r * n_cols + c
    best_key = np.int64(-1)  # -1: none found yet
    sp = 0
    stack_node[0] = top * n  # node = level * n + block index within the level
    stack_key[0] = 0
    sp = 1
    child_node = np.empty(4, dtype=np.int64)
    child_key = np.empty(4, dtype=np.int64)
    while sp > 0:
        sp -= 1
        key = stack_key[sp]
        if best_key >= 0 and key >= best_key:
            continue
        node = stack_node[sp]
        k = node // n
        if k == 0:
            best_key = key
            continue
        b = node % n
        br = b // level_cols[k]
        bc = b % level_cols[k]
        kk = k - 1
        rows_below = level_rows[kk]
        cols_below = level_cols[kk]
        m = 0
        for a in range(2):
            rr = 2 * br + a
            if rr >= rows_below:
                break
            for e in range(2):
                c2 = 2 * bc + e
                if c2 >= cols_below:
                    break
                if counts[offsets[kk] + rr * cols_below + c2] == 0:
                    continue
                ck = _block_key(kk, rr, c2, cr, cc, n_rows, n_cols, n)
                if best_key >= 0 and ck >= best_key:
                    continue
                # insert keeping child_key descending, so the closest child is pushed last
                j = m
                while j > 0 and child_key[j - 1] < ck:
                    child_key[j] = child_key[j - 1]
                    child_node[j] = child_node[j - 1]
                    j -= 1
                child_key[j] = ck
                child_node[j] = kk * n + rr * cols_below + c2
                m += 1
        for j in range(m):
            stack_node[sp] = child_node[j]
            stack_key[sp] = child_key[j]
            sp += 1
    return best_key % n


@njit(cache=True)
def _descend(allowed, src, dst, out):
    """The path `_astar` returns from `src` to `dst` when it never has to leave the shortest
    (Manhattan) distance, found in O(distance) steps; -1 where that does not hold.

    While every popped cell has an allowed neighbour one step closer to `dst`, A* with priority
    (f, h, index) pops exactly the chain that takes, at each cell, the lowest-index allowed such
    neighbour (its h is strictly below every other open entry with the minimal f), and stops at
    `dst` with parents along that chain. Lowest index among the closer neighbours: up, left, right,
    down. If some cell of the chain has no allowed closer neighbour the result is not known here and
    -1 is returned (the caller runs `_astar`). Output as `_astar`: dst, ..., first step.
    """
    n_cols = allowed.shape[1]
    r = src // n_cols
    c = src % n_cols
    tr = dst // n_cols
    tc = dst % n_cols
    steps = abs(tr - r) + abs(tc - c)
    for i in range(steps):
        if tr < r and allowed[r - 1, c]:
            r -= 1
        elif tc < c and allowed[r, c - 1]:
            c -= 1
        elif tc > c and allowed[r, c + 1]:
            c += 1
        elif tr > r and allowed[r + 1, c]:
            r += 1
        else:
            return -1
        out[steps - 1 - i] = r * n_cols + c
    return steps


@njit(cache=True)
def _label_component(allowed, seed, label, comp, queue):
    """Write `label` into `comp` for every allowed cell 4-connected to allowed cell `seed` through
    allowed cells (flat indices; `bfs_fill`); `queue` is a workspace of R*C entries."""
    n_rows, n_cols = allowed.shape
    dist = np.full(n_rows * n_cols, -1, dtype=np.int32)
    count = bfs_fill(allowed.ravel(), n_rows, n_cols, seed, dist, queue)
    for q in range(count):
        comp[queue[q]] = label


@njit(cache=True)
def _label_around(allowed, cur, comp, queue, next_label):
    """Label the component(s) A* can enter from `cur`: its own if allowed, else those of its allowed
    neighbours. Returns the next unused label."""
    n_rows, n_cols = allowed.shape
    r = cur // n_cols
    c = cur % n_cols
    if allowed[r, c]:
        if comp[cur] == 0:
            _label_component(allowed, cur, next_label, comp, queue)
            next_label += 1
        return next_label
    for k in range(4):
        rr = r + _DR[k]
        cc = c + _DC[k]
        if 0 <= rr < n_rows and 0 <= cc < n_cols and allowed[rr, cc] and comp[rr * n_cols + cc] == 0:
            _label_component(allowed, rr * n_cols + cc, next_label, comp, queue)
            next_label += 1
    return next_label


@njit(cache=True)
def _reachable(allowed, cur, dst, comp):
    """Whether `_astar` from `cur` reaches `dst`, given `comp` labels everything around `cur`
    (see `_label_around`): `dst` allowed and in a component A* can enter from `cur`."""
    n_rows, n_cols = allowed.shape
    if not allowed[dst // n_cols, dst % n_cols] or comp[dst] == 0:
        return False
    r = cur // n_cols
    c = cur % n_cols
    if allowed[r, c]:
        return comp[cur] == comp[dst]
    for k in range(4):
        rr = r + _DR[k]
        cc = c + _DC[k]
        if 0 <= rr < n_rows and 0 <= cc < n_cols and allowed[rr, cc] and comp[rr * n_cols + cc] == comp[dst]:
            return True
    return False


@njit(cache=True)
def greedy_coverage(allowed, targets, start_r, start_c):
    """Greedy coverage walk with implicit stitching.

    From the start, repeatedly pick the uncovered target nearest in Manhattan distance (ties: the
    smallest row-major index, i.e. the topmost, then leftmost cell), route to it with A* through
    `allowed` cells (`_astar`: priority (f, h, index)), and mark every uncovered target passed on
    the way as covered.

    The walk is the one this rule defines; how it is computed (in time close to linear in R*C):
    - nearest target: `_nearest_pending` over a count pyramid of the uncovered targets (rings of
      radius <= 4 cells first, then a pruned quadtree search), instead of a scan of all targets;
    - route: `_descend` when A* would never leave the Manhattan distance (O(distance), same cells
      as A*), else `_astar` with stamped workspaces (cost = cells it explores);
    - unreachable targets: after the first A* failure the components around the walk are labelled
      once (`_label_around`), and later targets outside them are skipped without an A* flood.

    Args:
        allowed: (R, C) bool cells the robot may occupy.
        targets: (R, C) bool cells to cover (the robot's assigned region).
        start_r, start_c: start cell (row, col).
    Returns:
        (path, unreachable): path is a flat-index int64 array starting at the start cell, each step
        4-connected; unreachable is a flat-index int64 array of targets A* could not reach
        (skipped), in the order the walk met them.
    """
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    flat_targets = targets.ravel()
    pyr = _pyramid_build(flat_targets, n_rows, n_cols)
    counts, offsets = pyr.counts, pyr.offsets
    top = offsets.shape[0] - 1
    stack_node = np.empty(4 * offsets.shape[0] + 4, dtype=np.int64)
    stack_key = np.empty(4 * offsets.shape[0] + 4, dtype=np.int64)
    n_targets = counts[offsets[top]]
    # A* workspaces, allocated at the first route `_descend` cannot give (g, parent are only read
    # where stamp == call_id, so they need no clearing)
    empty = np.zeros(0, dtype=np.int64)
    work = AStarWork(empty, empty, empty, empty)
    seg = np.empty(n, dtype=np.int64)
    path = np.empty(max(16, 2 * n_targets + 1), dtype=np.int64)
    unreachable = np.empty(max(1, n_targets), dtype=np.int64)
    n_unreachable = 0
    comp = np.zeros(0, dtype=np.int32)  # component labels, allocated at the first A* failure
    queue = np.zeros(0, dtype=np.int64)
    labelled = False
    next_label = 1
    cur = start_r * n_cols + start_c
    path[0] = cur
    length = 1
    call_id = 0

    if counts[cur] != 0:  # cover the start cell
        _pyramid_remove(pyr, cur)

    while True:
        best = _nearest_pending(pyr, cur // n_cols, cur % n_cols, stack_node, stack_key)
        if best < 0:
            break
        if labelled and not _reachable(allowed, cur, best, comp):
            count = 0
        else:
            count = _descend(allowed, cur, best, seg)
            if count < 0:
                if call_id == 0:
                    work = AStarWork(np.zeros(n, dtype=np.int64), np.empty(n, dtype=np.int64),
                                     np.empty(n, dtype=np.int64), np.empty(4 * n + 1, dtype=np.int64))
                call_id += 1
                count = _astar(allowed, cur, best, work, call_id, seg)
        if count == 0:
            unreachable[n_unreachable] = best
            n_unreachable += 1
            _pyramid_remove(pyr, best)
            if not labelled:
                comp = np.zeros(n, dtype=np.int32)
                queue = np.empty(n, dtype=np.int64)
                labelled = True
            next_label = _label_around(allowed, cur, comp, queue, next_label)
            continue
        path = room_for(path, length, count)
        for i in range(count):
            cell = seg[count - 1 - i]
            path[length] = cell
            length += 1
            if counts[cell] != 0:
                _pyramid_remove(pyr, cell)
        cur = best
    return path[:length].copy(), unreachable[:n_unreachable].copy()
