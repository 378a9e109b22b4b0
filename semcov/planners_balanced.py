"""The `balanced` planner: capability-aware coverage that minimises mission time in seconds.

Guarantees (the same as the proposed planner, `semcov.planners.plan_capability_aware`):
- a cell is only ever allocated to a robot whose admitted set holds it and which reaches it from its
  start through its own admitted cells (0 % capability-infeasible allocation);
- every cell that some robot reaches that way is allocated to one robot, and covered by its walk;
- each walk only occupies the robot's admitted cells (`admitted=` overrides them, as motion
  grounding does when it re-decomposes, exactly as for the proposed planner).

Cost model (all times in seconds; `step_costs`):
- a move between 4-adjacent cells takes cell_size_m / v, with v the robot's nominal speed from its
  world-file motion limits (`semcov.config.motion.motion_of(robot)`): a quadruped's
  max_speed_mps (default 1.0 m/s), a UAV's cruise_speed_mps (default 2.0 m/s); a robot of platform
  "other" moves at 1.0 m/s;
- a change of heading between two consecutive moves adds a turn cost: a quadruped turns in place at
  max_yaw_rate_rps (default 1.5 rad/s), so pi/2 / yaw rate for a 90 degree turn (1.05 s) and pi / yaw
  rate for a reversal (2.09 s); a UAV does not yaw but stops and accelerates again along the new
  axis, which loses cruise / a seconds against flying on, with a = g tan(max_tilt_deg) its largest
  horizontal acceleration (2.0 / (9.81 tan 20 deg) = 0.56 s with the defaults), for a 90 degree turn
  and a reversal alike; a robot of platform "other" turns for free;
- the first move has no turn cost (the robot may start facing any way); a robot's time is the sum
  over its walk, and the mission time is the longest robot's time.
The UAV's grounded coverage schedule allows segment_time_factor (default 3) times the cruise time
per segment; the planner uses the nominal cruise speed, not that slack. Callers with measured
per-step durations (e.g. from motion grounding) pass their own `StepCost` per robot. With
objective="steps" (the `balanced_steps` planner, `plan_balanced_steps`) every move of every robot
costs 1 and turns nothing, so the same search minimises the makespan in moves instead.

Method:
1. Each robot's reach: BFS from its start through its admitted cells. A cell reached by exactly one
   robot is fixed to it, as is each robot's start cell (unless `admitted=` excludes it); the other
   reached cells are shared.
2. Start from the proposed planner's partition (the geodesic Voronoi: least grid-step distance,
   ties to the robot listed first), which is the additively weighted partition with zero offsets.
3. Offset search: a shared cell goes to the reaching robot with the least d_i + b_i (d_i: grid-step
   distance from robot i's start, b_i: its offset; ties to the robot listed first). Each round raises
   the offset of the robot whose walk takes longest to each of its next breakpoints (the values at
   which some of its shared cells change hands) and keeps the best partition if it lowers the
   objective. Regions of such a partition stay connected to their robot's start along shortest
   paths, so the coverage walks stay short.
4. Boundary editing: the longest robot hands shared cells on the border of another robot's region
   (most distant from its own start relative to the other robot's first) to that robot in chunks
   sized by the time gap, halving the chunk until a transfer lowers the pair's longer time.
5. Ordering: each robot's region is ordered by the fastest, under the cost model, of 17 walks
   (WALK_ORDERINGS): the project's coverage ordering (`semcov.coverage.coverage_path`) and two
   row-lane orderings (`_lane_walk`, with and without running on through up to 3 non-target cells),
   these two each on the grid and its seven mirror images / transposes (which change their
   tie-breaks), and a run-by-run walk
   (`_segment_walk`: each maximal run of region cells along a row, or a column, walked end to end,
   the runs ordered and oriented by 2-opt on grid-step distances between run ends); the best one's
   first visits are then reordered by 2-opt on grid-step distances (`_tour_walk`) if that is faster.
6. Walk sharing and re-balancing: a shared cell of robot m that another robot's walk already passes
   goes to that robot (its walk is unchanged) when m's walk over the rest is faster; then step 4
   runs again on the walks; repeated until neither helps.
Every partition is scored with real walks under the cost model (steps 3-4 and step 6's boundary
edits: the faster of the two row-lane orderings SCORED_ORDERINGS); the objective is the descending
vector of robot times, compared lexicographically (the longest first), and no step accepts a change
that raises the longest time. The proposed partition is the starting point; at the end the plan is
compared with the proposed plan (the proposed partition walked in the proposed ordering) and, if
the search ended above it, the proposed partition with its fastest walks (which the proposed
ordering is among) is returned instead, so the mission time never exceeds the proposed planner's.
Deterministic: `seed` is unused, and the search effort is bounded by a count of grid cells walked
(`walk_budget_cells`), not by the clock.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np
from numba import njit

from semcov.coverage import coverage_path, flat_to_cells
from semcov.errors import SemcovError
from semcov.grid import SemanticGrid
from semcov.gridsearch import bfs_distance, bfs_fill, greedy_coverage
from semcov.plans import Plan
from semcov.team import Robot, admitted_masks

GRAVITY_MPS2 = 9.81
OBJECTIVES = ("time", "steps")  # plan_balanced's objective: mission time (s), or makespan (moves)
OTHER_SPEED_MPS = 1.0
_DR = np.array([-1, 1, 0, 0], dtype=np.int64)
_DC = np.array([0, 0, -1, 1], dtype=np.int64)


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
    step_of = np.array([-w, w, -1, 1], dtype=np.int64)
    cur = (start_r + 1) * w + start_c + 1
    path = np.empty(max(16, 2 * remaining + 1), dtype=np.int64)
    path[0] = cur
    length = 1
    if pending[cur]:
        pending[cur] = False
        remaining -= 1
    stamp = np.zeros(n, dtype=np.int64)
    parent = np.empty(n, dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    seg = np.empty(n, dtype=np.int64)
    call = 0
    heading = -1
    last_lane = 3
    while remaining > 0:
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
                    best_k = heading
                    best_s = -1
                    break
        if best_k >= 0:
            nxt = cur + step_of[best_k]
            count = 1
            seg[0] = nxt
        else:  # BFS to the nearest pending target
            call += 1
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
            if found < 0:  # the rest is unreachable from here
                break
            count = 0
            node = found
            while node != cur:
                seg[count] = node
                count += 1
                node = parent[node]
            # seg holds the route reversed; flip it in place
            for i in range(count // 2):
                seg[i], seg[count - 1 - i] = seg[count - 1 - i], seg[i]
        if length + count > path.shape[0]:
            grown = np.empty(2 * (length + count), dtype=np.int64)
            grown[:length] = path[:length]
            path = grown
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


@dataclass(frozen=True)
class StepCost:
    """Time a robot spends per walk step (seconds): a move to a 4-adjacent cell, and the extra time
    of a 90 degree heading change and of a reversal between two consecutive moves."""

    move_s: float
    turn90_s: float = 0.0
    turn180_s: float = 0.0


def step_cost(robot: Robot, cell_size_m: float = 1.0) -> StepCost:
    """The cost model of the module docstring for one robot on cells of `cell_size_m` metres."""
    from semcov.config.motion import QuadrupedMotion, UAVMotion, motion_of

    lim = motion_of(robot)
    if isinstance(lim, QuadrupedMotion):
        yaw = float(lim.max_yaw_rate_rps)
        return StepCost(cell_size_m / float(lim.max_speed_mps), 0.5 * math.pi / yaw, math.pi / yaw)
    if isinstance(lim, UAVMotion):
        v = float(lim.cruise_speed_mps)
        stop_go = v / (GRAVITY_MPS2 * math.tan(math.radians(float(lim.max_tilt_deg))))
        return StepCost(cell_size_m / v, stop_go, stop_go)
    return StepCost(cell_size_m / OTHER_SPEED_MPS)


def team_step_costs(grid: SemanticGrid, team: Sequence[Robot]) -> list[StepCost]:
    """`step_cost` of every robot on `grid`'s cell size."""
    return [step_cost(r, float(grid.cell_size_m)) for r in team]


