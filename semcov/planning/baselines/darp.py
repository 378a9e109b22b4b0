"""DARP: Divide Areas based on the Robots' initial Positions (Kapoutsis et al., 2017), then STC.

Area division by cyclic coordinate descent. Each robot i keeps an evaluation matrix E_i over the
free cells, initialised with the Euclidean distance (in cells) from its start. One iteration:

1. assign every free cell to argmin_i E_i (each start cell always to its own robot) and count k_i,
   the cells of robot i other than its start;
2. for every robot whose region is not 4-connected, build the connectivity matrix C_i from the
   Euclidean distance to the part holding its start (R_i) and to its other parts (Q_i):
   C_i = d(R_i) - d(Q_i) normalised (each distance to [0, 1], +1 on d(R_i)), rescaled to
   [1 - cc_variation, 1 + cc_variation]; C_i = 1 for connected regions;
3. stop when every region is connected and |f_i - k_i| <= threshold for all i, with
   f_i = portion_i * (free cells - robots) the fair share;
4. otherwise scale E_i by m_i * C_i * (1 +- random_level noise), where the correction m_i > 1
   shrinks an oversized region and m_i < 1 grows an undersized one:
   with p_i = k_i / (f_i * N) and the tolerance band lo = (T - thr (N - 1)) / (T N),
   hi = (T + thr) / (T N) for the threshold thr and T = R * C grid cells, robots above hi
   contribute their excess e = sum(p_i - hi) and P = sum of their p_i; then
   m_i = 1 + (p_i / P) e / 2 for those, m_i = 1 - (p_i / P) e / 2 for the others (m_i = 1 for
   all when no region is above the band).

The threshold starts at 0 (1 when the fair shares are fractional) and, whenever `max_iter`
iterations pass without reaching the goal, grows by one cell while the cap halves, up to `dcells`;
past that the division has not converged and the planner fails with reason "no_convergence".
DARP requires connected free space: a grid whose known cells split into several components fails
with reason "disconnected_free_space" (as the reference implementation refuses such grids).

Coverage: one STC tour per region (see `semcov.planning.baselines.stc`). The allocation of each robot is
its DARP region; it equals the unique cells of its STC walk, because the tour covers exactly the
region's cells and never leaves it.
"""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np
from numba import njit

from semcov.planning.baselines.common import label_components, require_distinct_roots, roots, terrain_graph, walk_plan
from semcov.planning.baselines.stc import stc_path
from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import bfs_fill
from semcov.core.plans import Plan, PlannerFailure
from semcov.core.team import Robot

NAME = "darp"
_INF = 1e20


@njit(cache=True)
def _edt_1d(f, n, out, v, z):
    k = 0
    v[0] = 0
    z[0] = -_INF
    z[1] = _INF
    for q in range(1, n):
        s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
        while s <= z[k]:
            k -= 1
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * q - 2.0 * v[k])
        k += 1
        v[k] = q
        z[k] = s
        z[k + 1] = _INF
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        out[q] = (q - v[k]) * (q - v[k]) + f[v[k]]


@njit(cache=True)
def edt(inside):
    """Exact Euclidean distance (in cells) from every cell to the nearest True cell of `inside`
    (Felzenszwalb-Huttenlocher separable transform). All +inf if `inside` is empty."""
    n_rows, n_cols = inside.shape
    m = max(n_rows, n_cols)
    f = np.empty(m)
    out = np.empty(m)
    v = np.empty(m, dtype=np.int64)
    z = np.empty(m + 1)
    tmp = np.empty((n_rows, n_cols))
    for c in range(n_cols):
        for r in range(n_rows):
            f[r] = 0.0 if inside[r, c] else _INF
        _edt_1d(f, n_rows, out, v, z)
        for r in range(n_rows):
            tmp[r, c] = out[r]
    res = np.empty((n_rows, n_cols))
    for r in range(n_rows):
        for c in range(n_cols):
            f[c] = tmp[r, c]
        _edt_1d(f, n_cols, out, v, z)
        for c in range(n_cols):
            res[r, c] = np.sqrt(out[c]) if out[c] < _INF / 2 else np.inf
    return res


@njit(cache=True)
def _component_of(mask, r0, c0):
    """(R, C) bool 4-connected component of `mask` holding (r0, c0), and its size
    (`semcov.core.gridsearch.bfs_fill`)."""
    n_rows, n_cols = mask.shape
    dist = np.full(n_rows * n_cols, -1, dtype=np.int32)
    queue = np.empty(n_rows * n_cols, dtype=np.int64)
    size = bfs_fill(mask.ravel(), n_rows, n_cols, r0 * n_cols + c0, dist, queue)
    return (dist >= 0).reshape(n_rows, n_cols), size


