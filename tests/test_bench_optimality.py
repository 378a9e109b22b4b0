"""The exact min-makespan coverage solver (semcov/bench/exact.py) and `python -m semcov.bench optimality`.

Truth comes from outside the solver: optima worked out by hand for tiny grids, and an independent
brute force for seeded 3 x 3 and 4 x 4 instances (per robot a breadth-first search over (cell,
visited set) states, then the best split of the cells among the robots), which shares no code with
the CP-SAT model."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from semcov.bench import optimality
from semcov.bench.exact import check_walks, lower_bound_moves, solve_min_makespan, solve_min_time
from semcov.planning.balanced.cost import StepCost
from semcov.core.errors import SemcovError
from semcov.core.taxonomy import DEFAULT_PROFILES

GROUND, UAV = DEFAULT_PROFILES["ground"], DEFAULT_PROFILES["uav"]


# ---- brute force ------------------------------------------------------------------------------
def _walk_table(ok: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """(cells, 2^cells) int16: least moves of a walk from `start` over `ok` cells that ends on the
    cell and has visited exactly the set (bit k: cell k in row-major order); -1 if none."""
    n_rows, n_cols = ok.shape
    n = n_rows * n_cols
    edges = [(r * n_cols + c, rr * n_cols + cc) for r in range(n_rows) for c in range(n_cols)
             for rr, cc in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1))
             if 0 <= rr < n_rows and 0 <= cc < n_cols and ok[r, c] and ok[rr, cc]]
    table = np.full((n, 1 << n), -1, dtype=np.int16)
    s = start[0] * n_cols + start[1]
    pos, mask = np.array([s]), np.array([1 << s], dtype=np.int64)
    table[s, 1 << s] = 0
    depth = 0
    while len(pos):
        depth += 1
        new_pos, new_mask = [], []
        for u, v in edges:
            sel = pos == u
            if sel.any():
                new_pos.append(np.full(int(sel.sum()), v))
                new_mask.append(mask[sel] | (1 << v))
        if not new_pos:
            break
        p, m = np.concatenate(new_pos), np.concatenate(new_mask)
        fresh = table[p, m] < 0
        key = np.unique(p[fresh] * (1 << n) + m[fresh])
        pos, mask = key >> n, key & ((1 << n) - 1)
        table[pos, mask] = depth
    return table


def brute_force_optimum(ok: np.ndarray, starts: list[tuple[int, int]], closed: bool = False, targets: np.ndarray | None = None) -> int:
    """Least makespan (moves) of walks from `starts` (robot i on ok[i] cells) that together visit
    every cell some robot can visit (or every cell of `targets`), by exhaustive search."""
    big = np.iinfo(np.int32).max
    costs, union = [], 0
    for i, start in enumerate(starts):
        table = _walk_table(ok[i], start).astype(np.int64)
        if closed:
            f = table[start[0] * ok.shape[2] + start[1]]
        else:
            f = np.where(table >= 0, table, big).min(axis=0)
        f = np.where(f >= 0, f, big)
        union |= int(np.bitwise_or.reduce(np.nonzero(f < big)[0]))
        costs.append(f)
    n = ok.shape[1] * ok.shape[2]
    masks = np.arange(1 << n)
    # g[X]: least cost of the last robots to visit at least the cells X (superset minimum)
    g = costs[-1].copy()
    for b in range(n):
        lo = masks[(masks >> b) & 1 == 0]
        g[lo] = np.minimum(g[lo], g[lo | (1 << b)])
    for f in reversed(costs[:-1]):
        sets = np.nonzero(f < big)[0]
        nxt = np.full(1 << n, big, dtype=np.int64)
        for s in sets:
            nxt = np.minimum(nxt, np.maximum(f[s], g[masks & ~s]))
        g = nxt
    if targets is not None:
        union = int(sum(1 << k for k in np.flatnonzero(targets.ravel())))
    return int(g[union])


def brute_force_min_time(ok: np.ndarray, starts: list[tuple[int, int]], costs: list[StepCost]) -> float:
    """Least mission time (s) of open walks visiting every cell some robot can visit, each move
    costing move_s and each heading change between consecutive moves turn90_s / turn180_s: per
    robot Dijkstra over (cell, heading, visited set), then the best split as above."""
    import heapq

    n_rows, n_cols = ok.shape[1:]
    n = n_rows * n_cols
    dirs = ((-1, 0), (1, 0), (0, -1), (0, 1))
    tables, union = [], 0
    for i, (sr, sc) in enumerate(starts):
        c = costs[i]
        best: dict[tuple[int, int, int], float] = {}
        s0 = (sr * n_cols + sc, 4, 1 << (sr * n_cols + sc))
        heap = [(0.0, s0)]
        while heap:
            d, state = heapq.heappop(heap)
            if state in best:
                continue
            best[state] = d
            pos, head, mask = state
            r, col = divmod(pos, n_cols)
            for k, (dr, dc) in enumerate(dirs):
                rr, cc = r + dr, col + dc
                if 0 <= rr < n_rows and 0 <= cc < n_cols and ok[i, rr, cc]:
                    turn = 0.0 if head in (4, k) else (c.turn180_s if (dirs[head][0] + dr, dirs[head][1] + dc) == (0, 0) else c.turn90_s)
                    nxt = (rr * n_cols + cc, k, mask | (1 << (rr * n_cols + cc)))
                    if nxt not in best:
                        heapq.heappush(heap, (d + c.move_s + turn, nxt))
        f = np.full(1 << n, np.inf)
        for (_, _, mask), d in best.items():
            f[mask] = min(f[mask], d)
        union |= int(np.bitwise_or.reduce(np.nonzero(np.isfinite(f))[0]))
        tables.append(f)
    masks = np.arange(1 << n)
    g = tables[-1].copy()
    for b in range(n):
        lo = masks[(masks >> b) & 1 == 0]
        g[lo] = np.minimum(g[lo], g[lo | (1 << b)])
    for f in reversed(tables[:-1]):
        nxt_g = np.full(1 << n, np.inf)
        for s in np.nonzero(np.isfinite(f))[0]:
            nxt_g = np.minimum(nxt_g, np.maximum(f[s], g[masks & ~s]))
        g = nxt_g
    return float(g[union])


def _seeded(seed: int, rows: int, cols: int, n_robots: int):
    rng = np.random.default_rng(seed)
    classes = rng.choice(np.array([6, 6, 6, 8, 0, 1, -1]), size=(rows, cols))
    profiles = [GROUND, UAV, GROUND if rng.random() < 0.5 else UAV][:n_robots]
    ok = np.stack([np.isin(classes, sorted(p)) for p in profiles])
    for i in range(n_robots):
        if not ok[i].any():
            classes[0, 0] = 6
            ok = np.stack([np.isin(classes, sorted(p)) for p in profiles])
    starts = []
    for i in range(n_robots):
        cells = np.argwhere(ok[i])
        starts.append(tuple(int(v) for v in cells[rng.integers(len(cells))]))
    return ok, starts


# ---- hand-worked optima -----------------------------------------------------------------------
ROAD = 6


def _road(rows: int, cols: int, n: int) -> np.ndarray:
    return np.ones((n, rows, cols), dtype=bool)


@pytest.mark.parametrize("ok, starts, open_opt, closed_opt", [
    (_road(1, 1, 1), [(0, 0)], 0, 0),
    (_road(2, 3, 1), [(0, 0)], 5, 6),            # a snake; the 2 x 3 ring
    (_road(2, 3, 2), [(0, 0), (1, 2)], 2, 4),    # one row each; closed: 3 cells each need 4 moves
    (_road(3, 3, 1), [(1, 1)], 8, 10),           # 5 cells of the centre's colour: 8 moves; a closed walk alternates colours
    (_road(3, 3, 1), [(0, 0)], 8, 10),
    (_road(1, 4, 1), [(0, 1)], 4, 6),            # left first (1), then to the right end (3)
    # water | road | tree: the UAV alone enters the water, the quadruped alone the trees
    (np.array([[[False, True, True]], [[True, True, False]]]), [(0, 1), (0, 1)], 1, 2),
])
def test_hand_worked_optima(ok, starts, open_opt, closed_opt):
    for closed, want in ((False, open_opt), (True, closed_opt)):
        res = solve_min_makespan(ok, starts, closed=closed)
        assert res.status == "optimal" and res.makespan == want, (closed, res)
        assert check_walks(ok, starts, res.paths, closed) == want
        assert lower_bound_moves(ok, starts, closed) <= want
        assert brute_force_optimum(ok, starts, closed) == want  # the brute force agrees with the hand too


def test_a_robot_that_cannot_move_stays_and_cells_nobody_reaches_are_not_required():
    # the quadruped stands on a road cell ringed by water; the UAV covers the rest
    ok = np.zeros((2, 3, 3), dtype=bool)
    ok[0, 1, 1] = True
    ok[1] = True
    ok[1, 1, 1] = False  # e.g. a tree the UAV cannot enter: only the quadruped's start
    res = solve_min_makespan(ok, [(1, 1), (0, 0)])
    assert res.status == "optimal" and res.makespan == 7 == brute_force_optimum(ok, [(1, 1), (0, 0)])
    assert len(res.paths[0]) == 1
    # a cell no robot admits is not a target; one no robot reaches (walled off) neither
    ok2 = _road(1, 4, 1)
    ok2[0, 0, 2] = False
    res = solve_min_makespan(ok2, [(0, 0)])
    assert res.makespan == 1 and res.status == "optimal"


@pytest.mark.parametrize("seed, rows, cols, n_robots", [
    *[(s, 3, 3, 2) for s in range(6)],
    *[(s, 3, 3, 3) for s in range(10, 14)],
    *[(s, 4, 4, 2) for s in range(20, 25)],
])
def test_seeded_small_instances_match_the_brute_force(seed, rows, cols, n_robots):
    ok, starts = _seeded(seed, rows, cols, n_robots)
    for closed in (False, True):
        want = brute_force_optimum(ok, starts, closed)
        res = solve_min_makespan(ok, starts, closed=closed)
        assert res.status == "optimal", res.solves
        assert res.makespan == want, (closed, res.solves)
        assert check_walks(ok, starts, res.paths, closed) == want
        assert lower_bound_moves(ok, starts, closed) <= want
        # from a loose upper bound down, and from an upper bound below the optimum (not trusted)
        for ub in (want + 3, max(want - 2, 0)):
            again = solve_min_makespan(ok, starts, closed=closed, upper_bound=ub)
            assert (again.status, again.makespan) == ("optimal", want), (ub, again.solves)
    # a seeded subset of the reached cells as the targets
    reach = np.zeros(ok.shape[1:], dtype=bool)
    for walk in res.paths:
        reach[np.asarray(walk)[:, 0], np.asarray(walk)[:, 1]] = True
    subset = reach & (np.random.default_rng(seed).random(reach.shape) < 0.4)
    want = brute_force_optimum(ok, starts, targets=subset)
    part = solve_min_makespan(ok, starts, targets=subset)
    assert (part.status, part.makespan) == ("optimal", want)
    assert check_walks(ok, starts, part.paths, targets=subset) == want


def test_targets_hand_worked_and_refused():
    ok = _road(1, 4, 1)
    for cells, want in (([], 0), ([(0, 1)], 0), ([(0, 3)], 2), ([(0, 0), (0, 3)], 4), ([(0, 0)], 1)):
        targets = np.zeros((1, 4), dtype=bool)
        for c in cells:
            targets[c] = True
        res = solve_min_makespan(ok, [(0, 1)], targets=targets)
        assert (res.status, res.makespan) == ("optimal", want), cells
        assert brute_force_optimum(ok, [(0, 1)], targets=targets) == want
    ok[0, 0, 3] = False
    with pytest.raises(SemcovError, match=r"target cell \[0, 3\] is reached by no robot"):
        solve_min_makespan(ok, [(0, 1)], targets=np.ones((1, 4), dtype=bool))
    with pytest.raises(SemcovError, match=r"targets must be an \(1, 4\) bool array"):
        solve_min_makespan(ok, [(0, 1)], targets=np.ones((2, 4), dtype=bool))


def test_a_plans_split_walked_optimally_lies_between_the_optimum_and_the_plan():
    from semcov.planning.registry import make_plan
    from semcov.core.team import admitted_masks

    for k in (0, 1):
        grid, team = optimality.small_instance(k, 0)
        ok, starts = admitted_masks(grid, team), [r.start for r in team]
        plan = make_plan(grid, team, "balanced_steps")
        moves = check_walks(ok, starts, plan.paths)
        split = optimality.split_optimum(ok, starts, plan.paths, 20.0)
        best = solve_min_makespan(ok, starts, upper_bound=moves).makespan
        assert best is not None and split is not None and best <= split <= moves


QUAD = StepCost(1.0, np.pi / 3, 2 * np.pi / 3)  # the default quadruped: 1 m/s, 1.5 rad/s yaw, 1 m cells
DRONE = StepCost(0.5, 0.5596, 0.5596)  # about the default UAV: 2 m/s, stop and go on a turn


def test_seconds_hand_worked():
    # 2 x 3 road, one robot in a corner: 5 moves and 2 turns (a path with one turn covers 4 cells)
    for cost in (QUAD, DRONE):
        res = solve_min_time(_road(2, 3, 1), [(0, 0)], [cost], upper_bound_s=20.0)
        assert res.status == "optimal"
        assert res.seconds == pytest.approx(5 * cost.move_s + 2 * cost.turn90_s, abs=1e-9)
        assert res.lower_s <= res.seconds and res.tolerance_s < 1e-2
    # 1 x 4 road from (0, 1): left, then a reversal and 3 moves right, or the other way round
    res = solve_min_time(_road(1, 4, 1), [(0, 1)], [QUAD], upper_bound_s=20.0)
    assert res.seconds == pytest.approx(4 + QUAD.turn180_s, abs=1e-9)
    # a quick robot with costly turns and a slow one that turns for free share a 2 x 3 grid
    slow_free = StepCost(2.0, 0.0, 0.0)
    res = solve_min_time(_road(2, 3, 2), [(0, 0), (1, 2)], [QUAD, slow_free], upper_bound_s=30.0)
    assert res.seconds == pytest.approx(brute_force_min_time(_road(2, 3, 2), [(0, 0), (1, 2)], [QUAD, slow_free]), abs=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_seconds_match_the_brute_force_on_3x3(seed):
    ok, starts = _seeded(40 + seed, 3, 3, 2)
    costs = [QUAD, DRONE]
    want = brute_force_min_time(ok, starts, costs)
    res = solve_min_time(ok, starts, costs, upper_bound_s=want + 5.0)
    assert res.status == "optimal"
    assert want - 1e-9 <= res.seconds <= want + res.tolerance_s
    assert res.lower_s <= want + 1e-9
    check_walks(ok, starts, res.paths)
    # an upper bound below the optimum leaves walks out of reach: never called optimal
    low = solve_min_time(ok, starts, costs, upper_bound_s=max(want - 1.0, 0.1))
    assert low.status == "unproven" and (low.seconds is None or low.seconds >= want - 1e-9)


def test_an_unfinished_proof_is_never_called_optimal():
    grid, team = optimality.small_instance(2, 0)  # 7 x 5, three robots: the proof takes ~1 s
    from semcov.core.team import admitted_masks

    ok, starts = admitted_masks(grid, team), [r.start for r in team]
    res = solve_min_makespan(ok, starts, time_limit_s=1e-4)
    assert res.status == "unproven" and res.makespan is None
    assert res.solves[-1][1] not in ("INFEASIBLE", "FEASIBLE", "OPTIMAL")
    full = solve_min_makespan(ok, starts)
    assert full.status == "optimal" and res.lower <= full.makespan
    assert res.upper is None or res.upper >= full.makespan


def test_check_walks_refuses_each_kind_of_bad_walk():
    ok = _road(2, 3, 1)
    ok[0, 0, 2] = False  # not admitted
    good = [np.array([[0, 0], [0, 1], [1, 1], [1, 2], [1, 1], [1, 0], [0, 0]])]
    assert check_walks(ok, [(0, 0)], good) == 6
    assert check_walks(ok, [(0, 0)], good, closed=True) == 6
    for walk, closed, message in (
        ([[0, 1], [1, 1]], False, "expected to start at"),
        ([[0, 0], [1, 1]], False, "not a 4-adjacent move"),
        ([[0, 0], [0, 0]], False, "not a 4-adjacent move"),
        ([[0, 0], [0, 1], [0, 2]], False, "not admitted"),
        ([[0, 0], [-1, 0]], False, "not admitted"),  # off the grid
        ([[0, 0], [0, 1], [1, 1], [1, 2], [1, 1], [1, 0]], True, "must end at its start"),
        ([[0, 0], [0, 1], [1, 1], [1, 0], [0, 0]], True, "1 reachable cells are not visited"),
    ):
        with pytest.raises(SemcovError, match=message):
            check_walks(ok, [(0, 0)], [np.array(walk)], closed)
    with pytest.raises(SemcovError, match="starts has 2 cells for 1 robots"):
        solve_min_makespan(ok, [(0, 0), (1, 1)])
    with pytest.raises(SemcovError, match=r"starts\[0\] \[0, 2\] is off the grid or not admitted"):
        solve_min_makespan(ok, [(0, 2)])
    with pytest.raises(SemcovError, match="upper_bound must be a non-negative"):
        solve_min_makespan(ok, [(0, 0)], upper_bound=-1)
    with pytest.raises(SemcovError, match="costs has 2 entries for 1 robots"):
        solve_min_time(ok, [(0, 0)], [QUAD, QUAD], upper_bound_s=5.0)
    with pytest.raises(SemcovError, match="upper_bound_s and resolution_s must be positive"):
        solve_min_time(ok, [(0, 0)], [QUAD], upper_bound_s=0.0)


# ---- the benchmark ----------------------------------------------------------------------------
def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    optimality.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_instances_are_seeded_small_and_mixed():
    sizes, kinds = set(), set()
    for k in range(30):
        grid, team = optimality.small_instance(k, 0)
        again, team2 = optimality.small_instance(k, 0)
        assert (grid.classes == again.classes).all() and team == team2
        assert 5 <= grid.shape[0] <= 7 and 5 <= grid.shape[1] <= 7 and 2 <= len(team) <= 3
        assert {r.platform for r in team[:2]} == {"quadruped", "uav"}
        sizes.add(grid.shape)
        kinds |= set(np.unique(grid.classes).tolist())
        for r in team:
            assert int(grid.classes[r.start]) in r.capabilities
    assert len(sizes) > 4 and {8, 0, 6, -1} <= kinds
    other, _ = optimality.small_instance(0, 1)
    assert not (other.shape == optimality.small_instance(0, 0)[0].shape
                and (other.classes == optimality.small_instance(0, 0)[0].classes).all())


def test_the_benchmark_proves_and_scores_each_instance(tmp_path, capsys):
    assert optimality.main(_args("--instances", "3", "--workers", "1", "--closed", "--splits", "--out", str(tmp_path))) == 0
    text = capsys.readouterr().out
    assert "3 of 3 instances proven optimal" in text and "| balanced_steps |" in text and "closed tours" in text
    assert "split walked optimally" in text
    data = json.loads((tmp_path / "optimality.json").read_text())
    for rec in data["records"]:
        bs = rec["planners"]["balanced_steps"]
        assert rec["open"]["optimum"] <= bs["split_moves"] <= bs["moves"]
        for mode, key in (("open", "moves"), ("closed", "closed_moves")):
            assert rec[mode]["status"] == "optimal"
            for p in rec["planners"].values():
                assert p["valid"] and p[key] >= rec[mode]["optimum"]
    s = data["summary"]["open"]["planners"]["balanced_steps"]
    ratios = [r["planners"]["balanced_steps"]["moves"] / r["open"]["optimum"] for r in data["records"]]
    assert s["mean"] == pytest.approx(np.mean(ratios)) and s["max"] == pytest.approx(max(ratios))


def test_unproven_instances_are_left_out_of_the_ratios():
    recs = [{"open": {"status": "optimal", "optimum": 4, "solver_s": 1.0}, "planners": {"p": {"moves": 5, "valid": True}}},
            {"open": {"status": "unproven", "optimum": None, "solver_s": 9.0}, "planners": {"p": {"moves": 99, "valid": True}}}]
    s = optimality.summarise(recs, ("p",))
    assert s["proven"] == 1 and s["planners"]["p"]["scored"] == 1 and s["planners"]["p"]["max"] == pytest.approx(1.25)


@pytest.mark.parametrize("argv, message", [
    (("--instances", "0"), "--instances: expected at least 1, got 0"),
    (("--workers", "0"), "--workers: expected at least 1, got 0"),
    (("--time-limit", "0"), "--time-limit: expected a positive number of seconds"),
    (("--seconds-time-limit", "-1"), "--seconds-time-limit: expected a positive number of seconds"),
    (("--planners", "proposed,astar"), r"--planners: unknown \['astar'\]"),
])
def test_bad_options_name_the_flag(argv, message):
    with pytest.raises(SemcovError, match=message):
        optimality.main(_args(*argv))


@pytest.mark.slow
def test_the_benchmark_in_seconds(tmp_path, capsys):
    """--seconds on one instance (~5-25 s on the loaded 2-core machine)."""
    assert optimality.main(_args("--instances", "1", "--workers", "1", "--seconds", "--worst", "0", "--out", str(tmp_path))) == 0
    assert "mission time in seconds" in capsys.readouterr().out
    rec = json.loads((tmp_path / "optimality.json").read_text())["records"][0]
    assert rec["seconds"]["status"] == "optimal"
    for p in rec["planners"].values():
        assert p["seconds"] >= rec["seconds"]["optimum"] - rec["seconds"]["tolerance_s"]


def test_tours_suffix_plans_closed_walks_scored_against_the_closed_optimum():
    rec = optimality.run_instance(5, 0, ("balanced_steps", "balanced_steps+tours"), 20.0, True)
    tours = rec["planners"]["balanced_steps+tours"]
    assert tours["valid"] and tours["closed_moves"] == tours["moves"]  # already back at every start
    assert rec["closed"]["status"] == "optimal" and rec["closed"]["optimum"] <= tours["closed_moves"]
    args = argparse.Namespace(planners="proposed+tours", instances=1, workers=1, time_limit=1.0, seconds_time_limit=1.0)
    with pytest.raises(SemcovError, match="unknown"):
        optimality.main(args)
