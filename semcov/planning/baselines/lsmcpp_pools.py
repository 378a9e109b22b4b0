"""LS-MCPP's operator pools (`semcov.planning.baselines.lsmcpp`): which boundary edits a
solution admits, with their priorities, and how one is drawn.

Pools: 0 grow, 1 deduplicate, 2 exchange, held in one `Pools` (a NamedTuple of arrays the compiled
search fills in place). Whole-cell operators (`cell_pools`) edit one terrain vertex; half-cell
operators (`half_pools`, the published ones) edit a pair of sibling sub-vertices under the rules of
the block comment before `pair_subs`. Neighbours are visited in the order of
`semcov.core.gridsearch.NEIGHBOUR_DR` (up, down, left, right).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from semcov.core.gridsearch import NEIGHBOUR_DC, NEIGHBOUR_DR


class Pools(NamedTuple):
    """The three operator pools, filled in place by `fill_pools` (row = pool: 0 grow,
    1 deduplicate, 2 exchange; column m < counts[pool] = one operator).

    Attributes:
        op_i: (3, cap) int64 robot whose set the operator edits (the receiver of an exchange).
        op_j: (3, cap) int64 giving robot of an exchange, -1 otherwise.
        op_p: (3, cap) int64 vertex: a flat cell index (whole cells) or a pair id (half cells).
        prio: (3, cap) float priority (lower is drawn more often).
        counts: (3,) int64 operators in each pool.
    """

    op_i: np.ndarray
    op_j: np.ndarray
    op_p: np.ndarray
    prio: np.ndarray
    counts: np.ndarray


@njit(cache=True)
def new_pools(n_robots, n_rows, n_cols, half):
    """Empty pools large enough for every operator of `n_robots` sets on an n_rows x n_cols
    terrain graph (four pair ids per cell when `half`)."""
    cap = n_robots * n_robots * (4 if half else 1) * n_rows * n_cols + 1
    return Pools(np.empty((3, cap), dtype=np.int64), np.empty((3, cap), dtype=np.int64),
                 np.empty((3, cap), dtype=np.int64), np.empty((3, cap)), np.zeros(3, dtype=np.int64))


@njit(cache=True)
def _push(pools, pool, i, j, p, priority):
    """Append operator (i, j, p) with `priority` to pool `pool`."""
    m = pools.counts[pool]
    pools.op_i[pool, m] = i
    pools.op_j[pool, m] = j
    pools.op_p[pool, m] = p
    pools.prio[pool, m] = priority
    pools.counts[pool] += 1


@njit(cache=True)
def take(pools, pool, k):
    """Remove operator k of pool `pool` (the last one takes its place); returns its (i, j, p)."""
    i = pools.op_i[pool, k]
    j = pools.op_j[pool, k]
    p = pools.op_p[pool, k]
    last = pools.counts[pool] - 1
    pools.op_i[pool, k] = pools.op_i[pool, last]
    pools.op_j[pool, k] = pools.op_j[pool, last]
    pools.op_p[pool, k] = pools.op_p[pool, last]
    pools.prio[pool, k] = pools.prio[pool, last]
    pools.counts[pool] = last
    return i, j, p


@njit(cache=True)
def articulation(mask, root_r, root_c):
    """(R, C) bool articulation vertices of the 4-connected subgraph induced by `mask`, within the
    component holding the root (iterative Tarjan, neighbours in the order of
    `semcov.core.gridsearch.NEIGHBOUR_DR`). Removing any other vertex of that component keeps
    it connected."""
    n_rows, n_cols = mask.shape
    n = n_rows * n_cols
    disc = np.full(n, -1, dtype=np.int64)
    low = np.zeros(n, dtype=np.int64)
    par = np.full(n, -1, dtype=np.int64)
    nxt = np.zeros(n, dtype=np.int64)
    child_count = np.zeros(n, dtype=np.int64)
    out = np.zeros((n_rows, n_cols), dtype=np.bool_)
    stack = np.empty(n, dtype=np.int64)
    root = root_r * n_cols + root_c
    if not mask[root_r, root_c]:
        return out
    t = 0
    disc[root] = t
    low[root] = t
    t += 1
    top = 0
    stack[0] = root
    while top >= 0:
        v = stack[top]
        r = v // n_cols
        c = v % n_cols
        if nxt[v] < 4:
            k = nxt[v]
            nxt[v] += 1
            rr = r + NEIGHBOUR_DR[k]
            cc = c + NEIGHBOUR_DC[k]
            if 0 <= rr < n_rows and 0 <= cc < n_cols and mask[rr, cc]:
                u = rr * n_cols + cc
                if disc[u] < 0:
                    par[u] = v
                    disc[u] = t
                    low[u] = t
                    t += 1
                    child_count[v] += 1
                    top += 1
                    stack[top] = u
                elif u != par[v]:
                    low[v] = min(low[v], disc[u])
        else:
            top -= 1
            p = par[v]
            if p >= 0:
                low[p] = min(low[p], low[v])
                if par[p] >= 0 and low[v] >= disc[p]:
                    out[p // n_cols, p % n_cols] = True
    if child_count[root] > 1:
        out[root_r, root_c] = True
    return out


@njit(cache=True)
def removable_cells(mask, r, c):
    """Vertices of `mask` whose removal keeps it connected, other than the start (r, c)."""
    m = mask & ~articulation(mask, r, c)
    m[r, c] = False
    return m


@njit(cache=True)
def _is_border(sets, i, graph, r, c):
    """True if (r, c) is a vertex of `graph` outside set i with a 4-neighbour in set i."""
    n_rows, n_cols = graph.shape
    if sets[i, r, c] or not graph[r, c]:
        return False
    return ((r > 0 and sets[i, r - 1, c]) or (r + 1 < n_rows and sets[i, r + 1, c])
            or (c > 0 and sets[i, r, c - 1]) or (c + 1 < n_cols and sets[i, r, c + 1]))


@njit(cache=True)
def choose_pool(counts, rho, uniform_pools):
    """Roulette wheel over the non-empty operator pools (weights exp(rho), or equal); -1 if all are empty."""
    total_w = 0.0
    for p in range(3):
        if counts[p] > 0:
            total_w += 1.0 if uniform_pools else np.exp(rho[p])
    if total_w == 0.0:
        return -1
    x = np.random.random() * total_w
    pool = -1
    acc = 0.0
    for p in range(3):
        if counts[p] > 0:
            acc += 1.0 if uniform_pools else np.exp(rho[p])
            pool = p
            if x < acc:
                break
    return pool


@njit(cache=True)
def pick(prio, count, uniform):
    """Index drawn with probability softmax(-prio[:count]), or uniformly if `uniform`."""
    if uniform:
        return min(int(np.random.random() * count), count - 1)
    lo = prio[0]
    for k in range(count):
        lo = min(lo, prio[k])
    total = 0.0
    for k in range(count):
        total += np.exp(-(prio[k] - lo))
    x = np.random.random() * total
    acc = 0.0
    for k in range(count):
        acc += np.exp(-(prio[k] - lo))
        if x < acc:
            return k
    return count - 1


@njit(cache=True)
def cell_pools(state, graph, pools):
    """The three whole-cell operator pools in one pass (`state`: the search's `SearchState`,
    `graph`: its `SearchGraph`); an operator's vertex is a flat cell index."""
    sets = state.sets
    dup = state.dup
    costs = state.costs
    removable = state.removable
    n, n_rows, n_cols = sets.shape
    avg = costs.mean()
    pools.counts[:] = 0
    for i in range(n):
        below = costs[i] <= avg
        for r in range(n_rows):
            for c in range(n_cols):
                cell = r * n_cols + c
                if below:
                    if _is_border(sets, i, graph.graph, r, c):
                        _push(pools, 0, i, -1, cell, costs[i] * n + dup[r, c])
                        for j in range(n):
                            if j != i and removable[j, r, c]:
                                _push(pools, 2, i, j, cell, costs[i] - costs[j])
                elif removable[i, r, c] and dup[r, c] >= 2:
                    _push(pools, 1, i, -1, cell, -costs[i] * n - dup[r, c])


