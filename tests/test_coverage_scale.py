"""Issue 16: the near-linear greedy coverage walk is the quadratic one, cell for cell.

The reference below is the implementation of `semcov.core.gridsearch.greedy_coverage` before issue 16
(a scan of every pending target per step, then a fresh A* per target), kept verbatim apart from the
names. Every case compares the new walk and its unreachable list with it exactly.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, seed, settings
from hypothesis import strategies as st
from numba import njit

from semcov.planning.proposed.coverage import coverage_path
from semcov.planning.proposed.decompose import geodesic_voronoi
from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import _nearest_pending, _pyramid_build, _pyramid_remove, greedy_coverage
from semcov.core.taxonomy import DEFAULT_PROFILES
from semcov.core.team import Robot, admitted_masks

_DR = np.array([-1, 1, 0, 0], dtype=np.int64)
_DC = np.array([0, 0, -1, 1], dtype=np.int64)


# ---- reference: greedy_coverage as it was before issue 16 ------------------------------------


@njit(cache=True)
def _ref_heap_push(heap, size, key):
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
def _ref_heap_pop(heap, size):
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
def _ref_astar(allowed, src, dst, stamp, call_id, g, parent, heap, out):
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
    size = _ref_heap_push(heap, 0, (h0 * span + h0) * n + src)
    found = False
    while size > 0:
        key, size = _ref_heap_pop(heap, size)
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
                    size = _ref_heap_push(heap, size, ((ng + h) * span + h) * n + nb)
    if not found or src == dst:
        return 0
    count = 0
    idx = dst
    while idx != src:
        out[count] = idx
        count += 1
        idx = parent[idx]
    return count


@njit(cache=True)
def _ref_discard(pending, where, n_pending, cell):
    pos = where[cell]
    last = pending[n_pending - 1]
    pending[pos] = last
    where[last] = pos
    where[cell] = -1
    return n_pending - 1


@njit(cache=True)
def reference_greedy_coverage(allowed, targets, start_r, start_c):
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    flat_targets = targets.ravel()
    pending = np.empty(n, dtype=np.int64)
    where = np.full(n, -1, dtype=np.int64)
    n_pending = 0
    for i in range(n):
        if flat_targets[i]:
            pending[n_pending] = i
            where[i] = n_pending
            n_pending += 1
    stamp = np.zeros(n, dtype=np.int64)
    g = np.zeros(n, dtype=np.int64)
    parent = np.zeros(n, dtype=np.int64)
    heap = np.empty(4 * n + 1, dtype=np.int64)
    seg = np.empty(n, dtype=np.int64)
    path = np.empty(max(16, 2 * n_pending + 1), dtype=np.int64)
    unreachable = np.empty(n, dtype=np.int64)
    n_unreachable = 0
    cur = start_r * n_cols + start_c
    path[0] = cur
    length = 1
    call_id = 0
    if where[cur] >= 0:
        n_pending = _ref_discard(pending, where, n_pending, cur)
    while n_pending > 0:
        cr = cur // n_cols
        cc = cur % n_cols
        best = -1
        best_d = n_rows + n_cols + 1
        for j in range(n_pending):
            t = pending[j]
            d = abs(t // n_cols - cr) + abs(t % n_cols - cc)
            if d < best_d or (d == best_d and t < best):
                best_d = d
                best = t
        call_id += 1
        count = _ref_astar(allowed, cur, best, stamp, call_id, g, parent, heap, seg)
        if count == 0:
            unreachable[n_unreachable] = best
            n_unreachable += 1
            n_pending = _ref_discard(pending, where, n_pending, best)
            continue
        if length + count > path.shape[0]:
            grown = np.empty(2 * (length + count), dtype=np.int64)
            grown[:length] = path[:length]
            path = grown
        for i in range(count):
            cell = seg[count - 1 - i]
            path[length] = cell
            length += 1
            if where[cell] >= 0:
                n_pending = _ref_discard(pending, where, n_pending, cell)
        cur = best
    return path[:length].copy(), unreachable[:n_unreachable].copy()


# ---- random cases -----------------------------------------------------------------------------


def random_case(rng: np.random.Generator, max_side: int):
    """(allowed, targets, start) on a random grid: i.i.d. blocked cells, optionally walls with gaps
    (detours and closed pockets, so A* leaves the Manhattan distance and some targets are
    unreachable), targets a random share of the cells (sometimes also blocked ones), and a start
    that is usually, not always, an allowed cell."""
    rows = int(rng.integers(1, max_side + 1))
    cols = int(rng.integers(1, max_side + 1))
    allowed = rng.random((rows, cols)) >= rng.uniform(0.0, 0.6)
    for _ in range(int(rng.integers(0, 4))):
        if rng.random() < 0.5:
            r = int(rng.integers(rows))
            allowed[r, :] = False
            allowed[r, rng.integers(cols, size=int(rng.integers(0, 3)))] = True
        else:
            c = int(rng.integers(cols))
            allowed[:, c] = False
            allowed[rng.integers(rows, size=int(rng.integers(0, 3))), c] = True
    share = float(rng.choice([0.02, 0.1, 0.5, 1.0]))
    targets = rng.random((rows, cols)) < share
    if rng.random() < 0.7:
        targets &= allowed
    cells = np.argwhere(allowed)
    if len(cells) and rng.random() < 0.9:
        start = tuple(int(v) for v in cells[rng.integers(len(cells))])
    else:
        start = (int(rng.integers(rows)), int(rng.integers(cols)))
    return allowed, targets, start


def assert_same_walk(allowed, targets, start):
    path, missed = greedy_coverage(allowed, targets, *start)
    ref_path, ref_missed = reference_greedy_coverage(allowed, targets, *start)
    assert path.tolist() == ref_path.tolist()
    assert missed.tolist() == ref_missed.tolist()


@seed(16)
@settings(max_examples=400, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([3, 12, 40]))
def test_walk_identical_to_reference_on_random_grids(case_seed, max_side):
    allowed, targets, start = random_case(np.random.default_rng(case_seed), max_side)
    assert_same_walk(allowed, targets, start)


@st.composite
def classed_grids_and_teams(draw, max_side: int = 48, max_robots: int = 4):
    """A grid of the 10 classes (mostly clear road, some unknown) and a team alternating the ground
    (quadruped) and UAV profiles, each started on a cell its set admits."""
    rows = draw(st.integers(2, max_side))
    cols = draw(st.integers(2, max_side))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    open_share = draw(st.sampled_from([0.55, 0.85, 0.97]))
    classes = np.where(rng.random((rows, cols)) < open_share, 6, rng.choice([-1, 0, 1, 2, 3, 4, 5, 7, 8, 9], (rows, cols)))
    classes[0, 0] = 6
    grid = SemanticGrid(classes.astype(np.int16))
    team = []
    for i in range(draw(st.integers(1, max_robots))):
        profile = "ground" if i % 2 == 0 else "uav"
        caps = DEFAULT_PROFILES[profile]
        cells = np.argwhere(grid.admitted(caps))
        r, c = cells[rng.integers(len(cells))]
        team.append(Robot(f"r{i}", "quadruped" if profile == "ground" else "uav", (int(r), int(c)), caps))
    return grid, team


@seed(1616)
@settings(max_examples=120, deadline=None)
@given(classed_grids_and_teams())
def test_planner_regions_walk_identical_to_reference(case):
    grid, team = case
    admitted = admitted_masks(grid, team)
    owner = geodesic_voronoi(grid, team, admitted)
    for i, robot in enumerate(team):
        region = admitted[i] & (owner == i)
        path, missed = coverage_path(admitted[i], region, robot.start)
        ref_path, ref_missed = reference_greedy_coverage(admitted[i], region, *robot.start)
        n_cols = grid.shape[1]
        assert (path[:, 0] * n_cols + path[:, 1]).tolist() == ref_path.tolist()
        assert len(missed) == len(ref_missed) == 0


def test_walk_identical_on_larger_seeded_grids():
    # 85 %-open grids of a few hundred cells a side: long jumps between distant leftovers
    for case_seed, (rows, cols) in enumerate([(150, 170), (97, 260), (1, 400), (300, 3)]):
        rng = np.random.default_rng(1600 + case_seed)
        allowed = rng.random((rows, cols)) < 0.85
        targets = allowed & (rng.random((rows, cols)) < 0.6)
        cells = np.argwhere(allowed)
        start = tuple(int(v) for v in cells[rng.integers(len(cells))])
        assert_same_walk(allowed, targets, start)


@seed(160)
@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_nearest_pending_matches_brute_force(case_seed):
    # random pending sets on odd-shaped grids, random removals, random query cells anywhere
    rng = np.random.default_rng(case_seed)
    rows, cols = (int(v) for v in rng.integers(1, 70, size=2))
    pending = rng.random(rows * cols) < float(rng.choice([0.001, 0.01, 0.1, 0.6]))
    pyr = _pyramid_build(pending, rows, cols)
    stack_node = np.empty(4 * len(pyr.offsets) + 4, dtype=np.int64)
    stack_key = np.empty(4 * len(pyr.offsets) + 4, dtype=np.int64)
    idx = np.arange(rows * cols)
    for _ in range(20):
        live = np.flatnonzero(pending)
        if len(live) and rng.random() < 0.5:
            for cell in rng.choice(live, size=min(len(live), int(rng.integers(1, 5))), replace=False):
                pending[cell] = False
                _pyramid_remove(pyr, int(cell))
        r, c = int(rng.integers(rows)), int(rng.integers(cols))
        got = _nearest_pending(pyr, r, c, stack_node, stack_key)
        if not pending.any():
            assert got == -1
            continue
        key = (np.abs(idx // cols - r) + np.abs(idx % cols - c)) * (rows * cols) + idx
        assert got == int(idx[pending][np.argmin(key[pending])])
