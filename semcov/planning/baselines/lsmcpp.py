"""LS-MCPP: local search over boundary-editing operators (Tang and Ma, AAAI 2024), from MFC.

A solution gives each robot i a connected vertex set V_i of the shared terrain graph holding its
start; together the sets cover every vertex of the rooted components (they may overlap). Robot i's
path is the STC tour of a spanning tree of V_i; with whole, unit-weight cells its cost is
2(|V_i| - 1) cell moves whatever the tree, and the makespan tau is the largest cost.

Operators edit the boundaries of the sets:
- grow (i, v): add a vertex v adjacent to V_i (possibly covered by others, creating a duplicate);
  proposed for robots whose cost is at most the mean cost; priority cost_i * N + dup(v);
- deduplicate (i, v): drop from V_i a vertex other robots also cover, if V_i stays connected and v
  is not i's start; proposed for robots above the mean cost; priority -cost_i * N - dup(v);
- exchange (i <- j, v): move a vertex v of V_j adjacent to V_i from j to i, if V_j stays connected
  and v is not j's start; proposed for receivers at most the mean cost; priority cost_i - cost_j.
Within a pool an operator is drawn with probability softmax(-priority); the pool is drawn by a
roulette wheel over weights rho (softmax), updated rho <- (1 - gamma) rho + gamma max(tau -
tau_new, 0) after each draw. Acceptance is simulated annealing: always when tau does not grow,
otherwise with probability exp(-(tau_new - tau) / T); the temperature decays T <- alpha T on each
accepted move, alpha = (t_final / t0)^(1 / iterations). Every `forced_dedup_every` iterations, and
whenever a new best makespan is reached, duplicates are removed greedily (most costly robot
first) as long as connectivity allows. The best solution seen is returned, so the makespan never
exceeds that of the MFC initial solution.

Granularity (`granularity`): "half" (the default) is the published version. Each cell is four
half-cell sub-vertices (the robot footprint is half a cell), the operators add or remove pairs of
sibling sub-vertices of one cell, and a robot's cost is the length of its extended-STC tour
(`semcov.planning.baselines.estc`) in half-cell moves, so a cell may end up half covered by each of two
robots (it is then allocated to both: allocation = unique cells of each walk). "cell" edits whole
cells (all four sub-vertices at once), where ESTC reduces to STC and the cost is 2(|V_i| - 1) cell
moves. The description above is written for cells; the half-cell rules are in the comment block
before `_pair_subs`. Both granularities run one search loop, `_search` (through `local_search`),
which differs between them only where the block comment and its docstring say.

Mapping (`mapping`): "cell" (the default) makes every semantic cell a terrain vertex with four
half-cell sub-vertices, as above. "subcell" maps the grid as the public reso1 / LS-MCPP code does:
every known cell is a sub-vertex, the terrain graph is their 2 x 2 contraction
(`semcov.planning.baselines.subcell`), the initial solution is MFC's cover under the same mapping, the
operators edit pairs of sibling sub-vertices (granularity "half" only) that exist in the map, a
robot starts on its start cell's own sub-vertex, costs are ESTC tour lengths in map-cell moves
(priorities and temperatures in those moves, one move = 1), and the walks are the tours themselves.
Two robots starting in one terrain vertex fail with "incompatible_roots", as the public code does.
"""

from __future__ import annotations

import time
from typing import Any, Sequence

import numpy as np
from numba import njit

from semcov.planning.baselines.common import require_distinct_roots, rooted_part, roots, terrain_graph, walk_plan
from semcov.planning.baselines.estc import estc_cost, estc_tour, tour_cells
from semcov.planning.baselines.mfc import MAPPINGS, cover_plan, rooted_tree_cover
from semcov.planning.baselines.subcell import build_terrain, subcell_tours, weighted_tree_cover
from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import NEIGHBOUR_DC, NEIGHBOUR_DR, bfs_fill
from semcov.core.plans import Plan, PlannerFailure
from semcov.core.team import Robot