# ---------------------------------------------------------------------------------------------
# Half-cell (sub-vertex) granularity: the published operators.
#
# Robot i holds a sub-vertex set D_i on the (2R, 2C) sub-grid (semcov.planning.baselines.estc). Operators
# add or remove a *pair* of sibling sub-vertices of one cell: pair id = 4 * cell + side, side 0 the
# top pair, 1 the bottom pair, 2 the left pair, 3 the right pair.
# - grow (i, pair): both outside D_i and the parallel pair next to it (across the pair's long
#   side, in this cell or the neighbour) is in D_i; priority cost_i * N + mean dup;
# - deduplicate (i, pair): both in D_i and covered by another robot, neither is i's start
#   sub-vertex, and the pair is removable: always in a partly covered cell; in a complete cell only
#   where the remaining half faces a complete cell, the removed half faces no sub-vertex of D_i and
#   each side neighbour present is complete along with its diagonal on the remaining side (the
#   reference's local rule, which keeps the ESTC shape); priority -cost_i * N - mean dup;
# - exchange (i <- j, pair): a grow pair of i that is in D_j and removable from j (same rule, not
#   j's start); priority cost_i - cost_j.
# Costs are ESTC tour lengths; priorities and temperatures use the reference's unit (a half-cell
# move costs 1/4 of a unit-weight cell). A removal that would disconnect D_i is refused when it is
# evaluated. A sampled operator leaves its pool; pools are rebuilt after every accepted move.
# ---------------------------------------------------------------------------------------------


