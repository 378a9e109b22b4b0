"""LS-MCPP's search loop (`semcov.planning.baselines.lsmcpp`): simulated annealing over the
boundary-editing operators of `semcov.planning.baselines.lsmcpp_pools`, at either granularity.

The compiled loop `_search` works on three small records (NamedTuples of arrays and scalars, so
that numba can pass them whole): `SearchState` (the sets and their counts, edited in place),
`SearchGraph` (what a set may hold and where each robot starts) and `SearchConfig` (granularity and
annealing schedule). `local_search` is the Python entry point; its options are a `SearchParams`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from semcov.core.gridsearch import bfs_fill
from semcov.planning.baselines.estc import estc_cost
from semcov.planning.baselines.lsmcpp_pools import (
    choose_pool, fill_pools, new_pools, pair_subs, pick, removable_cells, removable_pair, take,
)

GRANULARITIES = ("half", "cell")


@dataclass(frozen=True)
class SearchParams:
    """Options of one LS-MCPP run (`plan_lsmcpp` documents each).

    Attributes:
        iterations: operator draws M.
        forced_dedup_every: period S of the forced deduplication (iterations).
        t0, t_final: initial and final annealing temperature (in `unit`s of the cost).
        gamma: roulette-wheel learning rate.
        seed: seed of every random draw.
        operator_priority: "heur" (softmax over priorities) or "random" (uniform) within a pool.
        pool_sampling: "roulette" (softmax over pool weights) or "random" (uniform) pool choice.
    """

    iterations: int
    forced_dedup_every: int
    t0: float
    t_final: float
    gamma: float
    seed: int
    operator_priority: str = "heur"
    pool_sampling: str = "roulette"


class SearchState(NamedTuple):
    """The current solution, edited in place by the compiled search.

    Attributes:
        sets: (N, H, W) bool each robot's cells (H, W = R, C) or sub-vertices (H, W = 2R, 2C).
        cnt: (N, R, C) int64 vertices of each set per terrain cell.
        dup: (H, W) int64 how many sets hold each vertex.
        sizes: (N,) int64 vertices of each set.
        costs: (N,) float each robot's tour cost (cell moves, or half-cell / map-cell moves).
        removable: (N, R, C) bool whole-cell vertices each robot may drop (whole cells only).
    """

    sets: np.ndarray
    cnt: np.ndarray
    dup: np.ndarray
    sizes: np.ndarray
    costs: np.ndarray
    removable: np.ndarray


class SearchGraph(NamedTuple):
    """What the sets live on. graph: (R, C) bool terrain vertices; full: (H, W) bool vertices a set
    may hold; starts: (N, 2) int64 each robot's start at the sets' resolution."""

    graph: np.ndarray
    full: np.ndarray
    starts: np.ndarray


class SearchConfig(NamedTuple):
    """Granularity and schedule. half: pair operators (else whole cells); unit: one unit-weight
    move in the cost's unit (priorities, roulette reward and annealing delta are costs over it);
    iterations; dedup_every: forced-deduplication period; t0: initial temperature; alpha: its decay
    per accepted move; gamma: roulette learning rate; uniform_ops, uniform_pools: uniform draws."""

    half: bool
    unit: float
    iterations: int
    dedup_every: int
    t0: float
    alpha: float
    gamma: float
    uniform_ops: bool
    uniform_pools: bool


class Scratch(NamedTuple):
    """Workspaces of the connectivity test: queue int64 and seen int32, H * W entries each."""

    queue: np.ndarray
    seen: np.ndarray


@njit(cache=True)
def _connected(sub, start, total, scratch):
    """True if the 4-connected component of `start` (y, x) in `sub` holds all `total` sub-vertices
    (`semcov.core.gridsearch.bfs_fill`)."""
    h, w = sub.shape
    scratch.seen[:] = -1
    return bfs_fill(sub.ravel(), h, w, start[0] * w + start[1], scratch.seen, scratch.queue) == total


@njit(cache=True)
def _set_pair(sub, cnt, p, value):
    """Put pair p into `sub` (value True) or take it out, keeping the per-cell count `cnt`."""
    ya, xa, yb, xb = pair_subs(p, cnt.shape[1])
    k = 1 if value else -1
    sub[ya, xa] = value
    sub[yb, xb] = value
    cnt[ya // 2, xa // 2] += 2 * k


@njit(cache=True)
def _try_cost(sub, cnt, p, add, start, size, scratch):
    """ESTC cost of `sub` (`size` sub-vertices) with pair p added (or removed); -1 if a removal
    disconnects it from `start`. `sub` and `cnt` are restored."""
    _set_pair(sub, cnt, p, add)
    ok = True
    if not add:
        ok = _connected(sub, start, size - 2, scratch)
    cost = estc_cost(sub) if ok else -1
    _set_pair(sub, cnt, p, not add)
    return cost


@njit(cache=True)
def _forced_dedup_cells(state, graph):
    """Drop duplicated vertices greedily, most costly robot first, keeping every set connected."""
    sets = state.sets
    n, n_rows, n_cols = sets.shape
    order = np.argsort(-state.sizes, kind="mergesort")
    for i in order:
        changed = True
        while changed:
            changed = False
            for r in range(n_rows):
                for c in range(n_cols):
                    if state.removable[i, r, c] and state.dup[r, c] >= 2:
                        sets[i, r, c] = False
                        state.dup[r, c] -= 1
                        state.sizes[i] -= 1
                        state.removable[i] = removable_cells(sets[i], graph.starts[i, 0], graph.starts[i, 1])
                        changed = True
                        break
                if changed:
                    break


@njit(cache=True)
def _best_dedup_pair(state, i, start, refused):
    """The pair of robot i that other robots hold too, removable under the local rule (not at
    `start`), with the largest mean duplication (the smallest pair id on ties), skipping `refused`
    pair ids; -1 if none."""
    subs = state.sets
    dup = state.dup
    n_cols = subs.shape[2] // 2
    best_p = -1
    best_d = -1.0
    for p in range(refused.shape[0]):
        if refused[p]:
            continue
        ya, xa, yb, xb = pair_subs(p, n_cols)
        if dup[ya, xa] < 2 or dup[yb, xb] < 2:
            continue
        if not removable_pair(subs[i], state.cnt[i], p, n_cols, start[0], start[1]):
            continue
        d = 0.5 * (dup[ya, xa] + dup[yb, xb])
        if d > best_d:
            best_d = d
            best_p = p
    return best_p


@njit(cache=True)
def _forced_dedup_half(state, graph, scratch):
    """Remove duplicated removable pairs greedily, most costly robot first, the most duplicated pair
    first, as long as each set stays connected; costs are updated. `graph.starts` are start
    sub-vertices."""
    subs = state.sets
    n, h, w = subs.shape
    n_cols = w // 2
    order = np.argsort(-state.costs, kind="mergesort")
    for i in order:
        start = (graph.starts[i, 0], graph.starts[i, 1])
        refused = np.zeros(h * w, dtype=np.bool_)  # pair ids < 4 * R * C = h * w
        while True:
            best_p = _best_dedup_pair(state, i, start, refused)
            if best_p < 0:
                break
            _set_pair(subs[i], state.cnt[i], best_p, False)
            if _connected(subs[i], start, state.sizes[i] - 2, scratch):
                ya, xa, yb, xb = pair_subs(best_p, n_cols)
                state.dup[ya, xa] -= 1
                state.dup[yb, xb] -= 1
                state.sizes[i] -= 2
            else:
                _set_pair(subs[i], state.cnt[i], best_p, True)
                refused[best_p] = True
        state.costs[i] = estc_cost(subs[i])


@njit(cache=True)
def _init_state(sets, graph, half):
    """The search state of the initial `sets` (copied): counts, duplication, sizes and costs."""
    n, h, w = sets.shape
    n_rows, n_cols = graph.graph.shape
    side = 2 if half else 1  # vertices per cell side
    sets = sets.copy()
    dup = np.zeros((h, w), dtype=np.int64)
    cnt = np.zeros((n, n_rows, n_cols), dtype=np.int64)
    sizes = np.zeros(n, dtype=np.int64)
    costs = np.zeros(n)
    removable = np.zeros((n, n_rows, n_cols), dtype=np.bool_)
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
            removable[i] = removable_cells(sets[i], graph.starts[i, 0], graph.starts[i, 1])
    if not half:
        costs[:] = 2.0 * (sizes - 1)
    return SearchState(sets, cnt, dup, sizes, costs, removable)


@njit(cache=True)
def _draw(pools, rho, config):
    """Draw one operator (the pool by roulette wheel, then one of its operators), which leaves its
    pool: (pool, i, j, p), pool -1 when every pool is empty."""
    pool = choose_pool(pools.counts, rho, config.uniform_pools)
    if pool < 0:
        return -1, 0, 0, 0
    k = pick(pools.prio[pool], pools.counts[pool], config.uniform_ops)
    i, j, p = take(pools, pool, k)
    return pool, i, j, p


@njit(cache=True)
def _evaluate(state, graph, half, op, scratch):
    """Costs after operator `op` = (pool, i, j, p), and whether it is valid (a half-cell removal
    that disconnects a set is not); the state is left as it was."""
    pool, i, j, p = op
    new_costs = state.costs.copy()
    valid = True
    if half:
        sets = state.sets
        cnt = state.cnt
        if pool == 0:
            new_costs[i] = _try_cost(sets[i], cnt[i], p, True, (0, 0), state.sizes[i], scratch)
        elif pool == 1:
            c1 = _try_cost(sets[i], cnt[i], p, False, (graph.starts[i, 0], graph.starts[i, 1]), state.sizes[i], scratch)
            valid = c1 >= 0
            new_costs[i] = c1
        else:
            c2 = _try_cost(sets[j], cnt[j], p, False, (graph.starts[j, 0], graph.starts[j, 1]), state.sizes[j], scratch)
            valid = c2 >= 0
            new_costs[j] = c2
            if valid:
                new_costs[i] = _try_cost(sets[i], cnt[i], p, True, (0, 0), state.sizes[i], scratch)
    elif pool == 0:
        new_costs[i] += 2.0
    elif pool == 1:
        new_costs[i] -= 2.0
    else:
        new_costs[i] += 2.0
        new_costs[j] -= 2.0
    return new_costs, valid


@njit(cache=True)
def _apply_pair(state, op, new_costs):
    """Carry out half-cell operator `op` = (pool, i, j, p); the costs become `new_costs`."""
    pool, i, j, p = op
    sets = state.sets
    cnt = state.cnt
    ya, xa, yb, xb = pair_subs(p, cnt.shape[2])
    if pool == 0:
        _set_pair(sets[i], cnt[i], p, True)
        state.dup[ya, xa] += 1
        state.dup[yb, xb] += 1
        state.sizes[i] += 2
    elif pool == 1:
        _set_pair(sets[i], cnt[i], p, False)
        state.dup[ya, xa] -= 1
        state.dup[yb, xb] -= 1
        state.sizes[i] -= 2
    else:
        _set_pair(sets[i], cnt[i], p, True)
        _set_pair(sets[j], cnt[j], p, False)
        state.sizes[i] += 2
        state.sizes[j] -= 2
    state.costs[:] = new_costs


@njit(cache=True)
def _apply_cell(state, graph, op):
    """Carry out whole-cell operator `op` = (pool, i, j, p) and refresh the removable cells."""
    pool, i, j, p = op
    sets = state.sets
    n_cols = sets.shape[2]
    r = p // n_cols
    c = p % n_cols
    starts = graph.starts
    if pool == 0:
        sets[i, r, c] = True
        state.dup[r, c] += 1
        state.sizes[i] += 1
    elif pool == 1:
        sets[i, r, c] = False
        state.dup[r, c] -= 1
        state.sizes[i] -= 1
    else:
        sets[i, r, c] = True
        sets[j, r, c] = False
        state.sizes[i] += 1
        state.sizes[j] -= 1
        state.removable[j] = removable_cells(sets[j], starts[j, 0], starts[j, 1])
    state.removable[i] = removable_cells(sets[i], starts[i, 0], starts[i, 1])


@njit(cache=True)
def _search(sets, graph, config, seed):
    """The LS-MCPP loop, for both granularities (`semcov.planning.baselines.lsmcpp`'s docstring
    and the block comment of `lsmcpp_pools`).

    Args:
        sets: (N, H, W) bool initial sets: cells (H, W = R, C) when `config.half` is False,
            sub-vertices (H, W = 2R, 2C) when it is True.
        graph: a `SearchGraph`; config: a `SearchConfig`; seed: seed of every draw.
    Returns (best sets, iterations run, accepted moves, refused removals, initial makespan, best
    makespan); makespans in cell moves (whole cells) or the cost's unit (half).

    What differs between the granularities (everything else is one code path): the operators
    (whole cells, removable where no articulation vertex; sibling pairs under the local rule, a
    disconnecting removal refused when evaluated), the cost (2(|V_i| - 1) cell moves; the ESTC
    tour length in half-cell moves, scored in units of 1/4), the pools (rebuilt every iteration;
    rebuilt after each accepted move, a sampled operator leaving its pool), acceptance of a move
    that leaves tau unchanged (without, or with, a random draw; both accept) and the order of the
    forced deduplication (by set size; by cost).
    """
    np.random.seed(seed)
    half = config.half
    state = _init_state(sets, graph, half)
    n, h, w = sets.shape
    n_rows, n_cols = graph.graph.shape
    scratch = Scratch(np.empty(h * w, dtype=np.int64), np.empty(h * w, dtype=np.int32))
    pools = new_pools(n, n_rows, n_cols, half)
    rho = np.ones(3)
    tau = state.costs.max()
    tau0 = tau
    best = state.sets.copy()
    best_tau = tau
    temp = config.t0
    accepted = 0
    refused = 0
    it = 0
    fill_pools(state, graph, config, pools)
    while it < config.iterations:
        op = _draw(pools, rho, config)
        pool = op[0]
        if pool < 0:
            break
        it += 1
        new_costs, valid = _evaluate(state, graph, half, op, scratch)
        if not valid:
            refused += 1
            continue
        new_tau = new_costs.max()
        if not config.uniform_pools:
            rho[pool] = (1.0 - config.gamma) * rho[pool] + config.gamma * max((tau - new_tau) / config.unit, 0.0)
        delta = (new_tau - tau) / config.unit
        accept = delta < 0 or (delta == 0 and not half) or np.random.random() < np.exp(-delta / temp)
        if accept:
            if half:
                _apply_pair(state, op, new_costs)
            else:
                _apply_cell(state, graph, op)
            accepted += 1
            temp *= config.alpha
            if it % config.dedup_every == 0 or new_tau < best_tau:
                if half:
                    _forced_dedup_half(state, graph, scratch)
                else:
                    _forced_dedup_cells(state, graph)
            if not half:
                state.costs[:] = 2.0 * (state.sizes - 1)
            tau = state.costs.max()
            if tau < best_tau:
                best = state.sets.copy()
                best_tau = tau
        if accept or not half:
            fill_pools(state, graph, config, pools)
    return best, it, accepted, refused, tau0, best_tau


def local_search(
    sets: np.ndarray,
    graph: np.ndarray,
    starts: np.ndarray,
    params: SearchParams,
    *,
    granularity: str = "cell",
    full: np.ndarray | None = None,
    unit: float | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Run LS-MCPP (`semcov.planning.baselines.lsmcpp`'s docstring) from the initial sets, at
    either granularity.

    Args:
        sets: robots' initial sets: (N, R, C) bool cells for granularity "cell", (N, 2R, 2C) bool
            sub-vertices (frame of `semcov.planning.baselines.estc`) for "half".
        graph: (R, C) bool terrain vertices (cells holding at least one vertex of `full`).
        starts: (N, 2) start of each robot at the sets' resolution: its cell ("cell") or its start
            sub-vertex ("half").
        params: iterations, schedule, seed and sampling modes (`SearchParams`).
        granularity: "cell" (whole-cell operators, cost 2(|V_i| - 1) cell moves) or "half"
            (pairs of sibling sub-vertices, ESTC tour length in half-cell moves).
        full: the vertices a set may hold, at the sets' resolution; default `graph` ("cell") or
            every sub-vertex of its cells ("half").
        unit: one unit-weight move in the cost's unit, the scale of priorities and of the annealing
            temperatures; default 1 ("cell": cell moves) or 4 ("half": the reference's 1/4 per
            half-cell move). The subcell mapping passes 1 (one map-cell move).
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
    alpha = (params.t_final / params.t0) ** (1.0 / max(1, params.iterations))
    config = SearchConfig(half, float(unit), int(params.iterations), max(1, int(params.forced_dedup_every)),
                          float(params.t0), float(alpha), float(params.gamma),
                          params.operator_priority == "random", params.pool_sampling == "random")
    on = SearchGraph(graph, np.ascontiguousarray(full, dtype=bool), np.ascontiguousarray(starts, dtype=np.int64))
    best, it, accepted, refused, tau0, best_tau = _search(np.ascontiguousarray(sets, dtype=bool), on, config,
                                                           int(params.seed))
    info: dict[str, Any] = {"iterations": int(it), "accepted": int(accepted)}
    if half:
        info["refused_removals"] = int(refused)
    info.update({"initial_makespan": float(tau0), "best_makespan": float(best_tau)})
    if half:
        info["makespan_unit"] = "half-cell moves"
    return best, info
