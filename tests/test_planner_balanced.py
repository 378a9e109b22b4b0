"""The balanced planner: the proposed planner's guarantees, checked against a plain BFS, a mission
time never above the proposed planner's, a lower bound it never beats, and a known optimum; its
steps objective (`balanced_steps`); the turn-aware lower bound against hand-derived values and an
exhaustive optimum written here."""

from collections import deque
import heapq
import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from semcov.bench import table2
from semcov.core.grid import SemanticGrid
from semcov.planning.metrics import evaluate
from semcov.planning.registry import get_planner, make_plan, plan_capability_aware, planner_names
from semcov.core.errors import SemcovError
from semcov.planning.balanced.cost import StepCost, mission_time_s, step_cost, walk_counts, walk_time_s
from semcov.planning.balanced.bound import line_cover_number, lower_bound
from semcov.planning.balanced.search import plan_balanced, plan_balanced_steps
from semcov.core.taxonomy import DEFAULT_PROFILES
from semcov.core.team import Robot, admitted_masks

GROUND, UAV = DEFAULT_PROFILES["ground"], DEFAULT_PROFILES["uav"]
CLASSES = np.array([-1, 0, 1, 6, 6, 6, 7, 8, 8, 9], dtype=np.int16)  # ground-only 8, UAV-only 0/1/9