NAME = "lsmcpp"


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
def _removable(mask, r, c):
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
def _choose_pool(counts, rho, uniform_pools):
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
def _pick(prio, count, uniform):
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
def _forced_dedup(sets, dup, sizes, removable, starts):
    """Drop duplicated vertices greedily, most costly robot first, keeping every set connected."""
    n, n_rows, n_cols = sets.shape
    order = np.argsort(-sizes, kind="mergesort")
    for i in order:
        changed = True
        while changed:
            changed = False
            for r in range(n_rows):
                for c in range(n_cols):
                    if removable[i, r, c] and dup[r, c] >= 2:
                        sets[i, r, c] = False
                        dup[r, c] -= 1
                        sizes[i] -= 1
                        removable[i] = _removable(sets[i], starts[i, 0], starts[i, 1])
                        changed = True
                        break
                if changed:
                    break


@njit(cache=True)
def _cell_pools(sets, graph, dup, costs, removable, op_i, op_j, op_p, prio, counts):
    """The three whole-cell operator pools (0 grow, 1 deduplicate, 2 exchange) in one pass; an
    operator's vertex is a flat cell index."""
    n, n_rows, n_cols = sets.shape
    avg = costs.mean()
    counts[:] = 0
    for i in range(n):
        below = costs[i] <= avg
        for r in range(n_rows):
            for c in range(n_cols):
                cell = r * n_cols + c
                if below:
                    if _is_border(sets, i, graph, r, c):
                        m = counts[0]
                        op_i[0, m] = i
                        op_j[0, m] = -1
                        op_p[0, m] = cell
                        prio[0, m] = costs[i] * n + dup[r, c]
                        counts[0] += 1
                        for j in range(n):
                            if j != i and removable[j, r, c]:
                                m = counts[2]
                                op_i[2, m] = i
                                op_j[2, m] = j
                                op_p[2, m] = cell
                                prio[2, m] = costs[i] - costs[j]
                                counts[2] += 1
                elif removable[i, r, c] and dup[r, c] >= 2:
                    m = counts[1]
                    op_i[1, m] = i
                    op_j[1, m] = -1
                    op_p[1, m] = cell
                    prio[1, m] = -costs[i] * n - dup[r, c]
                    counts[1] += 1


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
def _pair_subs(p, n_cols):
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
    ya, xa, yb, xb = _pair_subs(p, n_cols)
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
def _removable_pair(sub, cnt, p, n_cols, sy, sx):
    """Pair p is in `sub`, avoids the start (sy, sx) and passes the local removal rule."""
    ya, xa, yb, xb = _pair_subs(p, n_cols)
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
def _connected(sub, sy, sx, total, queue, seen):
    """True if the 4-connected component of (sy, sx) in `sub` holds all `total` sub-vertices
    (`semcov.core.gridsearch.bfs_fill`; `queue` int64 and `seen` int32 scratch of sub.size)."""
    h, w = sub.shape
    seen[:] = -1
    return bfs_fill(sub.ravel(), h, w, sy * w + sx, seen, queue) == total


