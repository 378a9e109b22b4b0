"""Tours mode of the balanced planners (issue 27 item 2): every walk returns to its start. Checked
against closed-tour optima proven by the exact solver (`semcov.bench.exact`, CP-SAT), the walk
checker's closed rules, and the proposed planner's plan closed by a shortest way back."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from semcov.bench.exact import check_walks, solve_min_makespan
from semcov.bench.optimality import closed_makespan, small_instance
from semcov.core.grid import SemanticGrid
from semcov.core.taxonomy import DEFAULT_PROFILES
from semcov.core.team import Robot, admitted_masks
from semcov.planning.balanced.cost import walk_time_s, team_step_costs
from semcov.planning.balanced.search import plan_balanced, plan_balanced_steps
from semcov.planning.registry import plan_capability_aware

GROUND = DEFAULT_PROFILES["ground"]


def _road(shape):
    return SemanticGrid(np.full(shape, 6, dtype=np.int16), cell_size_m=1.0)


@pytest.mark.parametrize("shape, start, optimum", [((2, 3), (0, 0), 6), ((3, 4), (1, 1), 12), ((1, 4), (0, 1), 6)])
def test_one_robot_tour_reaches_the_proven_optimum(shape, start, optimum):
    # 2 x 3 and 3 x 4: a Hamiltonian cycle (6 and 12 moves); a 1 x 4 corridor from cell 1: out and back
    grid = _road(shape)
    team = [Robot("a", "quadruped", start, GROUND)]
    exact = solve_min_makespan(admitted_masks(grid, team), [start], closed=True, time_limit_s=30)
    assert exact.status == "optimal" and exact.makespan == optimum
    plan = plan_balanced_steps(grid, team, tours=True)
    assert plan.info["makespan_moves"] == optimum and plan.info["tours"] is True
    assert tuple(plan.paths[0][-1]) == start


def test_fork_tours_from_one_end_reach_the_proven_optimum():
    # stem into two wings, both robots at the stem's end: each takes a wing and comes back (20, 18)
    cls = np.zeros((5, 9), dtype=np.int16)
    cls[2, 0:5] = 6
    cls[:, 4] = 6
    cls[0, 4:] = 6
    cls[4, 4:] = 6
    grid = SemanticGrid(cls, cell_size_m=1.0)
    team = [Robot("a", "quadruped", (2, 0), GROUND), Robot("b", "quadruped", (2, 1), GROUND)]
    exact = solve_min_makespan(admitted_masks(grid, team), [r.start for r in team], closed=True, time_limit_s=30)
    assert exact.status == "optimal" and exact.makespan == 20
    assert plan_balanced_steps(grid, team, tours=True).info["makespan_moves"] == 20


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000))
def test_tours_are_closed_cover_and_never_above_the_proposed_plan_closed(index):
    grid, team = small_instance(index, seed=7)
    admitted = admitted_masks(grid, team)
    starts = [r.start for r in team]
    steps = plan_balanced_steps(grid, team, tours=True)
    moves = check_walks(admitted, starts, steps.paths, closed=True)  # closed, admitted, 4-adjacent, covering
    assert moves == steps.info["makespan_moves"] == max(len(p) - 1 for p in steps.paths)
    assert moves <= closed_makespan(admitted, plan_capability_aware(grid, team).paths)
    seconds = plan_balanced(grid, team, tours=True)
    check_walks(admitted, starts, seconds.paths, closed=True)
    costs = team_step_costs(grid, team)
    assert seconds.info["robot_times_s"] == pytest.approx([walk_time_s(p, c) for p, c in zip(seconds.paths, costs)])


def test_open_walks_unchanged_by_default():
    grid, team = small_instance(3, seed=0)
    open_plan = plan_balanced_steps(grid, team)
    assert open_plan.info["tours"] is False
    assert [p.tolist() for p in open_plan.paths] == [p.tolist() for p in plan_balanced_steps(grid, team, tours=False).paths]