def bfs_reach(allowed: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Cells reachable from `start` through `allowed` cells (4-connected), by a plain queue."""
    seen = np.zeros_like(allowed, dtype=bool)
    if not allowed[start]:
        return seen
    seen[start] = True
    todo = deque([start])
    while todo:
        r, c = todo.popleft()
        for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= rr < allowed.shape[0] and 0 <= cc < allowed.shape[1] and allowed[rr, cc] and not seen[rr, cc]:
                seen[rr, cc] = True
                todo.append((rr, cc))
    return seen


@st.composite
def instances(draw):
    """A random grid of 3..10 x 3..10 cells, 1..4 robots (ground/UAV, random speeds) started on
    admitted cells, a random cell size, and optionally a random admitted override."""
    rows, cols = draw(st.integers(3, 10)), draw(st.integers(3, 10))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    classes = CLASSES[rng.integers(len(CLASSES), size=(rows, cols))]
    grid = SemanticGrid(classes, cell_size_m=draw(st.sampled_from([0.5, 1.0, 2.0])))
    team = []
    for i in range(draw(st.integers(1, 4))):
        uav = bool(rng.integers(2))
        caps = UAV if uav else GROUND
        cells = np.argwhere(grid.admitted(caps))
        if len(cells) == 0:
            continue
        r, c = cells[rng.integers(len(cells))]
        motion = {"cruise_speed_mps": float(rng.uniform(0.5, 4.0))} if uav else {"max_speed_mps": float(rng.uniform(0.3, 2.0))}
        team.append(Robot(f"r{i}", "uav" if uav else "quadruped", (int(r), int(c)), caps, motion))
    if not team:  # no admitted cell for anyone: open one corner for a UAV
        classes = classes.copy()
        classes[0, 0] = 6
        grid = SemanticGrid(classes, cell_size_m=grid.cell_size_m)
        team = [Robot("x", "uav", (0, 0), UAV)]
    admitted = None
    if draw(st.booleans()):
        admitted = admitted_masks(grid, team) & (rng.random((len(team), rows, cols)) < 0.85)
        for i, robot in enumerate(team):
            admitted[i][robot.start] = True
    return grid, team, admitted


def check_guarantees(grid, team, plan, admitted):
    """The proposed planner's guarantees, against an independent BFS of each robot's admitted cells."""
    adm = admitted_masks(grid, team) if admitted is None else admitted
    reach = np.stack([bfs_reach(adm[i], robot.start) for i, robot in enumerate(team)])
    alloc = plan.allocation
    assert alloc.shape == (len(team), *grid.shape)
    assert not (alloc & ~reach).any(), "a cell allocated to a robot that cannot reach it"
    assert (alloc.sum(axis=0) <= 1).all(), "a cell allocated twice"
    assert (alloc.any(axis=0) == reach.any(axis=0)).all(), "a reachable cell left out"
    assert evaluate(grid, team, plan).infeasible_allocation_pct == 0.0
    for i, (robot, path) in enumerate(zip(team, plan.paths)):
        path = np.asarray(path)
        assert tuple(path[0]) == tuple(robot.start)
        assert (np.abs(np.diff(path, axis=0)).sum(axis=1) == 1).all(), "a step that is not 4-connected"
        assert adm[i][path[:, 0], path[:, 1]].all(), "a walk leaves its robot's admitted cells"
        seen = np.zeros(grid.shape, dtype=bool)
        seen[path[:, 0], path[:, 1]] = True
        assert not (alloc[i] & ~seen).any(), "an allocated cell the walk misses"


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances())
def test_guarantees_and_never_worse_than_proposed(inst):
    grid, team, admitted = inst
    plan = plan_balanced(grid, team, admitted=admitted)
    check_guarantees(grid, team, plan, admitted)
    proposed = plan_capability_aware(grid, team, admitted=admitted)
    t_bal, t_prop = mission_time_s(grid, team, plan), mission_time_s(grid, team, proposed)
    assert t_bal <= t_prop + 1e-9
    assert math.isclose(t_bal, plan.info["mission_time_s"], abs_tol=1e-9)
    # the plan the search is checked against at the end is the proposed planner's own
    assert math.isclose(plan.info["proposed_partition_mission_time_s"], t_prop, abs_tol=1e-6)
    if plan.info["fell_back_to_proposed_partition"]:
        assert (plan.allocation == proposed.allocation).all()
    bound = lower_bound(grid, team, admitted)
    assert t_bal >= bound["seconds"] - 1e-9
    assert max(len(p) - 1 for p in plan.paths) >= bound["steps"]
    # the turn-aware bound: never below the simple one, never above either planner's mission time
    assert bound["seconds_turns"] >= bound["seconds"] - 1e-9
    assert t_bal >= bound["seconds_turns"] - 1e-9 and t_prop >= bound["seconds_turns"] - 1e-9


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000))
def test_deterministic(seed):
    rng = np.random.default_rng(seed)
    grid = SemanticGrid(CLASSES[rng.integers(len(CLASSES), size=(8, 8))])
    team = []
    for i, caps in enumerate((GROUND, UAV)):
        cells = np.argwhere(grid.admitted(caps))
        if len(cells):
            r, c = cells[rng.integers(len(cells))]
            team.append(Robot(f"r{i}", "quadruped" if caps is GROUND else "uav", (int(r), int(c)), caps))
    if not team:
        return
    a, b = plan_balanced(grid, team, seed=1), plan_balanced(grid, team, seed=2)
    assert (a.allocation == b.allocation).all()
    assert all((p == q).all() for p, q in zip(a.paths, b.paths))


def corridor():
    """A 1 x 10 corridor of open land (class 6): a quadruped (1 m/s) at the west end, a UAV (2 m/s)
    at the east end. Splitting after k cells costs max(k - 1, (9 - k) / 2) s with no turns; the
    optimum is 3 s (k = 3 or 4); the geodesic Voronoi splits in the middle (k = 5): 4 s."""
    grid = SemanticGrid(np.full((1, 10), 6, dtype=np.int16))
    team = [Robot("ground", "quadruped", (0, 0), GROUND), Robot("uav", "uav", (0, 9), UAV)]
    return grid, team


def test_known_optimum_on_a_corridor():
    grid, team = corridor()
    proposed = plan_capability_aware(grid, team)
    plan = plan_balanced(grid, team)
    check_guarantees(grid, team, plan, None)
    assert mission_time_s(grid, team, proposed) == pytest.approx(4.0)
    assert mission_time_s(grid, team, plan) == pytest.approx(3.0)
    bound = lower_bound(grid, team)
    assert bound["forced_steps"] == [0, 0] and bound["reachable_cells"] == 10
    assert bound["seconds"] == pytest.approx(8 / 3)  # (10 cells - 2 starts) / (1 + 2 cells per second)
    assert bound["steps"] == 4


def test_exclusive_cells_are_fixed_and_bound_the_time():
    # a UAV-only strip (class 0) east of open land: the UAV must take the strip, the quadruped the rest
    classes = np.full((3, 6), 6, dtype=np.int16)
    classes[:, 4:] = 0
    grid = SemanticGrid(classes)
    team = [Robot("ground", "quadruped", (0, 0), GROUND), Robot("uav", "uav", (2, 5), UAV)]
    plan = plan_balanced(grid, team)
    check_guarantees(grid, team, plan, None)
    assert plan.allocation[1][:, 4:].all()
    bound = lower_bound(grid, team)
    assert bound["forced_steps"] == [0, 5]
    assert mission_time_s(grid, team, plan) >= bound["seconds"]


def test_cost_model_from_motion_limits():
    q = step_cost(Robot("q", "quadruped", (0, 0), GROUND))
    assert q.move_s == pytest.approx(1.0) and q.turn90_s == pytest.approx(math.pi / 2 / 1.5)
    assert q.turn180_s == pytest.approx(math.pi / 1.5)
    u = step_cost(Robot("u", "uav", (0, 0), UAV), cell_size_m=3.0)
    assert u.move_s == pytest.approx(1.5)
    assert u.turn90_s == pytest.approx(2.0 / (9.81 * math.tan(math.radians(20.0))))
    slow = step_cost(Robot("q", "quadruped", (0, 0), GROUND, {"max_speed_mps": 0.5, "max_yaw_rate_rps": 1.0}), 2.0)
    assert slow.move_s == pytest.approx(4.0) and slow.turn90_s == pytest.approx(math.pi / 2)
    assert step_cost(Robot("o", "other", (0, 0), GROUND)) == StepCost(1.0)
    # an L then a reversal: 3 moves, one 90 degree turn, one reversal
    path = np.array([[0, 0], [0, 1], [1, 1], [0, 1]])
    assert walk_counts(path) == (3, 1, 1)
    assert walk_time_s(path, StepCost(1.0, 0.25, 0.5)) == pytest.approx(3.75)


def test_registered_and_accepts_admitted():
    import inspect

    assert "balanced" in planner_names() and "balanced" in table2.PLANNERS
    assert "admitted" in inspect.signature(get_planner("balanced").plan).parameters
    grid, team = corridor()
    admitted = admitted_masks(grid, team)
    admitted[:, 0, 7] = False  # grounding found cell (0, 7) unusable: the quadruped keeps 0..6 only
    plan = make_plan(grid, team, "balanced", admitted=admitted)
    assert plan.planner == "balanced"
    check_guarantees(grid, team, plan, admitted)
    assert not plan.allocation[:, 0, 7].any()


def test_table2_shows_mission_time_and_bound():
    rows = [{"planner": p, "ok": True, "reason": None, "coverage_pct": 90.0, "strict_coverage_pct": 90.0,
             "infeasible_allocation_pct": 0.0, "makespan": m, "mission_time_s": s, "runtime_s": 0.01}
            for p, m, s in (("proposed", 20, 12.0), ("balanced", 18, 9.0))]
    records = {0: {"config": 0, "rows": rows, "class_counts": [1] * 11, "lower_bound": {"steps": 10, "seconds": 6.0}}}
    s = table2.summarise(records, ["proposed", "balanced"])
    assert s["table"]["balanced"]["mission_time_s"] == 9.0
    assert s["table"]["balanced"]["mission_time_over_bound"] == pytest.approx(1.5)
    assert s["table"]["proposed"]["makespan_over_bound"] == pytest.approx(2.0)
    # a record from before the turn-aware bound existed: that ratio is nan, the others stand
    assert math.isnan(s["table"]["balanced"]["mission_time_over_turn_bound"])
    md = table2.markdown(s, ["proposed", "balanced"], "test machine", 1.0)
    assert "Mean mission time (s)" in md and "Mean makespan (moves)" in md and "| 9.0 | 1.50 | nan | 1.80 |" in md
    records[0]["lower_bound"]["seconds_turns"] = 7.5
    s = table2.summarise(records, ["proposed", "balanced"])
    assert s["table"]["balanced"]["mission_time_over_turn_bound"] == pytest.approx(1.2)
    assert s["table"]["proposed"]["mission_time_over_turn_bound"] == pytest.approx(1.6)
    md = table2.markdown(s, ["proposed", "balanced"], "test machine", 1.0)
    assert "Mission time / bound with turns" in md and "| 9.0 | 1.50 | 1.20 | 1.80 |" in md


def test_start_excluded_by_admitted_is_not_allocated():
    grid, team = corridor()
    admitted = admitted_masks(grid, team)
    admitted[0, 0, 0] = False  # grounding excluded the quadruped's own start cell
    plan = plan_balanced(grid, team, admitted=admitted)
    assert not plan.allocation[0].any()
    assert plan.allocation[1].all()  # the UAV reaches and takes the whole corridor


def bfs_steps(ok: np.ndarray, src: tuple[int, int]) -> np.ndarray:
    """Grid steps from `src` (0 there, whether or not it is ok) through ok cells; -1 unreachable."""
    dist = np.full(ok.shape, -1, dtype=np.int64)
    dist[src] = 0
    todo = deque([src])
    while todo:
        r, c = todo.popleft()
        for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= rr < ok.shape[0] and 0 <= cc < ok.shape[1] and ok[rr, cc] and dist[rr, cc] < 0:
                dist[rr, cc] = dist[r, c] + 1
                todo.append((rr, cc))
    return dist


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_distance_rows_and_cached_walks_match_fresh_bfs(seed):
    """The per-robot distance rows (kept across walks for speed) hold plain-BFS distances, from
    blocked cells too, and the 2-opt and run-by-run walks built on them are the walks the kernels
    that run their own BFS on every call build."""
    from semcov.planning.balanced.walks import (
        _fill_rows,
        _segment_walk,
        _segment_walk_cached,
        _tour_walk,
        _tour_walk_cached,
    )

    rng = np.random.default_rng(seed)
    rows, cols = int(rng.integers(1, 9)), int(rng.integers(1, 9))
    ok = rng.random((rows, cols)) < 0.75
    n = rows * cols
    dist, done = np.full((n, n), -1, dtype=np.int32), np.zeros(n, dtype=bool)
    srcs = rng.choice(n, size=min(n, 5), replace=False).astype(np.int64)
    _fill_rows(ok.ravel(), rows, cols, dist, done, srcs)
    assert done[srcs].all() and done.sum() == len(srcs)
    for s in srcs:
        assert (dist[s] == bfs_steps(ok, divmod(int(s), cols)).ravel()).all()
    # walks: nodes of one connected component of ok cells, from its first cell
    cells = np.flatnonzero(ok.ravel())
    if len(cells) == 0:
        return
    start = divmod(int(cells[0]), cols)
    comp = bfs_steps(ok, start) >= 0
    region = comp & (rng.random((rows, cols)) < 0.6)
    nodes = np.concatenate([[cells[0]], np.flatnonzero(region.ravel() & (np.arange(n) != cells[0]))]).astype(np.int64)
    ok_c = np.ascontiguousarray(ok)
    # the same cache serves several calls (rows from the first call reused by the later ones)
    for k in (len(nodes), max(1, len(nodes) // 2)):
        assert (_tour_walk_cached(ok_c, nodes[:k], 50, dist, done, False) == _tour_walk(ok_c, nodes[:k], 50, False)).all()
    seg_dist, seg_done = np.full((n, n), -1, dtype=np.int32), np.zeros(n, dtype=bool)
    for _ in range(2):
        fresh = _segment_walk(ok_c, region, start[0], start[1], 50)
        cached = _segment_walk_cached(ok_c, region, start[0], start[1], 50, seg_dist, seg_done)
        assert fresh.shape == cached.shape and (fresh == cached).all()


def test_lane_walk_follows_its_rule_on_an_open_grid():
    """On an open 3 x 4 grid from the north-west corner the lane rule walks row 0 east, steps down,
    walks row 1 west (reversing the previous lane after a shift), steps down, walks row 2 east: a
    boustrophedon of 12 cells and 11 moves; with a blocked cell in row 1 it routes round it by BFS."""
    from semcov.planning.balanced.walks import _lane_walk

    allowed = np.ones((3, 4), dtype=bool)
    walk = _lane_walk(allowed, allowed.copy(), 0, 0, 0)
    expected = [(0, 0), (0, 1), (0, 2), (0, 3), (1, 3), (1, 2), (1, 1), (1, 0), (2, 0), (2, 1), (2, 2), (2, 3)]
    assert [divmod(int(f), 4) for f in walk] == expected
    # targets only in row 0 and row 2, row 1 passable: lanes-skip may not run on through row 1's
    # non-target cells along a row, but the BFS crosses it to the nearest row-2 target
    targets = np.zeros((3, 4), dtype=bool)
    targets[0] = targets[2] = True
    walk = [divmod(int(f), 4) for f in _lane_walk(allowed, targets, 0, 0, 3)]
    assert walk[:4] == [(0, 0), (0, 1), (0, 2), (0, 3)] and walk[4] == (1, 3) and walk[5] == (2, 3)
    assert set(walk) >= {(2, c) for c in range(4)} and len(walk) == 9
    assert (np.abs(np.diff(np.array(walk), axis=0)).sum(axis=1) == 1).all()


# --- the steps objective (balanced_steps) -------------------------------------------------------


def makespan(plan) -> int:
    return max(len(p) - 1 for p in plan.paths)


def test_steps_objective_on_the_corridor_trades_seconds_for_moves():
    """The 1 x 10 corridor of `corridor`: splitting after k cells takes max(k - 1, 9 - k) moves, least
    (4) at k = 5, which is also the geodesic Voronoi's split; the time optimum (k = 3 or 4, 3 s)
    takes 5 or 6 moves. So balanced_steps reaches 4 moves at 4 s, balanced 3 s at 5 or 6 moves."""
    grid, team = corridor()
    steps = make_plan(grid, team, "balanced_steps")
    check_guarantees(grid, team, steps, None)
    assert steps.planner == "balanced_steps" and steps.info["objective"] == "steps"
    assert makespan(steps) == 4 and steps.info["makespan_moves"] == 4 and steps.info["robot_moves"] == [4, 4]
    assert mission_time_s(grid, team, steps) == pytest.approx(4.0)
    assert steps.info["mission_time_s"] == pytest.approx(4.0)  # the same walks in seconds
    timed = make_plan(grid, team, "balanced")
    assert mission_time_s(grid, team, timed) == pytest.approx(3.0) and makespan(timed) in (5, 6)
    assert timed.info["objective"] == "time"


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(instances())
def test_steps_objective_guarantees_and_never_more_moves_than_proposed(inst):
    grid, team, admitted = inst
    plan = plan_balanced_steps(grid, team, admitted=admitted)
    check_guarantees(grid, team, plan, admitted)
    proposed = plan_capability_aware(grid, team, admitted=admitted)
    assert makespan(plan) <= makespan(proposed)
    assert plan.info["proposed_partition_makespan_moves"] == makespan(proposed)
    bound = lower_bound(grid, team, admitted)
    assert makespan(plan) >= bound["steps"]
    assert mission_time_s(grid, team, plan) >= bound["seconds_turns"] - 1e-9
    # the same search as the time objective with every move 1 and turns free
    unit = plan_balanced(grid, team, admitted=admitted, step_costs=[StepCost(1.0)] * len(team))
    assert (unit.allocation == plan.allocation).all() and all((p == q).all() for p, q in zip(unit.paths, plan.paths))


def test_steps_objective_refuses_options_that_cannot_apply():
    grid, team = corridor()
    with pytest.raises(SemcovError, match="step_costs cannot apply"):
        plan_balanced(grid, team, objective="steps", step_costs=[StepCost(1.0)] * 2)
    with pytest.raises(SemcovError, match="objective 'moves' unknown"):
        plan_balanced(grid, team, objective="moves")
    for kw in ({"objective": "time"}, {"step_costs": [StepCost(1.0)] * 2}):
        with pytest.raises(SemcovError, match="balanced_steps planner: .* cannot apply"):
            make_plan(grid, team, "balanced_steps", **kw)
    # just inside: the steps objective alone, and step costs with the time objective
    assert makespan(plan_balanced(grid, team, objective="steps")) == 4
    assert plan_balanced(grid, team, objective="time", step_costs=[StepCost(1.0)] * 2).planner == "balanced"


def test_balanced_steps_registered_and_accepts_admitted():
    import inspect

    assert "balanced_steps" in planner_names() and "balanced_steps" in table2.PLANNERS
    entry = get_planner("balanced_steps")
    assert entry.capability_aware
    assert "admitted" in inspect.signature(entry.plan).parameters
    grid, team = corridor()
    admitted = admitted_masks(grid, team)
    admitted[:, 0, 7] = False  # cell (0, 7) unusable: the quadruped keeps 0..6, the UAV 8..9
    plan = make_plan(grid, team, "balanced_steps", admitted=admitted)
    check_guarantees(grid, team, plan, admitted)
    assert not plan.allocation[:, 0, 7].any() and makespan(plan) == 6  # the quadruped's 7 cells


# --- the turn-aware lower bound -----------------------------------------------------------------


def brute_line_cover(mask: np.ndarray) -> int:
    """Fewest rows + columns holding every True cell, by trying every set of rows and columns."""
    rows, cols = mask.shape
    best = rows + cols
    for k in range(rows + 1):
        for rs in itertools.combinations(range(rows), k):
            rest = mask.copy()
            rest[list(rs), :] = False
            best = min(best, k + int(rest.any(axis=0).sum()))  # the columns still needed
    return best


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_line_cover_number_matches_exhaustive_search(seed):
    rng = np.random.default_rng(seed)
    mask = rng.random((int(rng.integers(1, 6)), int(rng.integers(1, 6)))) < rng.uniform(0.1, 0.9)
    assert line_cover_number(mask) == brute_line_cover(mask)


def brute_run_cover(cells: np.ndarray, allowed: np.ndarray) -> int:
    """Fewest maximal straight stretches of allowed cells holding every cell, by trying every set."""
    runs = []
    for grid_ in (allowed, allowed.T):
        for r, row in enumerate(grid_):
            c = 0
            while c < len(row):
                if row[c]:
                    c0 = c
                    while c < len(row) and row[c]:
                        c += 1
                    runs.append({(r, k) if grid_ is allowed else (k, r) for k in range(c0, c)})
                else:
                    c += 1
    want = set(zip(*np.nonzero(cells)))
    for k in range(len(runs) + 1):
        for pick in itertools.combinations(runs, k):
            if want <= set().union(*pick):
                return k
    raise AssertionError("unreachable")


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_run_cover_number_matches_exhaustive_search(seed):
    rng = np.random.default_rng(seed)
    shape = (int(rng.integers(1, 5)), int(rng.integers(1, 5)))
    allowed = rng.random(shape) < 0.75
    cells = allowed & (rng.random(shape) < 0.6)
    assert line_cover_number(cells, allowed) == brute_run_cover(cells, allowed)


def test_run_cover_hand_cases():
    # one row with a blocked cell in the middle: both ends need their own stretch (one line would do)
    allowed = np.array([[True, True, False, True, True]])
    cells = np.array([[True, False, False, False, True]])
    assert line_cover_number(cells) == 1 and line_cover_number(cells, allowed) == 2
    with pytest.raises(ValueError, match="allowed"):
        line_cover_number(np.ones((1, 5), dtype=bool), allowed)


def test_line_cover_number_hand_cases():
    assert line_cover_number(np.zeros((3, 3), dtype=bool)) == 0
    assert line_cover_number(np.ones((3, 3), dtype=bool)) == 3
    assert line_cover_number(np.eye(4, dtype=bool)) == 4
    cross = np.zeros((5, 5), dtype=bool)
    cross[2, :] = cross[:, 2] = True
    assert line_cover_number(cross) == 2


Q90 = math.pi / 2 / 1.5  # the default quadruped's 90 degree turn (s)


def test_turn_bound_l_corridor_one_forced_turn():
    """An L of 5 cells (row 0 east, then column 2 south): one quadruped from (0, 0) must move 4 times
    and turn once; that walk exists, so the bound (4 + one 90 degree turn) is the optimum."""
    classes = np.full((3, 3), -1, dtype=np.int16)
    classes[0, :] = classes[:, 2] = 6
    grid = SemanticGrid(classes)
    team = [Robot("q", "quadruped", (0, 0), GROUND)]
    bound = lower_bound(grid, team)
    assert bound["forced_turns"] == [1] and bound["team_lines"] == 2
    assert bound["seconds"] == pytest.approx(4.0)
    assert bound["seconds_turns"] == pytest.approx(4.0 + Q90)
    assert exhaustive_optimum(grid, team, team_step_costs_of(grid, team)) == pytest.approx(4.0 + Q90)
    assert mission_time_s(grid, team, plan_balanced(grid, team)) == pytest.approx(4.0 + Q90)


def test_turn_bound_open_block():
    """A 3 x 3 open block: tau = 3 (three rows), so one robot turns at least twice: 8 moves + 2 turns.
    Two quadrupeds at opposite corners: 7 moves and tau(U) - 2 = 1 turn between them, each robot's
    share unconstrained, so T = (7 + t90) / 2."""
    grid = SemanticGrid(np.full((3, 3), 6, dtype=np.int16))
    one = [Robot("q", "quadruped", (0, 0), GROUND)]
    bound = lower_bound(grid, one)
    assert bound["forced_turns"] == [2] and bound["seconds_turns"] == pytest.approx(8.0 + 2 * Q90)
    assert exhaustive_optimum(grid, one, team_step_costs_of(grid, one)) >= bound["seconds_turns"] - 1e-9
    two = [Robot("q", "quadruped", (0, 0), GROUND), Robot("p", "quadruped", (2, 2), GROUND)]
    bound = lower_bound(grid, two)
    assert bound["forced_turns"] == [0, 0] and bound["team_lines"] == 3
    assert bound["seconds"] == pytest.approx(3.5)
    assert bound["seconds_turns"] == pytest.approx((7.0 + Q90) / 2)
    # free turns: the turn-aware bound is the simple one
    free = lower_bound(grid, two, costs=[StepCost(1.0)] * 2)
    assert free["seconds_turns"] == pytest.approx(free["seconds"])


def test_turn_bound_uses_the_cheaper_turn():
    """With reversals cheaper than 90 degree turns (a caller's own step costs), a forced turn costs
    the reversal's time: the L corridor then gives 4 + 0.25."""
    classes = np.full((3, 3), -1, dtype=np.int16)
    classes[0, :] = classes[:, 2] = 6
    grid = SemanticGrid(classes)
    team = [Robot("q", "quadruped", (0, 0), GROUND)]
    assert lower_bound(grid, team, costs=[StepCost(1.0, 2.0, 0.25)])["seconds_turns"] == pytest.approx(4.25)


def team_step_costs_of(grid, team):
    from semcov.planning.balanced.cost import team_step_costs

    return team_step_costs(grid, team)


def exhaustive_optimum(grid, team, costs) -> float:
    """The least mission time of any plan covering every reached cell, by exhaustive search.

    Per robot, Dijkstra over states (cell, heading, set of cells visited) from its start through its
    admitted cells, each move costing move_s plus turn90_s / turn180_s on a change of heading (none
    on the first move): the least time to have visited exactly each set; then the least time to
    have visited at least each set; then the best split of the reached cells among the robots.
    """
    adm = admitted_masks(grid, team)
    reach = np.stack([bfs_reach(adm[i], r.start) for i, r in enumerate(team)])
    cells = [tuple(int(v) for v in rc) for rc in np.argwhere(reach.any(axis=0))]
    index = {c: k for k, c in enumerate(cells)}
    full = (1 << len(cells)) - 1
    moves = ((-1, 0), (1, 0), (0, -1), (0, 1))
    covers = []
    for i, robot in enumerate(team):
        c = costs[i]
        best = [math.inf] * (full + 1)
        start = (robot.start, -1, 1 << index[robot.start])
        dist = {start: 0.0}
        heap = [(0.0, start)]
        while heap:
            t, state = heapq.heappop(heap)
            if t > dist[state]:
                continue
            cell, heading, seen = state
            best[seen] = min(best[seen], t)
            for d, (dr, dc) in enumerate(moves):
                nxt = (cell[0] + dr, cell[1] + dc)
                if nxt not in index or not reach[i][nxt]:
                    continue
                turn = 0.0 if heading in (-1, d) else (c.turn180_s if d == heading ^ 1 else c.turn90_s)
                new = (nxt, d, seen | (1 << index[nxt]))
                nt = t + c.move_s + turn
                if nt < dist.get(new, math.inf):
                    dist[new] = nt
                    heapq.heappush(heap, (nt, new))
        for bit in range(len(cells)):  # least time to have visited a superset of each set
            for m in range(full + 1):
                if not m >> bit & 1:
                    best[m] = min(best[m], best[m | 1 << bit])
        covers.append(best)
    split = covers[0][:]
    for cover in covers[1:]:  # split[S]: best max time of the robots so far covering S
        merged = [math.inf] * (full + 1)
        for s in range(full + 1):
            t = s
            while True:  # every subset t of s for the new robot
                merged[s] = min(merged[s], max(split[s & ~t], cover[t]))
                if t == 0:
                    break
                t = (t - 1) & s
        split = merged
    return split[full]


@st.composite
def tiny_instances(draw):
    """2 x 3, 3 x 2 or 3 x 3 grids of random classes, 1-3 robots with random move and turn times
    (reversals sometimes cheaper than 90 degree turns)."""
    rows, cols = draw(st.sampled_from([(2, 3), (3, 2), (3, 3)]))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    grid = SemanticGrid(CLASSES[rng.integers(len(CLASSES), size=(rows, cols))])
    team, costs = [], []
    for i in range(draw(st.integers(1, 3))):
        caps = UAV if rng.integers(2) else GROUND
        cells = np.argwhere(grid.admitted(caps))
        if len(cells) == 0:
            continue
        r, c = cells[rng.integers(len(cells))]
        team.append(Robot(f"r{i}", "uav" if caps is UAV else "quadruped", (int(r), int(c)), caps))
        costs.append(StepCost(float(rng.uniform(0.3, 2.0)), float(rng.uniform(0.0, 2.0)), float(rng.uniform(0.0, 3.0))))
    if not team:
        grid = SemanticGrid(np.full((rows, cols), 6, dtype=np.int16))
        team, costs = [Robot("x", "quadruped", (0, 0), GROUND)], [StepCost(1.0, 1.0, 2.0)]
    return grid, team, costs


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tiny_instances())
def test_turn_bound_never_exceeds_the_exhaustive_optimum(inst):
    grid, team, costs = inst
    bound = lower_bound(grid, team, costs=costs)
    opt = exhaustive_optimum(grid, team, costs)
    assert bound["seconds"] - 1e-9 <= bound["seconds_turns"] <= opt + 1e-9
    # and the exhaustive optimum is one no planner beats (a check of the search above)
    assert opt <= mission_time_s(grid, team, plan_balanced(grid, team, step_costs=costs), costs) + 1e-9