@njit(cache=True)
def _set_pair(sub, cnt, p, n_cols, value):
    ya, xa, yb, xb = _pair_subs(p, n_cols)
    k = 1 if value else -1
    sub[ya, xa] = value
    sub[yb, xb] = value
    cnt[ya // 2, xa // 2] += 2 * k


@njit(cache=True)
def _try_cost(sub, cnt, p, n_cols, add, sy, sx, size, queue, seen):
    """ESTC cost of `sub` with pair p added (or removed); -1 if a removal disconnects it. `sub`
    and `cnt` are restored."""
    _set_pair(sub, cnt, p, n_cols, add)
    ok = True
    if not add:
        ok = _connected(sub, sy, sx, size - 2, queue, seen)
    cost = estc_cost(sub) if ok else -1
    _set_pair(sub, cnt, p, n_cols, not add)
    return cost


@njit(cache=True)
def _half_pools(subs, cnt, dup, costs, unit, graph, full, starts, op_i, op_j, op_p, prio, counts):
    """The three pair operator pools in one pass; an operator's vertex is a pair id; `starts` are
    start sub-vertices."""
    n, h, w = subs.shape
    n_rows = h // 2
    n_cols = w // 2
    units = costs / unit
    avg = units.mean()
    counts[:] = 0
    for i in range(n):
        below = units[i] <= avg
        sy = starts[i, 0]
        sx = starts[i, 1]
        for r in range(n_rows):
            for c in range(n_cols):
                if not graph[r, c]:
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
                    ya, xa, yb, xb = _pair_subs(p, n_cols)
                    mdup = 0.5 * (dup[ya, xa] + dup[yb, xb])
                    if below:
                        if _grow_ok(subs[i], full, p, n_cols):
                            m = counts[0]
                            op_i[0, m] = i
                            op_j[0, m] = -1
                            op_p[0, m] = p
                            prio[0, m] = units[i] * n + mdup
                            counts[0] += 1
                            for j in range(n):
                                if j != i and _removable_pair(subs[j], cnt[j], p, n_cols, starts[j, 0], starts[j, 1]):
                                    m = counts[2]
                                    op_i[2, m] = i
                                    op_j[2, m] = j
                                    op_p[2, m] = p
                                    prio[2, m] = units[i] - units[j]
                                    counts[2] += 1
                    elif dup[ya, xa] >= 2 and dup[yb, xb] >= 2 and _removable_pair(subs[i], cnt[i], p, n_cols, sy, sx):
                        m = counts[1]
                        op_i[1, m] = i
                        op_j[1, m] = -1
                        op_p[1, m] = p
                        prio[1, m] = -units[i] * n - mdup
                        counts[1] += 1


@njit(cache=True)
def _forced_dedup_half(subs, cnt, dup, sizes, costs, starts, queue, seen):
    """Remove duplicated removable pairs greedily, most costly robot first, the most duplicated pair
    first, as long as each set stays connected; costs are updated. `starts` are start sub-vertices."""
    n, h, w = subs.shape
    n_cols = w // 2
    order = np.argsort(-costs, kind="mergesort")
    for i in order:
        sy = starts[i, 0]
        sx = starts[i, 1]
        refused = np.zeros(h * w, dtype=np.bool_)  # pair ids < 4 * R * C = h * w
        while True:
            best_p = -1
            best_d = -1.0
            for p in range(h * w):
                if refused[p]:
                    continue
                ya, xa, yb, xb = _pair_subs(p, n_cols)
                if dup[ya, xa] < 2 or dup[yb, xb] < 2:
                    continue
                if not _removable_pair(subs[i], cnt[i], p, n_cols, sy, sx):
                    continue
                d = 0.5 * (dup[ya, xa] + dup[yb, xb])
                if d > best_d:
                    best_d = d
                    best_p = p
            if best_p < 0:
                break
            _set_pair(subs[i], cnt[i], best_p, n_cols, False)
            if _connected(subs[i], sy, sx, sizes[i] - 2, queue, seen):
                ya, xa, yb, xb = _pair_subs(best_p, n_cols)
                dup[ya, xa] -= 1
                dup[yb, xb] -= 1
                sizes[i] -= 2
            else:
                _set_pair(subs[i], cnt[i], best_p, n_cols, True)
                refused[best_p] = True
        costs[i] = estc_cost(subs[i])


@njit(cache=True)
def _fill_pools(half, unit, sets, cnt, dup, costs, removable, graph, full, starts, op_i, op_j, op_p, prio, counts):
    if half:
        _half_pools(sets, cnt, dup, costs, unit, graph, full, starts, op_i, op_j, op_p, prio, counts)
    else:
        _cell_pools(sets, graph, dup, costs, removable, op_i, op_j, op_p, prio, counts)


@njit(cache=True)
def _search(sets, graph, full, starts, half, unit, iterations, dedup_every, t0, alpha, gamma, seed, uniform_ops, uniform_pools):
    """The LS-MCPP loop, for both granularities (module docstring and the block comment above).

    Args:
        sets: (N, H, W) bool initial sets: cells (H, W = R, C) when `half` is False, sub-vertices
            (H, W = 2R, 2C) when it is True.
        graph: (R, C) bool terrain vertices; full: (H, W) bool vertices a set may hold.
        starts: (N, 2) int64 start of each robot at the sets' resolution (a cell or a sub-vertex).
        unit: cost of one unit-weight move in the cost's unit; priorities, the roulette reward and
            the annealing delta are costs divided by it.
    Returns (best sets, iterations run, accepted moves, refused removals, initial makespan, best
    makespan); makespans in cell moves (whole cells) or half-cell moves (half).

    What differs between the granularities (everything else is one code path): the operators
    (whole cells, removable where no articulation vertex; sibling pairs under the local rule, a
    disconnecting removal refused when evaluated), the cost (2(|V_i| - 1) cell moves; the ESTC
    tour length in half-cell moves, scored in units of 1/4), the pools (rebuilt every iteration;
    rebuilt after each accepted move, a sampled operator leaving its pool), acceptance of a move
    that leaves tau unchanged (without, or with, a random draw; both accept) and the order of the
    forced deduplication (by set size; by cost).
    """
    np.random.seed(seed)
    n, h, w = sets.shape
    n_rows, n_cols = graph.shape
    side = 2 if half else 1  # vertices per cell side
    sets = sets.copy()
    dup = np.zeros((h, w), dtype=np.int64)
    cnt = np.zeros((n, n_rows, n_cols), dtype=np.int64)  # sub-vertices of each set per cell (half)
    sizes = np.zeros(n, dtype=np.int64)
    costs = np.zeros(n)
    removable = np.zeros((n, n_rows, n_cols), dtype=np.bool_)  # removable cells (whole cells)
    for i in range(n):
        for y in range(h):
            for x in range(w):
                if sets[i, y, x]:
                    dup[y, x] += 1
                    cnt[i, y // side, x // side] += 1
                    sizes[i] += 1
        if half:
            costs[i] = estc_cost(sets[i])
        else:
            removable[i] = _removable(sets[i], starts[i, 0], starts[i, 1])
    if not half:
        costs = 2.0 * (sizes - 1)
    queue = np.empty(h * w, dtype=np.int64)
    seen = np.empty(h * w, dtype=np.int32)
    cap = n * n * (4 if half else 1) * n_rows * n_cols + 1
    op_i = np.empty((3, cap), dtype=np.int64)
    op_j = np.empty((3, cap), dtype=np.int64)
    op_p = np.empty((3, cap), dtype=np.int64)
    prio = np.empty((3, cap))
    counts = np.zeros(3, dtype=np.int64)
    rho = np.ones(3)
    tau = costs.max()
    tau0 = tau
    best = sets.copy()
    best_tau = tau
    temp = t0
    accepted = 0
    refused = 0
    it = 0
    _fill_pools(half, unit, sets, cnt, dup, costs, removable, graph, full, starts, op_i, op_j, op_p, prio, counts)
    while it < iterations:
        pool = _choose_pool(counts, rho, uniform_pools)
        if pool < 0:
            break
        k = _pick(prio[pool], counts[pool], uniform_ops)
        i = op_i[pool, k]
        j = op_j[pool, k]
        p = op_p[pool, k]
        # the sampled operator leaves its pool
        last = counts[pool] - 1
        op_i[pool, k] = op_i[pool, last]
        op_j[pool, k] = op_j[pool, last]
        op_p[pool, k] = op_p[pool, last]
        prio[pool, k] = prio[pool, last]
        counts[pool] = last
        it += 1
        new_costs = costs.copy()
        valid = True
        if half:
            if pool == 0:
                new_costs[i] = _try_cost(sets[i], cnt[i], p, n_cols, True, 0, 0, sizes[i], queue, seen)
            elif pool == 1:
                c1 = _try_cost(sets[i], cnt[i], p, n_cols, False, starts[i, 0], starts[i, 1], sizes[i], queue, seen)
                valid = c1 >= 0
                new_costs[i] = c1
            else:
                c2 = _try_cost(sets[j], cnt[j], p, n_cols, False, starts[j, 0], starts[j, 1], sizes[j], queue, seen)
                valid = c2 >= 0
                new_costs[j] = c2
                if valid:
                    new_costs[i] = _try_cost(sets[i], cnt[i], p, n_cols, True, 0, 0, sizes[i], queue, seen)
        elif pool == 0:
            new_costs[i] += 2.0
        elif pool == 1:
            new_costs[i] -= 2.0
        else:
            new_costs[i] += 2.0
            new_costs[j] -= 2.0
        if not valid:
            refused += 1
            continue
        new_tau = new_costs.max()
        if not uniform_pools:
            rho[pool] = (1.0 - gamma) * rho[pool] + gamma * max((tau - new_tau) / unit, 0.0)
        delta = (new_tau - tau) / unit
        accept = delta < 0 or (delta == 0 and not half) or np.random.random() < np.exp(-delta / temp)
        if accept:
            if half:
                ya, xa, yb, xb = _pair_subs(p, n_cols)
                if pool == 0:
                    _set_pair(sets[i], cnt[i], p, n_cols, True)
                    dup[ya, xa] += 1
                    dup[yb, xb] += 1
                    sizes[i] += 2
                elif pool == 1:
                    _set_pair(sets[i], cnt[i], p, n_cols, False)
                    dup[ya, xa] -= 1
                    dup[yb, xb] -= 1
                    sizes[i] -= 2
                else:
                    _set_pair(sets[i], cnt[i], p, n_cols, True)
                    _set_pair(sets[j], cnt[j], p, n_cols, False)
                    sizes[i] += 2
                    sizes[j] -= 2
                costs = new_costs
            else:
                r = p // n_cols
                c = p % n_cols
                if pool == 0:
                    sets[i, r, c] = True
                    dup[r, c] += 1
                    sizes[i] += 1
                elif pool == 1:
                    sets[i, r, c] = False
                    dup[r, c] -= 1
                    sizes[i] -= 1
                else:
                    sets[i, r, c] = True
                    sets[j, r, c] = False
                    sizes[i] += 1
                    sizes[j] -= 1
                    removable[j] = _removable(sets[j], starts[j, 0], starts[j, 1])
                removable[i] = _removable(sets[i], starts[i, 0], starts[i, 1])
            accepted += 1
            temp *= alpha
            if it % dedup_every == 0 or new_tau < best_tau:
                if half:
                    _forced_dedup_half(sets, cnt, dup, sizes, costs, starts, queue, seen)
                else:
                    _forced_dedup(sets, dup, sizes, removable, starts)
            if not half:
                costs = 2.0 * (sizes - 1)
            tau = costs.max()
            if tau < best_tau:
                best = sets.copy()
                best_tau = tau
        if accept or not half:
            _fill_pools(half, unit, sets, cnt, dup, costs, removable, graph, full, starts, op_i, op_j, op_p, prio, counts)
    return best, it, accepted, refused, tau0, best_tau


GRANULARITIES = ("half", "cell")


def local_search(
    sets: np.ndarray,
    graph: np.ndarray,
    starts: np.ndarray,
    *,
    granularity: str = "cell",
    full: np.ndarray | None = None,
    unit: float | None = None,
    iterations: int,
    forced_dedup_every: int,
    t0: float,
    t_final: float,
    gamma: float,
    seed: int,
    operator_priority: str = "heur",
    pool_sampling: str = "roulette",
) -> tuple[np.ndarray, dict]:
    """Run LS-MCPP (module docstring) from the initial sets, at either granularity.

    Args:
        sets: robots' initial sets: (N, R, C) bool cells for granularity "cell", (N, 2R, 2C) bool
            sub-vertices (frame of `semcov.planning.baselines.estc`) for "half".
        graph: (R, C) bool terrain vertices (cells holding at least one vertex of `full`).
        starts: (N, 2) start of each robot at the sets' resolution: its cell ("cell") or its start
            sub-vertex ("half").
        granularity: "cell" (whole-cell operators, cost 2(|V_i| - 1) cell moves) or "half"
            (pairs of sibling sub-vertices, ESTC tour length in half-cell moves).
        full: the vertices a set may hold, at the sets' resolution; default `graph` ("cell") or
            every sub-vertex of its cells ("half").
        unit: one unit-weight move in the cost's unit, the scale of priorities and of the annealing
            temperatures; default 1 ("cell": cell moves) or 4 ("half": the reference's 1/4 per
            half-cell move). The subcell mapping passes 1 (one map-cell move).
        iterations, forced_dedup_every, t0, t_final, gamma, seed, operator_priority,
            pool_sampling: as in `plan_lsmcpp`.
    Returns:
        (best sets, shaped as `sets`; info with iterations, accepted moves, the initial and best
        makespan (cell moves, or half-cell moves for "half"), and for "half" the refused
        (disconnecting) removals and `makespan_unit`).
    """
    if granularity not in GRANULARITIES:
        raise ValueError(f"granularity must be 'half' or 'cell', got {granularity!r}")
    half = granularity == "half"
    graph = np.ascontiguousarray(graph, dtype=bool)
    if full is None:
        full = np.repeat(np.repeat(graph, 2, axis=0), 2, axis=1) if half else graph
    if unit is None:
        unit = 4.0 if half else 1.0
    alpha = (t_final / t0) ** (1.0 / max(1, iterations))
    best, it, accepted, refused, tau0, best_tau = _search(
        np.ascontiguousarray(sets, dtype=bool), graph, np.ascontiguousarray(full, dtype=bool),
        np.ascontiguousarray(starts, dtype=np.int64), half, float(unit),
        int(iterations), max(1, int(forced_dedup_every)), float(t0), float(alpha), float(gamma), int(seed),
        operator_priority == "random", pool_sampling == "random",
    )
    info: dict[str, Any] = {"iterations": int(it), "accepted": int(accepted)}
    if half:
        info["refused_removals"] = int(refused)
    info.update({"initial_makespan": float(tau0), "best_makespan": float(best_tau)})
    if half:
        info["makespan_unit"] = "half-cell moves"
    return best, info


def half_cell_search(cover: np.ndarray, graph: np.ndarray, starts: np.ndarray, **params) -> tuple[np.ndarray, dict]:
    """Half-cell LS-MCPP from the whole-cell sets `cover` ((N, R, C) bool) on the (R, C) `graph`
    with start cells `starts` (each robot starts at its cell's bottom-right sub-vertex, the
    reference's "SE"); `params` as in `local_search`.

    Returns (best sub-vertex sets (N, 2R, 2C) bool, info as `local_search`'s)."""
    subs = np.repeat(np.repeat(np.asarray(cover, dtype=bool), 2, axis=1), 2, axis=2)
    return local_search(subs, graph, 2 * np.asarray(starts, dtype=np.int64) + 1, granularity="half", **params)


def half_cell_plan(grid: SemanticGrid, subs: np.ndarray, starts: np.ndarray) -> tuple[Plan, list[np.ndarray]]:
    """Plan with one ESTC tour per sub-vertex set (from the start cell's bottom-right sub-vertex);
    the path is the cell walk of the tour and the allocation the unique cells it touches (a cell
    half covered by two robots is allocated to both). Also returns the sub-vertex tours (flat
    indices on the (2R, 2C) sub-grid)."""
    w = subs.shape[2]
    paths, tours = [], []
    for i in range(len(subs)):
        sy, sx = 2 * int(starts[i][0]) + 1, 2 * int(starts[i][1]) + 1
        tour = estc_tour(np.ascontiguousarray(subs[i]), sy, sx)
        covered = np.zeros(subs[i].size, dtype=bool)
        covered[tour] = True
        if not (covered.reshape(subs[i].shape) == subs[i]).all():
            raise PlannerFailure(NAME, "internal_error", f"robot {i}'s sub-vertex set is not connected")
        tours.append(tour)
        paths.append(tour_cells(tour, w))
    plan = walk_plan(NAME, paths, grid.shape, {"subcell_tour_moves": [int(len(t) - 1) for t in tours]})
    return plan, tours


def plan_lsmcpp(
    grid: SemanticGrid,
    team: Sequence[Robot],
    *,
    seed: int = 0,
    iterations: int = 2000,
    forced_dedup_every: int = 100,
    t0: float = 1.0,
    t_final: float = 0.1,
    gamma: float = 0.01,
    operator_priority: str = "heur",
    pool_sampling: str = "roulette",
    granularity: str = "half",
    mapping: str = "cell",
) -> Plan:
    """Capability-blind LS-MCPP on the shared terrain graph, from the MFC solution (module docstring).

    Args:
        iterations: operator draws M.
        forced_dedup_every: period S of the forced deduplication.
        t0, t_final: initial and final annealing temperature (cell moves; map-cell moves with
            mapping "subcell").
        gamma: roulette-wheel learning rate.
        operator_priority: "heur" (softmax over the priorities) or "random" (uniform) draw of an
            operator within its pool (the reference's PrioType).
        pool_sampling: "roulette" (softmax over the pool weights) or "random" (uniform) choice of
            the pool (the reference's SampleType).
        granularity: "half" (the published operators on pairs of half-cell sub-vertices, ESTC
            tours; costs in half-cell moves) or "cell" (whole-cell operators, STC tours; mapping
            "cell" only).
        mapping: "cell" (each semantic cell a terrain vertex with four half-cell sub-vertices) or
            "subcell" (the public code's: each known cell a sub-vertex, the terrain graph its 2 x 2
            contraction, MFC's cover on it; `semcov.planning.baselines.subcell`).
    Raises:
        PlannerFailure: "incompatible_roots" when two robots share a start cell (mapping "cell")
            or a terrain vertex (mapping "subcell"); "bad_parameters" for an unknown sampling mode,
            granularity or mapping, granularity "cell" with mapping "subcell", or a non-positive
            iteration count or temperature.
    """
    if operator_priority not in ("heur", "random") or pool_sampling not in ("roulette", "random"):
        raise PlannerFailure(NAME, "bad_parameters", f"operator_priority must be 'heur' or 'random' and pool_sampling "
                             f"'roulette' or 'random', got {operator_priority!r}, {pool_sampling!r}")
    if granularity not in GRANULARITIES:
        raise PlannerFailure(NAME, "bad_parameters", f"granularity must be 'half' or 'cell', got {granularity!r}")
    if mapping not in MAPPINGS:
        raise PlannerFailure(NAME, "bad_parameters", f"mapping must be 'cell' or 'subcell', got {mapping!r}")
    if mapping == "subcell" and granularity != "half":
        raise PlannerFailure(NAME, "bad_parameters", "mapping='subcell' edits pairs of sub-vertices (map cells): "
                             f"granularity must be 'half', got {granularity!r}")
    if iterations < 0 or t0 <= 0 or t_final <= 0 or forced_dedup_every < 1:
        raise PlannerFailure(NAME, "bad_parameters", f"expected iterations >= 0, t0 > 0, t_final > 0, forced_dedup_every >= 1; "
                             f"got {iterations}, {t0}, {t_final}, {forced_dedup_every}")
    t_start = time.perf_counter()
    params: dict[str, Any] = {"iterations": iterations, "forced_dedup_every": forced_dedup_every, "t0": t0, "t_final": t_final,
              "gamma": gamma, "seed": seed, "operator_priority": operator_priority, "pool_sampling": pool_sampling}
    if mapping == "subcell":
        terrain = build_terrain(NAME, grid, team)
        cover, mfc_info = weighted_tree_cover(terrain, NAME)
        subs = np.stack([terrain.subs_of(cover[i]) for i in range(len(team))])
        sets, info = local_search(subs, terrain.blocks, terrain.starts, granularity="half", full=terrain.full, unit=1.0,
                                  **params)
        paths, moves = subcell_tours(NAME, terrain, sets)
        plan = walk_plan(NAME, paths, grid.shape, {"subcell_tour_moves": moves})
        info["makespan_unit"] = "map-cell moves"
        h, w = terrain.full.shape
        present = terrain.full.reshape(h // 2, 2, w // 2, 2).sum(axis=(1, 3))
        held = sets.reshape(len(sets), h // 2, 2, w // 2, 2).sum(axis=(2, 4))
        info["split_cells"] = int(((held > 0) & (held < present)).sum())
        unrooted = terrain.unrooted
    else:
        require_distinct_roots(NAME, team)
        graph = terrain_graph(grid)
        rooted = rooted_part(graph, team)
        starts = roots(team)
        cover, mfc_info = rooted_tree_cover(rooted, starts)
        if granularity == "half":
            sets, info = half_cell_search(cover, rooted, starts, **params)
            plan, _ = half_cell_plan(grid, sets, starts)
            info["split_cells"] = int(sum(((sets[i].reshape(grid.shape[0], 2, grid.shape[1], 2).sum(axis=(1, 3)) % 4) != 0).sum()
                                          for i in range(len(sets))))
        else:
            sets, info = local_search(cover, rooted, starts, granularity="cell", **params)
            plan = cover_plan(NAME, grid, sets, starts)
        unrooted = int((graph & ~rooted).sum())
    plan.info.update(info)
    del params["seed"]
    plan.info.update({"mfc_bound": mfc_info["bound"], "uncovered_unrooted": unrooted,
                      "params": {**params, "granularity": granularity, "mapping": mapping},
                      "seconds": time.perf_counter() - t_start})
    return plan