@njit(cache=True)
def _normalised(d, plus_one):
    lo = np.inf
    hi = -np.inf
    for x in d.ravel():
        if np.isfinite(x):
            lo = min(lo, x)
            hi = max(hi, x)
    out = np.empty_like(d)
    span = hi - lo if hi > lo else 1.0
    for i in range(d.shape[0]):
        for j in range(d.shape[1]):
            x = d[i, j] if np.isfinite(d[i, j]) else hi
            out[i, j] = (x - lo) / span + (1.0 if plus_one else 0.0)
    return out


@njit(cache=True)
def _assign(E, free, starts, A, counts):
    """Step 1: every free cell to argmin_i E_i (first robot on ties), each start cell to its own
    robot, into `A` (-1 off `free`); counts[i] = robot i's cells other than its start."""
    n = starts.shape[0]
    n_rows, n_cols = free.shape
    counts[:] = 0
    for r in range(n_rows):
        for c in range(n_cols):
            if not free[r, c]:
                A[r, c] = -1
                continue
            best = 0
            for i in range(1, n):
                if E[i, r, c] < E[best, r, c]:
                    best = i
            A[r, c] = best
    for i in range(n):
        A[starts[i, 0], starts[i, 1]] = i
    for r in range(n_rows):
        for c in range(n_cols):
            if A[r, c] >= 0:
                counts[A[r, c]] += 1
    for i in range(n):
        counts[i] -= 1  # the start cell is not part of the share


@njit(cache=True)
def _connectivity(A, starts, counts, cc_variation, connected, mult):
    """Step 2: connected[i] whether robot i's region is 4-connected; mult[i] its connectivity
    matrix C_i (1 where connected, else d(R_i) - d(Q_i) rescaled to [1 - cc_variation,
    1 + cc_variation])."""
    for i in range(starts.shape[0]):
        region = A == i
        own, size = _component_of(region, starts[i, 0], starts[i, 1])
        connected[i] = size == counts[i] + 1
        if connected[i]:
            mult[i, :, :] = 1.0
        else:
            other = region & ~own
            d_own = _normalised(edt(own), True)
            d_other = _normalised(edt(other), False)
            diff = d_own - d_other
            dmin = diff.min()
            dmax = diff.max()
            span = dmax - dmin if dmax > dmin else 1.0
            mult[i, :, :] = (diff - dmin) * (2.0 * cc_variation / span) + (1.0 - cc_variation)


@njit(cache=True)
def _update(E, counts, fair, band, mult, random_level):
    """Step 4: E_i <- E_i * m_i * C_i * (1 +- random_level noise) with the correction m_i of the
    module docstring for the tolerance band (lo, hi) = `band`; noise drawn robot by robot, row-major."""
    n, n_rows, n_cols = E.shape
    lo, hi = band
    plain = np.empty(n)
    err = np.zeros(n)
    for i in range(n):
        plain[i] = counts[i] / (fair[i] * n) if fair[i] > 0 else 0.0
        if plain[i] < lo:
            err[i] = lo - plain[i]
        elif plain[i] > hi:
            err[i] = hi - plain[i]
    neg_perc = 0.0
    neg_plain = 0.0
    for i in range(n):
        if err[i] < 0:
            neg_perc += abs(err[i])
            neg_plain += plain[i]
    for i in range(n):
        m = 1.0
        if neg_plain != 0.0:
            if err[i] < 0:
                m = 1.0 + (plain[i] / neg_plain) * (neg_perc / 2.0)
            else:
                m = 1.0 - (plain[i] / neg_plain) * (neg_perc / 2.0)
        for r in range(n_rows):
            for c in range(n_cols):
                noise = 1.0 + (np.random.random() - 0.5) * 2.0 * random_level
                E[i, r, c] = E[i, r, c] * m * noise * mult[i, r, c]


