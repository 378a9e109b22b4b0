"""Walk kernels of the balanced planner: row-lane, 2-opt tour and run-by-run walks over a region (cells as (row, col)).

Each kernel orders one robot's region into a 4-connected walk from its start through its admitted
cells; `semcov.planning.balanced.orderings` picks the fastest of them under the cost model.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from semcov.core.gridsearch import NEIGHBOUR_DC as _DC
from semcov.core.gridsearch import NEIGHBOUR_DR as _DR
from semcov.core.gridsearch import bfs_fill, room_for, trace_back


@njit(cache=True)
def _reverse(values, lo, hi):
    """Reverse values[lo..hi] (both ends included) in place (a 2-opt move)."""
    while lo < hi:
        values[lo], values[hi] = values[hi], values[lo]
        lo += 1
        hi -= 1


@njit(cache=True)
def _lane_walk(allowed, targets, start_r, start_c, skip):
    """Flat-index walk covering `targets` in lanes along the rows (boustrophedon-like).

    From the current cell, step to an adjacent uncovered target if there is one, preferring (in
    this order) to go straight on along a row, to reverse the previous row's direction after a
    shift (left/right), to keep the heading, then down before up; with none adjacent, move along a
    BFS shortest path through `allowed` cells to the nearest uncovered target (BFS order up, down,
    left, right), covering targets passed on the way. Targets the BFS cannot reach are dropped.
    """
    n_rows, n_cols = allowed.shape
    # work on a copy of the grid with a border of blocked cells (flat index (r + 1) w + c + 1), so
    # that no neighbour needs a bounds test; the walk returned is in the grid's own flat indices
    w = n_cols + 2
    ok, pending, remaining = _padded_cells(allowed, targets)
    n = ok.shape[0]
    step_of = np.array([-w, w, -1, 1], dtype=np.int64)
    cur = (start_r + 1) * w + start_c + 1
    path = np.empty(max(16, 2 * remaining + 1), dtype=np.int64)
    path[0] = cur
    length = 1
    if pending[cur]:
        pending[cur] = False
        remaining -= 1
    scratch = np.zeros((3, n), dtype=np.int64)  # `_route_to_pending`'s stamp, parent and queue
    seg = np.empty(n, dtype=np.int64)
    call = 0
    heading = -1
    last_lane = 3
    while remaining > 0:
        best_k = _lane_step(ok, pending, cur, heading, last_lane, step_of, skip)
        if best_k >= 0:
            count = 1
            seg[0] = cur + step_of[best_k]
        else:  # BFS to the nearest pending target
            call += 1
            count = _route_to_pending(ok, pending, cur, step_of, call, scratch, seg)
            if count < 0:  # the rest is unreachable from here
                break
        path = room_for(path, length, count)
        for i in range(count):
            cell = seg[i]
            d = cell - cur
            if d == -w:
                heading = 0
            elif d == w:
                heading = 1
            elif d == -1:
                heading = 2
            else:
                heading = 3
            if heading >= 2:
                last_lane = heading
            cur = cell
            path[length] = cell
            length += 1
            if pending[cell]:
                pending[cell] = False
                remaining -= 1
    out = path[:length].copy()
    for i in range(length):
        out[i] = (out[i] // w - 1) * n_cols + out[i] % w - 1
    return out


@njit(cache=True)
def _padded_cells(allowed, targets):
    """(ok, pending, count of pending): `allowed` and `targets & allowed` as flat bool arrays of the
    grid with a border of blocked cells (flat index (r + 1) (C + 2) + c + 1)."""
    n_rows, n_cols = allowed.shape
    w = n_cols + 2
    n = (n_rows + 2) * w
    pending = np.zeros(n, dtype=np.bool_)
    ok = np.zeros(n, dtype=np.bool_)
    fa = allowed.ravel()
    ft = targets.ravel()
    remaining = 0
    for r in range(n_rows):
        for c in range(n_cols):
            p = (r + 1) * w + c + 1
            ok[p] = fa[r * n_cols + c]
            pending[p] = ft[r * n_cols + c] and ok[p]
            if pending[p]:
                remaining += 1
    return ok, pending, remaining


@njit(cache=True)
def _lane_step(ok, pending, cur, heading, last_lane, step_of, skip):
    """`_lane_walk`'s next move from padded cell `cur` (0 up, 1 down, 2 left, 3 right), or -1 for
    none: the adjacent pending target by the lane preferences (heading: the last move's, -1 at
    the start; last_lane: the last row move), or on a row lane the heading kept where a pending
    target lies within `skip` allowed cells ahead."""
    best_k = -1
    best_s = 99
    for k in range(4):
        if not pending[cur + step_of[k]]:
            continue
        if heading >= 2:  # on a row lane
            s = 0 if k == heading else (1 if k == 1 else (2 if k == 0 else 3))
        else:  # just shifted (or at the start)
            if k >= 2:
                s = 0 if k != last_lane else 1
            else:
                s = 2 if k == heading else (3 if k == 1 else 4)
        if s < best_s:
            best_s = s
            best_k = k
    if (best_k < 0 or best_s > 0) and heading >= 2 and skip > 0:
        # look along the row through allowed non-target cells for a target within `skip` cells
        d = step_of[heading]
        for step in range(2, skip + 2):
            if not ok[cur + (step - 1) * d]:  # (a border cell stops the look before the edge)
                break
            if not ok[cur + step * d]:
                break
            if pending[cur + step * d]:
                return heading
    return best_k


@njit(cache=True)
def _route_to_pending(ok, pending, cur, step_of, call, scratch, seg):
    """BFS (neighbour order up, down, left, right) through `ok` padded cells from `cur` to the
    nearest pending target; writes the route (without `cur`, ending on the target) into seg and
    returns its length, -1 if no pending target is reachable. scratch[0] (stamp) marks the cells
    this call (number `call`) visited, 0 before the first call; scratch[1] (parent) and
    scratch[2] (queue) are work space."""
    stamp = scratch[0]
    parent = scratch[1]
    queue = scratch[2]
    stamp[cur] = call
    parent[cur] = -1
    head = 0
    tail = 1
    queue[0] = cur
    found = -1
    while head < tail and found < 0:
        idx = queue[head]
        head += 1
        for k in range(4):
            nb = idx + step_of[k]
            if ok[nb] and stamp[nb] != call:
                stamp[nb] = call
                parent[nb] = idx
                if pending[nb]:
                    found = nb
                    break
                queue[tail] = nb
                tail += 1
    if found < 0:
        return -1
    count = trace_back(parent, cur, found, seg)
    _reverse(seg, 0, count - 1)  # trace_back writes the route from its end
    return count


@njit(cache=True)
def _tour_walk(allowed, nodes, max_passes, closed):
    """Walk visiting the flat cells `nodes` (nodes[0]: the start, kept first), reordered by 2-opt on
    BFS grid-step distances through `allowed` cells (an open path, or with `closed` a tour back to
    nodes[0]: segment reversals while one lowers the summed distance, at most `max_passes`
    sweeps), joined by shortest paths that keep their heading where a tie allows. Returns the
    flat-index walk; nodes must be mutually reachable."""
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    k = nodes.shape[0]
    ok = allowed.ravel()
    dmap = np.full((k, n), -1, dtype=np.int32)
    queue = np.empty(n, dtype=np.int64)
    for a in range(k):  # BFS from each node, into its row of dmap
        bfs_fill(ok, n_rows, n_cols, nodes[a], dmap[a], queue)
    return _tour_from_rows(n_rows, n_cols, nodes, max_passes, dmap, np.arange(k), closed)


@njit(cache=True)
def _tour_from_rows(n_rows, n_cols, nodes, max_passes, rows, row_of, closed):
    """The 2-opt tour and walk of `_tour_walk`, with the grid-step distances from node a in
    rows[row_of[a]] (its own BFS rows, or the all-cells cache of `_fill_rows`)."""
    n = n_rows * n_cols
    k = nodes.shape[0]
    d = np.empty((k, k), dtype=np.int64)
    for a in range(k):
        for b in range(k):
            d[a, b] = rows[row_of[a], nodes[b]]
    order = np.arange(k)
    for _ in range(max_passes):
        improved = False
        for i in range(1, k - 1):
            for j in range(i + 1, k):
                a, b = order[i - 1], order[i]
                c = order[j]
                delta = d[a, c] - d[a, b]
                if j + 1 < k:
                    e = order[j + 1]
                    delta += d[b, e] - d[c, e]
                elif closed:  # the leg back to the start
                    delta += d[b, order[0]] - d[c, order[0]]
                if delta < 0:
                    _reverse(order, i, j)
                    improved = True
        if not improved:
            break
    legs = k + 1 if closed and k > 1 else k  # with `closed`, leg k returns to order[0]
    total = 1
    for i in range(1, legs):
        total += d[order[i - 1], order[i % k]]
    walk = np.empty(total, dtype=np.int64)
    walk[0] = nodes[order[0]]
    length = 1
    seg = np.empty(n, dtype=np.int64)
    for i in range(1, legs):
        src = row_of[order[i - 1]]
        cur = nodes[order[i % k]]
        steps = rows[src, cur]
        heading = -1
        for s in range(steps):  # descend from the leg's end back to its start
            seg[s] = cur
            cur, heading = _descend(rows[src], cur, heading, n_rows, n_cols)
        for s in range(steps):
            walk[length] = seg[steps - 1 - s]
            length += 1
    return walk[:length]


@njit(cache=True)
def _descend(row, cur, heading, n_rows, n_cols):
    """(next flat cell, its heading 0 up, 1 down, 2 left, 3 right) one step down the distance
    row `row` from `cur` (a 4-neighbour one step nearer the row's source): `heading` kept if it
    leads there, else the first such in that order; (-1, -1) if none does."""
    r = cur // n_cols
    c = cur % n_cols
    for t in range(5):
        q = heading if t == 0 else t - 1
        if q < 0 or (t > 0 and q == heading):
            continue
        rr = r + _DR[q]
        cc = c + _DC[q]
        if 0 <= rr < n_rows and 0 <= cc < n_cols and row[rr * n_cols + cc] == row[cur] - 1:
            return rr * n_cols + cc, q
    return -1, -1


@njit(cache=True)
def _segment_walk(allowed, targets, start_r, start_c, max_passes):
    """Flat-index walk covering `targets` run by run: each maximal run of targets along a row is
    walked end to end in one go (no turns inside), the runs ordered and oriented by nearest-run
    construction and then 2-opt (reversing a block of runs also turns each round), on BFS
    grid-step distances through `allowed` cells between run ends; joined by shortest paths that
    keep their heading where a tie allows. Runs must be reachable from the start."""
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    ok = allowed.ravel()
    ends = _run_ends(ok, targets.ravel(), n_rows, n_cols, start_r * n_cols + start_c)
    k = ends.shape[0]
    # distance maps from every run end (row 2 s + e)
    dmap = np.full((2 * k, n), -1, dtype=np.int32)
    queue = np.empty(n, dtype=np.int64)
    for q in range(2 * k):
        bfs_fill(ok, n_rows, n_cols, ends[q // 2, q % 2], dmap[q], queue)
    return _segment_from_rows(n_rows, n_cols, ends, max_passes, dmap, np.arange(2 * k).reshape(k, 2))


@njit(cache=True)
def _run_ends(ok, tg, n_rows, n_cols, start):
    """(m + 1, 2) flat cells: row 0 the start (both ends), then the first and last cell of every
    maximal run of `tg` and `ok` cells along a row, in flat order."""
    n = n_rows * n_cols
    m = 0
    for i in range(n):
        if tg[i] and ok[i] and (i % n_cols == 0 or not (tg[i - 1] and ok[i - 1])):
            m += 1
    ends = np.empty((m + 1, 2), dtype=np.int64)
    ends[0, 0] = ends[0, 1] = start
    s = 1
    for i in range(n):
        if tg[i] and ok[i] and (i % n_cols == 0 or not (tg[i - 1] and ok[i - 1])):
            j = i
            while (j + 1) % n_cols != 0 and tg[j + 1] and ok[j + 1]:
                j += 1
            ends[s, 0] = i
            ends[s, 1] = j
            s += 1
    return ends


@njit(cache=True)
def _segment_from_rows(n_rows, n_cols, ends, max_passes, rows, row_of):
    """The run ordering and walk of `_segment_walk` over the run `ends`, with the grid-step
    distances from end e of run r in rows[row_of[r, e]] (its own BFS rows, or the all-cells cache
    of `_fill_rows`)."""
    k = ends.shape[0]
    # nearest-run construction: order[p] = run, orient[run] = end entered
    order = np.empty(k, dtype=np.int64)
    orient = np.zeros(k, dtype=np.int64)
    used = np.zeros(k, dtype=np.bool_)
    order[0] = 0
    used[0] = True
    cur = ends[0, 0]
    for p in range(1, k):
        best, best_d, best_e = -1, 1 << 60, 0
        for r in range(1, k):
            if used[r]:
                continue
            for e in range(2):
                dd = rows[row_of[r, e], cur]
                if 0 <= dd < best_d:
                    best, best_d, best_e = r, dd, e
        if best < 0:
            return np.empty(0, dtype=np.int64)
        order[p] = best
        orient[best] = best_e
        used[best] = True
        cur = ends[best, 1 - best_e]
    # 2-opt over blocks of runs (a block of one only turns that run round)
    for _ in range(max_passes):
        improved = False
        for i in range(1, k):
            for j in range(i, k):
                a = order[i - 1]
                b = order[i]
                c = order[j]
                exit_a = ends[a, 1 - orient[a]] if i - 1 > 0 else ends[0, 0]
                delta = rows[row_of[c, 1 - orient[c]], exit_a] - rows[row_of[b, orient[b]], exit_a]
                if j + 1 < k:
                    e = order[j + 1]
                    entry_e = row_of[e, orient[e]]
                    delta += rows[entry_e, ends[b, orient[b]]] - rows[entry_e, ends[c, 1 - orient[c]]]
                if delta < 0:
                    for p in range(i, j + 1):
                        orient[order[p]] = 1 - orient[order[p]]
                    _reverse(order, i, j)
                    improved = True
        if not improved:
            break
    # the walk
    total = 1
    cur = ends[0, 0]
    for p in range(1, k):
        r = order[p]
        total += rows[row_of[r, orient[r]], cur] + (ends[r, 1] - ends[r, 0])
        cur = ends[r, 1 - orient[r]]
    walk = np.empty(total, dtype=np.int64)
    walk[0] = ends[0, 0]
    length = 1
    cur = ends[0, 0]
    heading = -1
    for p in range(1, k):
        r = order[p]
        goal = row_of[r, orient[r]]
        while rows[goal, cur] > 0:  # descend towards the run's entry, keeping the heading if possible
            cur, heading = _descend(rows[goal], cur, heading, n_rows, n_cols)
            walk[length] = cur
            length += 1
        step = 1 if orient[r] == 0 else -1
        heading = 3 if step == 1 else 2
        while cur != ends[r, 1 - orient[r]]:
            cur += step
            walk[length] = cur
            length += 1
    return walk[:length]


@njit(cache=True)
def _fill_rows(ok, n_rows, n_cols, dist, done, srcs):
    """Distance rows on demand: for each flat cell s of `srcs` whose row is not `done` yet, write
    into dist[s] (which holds -1 everywhere until then) the grid steps from s (0 at s, whether or
    not it is `ok`) to every flat cell through `ok` cells (-1 where unreachable), by the package's
    one BFS (`semcov.core.gridsearch.bfs_fill`), and mark it done; a row, once computed, serves
    every later walk of the same robot and frame."""
    queue = np.empty(n_rows * n_cols, dtype=np.int64)
    for p in range(srcs.shape[0]):
        src = srcs[p]
        if done[src]:
            continue
        bfs_fill(ok, n_rows, n_cols, src, dist[src], queue)
        done[src] = True


@njit(cache=True)
def _tour_walk_cached(allowed, nodes, max_passes, dist, done, closed):
    """`_tour_walk` with its distance maps taken from (and added to) the all-cells cache
    `dist` / `done` of `_fill_rows` for this `allowed` grid: the same walk, without the BFS from
    every node on every call."""
    n_rows, n_cols = allowed.shape
    _fill_rows(allowed.ravel(), n_rows, n_cols, dist, done, nodes)
    return _tour_from_rows(n_rows, n_cols, nodes, max_passes, dist, nodes, closed)


@njit(cache=True)
def _segment_walk_cached(allowed, targets, start_r, start_c, max_passes, dist, done):
    """`_segment_walk` with its distance maps taken from (and added to) the all-cells cache
    `dist` / `done` of `_fill_rows` for this `allowed` grid (in this frame): the same walk."""
    n_rows, n_cols = allowed.shape
    ok = allowed.ravel()
    ends = _run_ends(ok, targets.ravel(), n_rows, n_cols, start_r * n_cols + start_c)
    _fill_rows(ok, n_rows, n_cols, dist, done, ends.ravel())
    return _segment_from_rows(n_rows, n_cols, ends, max_passes, dist, ends)


@njit(cache=True)
def close_flat(allowed, flat, start):
    """The flat-index walk `flat` (through `allowed` cells, an (R, C) bool grid) with a shortest
    way back to the flat cell `start` appended (the package's BFS from `start`, descended from
    the walk's last cell keeping its last heading where a tie allows); `flat` itself if it already
    ends there. The last cell must be reachable from `start`."""
    n_rows, n_cols = allowed.shape
    home = np.full(n_rows * n_cols, -1, dtype=np.int32)
    queue = np.empty(n_rows * n_cols, dtype=np.int64)
    bfs_fill(allowed.ravel(), n_rows, n_cols, start, home, queue)
    cur = flat[-1]
    steps = home[cur]
    out = np.empty(flat.shape[0] + max(steps, 0), dtype=np.int64)
    out[:flat.shape[0]] = flat
    heading = -1
    if flat.shape[0] >= 2:
        d = flat[-1] - flat[-2]
        heading = 0 if d == -n_cols else (1 if d == n_cols else (2 if d == -1 else 3))
    for s in range(steps):
        cur, heading = _descend(home, cur, heading, n_rows, n_cols)
        out[flat.shape[0] + s] = cur
    return out