@njit(cache=True)
def pair_subs(p, n_cols):
    """Sub-vertices (ya, xa, yb, xb) of pair id p."""
    cell = p // 4
    side = p % 4
    y = 2 * (cell // n_cols)
    x = 2 * (cell % n_cols)
    if side == 0:
        return y, x, y, x + 1
    if side == 1:
        return y + 1, x, y + 1, x + 1
    if side == 2:
        return y, x, y + 1, x
    return y, x + 1, y + 1, x + 1


@njit(cache=True)
def _grow_ok(sub, full, p, n_cols):
    """Pair p may join `sub`: both sub-vertices are vertices (`full`) outside `sub`, and the parallel
    pair beside it is in `sub`."""
    h, w = sub.shape
    ya, xa, yb, xb = pair_subs(p, n_cols)
    if sub[ya, xa] or sub[yb, xb] or not (full[ya, xa] and full[yb, xb]):
        return False
    if ya == yb:  # horizontal pair: parallel pairs above and below
        for dy in (-1, 1):
            y = ya + dy
            if 0 <= y < h and sub[y, xa] and sub[y, xb]:
                return True
    else:
        for dx in (-1, 1):
            x = xa + dx
            if 0 <= x < w and sub[ya, x] and sub[yb, x]:
                return True
    return False


@njit(cache=True)
def _occupied(cnt, r, c):
    return 0 <= r < cnt.shape[0] and 0 <= c < cnt.shape[1] and cnt[r, c] > 0


@njit(cache=True)
def _complete(cnt, r, c):
    return 0 <= r < cnt.shape[0] and 0 <= c < cnt.shape[1] and cnt[r, c] == 4


@njit(cache=True)
def removable_pair(sub, cnt, p, n_cols, sy, sx):
    """Pair p is in `sub`, avoids the start (sy, sx) and passes the local removal rule."""
    ya, xa, yb, xb = pair_subs(p, n_cols)
    if not (sub[ya, xa] and sub[yb, xb]):
        return False
    if (ya == sy and xa == sx) or (yb == sy and xb == sx):
        return False
    r = (p // 4) // n_cols
    c = (p // 4) % n_cols
    if cnt[r, c] < 4:
        return True
    side = p % 4
    if side <= 1:  # top / bottom pair removed: near is above / below
        dn = -1 if side == 0 else 1
        if not _complete(cnt, r - dn, c) or _occupied(cnt, r + dn, c):
            return False
        for dc in (-1, 1):
            if _occupied(cnt, r, c + dc) and not (_complete(cnt, r, c + dc) and _complete(cnt, r - dn, c + dc)):
                return False
    else:
        dn = -1 if side == 2 else 1
        if not _complete(cnt, r, c - dn) or _occupied(cnt, r, c + dn):
            return False
        for dr in (-1, 1):
            if _occupied(cnt, r + dr, c) and not (_complete(cnt, r + dr, c) and _complete(cnt, r + dr, c - dn)):
                return False
    return True



@njit(cache=True)
def half_pools(state, graph, unit, pools):
    """The three pair operator pools in one pass; an operator's vertex is a pair id; `graph.starts`
    are start sub-vertices and `unit` one unit-weight move in the cost's unit."""
    subs = state.sets
    cnt = state.cnt
    dup = state.dup
    full = graph.full
    starts = graph.starts
    n, h, w = subs.shape
    n_rows = h // 2
    n_cols = w // 2
    units = state.costs / unit
    avg = units.mean()
    pools.counts[:] = 0
    for i in range(n):
        below = units[i] <= avg
        sy = starts[i, 0]
        sx = starts[i, 1]
        for r in range(n_rows):
            for c in range(n_cols):
                if not graph.graph[r, c]:
                    continue
                if below:
                    # a grow pair lies outside D_i next to it: not in a complete cell, not far away
                    if cnt[i, r, c] == 4:
                        continue
                    if cnt[i, r, c] == 0 and not (_occupied(cnt[i], r - 1, c) or _occupied(cnt[i], r + 1, c)
                                                  or _occupied(cnt[i], r, c - 1) or _occupied(cnt[i], r, c + 1)):
                        continue
                elif cnt[i, r, c] < 2:
                    continue
                for side in range(4):
                    p = 4 * (r * n_cols + c) + side
                    ya, xa, yb, xb = pair_subs(p, n_cols)
                    mdup = 0.5 * (dup[ya, xa] + dup[yb, xb])
                    if below:
                        if _grow_ok(subs[i], full, p, n_cols):
                            _push(pools, 0, i, -1, p, units[i] * n + mdup)
                            for j in range(n):
                                if j != i and removable_pair(subs[j], cnt[j], p, n_cols, starts[j, 0], starts[j, 1]):
                                    _push(pools, 2, i, j, p, units[i] - units[j])
                    elif dup[ya, xa] >= 2 and dup[yb, xb] >= 2 and removable_pair(subs[i], cnt[i], p, n_cols, sy, sx):
                        _push(pools, 1, i, -1, p, -units[i] * n - mdup)


@njit(cache=True)
def fill_pools(state, graph, config, pools):
    """Rebuild `pools` for the current `state` at the granularity of `config` (a `SearchConfig`)."""
    if config.half:
        half_pools(state, graph, config.unit, pools)
    else:
        cell_pools(state, graph, pools)