@njit(cache=True)
def darp_divide(free, starts, portions, max_iter, cc_variation, random_level, dcells, seed):
    """The DARP iteration (see the module docstring).

    Args:
        free: (R, C) bool free cells (assumed 4-connected).
        starts: (N, 2) int64 distinct start cells, all free.
        portions: (N,) float shares summing to 1.
        max_iter: iteration cap of the first threshold level (halved at every next level).
        cc_variation, random_level: DARP's connectivity and noise amplitudes.
        dcells: largest threshold (cells) tried.
        seed: random seed of the multiplicative noise.
    Returns:
        (assignment (R, C) int64 with -1 off `free`, converged, total iterations, final threshold).
    """
    np.random.seed(seed)
    n_rows, n_cols = free.shape
    n = starts.shape[0]
    n_free = 0
    for r in range(n_rows):
        for c in range(n_cols):
            if free[r, c]:
                n_free += 1
    effective = n_free - n
    n_tiles = n_rows * n_cols
    fair = np.empty(n)
    for i in range(n):
        fair[i] = effective * portions[i]
    fractional = False
    for i in range(n):
        if abs(fair[i] - np.round(fair[i])) > 1e-9:
            fractional = True
    thr = 1 if fractional else 0
    E = np.empty((n, n_rows, n_cols))
    for i in range(n):
        for r in range(n_rows):
            for c in range(n_cols):
                E[i, r, c] = np.sqrt((r - starts[i, 0]) ** 2 + (c - starts[i, 1]) ** 2)
    A = np.full((n_rows, n_cols), -1, dtype=np.int64)
    counts = np.zeros(n)
    connected = np.zeros(n, dtype=np.bool_)
    mult = np.ones((n, n_rows, n_cols))
    cap = max_iter
    total = 0
    while thr <= dcells:
        # the tolerance band is taken relative to the whole grid (obstacles included), as in the
        # reference implementation
        lo = (n_tiles - thr * (n - 1)) / (n_tiles * n)
        hi = (n_tiles + thr) / (n_tiles * n)
        it = 0
        while it <= cap:
            total += 1
            _assign(E, free, starts, A, counts)
            _connectivity(A, starts, counts, cc_variation, connected, mult)
            # 3. goal test
            goal = True
            for i in range(n):
                if not connected[i] or abs(fair[i] - counts[i]) > thr:
                    goal = False
            if goal:
                return A, True, total, thr
            _update(E, counts, fair, (lo, hi), mult, random_level)
            it += 1
        cap = cap // 2
        thr += 1
    return A, False, total, thr - 1


def plan_darp(
    grid: SemanticGrid,
    team: Sequence[Robot],
    *,
    seed: int = 0,
    max_iter: int = 80000,
    cc_variation: float = 0.01,
    random_level: float = 0.0001,
    dcells: int = 2,
    portions: Sequence[float] | None = None,
) -> Plan:
    """DARP division of the known cells, then one STC walk per region (capability-blind).

    Args:
        grid: semantic map; the free space is every known cell.
        team: robots; their starts must be distinct.
        seed: seed of DARP's multiplicative noise.
        max_iter, cc_variation, random_level, dcells: DARP parameters (module docstring).
        portions: optional per-robot area shares (default equal), summing to 1.
    Raises:
        PlannerFailure: "disconnected_free_space", "no_convergence" or "incompatible_roots".
    """
    t0 = time.perf_counter()
    require_distinct_roots(NAME, team)
    free = terrain_graph(grid)
    _, n_parts = label_components(free)
    if n_parts != 1:
        raise PlannerFailure(NAME, "disconnected_free_space", f"the known cells form {n_parts} separate components; DARP needs one")
    n = len(team)
    shares = np.full(n, 1.0 / n) if portions is None else np.asarray(portions, dtype=float)
    if shares.shape != (n,) or np.any(shares <= 0) or abs(shares.sum() - 1.0) > 1e-6:
        raise PlannerFailure(NAME, "bad_parameters", f"portions must be {n} positive shares summing to 1, got {list(shares)}")
    starts = roots(team)
    owner, converged, iterations, thr = darp_divide(
        free, starts, shares, int(max_iter), float(cc_variation), float(random_level), int(dcells), int(seed)
    )
    if not converged:
        raise PlannerFailure(NAME, "no_convergence", f"no balanced connected division after {iterations} iterations (threshold up to {dcells} cells)")
    paths, tour = [], []
    for i in range(n):
        path, sub_moves = stc_path(owner == i, tuple(starts[i]))
        paths.append(path)
        tour.append(sub_moves)
    allocation = owner[None] == np.arange(n)[:, None, None]
    info = {"iterations": int(iterations), "threshold_cells": int(thr), "region_sizes": allocation.sum(axis=(1, 2)).tolist(),
            "subcell_tour_moves": tour, "params": {"max_iter": max_iter, "cc_variation": cc_variation,
            "random_level": random_level, "dcells": dcells}, "seconds": time.perf_counter() - t0}
    return walk_plan(NAME, paths, grid.shape, info, allocation)