def walk_counts(path: np.ndarray) -> tuple[int, int, int]:
    """(moves, 90 degree turns, reversals) of a 4-connected walk given as (L, 2) cells."""
    path = np.asarray(path, dtype=np.int64).reshape(-1, 2)
    if len(path) < 2:
        return 0, 0, 0
    d = np.diff(path, axis=0)
    if len(d) < 2:
        return len(d), 0, 0
    dot = (d[1:] * d[:-1]).sum(axis=1)
    return int(len(d)), int((dot == 0).sum()), int((dot < 0).sum())


def walk_time_s(path: np.ndarray, cost: StepCost) -> float:
    """Seconds a robot with `cost` takes to walk `path` ((L, 2) cells) under the cost model."""
    moves, t90, t180 = walk_counts(path)
    return moves * cost.move_s + t90 * cost.turn90_s + t180 * cost.turn180_s


def mission_time_s(grid: SemanticGrid, team: Sequence[Robot], plan: Plan, costs: Sequence[StepCost] | None = None) -> float:
    """Longest robot's walk time in seconds (any planner's plan; default costs: `team_step_costs`)."""
    costs = team_step_costs(grid, team) if costs is None else costs
    return max((walk_time_s(p, c) for p, c in zip(plan.paths, costs)), default=0.0)


