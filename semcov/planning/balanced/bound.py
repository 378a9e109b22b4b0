"""Lower bounds on a configuration's makespan and mission time (used by the Table II benchmark, not by the planner).

`lower_bound` gives the simple bound (steps, seconds) and the turn-aware one ("seconds_turns", a
small linear program over forced turns); `line_cover_number` counts the lines a team must run.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from semcov.core.grid import SemanticGrid
from semcov.core.team import Robot, admitted_masks
from semcov.planning.balanced.cost import StepCost, reach_masks, team_step_costs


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
