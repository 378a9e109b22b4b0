"""Seeded partitions of the balanced planners (issue 27 item 3): a robot's region may lie beyond
cells other robots own, so a team started close together no longer leaves robots idle. Checked
against optima proven by the exact solver (`semcov.bench.exact`, CP-SAT), a counting lower bound
worked out here, and the guarantees checked with a plain BFS written here."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from semcov.bench.exact import solve_min_makespan
from semcov.bench.staging import AREA, KINDS, check_plan, staging_instance
from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.taxonomy import DEFAULT_PROFILES
from semcov.core.team import Robot, admitted_masks
from semcov.planning.balanced.search import plan_balanced, plan_balanced_steps
from semcov.planning.balanced.seeds import centroidal_seeds
from test_planner_balanced import bfs_reach  # a plain-queue BFS written in the tests

GROUND, UAV = DEFAULT_PROFILES["ground"], DEFAULT_PROFILES["uav"]


def fork_grid() -> SemanticGrid:
    """A stem (row 2, columns 0-4) into a bar (column 4) with two wings (rows 0 and 4, columns
    4-8) of road; the rest water, which ground robots may not enter."""
    cls = np.zeros((5, 9), dtype=np.int16)
    cls[2, 0:5] = 6
    cls[:, 4] = 6
    cls[0, 4:] = 6
    cls[4, 4:] = 6
    return SemanticGrid(cls, cell_size_m=1.0)


def test_fork_from_one_end_each_robot_takes_a_wing_the_proven_optimum():
    # both robots start at the stem's far end: one must cross the other's cells to reach a wing;
    # by hand: (2,0) walks 4 + 2 + 4 = 10 moves to cover a wing, (2,1) 3 + 2 + 4 = 9 the other
    grid = fork_grid()
    team = [Robot("a", "quadruped", (2, 0), GROUND), Robot("b", "quadruped", (2, 1), GROUND)]
    exact = solve_min_makespan(admitted_masks(grid, team), [r.start for r in team], time_limit_s=30)
    assert exact.status == "optimal" and exact.makespan == 10
    plan = plan_balanced_steps(grid, team)
    assert plan.info["makespan_moves"] == 10
    assert min(plan.info["robot_moves"]) > 0
    assert plan.info["seeded_partition"] is True


def test_four_robots_in_one_corner_of_an_open_grid_all_work():
    # 10 x 10 road, four robots on the 2 x 2 corner: 96 cells beyond the starts, so some robot
    # moves at least ceil(96 / 4) = 24 times; each region spreads from the corner
    grid = SemanticGrid(np.full((10, 10), 6, dtype=np.int16), cell_size_m=1.0)
    team = [Robot(f"g{i}", "quadruped", s, GROUND) for i, s in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)])]
    plan = plan_balanced_steps(grid, team)
    moves = plan.info["robot_moves"]
    assert min(moves) > 0
    assert 24 <= max(moves) <= 32  # the start-based split alone leaves a robot idle and another at 35


def test_seeds_lie_in_each_robots_reach_with_split_capabilities():
    rng = np.random.default_rng(3)
    classes = np.array([0, 1, 6, 6, 6, 8, 9], dtype=np.int16)[rng.integers(7, size=(9, 11))]
    grid = SemanticGrid(classes, cell_size_m=1.0)
    team = [Robot("g", "quadruped", tuple(np.argwhere(grid.admitted(GROUND))[0]), GROUND),
            Robot("u", "uav", tuple(np.argwhere(grid.admitted(UAV))[-1]), UAV)]
    admitted = admitted_masks(grid, team)
    reach = np.stack([bfs_reach(admitted[i], r.start) for i, r in enumerate(team)])
    fixed = np.full(grid.shape, -1, dtype=np.int16)
    seeds, dist = centroidal_seeds(admitted, reach, fixed, [r.start for r in team])
    for i, s in enumerate(seeds):
        assert reach[i][s]
        assert ((dist[i] >= 0) == reach[i]).all()  # a seed's component is its start's


@st.composite
def clustered(draw):
    """A random grid of 4..9 x 4..9 cells and 2..4 robots (ground / UAV) started on distinct
    admitted cells of one 3 x 3 window."""
    rows, cols = draw(st.integers(4, 9)), draw(st.integers(4, 9))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    classes = np.array([-1, 0, 1, 6, 6, 6, 6, 7, 8, 9], dtype=np.int16)[rng.integers(10, size=(rows, cols))]
    grid = SemanticGrid(classes, cell_size_m=1.0)
    r0, c0 = int(rng.integers(rows - 2)), int(rng.integers(cols - 2))
    team, taken = [], set()
    for i in range(draw(st.integers(2, 4))):
        caps = UAV if rng.integers(2) else GROUND
        free = [(r, c) for r in range(r0, r0 + 3) for c in range(c0, c0 + 3) if grid.admitted(caps)[r, c] and (r, c) not in taken]
        if not free:
            continue
        start = free[int(rng.integers(len(free)))]
        taken.add(start)
        team.append(Robot(f"r{i}", "uav" if caps == UAV else "quadruped", start, caps))
    return grid, team


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(clustered())
def test_guarantees_with_clustered_starts(inst):
    grid, team = inst
    if not team:
        return
    admitted = admitted_masks(grid, team)
    reach = np.stack([bfs_reach(admitted[i], r.start) for i, r in enumerate(team)])
    for plan in (plan_balanced_steps(grid, team), plan_balanced(grid, team)):
        alloc = np.asarray(plan.allocation, dtype=bool)
        assert not (alloc & ~reach).any()  # 0 % capability-infeasible allocation
        assert (alloc.sum(axis=0) <= 1).all()
        assert (alloc.any(axis=0) == reach.any(axis=0)).all()  # every reached cell allocated
        for i, p in enumerate(plan.paths):
            assert tuple(p[0]) == team[i].start
            assert (np.abs(np.diff(p, axis=0)).sum(axis=1) == 1).all()
            assert admitted[i][p[:, 0], p[:, 1]].all()
            seen = np.zeros(grid.shape, dtype=bool)
            seen[p[:, 0], p[:, 1]] = True
            assert (alloc[i] <= seen).all()  # its own walk covers what it is allocated


def test_staging_instances_start_in_one_area_and_spread_over_the_same_reach():
    for k in range(3):
        inst = staging_instance(k, 0)
        assert inst is not None
        r0, c0 = inst.area
        assert [r.name for r in inst.staged] == [r.name for r in inst.spread]
        assert len({r.start for r in inst.staged}) == len(KINDS)
        for a, b in zip(inst.staged, inst.spread):
            assert r0 <= a.start[0] < r0 + AREA and c0 <= a.start[1] < c0 + AREA
            ok = inst.grid.admitted(a.capabilities)
            assert ok[a.start] and ok[b.start]
            assert (bfs_reach(ok, a.start) == bfs_reach(ok, b.start)).all()
        again = staging_instance(k, 0)  # seeded
        assert again is not None and again.staged == inst.staged and again.spread == inst.spread


def test_check_plan_refuses_a_walk_that_misses_a_cell():
    inst = staging_instance(0, 0)
    assert inst is not None
    plan = plan_balanced_steps(inst.grid, list(inst.staged))
    assert check_plan(inst.grid, inst.staged, plan)["idle"] == []
    plan.paths[0] = plan.paths[0][:1]
    with pytest.raises(SemcovError, match="not visited"):
        check_plan(inst.grid, inst.staged, plan)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(clustered())
def test_never_above_the_start_based_plan(monkeypatch, inst):
    import semcov.planning.balanced.search as search

    grid, team = inst
    if not team:
        return
    with_seeds = plan_balanced_steps(grid, team).info["makespan_moves"], plan_balanced(grid, team).info["mission_time_s"]
    monkeypatch.setattr(search, "SEED_RESTARTS", 0)  # the start-based split only
    without = plan_balanced_steps(grid, team).info["makespan_moves"], plan_balanced(grid, team).info["mission_time_s"]
    monkeypatch.undo()
    assert with_seeds[0] <= without[0]
    assert with_seeds[1] <= without[1] + 1e-9