def reach_masks(team: Sequence[Robot], admitted: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((N, R, C) int32 grid-step distances, -1 unreachable; (N, R, C) bool reach) of each robot
    from its start through its admitted cells."""
    dist = np.stack([bfs_distance(np.ascontiguousarray(admitted[i], dtype=bool), *r.start) for i, r in enumerate(team)])
    return dist, dist >= 0


def line_cover_number(cells: np.ndarray, allowed: np.ndarray | None = None) -> int:
    """tau: the fewest straight runs of `allowed` cells that together hold every True cell of the
    2-D bool mask `cells` (which must lie in `allowed`).

    A run is a maximal stretch of consecutive `allowed` cells in one grid row or one column; with
    `allowed` None (every cell allowed) the runs are whole rows and columns. Each cell lies in one
    row run and one column run, so by Koenig's theorem tau equals the size of a maximum matching of
    the bipartite graph with the row runs and the column runs as its two sides and one edge per
    True cell (a set of runs covers every cell exactly when it is a vertex cover of that graph);
    found with `scipy.sparse.csgraph.maximum_bipartite_matching`. 0 for an empty mask.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching

    cells = np.asarray(cells, dtype=bool)
    ok = np.ones(cells.shape, dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
    if (cells & ~ok).any():
        raise ValueError("line_cover_number: every cell to cover must be allowed")
    r, c = np.nonzero(cells)
    if len(r) == 0:
        return 0

    def run_ids(mask: np.ndarray) -> np.ndarray:
        # a new run starts at every allowed cell whose left neighbour is not allowed (or the row start)
        start = mask & ~np.pad(mask, ((0, 0), (1, 0)))[:, :-1]
        return np.cumsum(start.ravel()).reshape(mask.shape) - 1

    row_run = run_ids(ok)[r, c]
    col_run = run_ids(ok.T).T[r, c]
    graph = csr_matrix((np.ones(len(r), dtype=np.int8), (row_run, col_run)),
                       shape=(int(row_run.max()) + 1, int(col_run.max()) + 1))
    match = maximum_bipartite_matching(graph, perm_type="column")
    return int((match >= 0).sum())


def _turn_bound_lp(forced_moves: Sequence[int], forced_turns: Sequence[int], team_moves: int, team_turns: int,
                   costs: Sequence[StepCost]) -> float:
    """min T s.t. L_i m_i + K_i t_i <= T, L_i >= forced_moves[i], K_i >= forced_turns[i],
    sum L_i >= team_moves, sum K_i >= team_turns, everything >= 0 (m_i: move time, t_i: the cheaper
    of a 90 degree turn and a reversal; seconds). Solved with HiGHS (`scipy.optimize.linprog`)."""
    from scipy.optimize import linprog

    n = len(costs)
    # variables: T, L_0..L_{n-1}, K_0..K_{n-1}
    a_ub = np.zeros((n + 2, 1 + 2 * n))
    b_ub = np.zeros(n + 2)
    for i, c in enumerate(costs):
        a_ub[i, 0] = -1.0
        a_ub[i, 1 + i] = c.move_s
        a_ub[i, 1 + n + i] = min(c.turn90_s, c.turn180_s)
    a_ub[n, 1:1 + n] = -1.0
    b_ub[n] = -float(team_moves)
    a_ub[n + 1, 1 + n:] = -1.0
    b_ub[n + 1] = -float(team_turns)
    bounds = [(0.0, None)] + [(float(max(f, 0)), None) for f in forced_moves] + [(float(max(k, 0)), None) for k in forced_turns]
    objective = np.zeros(1 + 2 * n)
    objective[0] = 1.0
    res = linprog(objective, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if res.status != 0:  # cannot happen: T large enough is always feasible
        raise RuntimeError(f"turn-aware lower bound: linprog failed ({res.message})")
    return float(res.x[0])


def lower_bound(grid: SemanticGrid, team: Sequence[Robot], admitted: np.ndarray | None = None,
                costs: Sequence[StepCost] | None = None) -> dict:
    """Lower bounds on any plan's makespan (moves) and mission time (s) that covers every cell some
    robot reaches, each robot staying in its admitted cells.

    Simple bound ("steps", "seconds"): robot i must visit its exclusive cells E_i (reached by no
    other robot) and its start, so it moves at least |E_i + start| - 1 times; the team visits all U
    reached cells, robot i at most moves_i + 1 distinct ones, so the moves sum to at least |U| - N.
    In seconds, with m_i robot i's move time: max(max_i (|E_i + start| - 1) m_i, (|U| - N) /
    sum_i 1 / m_i); in moves the same with every m_i = 1 (rounded up). Turns are left out, so it
    holds for any turn cost.

    Turn-aware bound ("seconds_turns", seconds): a walk is a sequence of maximal straight runs
    (consecutive moves in one direction), one turn (90 degrees or a reversal) between two runs, so
    its turns are its runs less one. The cells of one run are consecutive cells of one grid row or
    column, all reached by robot i (R_i), so they lie in one maximal straight stretch of R_i; the
    runs of robot i's walk are therefore at least tau(V_i), the fewest such stretches covering the
    set V_i of cells it visits (`line_cover_number(V_i, R_i)`; for the team, stretches of the union
    of the R_i), and it turns at least tau(V_i) - 1 times, each turn costing at least
    t_i = min(turn90_s, turn180_s) (the defaults have turn180 >= turn90). Robot i's time is then at
    least L_i m_i + K_i t_i with L_i its moves and K_i its turns, where L_i >= |E_i + start| - 1
    and K_i >= tau(E_i + start) - 1 (V_i holds E_i and the start; tau does not shrink on a
    superset); over the team, sum L_i >= |U| - N as above and sum K_i >= sum_i tau(V_i) - N >=
    tau(U) - N (each robot's stretches lie in stretches of the union, and together they cover the
    union of the V_i, which holds U). The least T with L_i m_i + K_i t_i <= T for every robot under
    these constraints, over real L_i, K_i >= 0, is a linear program (HiGHS through
    `scipy.optimize.linprog`) whose optimum no plan beats. Without the turn terms the same program
    has the simple bound as its optimum, so this one is never below "seconds" (up to the solver's
    tolerance, about 1e-9 s).

    Returns {"steps", "seconds", "seconds_turns", "forced_steps" (per robot: |E_i + start| - 1),
    "forced_turns" (per robot: tau(E_i + start) - 1), "team_lines" (tau(U)), "reachable_cells"}.
    """
    if admitted is None:
        admitted = admitted_masks(grid, team)
    costs = team_step_costs(grid, team) if costs is None else costs
    _, reach = reach_masks(team, admitted)
    n = len(team)
    count = reach.sum(axis=0)
    forced, forced_turns = [], []
    for i, r in enumerate(team):
        own = reach[i] & (count == 1)
        own[r.start] = True
        forced.append(int(own.sum()) - 1)
        forced_turns.append(line_cover_number(own, reach[i] | own) - 1)
    total = int((count > 0).sum())
    team_moves = max(total - n, 0)
    steps = max(max(forced), math.ceil(team_moves / n))
    seconds = max(max(f * c.move_s for f, c in zip(forced, costs)), team_moves / sum(1.0 / c.move_s for c in costs))
    lines = line_cover_number(count > 0, count > 0)
    seconds_turns = _turn_bound_lp(forced, forced_turns, team_moves, max(lines - n, 0), costs)
    return {"steps": int(steps), "seconds": float(seconds), "seconds_turns": seconds_turns, "forced_steps": forced,
            "forced_turns": forced_turns, "team_lines": lines, "reachable_cells": total}


@njit(cache=True)
def _tour_walk(allowed, nodes, max_passes):
    """Walk visiting the flat cells `nodes` (nodes[0]: the start, kept first), reordered by 2-opt on
    BFS grid-step distances through `allowed` cells (an open path: segment reversals while one
    lowers the summed distance, at most `max_passes` sweeps), joined by shortest paths that keep
    their heading where a tie allows. Returns the flat-index walk; nodes must be mutually reachable."""
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    k = nodes.shape[0]
    ok = allowed.ravel()
    dmap = np.full((k, n), -1, dtype=np.int32)
    queue = np.empty(n, dtype=np.int64)
    for a in range(k):  # BFS from each node, into its row of dmap
        bfs_fill(ok, n_rows, n_cols, nodes[a], dmap[a], queue)
    return _tour_from_rows(n_rows, n_cols, nodes, max_passes, dmap, np.arange(k))


@njit(cache=True)
def _tour_from_rows(n_rows, n_cols, nodes, max_passes, rows, row_of):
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
                if delta < 0:
                    lo, hi = i, j
                    while lo < hi:
                        order[lo], order[hi] = order[hi], order[lo]
                        lo += 1
                        hi -= 1
                    improved = True
        if not improved:
            break
    total = 1
    for i in range(1, k):
        total += d[order[i - 1], order[i]]
    walk = np.empty(total, dtype=np.int64)
    walk[0] = nodes[order[0]]
    length = 1
    seg = np.empty(n, dtype=np.int64)
    for i in range(1, k):
        src = row_of[order[i - 1]]
        cur = nodes[order[i]]
        steps = rows[src, cur]
        heading = -1
        for s in range(steps):  # descend from the leg's end back to its start
            seg[s] = cur
            r = cur // n_cols
            c = cur % n_cols
            best = -1
            for t in range(5):
                q = heading if t == 0 else t - 1
                if q < 0 or (t > 0 and q == heading):
                    continue
                rr = r + _DR[q]
                cc = c + _DC[q]
                if 0 <= rr < n_rows and 0 <= cc < n_cols and rows[src, rr * n_cols + cc] == rows[src, cur] - 1:
                    best = q
                    break
            heading = best
            cur = (r + _DR[best]) * n_cols + (c + _DC[best])
        for s in range(steps):
            walk[length] = seg[steps - 1 - s]
            length += 1
    return walk[:length]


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
                    lo, hi = i, j
                    while lo < hi:
                        order[lo], order[hi] = order[hi], order[lo]
                        lo += 1
                        hi -= 1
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
            cr = cur // n_cols
            cc = cur % n_cols
            nxt = -1
            for t in range(5):
                q = heading if t == 0 else t - 1
                if q < 0 or (t > 0 and q == heading):
                    continue
                rr = cr + _DR[q]
                c2 = cc + _DC[q]
                if 0 <= rr < n_rows and 0 <= c2 < n_cols and rows[goal, rr * n_cols + c2] == rows[goal, cur] - 1:
                    nxt = rr * n_cols + c2
                    heading = q
                    break
            cur = nxt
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
    into dist[s] the grid steps from s (0 at s, whether or not it is `ok`) to every flat cell
    through `ok` cells (-1 where unreachable) and mark it done. The same distances as `semcov.gridsearch.bfs_fill`,
    by a BFS on a copy of the grid with a border of blocked cells (no bounds tests), kept here so
    that a row, once computed, serves every later walk of the same robot and frame."""
    w = n_cols + 2
    okp = np.zeros((n_rows + 2) * w, dtype=np.bool_)
    for r in range(n_rows):
        for c in range(n_cols):
            okp[(r + 1) * w + c + 1] = ok[r * n_cols + c]
    rowp = np.full((n_rows + 2) * w, -1, dtype=np.int32)
    qp = np.empty((n_rows + 2) * w, dtype=np.int64)
    for p in range(srcs.shape[0]):
        src = srcs[p]
        if done[src]:
            continue
        sp = (src // n_cols + 1) * w + src % n_cols + 1
        rowp[sp] = 0
        qp[0] = sp
        head = 0
        tail = 1
        while head < tail:
            idx = qp[head]
            head += 1
            nd = rowp[idx] + 1
            for nb in (idx - w, idx + w, idx - 1, idx + 1):
                if okp[nb] and rowp[nb] < 0:
                    rowp[nb] = nd
                    qp[tail] = nb
                    tail += 1
        row = dist[src]
        for r in range(n_rows):
            base = (r + 1) * w + 1
            for c in range(n_cols):
                row[r * n_cols + c] = rowp[base + c]
        for q in range(tail):  # reset the visited cells for the next source
            rowp[qp[q]] = -1
        done[src] = True


@njit(cache=True)
def _tour_walk_cached(allowed, nodes, max_passes, dist, done):
    """`_tour_walk` with its distance maps taken from (and added to) the all-cells cache
    `dist` / `done` of `_fill_rows` for this `allowed` grid: the same walk, without the BFS from
    every node on every call."""
    n_rows, n_cols = allowed.shape
    _fill_rows(allowed.ravel(), n_rows, n_cols, dist, done, nodes)
    return _tour_from_rows(n_rows, n_cols, nodes, max_passes, dist, nodes)


@njit(cache=True)
def _segment_walk_cached(allowed, targets, start_r, start_c, max_passes, dist, done):
    """`_segment_walk` with its distance maps taken from (and added to) the all-cells cache
    `dist` / `done` of `_fill_rows` for this `allowed` grid (in this frame): the same walk."""
    n_rows, n_cols = allowed.shape
    ok = allowed.ravel()
    ends = _run_ends(ok, targets.ravel(), n_rows, n_cols, start_r * n_cols + start_c)
    _fill_rows(ok, n_rows, n_cols, dist, done, ends.ravel())
    return _segment_from_rows(n_rows, n_cols, ends, max_passes, dist, ends)


# orderings: (kernel, transpose, flip rows, flip cols); the scorer uses SCORED_ORDERINGS
SKIP = {"lanes": 0, "lanes-skip": 3}  # cells a lane may run on through non-target cells to reach a target
_SYMMETRIES = tuple((t, fr, fc) for t in (False, True) for fr in (False, True) for fc in (False, True))
_SCORED_FIRST = (("greedy", False, False, False), ("lanes-skip", False, False, False), ("lanes-skip", True, False, False))
ORDERINGS = _SCORED_FIRST + tuple(
    o for o in ((k, *sym) for k in ("greedy", "lanes", "lanes-skip") for sym in _SYMMETRIES) if o not in _SCORED_FIRST)
PROPOSED_ORDERING = ORDERINGS[0]  # the proposed planner's coverage ordering (`coverage_path`)
# steps 3-4 (and step 6's boundary edits) score a partition with the two row-lane orderings only:
# on Table II configurations 0-99 that gave a lower mean mission time than adding the greedy
# ordering (214.3 s against 215.1 s) at less cost (docs/engineering/issue-13.md, session 2 runtime)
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
    a, g = allowed, region
    r, c = int(start[0]), int(start[1])
    if transpose:
        a, g, r, c = a.T, g.T, c, r
    rows, cols = a.shape
    if flip_r:
        a, g, r = a[::-1], g[::-1], rows - 1 - r
    if flip_c:
        a, g, c = a[:, ::-1], g[:, ::-1], cols - 1 - c
    a, g = np.ascontiguousarray(a), np.ascontiguousarray(g & a)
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
def _orderings_kernel(allowed, region, start_r, start_c, kinds, syms, skips, move_s, turn90_s, turn180_s):
    """(index of the fastest ordering that covers `region`, its seconds): ordering o runs kernel
    kinds[o] (0: `greedy_coverage`, 1: `_lane_walk` with skips[o]) on the frame syms[o] = 4 transpose
    + 2 flip rows + flip cols of the grid (`_frame`, built once per frame), scored by `_flat_score`;
    the first strictly faster one (by more than 1e-9 s) wins, as in `_best_ordering`. (-1, inf)
    when none covers the region."""
    n_rows, n_cols = allowed.shape
    n = n_rows * n_cols
    fa = np.zeros((8, n), dtype=np.bool_)
    fg = np.zeros((8, n), dtype=np.bool_)
    have = np.zeros(8, dtype=np.bool_)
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
        if covers and t < best_t - 1e-9:
            best = o
            best_t = t
    return best, best_t


_ORDERING_ARRAYS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _best_ordering(allowed: np.ndarray, region: np.ndarray, start: tuple[int, int], cost: StepCost,
                   orderings: Sequence[tuple]) -> tuple[tuple, float]:
    """(the fastest of `orderings` that covers `region` (already & `allowed`), its seconds under
    `cost`), scored in each ordering's own frame (moves and turns do not change under mirroring or
    transposing) by one `_orderings_kernel` call; `ordered_walk` gives its walk."""
    key = tuple(orderings)
    arrays = _ORDERING_ARRAYS.get(key)
    if arrays is None:
        kinds = np.array([0 if o[0] == "greedy" else 1 for o in key], dtype=np.int64)
        syms = np.array([4 * bool(o[1]) + 2 * bool(o[2]) + bool(o[3]) for o in key], dtype=np.int64)
        skips = np.array([0 if o[0] == "greedy" else SKIP[o[0]] for o in key], dtype=np.int64)
        arrays = _ORDERING_ARRAYS[key] = (kinds, syms, skips)
    best, best_t = _orderings_kernel(np.ascontiguousarray(allowed, dtype=bool), np.ascontiguousarray(region, dtype=bool),
                                     int(start[0]), int(start[1]), *arrays, float(cost.move_s), float(cost.turn90_s),
                                     float(cost.turn180_s))
    assert best >= 0, "balanced: no ordering covers the region"
    return key[best], float(best_t)


def best_walk(allowed: np.ndarray, region: np.ndarray, start: tuple[int, int], cost: StepCost,
              orderings: Sequence[tuple] = ORDERINGS, tour: bool = False,
              dist: _DistRows | None = None) -> tuple[np.ndarray, float]:
    """The fastest walk (and its seconds under `cost`) over `orderings` that covers all of `region`;
    with `tour`, the run-by-run walks (`_segment_walk`, row runs and column runs) compete too, and
    the best one's first visits are then reordered by `_tour_walk` (twice, each time
    from the visits of the walk before) while that is faster, while (region cells + 1) x grid cells is
    at most TOUR_MAX_ENTRIES (the distance maps' memory). Times and coverage are scored in each
    ordering's own frame (moves and turns do not change under mirroring or transposing); only the
    best walk is mapped back (`ordered_walk` gives any one of them). `dist`, the robot's
    `_DistRows` for this `allowed` grid, lets the tour and run-by-run walks reuse its distance rows
    (the same walks, computed with fewer BFS)."""
    region = region & allowed
    best_order, best_t = _best_ordering(allowed, region, start, cost, orderings)
    best_path = ordered_walk(allowed, region, start, best_order)
    if tour and (int(region.sum()) + 1) * 2 * region.size <= TOUR_MAX_ENTRIES:
        for transpose in (False, True):
            a, g, r, c = _frame(allowed, region, start, transpose, False, False)
            if dist is None:
                flat = _segment_walk(a, g, r, c, TOUR_PASSES)
            else:
                flat = _segment_walk_cached(a, g, r, c, TOUR_PASSES, *dist.get(transpose))
            if len(flat) == 0:
                continue
            t, covers = _flat_score(flat, g.ravel(), a.shape[1], cost.move_s, cost.turn90_s, cost.turn180_s)
            if covers and t < best_t - 1e-9:
                path = flat_to_cells(flat, a.shape[1])
                best_path, best_t = (np.ascontiguousarray(path[:, ::-1]) if transpose else path), t
    if tour and 2 < int(region.sum()) + 1 and (int(region.sum()) + 1) * region.size <= TOUR_MAX_ENTRIES:
        a = np.ascontiguousarray(allowed)
        for _ in range(2):
            nodes = first_visits(best_path, region, allowed.shape[1])
            if dist is None:
                flat = _tour_walk(a, nodes, TOUR_PASSES)
            else:
                flat = _tour_walk_cached(a, nodes, TOUR_PASSES, *dist.get(False))
            path = flat_to_cells(flat, allowed.shape[1])
            t = walk_time_s(path, cost)
            if not (t < best_t - 1e-9 and _covers(path, region)):
                break
            best_path, best_t = path, t
    return best_path, best_t


class _Scorer:
    """Best walk times over SCORED_ORDERINGS for candidate regions, cached per (robot, region)."""

    def __init__(self, admitted: np.ndarray, team: Sequence[Robot], costs: Sequence[StepCost], budget: list[int]):
        self.admitted = [np.ascontiguousarray(a, dtype=bool) for a in admitted]
        self.team = team
        self.costs = costs
        self.cache: dict[tuple[int, bytes], float] = {}
        self.walks = 0
        self.budget = budget  # [grid cells still to walk over]; shared with `_Walks`

    def time(self, i: int, region: np.ndarray) -> float:
        key = (i, np.packbits(region).tobytes())
        hit = self.cache.get(key)
        if hit is None:
            _, hit = _best_ordering(self.admitted[i], region & self.admitted[i], self.team[i].start, self.costs[i],
                                    SCORED_ORDERINGS)
            self.cache[key] = hit
            self.walks += SCORED
            self.budget[0] -= SCORED * region.size
        return hit

    def times(self, owner: np.ndarray) -> np.ndarray:
        return np.array([self.time(i, owner == i) for i in range(len(self.team))])


def _objective(times: np.ndarray) -> tuple[float, ...]:
    return tuple(np.round(np.sort(times)[::-1], 9))


def _offset_owner(dist: np.ndarray, reach: np.ndarray, offsets: np.ndarray, fixed_owner: np.ndarray) -> np.ndarray:
    """(R, C) int16 owner: fixed cells keep theirs, shared cells go to argmin d_i + b_i (ties: lowest i)."""
    key = np.where(reach, dist + offsets[:, None, None], np.inf)
    owner = np.argmin(key, axis=0).astype(np.int16)
    owner[~reach.any(axis=0)] = -1
    return np.where(fixed_owner >= 0, fixed_owner, owner).astype(np.int16)


def _boundary_edit(owner, times, shared, reach, dist, costs, time_of, max_edits, budget):
    """Step 4: hand shared cells of the longest robot m on the border of a shorter robot j's
    region to j, the cells most distant from m relative to j first, in chunks sized by the time
    gap and halved until max(new t_m, new t_j) < t_m. Returns (owner, times, accepted edits)."""
    n = len(times)
    edits = 0
    while edits < max_edits and n > 1 and budget[0] > 0:
        m = int(np.argmax(times))
        mine = shared & (owner == m)
        moved = False
        for j in np.argsort(times):
            j = int(j)
            if j == m or times[j] >= times[m]:
                continue
            oj = owner == j
            nb = np.zeros_like(mine)
            nb[1:] |= oj[:-1]
            nb[:-1] |= oj[1:]
            nb[:, 1:] |= oj[:, :-1]
            nb[:, :-1] |= oj[:, 1:]
            cells = np.argwhere(mine & reach[j] & nb)
            if len(cells) == 0:
                continue
            dm, dj = dist[m][cells[:, 0], cells[:, 1]], dist[j][cells[:, 0], cells[:, 1]]
            cells = cells[np.lexsort((-dm, dj - dm))]
            gap = (times[m] - times[j]) / (costs[m].move_s + costs[j].move_s)
            k = int(min(len(cells), max(1, math.floor(gap))))
            while k >= 1:
                o = owner.copy()
                o[cells[:k, 0], cells[:k, 1]] = j
                tm, tj = time_of(m, o == m), time_of(j, o == j)
                if max(tm, tj) < times[m] - 1e-9:
                    owner, times = o, times.copy()
                    times[m], times[j] = tm, tj
                    moved = True
                    break
                k //= 2
            if moved:
                break
        if not moved:
            break
        edits += 1
    return owner, times, edits


class _Walks:
    """The robots' current walks and times; `trial` scores a region with SCORED_ORDERINGS and
    remembers the walk, `commit` adopts the remembered walks of a new partition."""

    def __init__(self, admitted, team, costs, owner, budget, dist=None):
        self.admitted, self.team, self.costs, self.budget = admitted, team, costs, budget
        self.dist = dist if dist is not None else [None] * len(team)  # per robot `_DistRows` or None
        found = [best_walk(admitted[i], owner == i, r.start, costs[i], WALK_ORDERINGS, tour=True, dist=self.dist[i])
                 for i, r in enumerate(team)]
        self.paths = [p for p, _ in found]
        self.times = np.array([t for _, t in found])
        self.owner = owner.copy()
        self.tried: dict[tuple[int, bytes], tuple[tuple, float]] = {}

    def trial(self, i: int, region: np.ndarray) -> float:
        key = (i, np.packbits(region).tobytes())
        if key not in self.tried:  # the best ordering only; `commit` walks it for the regions it adopts
            self.tried[key] = _best_ordering(self.admitted[i], region & self.admitted[i], self.team[i].start,
                                             self.costs[i], SCORED_ORDERINGS)
            self.budget[0] -= SCORED * region.size
        return self.tried[key][1]

    def commit(self, owner: np.ndarray, times: np.ndarray) -> None:
        for i in range(len(self.team)):
            region = owner == i
            if (region != (self.owner == i)).any():
                ordering, t = self.tried[(i, np.packbits(region).tobytes())]
                self.paths[i] = ordered_walk(self.admitted[i], region, self.team[i].start, ordering)
                self.times[i] = t
        assert np.allclose(self.times, times)
        self.owner = owner.copy()
        self.tried.clear()

    def share(self, owner: np.ndarray, shared: np.ndarray) -> int:
        """Step 6: a shared cell of robot m that another robot's walk already passes goes to the
        fastest such robot (whose walk stays as it is), if m's walk over the rest is faster.
        Edits `owner` in place; returns the number of robots whose time fell."""
        gained = 0
        for m in np.argsort(-self.times):
            m = int(m)
            passed = np.full(owner.shape, -1, dtype=np.int16)
            for j in np.argsort(-self.times):  # written slowest first: the fastest passer wins
                if int(j) != m:
                    passed[self.paths[j][:, 0], self.paths[j][:, 1]] = j
            give = (owner == m) & (passed >= 0) & shared
            if not give.any():
                continue
            path, t = best_walk(self.admitted[m], (owner == m) & ~give, self.team[m].start, self.costs[m],
                                WALK_ORDERINGS, tour=True, dist=self.dist[m])
            if t < self.times[m] - 1e-9:
                owner[give] = passed[give]
                self.paths[m], self.times[m] = path, t
                gained += 1
        self.owner = owner.copy()
        return gained


def plan_balanced(
    grid: SemanticGrid,
    team: Sequence[Robot],
    *,
    seed: int = 0,
    admitted: np.ndarray | None = None,
    step_costs: Sequence[StepCost] | None = None,
    objective: str = "time",
    max_rounds: int = 60,
    breakpoints_per_round: int = 12,
    max_edits: int = 200,
    walk_budget_cells: int = 20_000_000,
) -> Plan:
    """Capability-aware coverage plan minimising mission time (see the module docstring).

    Args:
        grid: the semantic map (its cell_size_m, metres, scales the move times).
        team: robots; their `motion` limits give the speeds and turn costs.
        seed: unused (the method is deterministic); accepted for a uniform planner signature.
        admitted: optional (N, R, C) bool override of the cells each robot may occupy (as for the
            proposed planner; motion grounding passes the dynamically reachable cells).
        step_costs: optional per-robot `StepCost` (seconds) replacing the motion-limit model (only
            with objective="time").
        objective: "time" (default) minimises the mission time in seconds under the cost model;
            "steps" minimises the makespan in moves (every move costs 1, turns 0, for every robot,
            whatever its speed), i.e. the same search with `StepCost(1.0)` for each robot.
        max_rounds: offset-search rounds at most (step 3).
        breakpoints_per_round: offsets tried per round for the longest robot (step 3).
        max_edits: accepted boundary transfers at most (step 4, and per round of step 6).
        walk_budget_cells: search effort: steps 3, 4 and 6 stop trying partitions once the walks
            they scored add up to this many grid cells (a deterministic budget; it binds from about
            200 x 200 cells up, below that the other limits end the search first).
    Returns:
        Plan "balanced"; info holds the objective, the robot times (s), the mission time (s), the
        lower bound (`lower_bound`, with `step_costs` where given), the proposed plan's value of the
        objective (the proposed partition in the proposed ordering: "proposed_partition_mission_time_s"
        in seconds, or with objective="steps" "proposed_partition_makespan_moves"), whether the search
        fell back to the proposed partition, and the walks scored. With objective="steps" it also
        holds "robot_moves" and "makespan_moves"; its robot and mission times are those of the same
        walks under the motion-limit cost model.
    Raises:
        SemcovError: an unknown `objective`, or `step_costs` with objective="steps" (there every
            move costs 1 and turns nothing, so step costs cannot apply).
    """
    del seed
    if objective not in OBJECTIVES:
        raise SemcovError(f"balanced planner: objective {objective!r} unknown; expected one of {list(OBJECTIVES)}")
    if objective == "steps" and step_costs is not None:
        raise SemcovError("balanced planner: step_costs cannot apply with objective='steps' (every move costs 1 and "
                          "turns nothing there); drop step_costs, or use objective='time'")
    t0 = time.perf_counter()
    n = len(team)
    if admitted is None:
        admitted = admitted_masks(grid, team)
    admitted = np.asarray(admitted, dtype=bool)
    if objective == "steps":
        costs = [StepCost(1.0)] * n
    else:
        costs = list(team_step_costs(grid, team) if step_costs is None else step_costs)
    dist, reach = reach_masks(team, admitted)
    count = reach.sum(axis=0)
    fixed_owner = np.full(grid.shape, -1, dtype=np.int16)
    single = count == 1
    fixed_owner[single] = np.argmax(reach, axis=0)[single]
    for i in reversed(range(n)):  # a start cell is its own robot's (the first listed, if shared)
        if reach[i][team[i].start]:  # (not where `admitted` excludes it)
            fixed_owner[team[i].start] = i
    shared = (count > 1) & (fixed_owner < 0)
    budget = [int(walk_budget_cells)]
    scorer = _Scorer(admitted, team, costs, budget)

    # step 2-3: offset search from the proposed partition (zero offsets)
    offsets = np.zeros(n)
    owner = _offset_owner(dist, reach, offsets, fixed_owner)
    times = scorer.times(owner)
    proposed_owner = owner.copy()
    best = _objective(times)
    distf = dist.astype(float)
    for _ in range(max_rounds if shared.any() and n > 1 else 0):
        if budget[0] <= 0:
            break
        m = int(np.argmax(times))
        mine = shared & (owner == m)
        if not mine.any():
            break
        # margin of each of m's shared cells to its next-best reaching robot
        other = np.where(reach, distf + offsets[:, None, None], np.inf)
        other[m] = np.inf
        margin = other.min(axis=0) - (distf[m] + offsets[m])
        levels = np.unique(margin[mine & np.isfinite(margin)])
        if len(levels) == 0:
            break
        picks = levels[: breakpoints_per_round] if len(levels) <= breakpoints_per_round else \
            levels[np.unique(np.linspace(0, len(levels) - 1, breakpoints_per_round).round().astype(int))]
        cand = None
        for lv in picks:
            trial = offsets.copy()
            trial[m] += lv + 0.5  # past the breakpoint, off any tie
            o = _offset_owner(dist, reach, trial, fixed_owner)
            t = scorer.times(o)
            obj = _objective(t)
            if obj < best and (cand is None or obj < cand[0]):
                cand = (obj, trial, o, t)
        if cand is None:
            break
        best, offsets, owner, times = cand

    # step 4: boundary editing between the longest robot and a shorter neighbour
    owner, times, edits = _boundary_edit(owner, times, shared, reach, dist, costs, scorer.time, max_edits, budget)

    # step 5: ordering, the fastest of WALK_ORDERINGS (and the run-by-run and 2-opt walks) per robot
    # one `_DistRows` per robot (two frames of n x n int32 rows) while they fit DIST_ROWS_MAX_ENTRIES
    cells = int(np.prod(grid.shape))
    dist_rows = [_DistRows(cells) for _ in range(n)] if 2 * n * cells * cells <= DIST_ROWS_MAX_ENTRIES else None
    walks = _Walks(admitted, team, costs, owner, budget, dist_rows)
    # step 6: walk sharing, then boundary editing on the walks, until neither helps
    shares = 0
    for _ in range(max_rounds if n > 1 and shared.any() else 0):
        gained = walks.share(owner, shared)
        shares += gained
        owner, new_times, more = _boundary_edit(owner, walks.times.copy(), shared, reach, dist, costs, walks.trial, max_edits, budget)
        edits += more
        walks.commit(owner, new_times)
        if (not gained and not more) or budget[0] <= 0:
            break
    # the proposed plan (its partition, its ordering): never end above it; the partition search
    # scores with SCORED_ORDERINGS, which do not hold the proposed ordering, so check, and where the
    # search ended above it, keep the proposed partition with its own fastest walks instead
    proposed_times = np.array([
        _best_ordering(walks.admitted[i], (proposed_owner == i) & walks.admitted[i], r.start, costs[i], (PROPOSED_ORDERING,))[1]
        for i, r in enumerate(team)])
    fell_back = bool(n and walks.times.max() > proposed_times.max() + 1e-9)
    if fell_back:
        owner = proposed_owner
        walks = _Walks(admitted, team, costs, owner, budget, dist_rows)
    paths, final = walks.paths, walks.times
    allocation = owner[None, :, :] == np.arange(n)[:, None, None]
    if objective == "steps":
        seconds = team_step_costs(grid, team)
        times_s = [walk_time_s(p, c) for p, c in zip(paths, seconds)]
        head = {"objective": objective, "robot_moves": [int(t) for t in final], "makespan_moves": int(max(final, default=0)),
                "robot_times_s": times_s, "mission_time_s": float(max(times_s, default=0.0)),
                "proposed_partition_makespan_moves": int(proposed_times.max()),
                "lower_bound": lower_bound(grid, team, admitted, seconds)}
    else:
        head = {"objective": objective, "robot_times_s": [float(t) for t in final],
                "mission_time_s": float(max(final, default=0.0)),
                "proposed_partition_mission_time_s": float(proposed_times.max()),
                "lower_bound": lower_bound(grid, team, admitted, costs)}
    info = {
        **head,
        "offsets": [float(b) for b in offsets],
        "boundary_edits": edits,
        "walk_shares": shares,
        "walks_scored": scorer.walks,
        "fell_back_to_proposed_partition": fell_back,
        "step_costs": [asdict(c) for c in costs],
    }
    return Plan("balanced", allocation, paths, time.perf_counter() - t0, info)


def plan_balanced_steps(
    grid: SemanticGrid,
    team: Sequence[Robot],
    *,
    seed: int = 0,
    admitted: np.ndarray | None = None,
    max_rounds: int = 60,
    breakpoints_per_round: int = 12,
    max_edits: int = 200,
    walk_budget_cells: int = 20_000_000,
    objective: str | None = None,
    step_costs: Sequence[StepCost] | None = None,
) -> Plan:
    """The `balanced_steps` planner: `plan_balanced` with objective="steps", i.e. the same guarantees
    and search minimising the makespan in moves (every move of every robot costs 1, turns 0) instead
    of the mission time in seconds. The other arguments are `plan_balanced`'s. Plan
    "balanced_steps", so that motion grounding's re-decomposition (which re-runs the plan's planner
    by name with `admitted=`) stays in steps.

    Raises:
        SemcovError: `objective` or `step_costs` given (the objective is fixed to moves here, where
            step costs cannot apply; the `balanced` planner takes both).
    """
    given = [k for k, v in (("objective", objective), ("step_costs", step_costs)) if v is not None]
    if given:
        raise SemcovError(f"balanced_steps planner: {' and '.join(given)} cannot apply (it minimises the makespan in "
                          "moves, every move costing 1 and turns nothing); use the 'balanced' planner for those")
    plan = plan_balanced(grid, team, seed=seed, admitted=admitted, objective="steps", max_rounds=max_rounds,
                         breakpoints_per_round=breakpoints_per_round, max_edits=max_edits,
                         walk_budget_cells=walk_budget_cells)
    plan.planner = "balanced_steps"
    return plan
