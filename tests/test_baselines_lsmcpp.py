"""LS-MCPP: never worse than its MFC initial solution; sets stay connected and covering."""

import itertools

import numpy as np
from hypothesis import given, settings, strategies as st

from semcov.planning.baselines.common import label_components
from semcov.planning.baselines.estc import estc_cost, estc_tour
from semcov.planning.baselines.lsmcpp import SearchParams, articulation, half_cell_plan, half_cell_search, plan_lsmcpp
from semcov.planning.baselines.mfc import plan_mfc
from semcov.bench.configs import make_config
from semcov.planning.metrics import evaluate


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(2, 8), st.integers(2, 8))
def test_articulation_matches_brute_force(seed, rows, cols):
    rng = np.random.default_rng(seed)
    mask = rng.random((rows, cols)) < 0.7
    cells = np.argwhere(mask)
    if len(cells) == 0:
        return
    r0, c0 = cells[0]
    labels, _ = label_components(mask)
    comp = labels == labels[r0, c0]
    art = articulation(mask, int(r0), int(c0))
    for r, c in np.argwhere(comp):
        rest = comp.copy()
        rest[r, c] = False
        cut = rest.any() and label_components(rest)[1] > 1
        assert art[r, c] == cut, (r, c)


def test_lsmcpp_never_worse_than_mfc_and_covers():
    for k in range(6):
        cfg = make_config(k, 0)
        team = list(cfg.team)
        mfc = plan_mfc(cfg.grid, team)
        ls = plan_lsmcpp(cfg.grid, team, seed=k, iterations=300, granularity="cell")
        assert evaluate(cfg.grid, team, ls).makespan <= evaluate(cfg.grid, team, mfc).makespan
        assert ls.info["best_makespan"] <= ls.info["initial_makespan"]
        assert (ls.allocation.any(axis=0) == mfc.allocation.any(axis=0)).all()
        for i, robot in enumerate(team):
            assert ls.allocation[i][robot.start]
            assert label_components(ls.allocation[i])[1] == 1
            assert len(ls.paths[i]) - 1 == 2 * (ls.allocation[i].sum() - 1)


def test_same_seed_same_plans():
    from semcov.planning.registry import make_plan

    cfg = make_config(2, 0)
    for name in ("darp", "boustrophedon", "mfc", "lsmcpp"):
        a = make_plan(cfg.grid, list(cfg.team), name, seed=4)
        b = make_plan(cfg.grid, list(cfg.team), name, seed=4)
        assert (a.allocation == b.allocation).all()
        assert all((p == q).all() for p, q in itertools.zip_longest(a.paths, b.paths))


def test_sampling_modes_and_bad_parameters():
    import pytest

    from semcov.core.plans import PlannerFailure

    cfg = make_config(4, 0)
    team = list(cfg.team)
    mfc = evaluate(cfg.grid, team, plan_mfc(cfg.grid, team)).makespan
    plan = plan_lsmcpp(cfg.grid, team, iterations=200, operator_priority="random", pool_sampling="random", granularity="cell")
    assert evaluate(cfg.grid, team, plan).makespan <= mfc
    half = plan_lsmcpp(cfg.grid, team, iterations=200, operator_priority="random", pool_sampling="random")
    assert half.info["best_makespan"] <= half.info["initial_makespan"]
    for bad in ({"pool_sampling": "greedy"}, {"granularity": "quarter"}):
        with pytest.raises(PlannerFailure) as err:
            plan_lsmcpp(cfg.grid, team, **bad)
        assert err.value.reason == "bad_parameters"


# ---- half-cell granularity (the published sub-vertex operators with ESTC) ----


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 6), st.integers(1, 6), st.floats(0.4, 1.0))
def test_estc_tour_covers_connected_subvertex_sets(seed, rows, cols, density):
    rng = np.random.default_rng(seed)
    sub = rng.random((2 * rows, 2 * cols)) < density
    labels, count = label_components(sub)
    if count == 0:
        return
    ys, xs = np.nonzero(sub)
    k = int(rng.integers(len(ys)))
    sy, sx = int(ys[k]), int(xs[k])
    sub = labels == labels[sy, sx]
    tour = estc_tour(sub, sy, sx)
    w = 2 * cols
    ty, tx = tour // w, tour % w
    assert tour[0] == tour[-1] == sy * w + sx
    assert len(tour) - 1 == estc_cost(sub)
    if len(tour) > 1:
        assert (np.abs(np.diff(ty)) + np.abs(np.diff(tx)) == 1).all()
    seen = np.zeros_like(sub)
    seen[ty, tx] = True
    assert (seen == sub).all()
    # a closed walk on the bipartite sub-grid is even and at least as long as the set
    assert len(tour) - 1 >= (sub.sum() if sub.sum() > 1 else 0) and (len(tour) - 1) % 2 == 0


def test_estc_whole_cells_is_stc():
    rng = np.random.default_rng(3)
    for _ in range(20):
        cells = rng.random((6, 7)) < 0.7
        labels, count = label_components(cells)
        if count == 0:
            continue
        region = labels == np.bincount(labels.ravel())[1:].argmax() + 1
        sub = np.repeat(np.repeat(region, 2, axis=0), 2, axis=1)
        assert estc_cost(sub) == 4 * region.sum()


def _check_walk(path, start, graph):
    assert tuple(path[0]) == tuple(start) and tuple(path[-1]) == tuple(start)
    assert graph[path[:, 0], path[:, 1]].all()
    if len(path) > 1:
        assert (np.abs(np.diff(path, axis=0)).sum(axis=1) == 1).all()


def test_half_mode_never_worse_than_mfc_covers_every_subvertex_and_walks_are_valid():
    from semcov.planning.baselines.common import roots, rooted_part, terrain_graph
    from semcov.planning.baselines.mfc import rooted_tree_cover

    improved = 0
    split = 0
    for k in range(5):
        cfg = make_config(k, 0)
        team = list(cfg.team)
        graph = rooted_part(terrain_graph(cfg.grid), team)
        starts = roots(team)
        cover, _ = rooted_tree_cover(graph, starts)
        subs, info = half_cell_search(cover, graph, starts, SearchParams(iterations=600, forced_dedup_every=100, t0=1.0,
                                                                         t_final=0.1, gamma=0.01, seed=k))
        mfc = plan_mfc(cfg.grid, team)
        # the objective (ESTC tour length in half-cell moves) never exceeds MFC's STC tours
        assert info["initial_makespan"] == max(mfc.info["subcell_tour_moves"])
        assert info["best_makespan"] <= info["initial_makespan"]
        improved += info["best_makespan"] < info["initial_makespan"]
        # every sub-vertex of the (rooted) terrain graph is covered by some robot
        full = np.repeat(np.repeat(graph, 2, axis=0), 2, axis=1)
        assert (subs.any(axis=0) == full).all()
        assert not (subs & ~full).any()
        plan, tours = half_cell_plan(cfg.grid, subs, starts)
        assert max(len(t) - 1 for t in tours) == info["best_makespan"]
        visited = np.zeros(full.size, dtype=bool)
        for i, robot in enumerate(team):
            assert subs[i][2 * robot.start[0] + 1, 2 * robot.start[1] + 1]
            visited[tours[i]] = True
            _check_walk(plan.paths[i], robot.start, graph)
            # allocation = unique cells the walk touches = cells holding any sub-vertex of D_i
            touched = subs[i].reshape(graph.shape[0], 2, graph.shape[1], 2).any(axis=(1, 3))
            assert (plan.allocation[i] == touched).all()
        assert (visited.reshape(full.shape) == full).all()
        split += int(((subs.reshape(len(team), graph.shape[0], 2, graph.shape[1], 2).sum(axis=(2, 4)) % 4) != 0).sum())
        # through the planner (default granularity): same objective guarantee; a cell walk has at
        # most as many moves as its half-cell tour
        ls = plan_lsmcpp(cfg.grid, team, seed=k, iterations=600)
        assert ls.info["params"]["granularity"] == "half"
        assert max(ls.info["subcell_tour_moves"]) == ls.info["best_makespan"] <= max(mfc.info["subcell_tour_moves"])
        for path, moves in zip(ls.paths, ls.info["subcell_tour_moves"]):
            assert len(path) - 1 <= moves
    assert improved >= 3  # the search does improve on MFC
    assert split > 0  # and really works below whole cells


def test_half_mode_same_seed_same_plan():
    cfg = make_config(3, 0)
    team = list(cfg.team)
    a = plan_lsmcpp(cfg.grid, team, seed=7, iterations=400)
    b = plan_lsmcpp(cfg.grid, team, seed=7, iterations=400)
    assert (a.allocation == b.allocation).all()
    assert all((p == q).all() for p, q in itertools.zip_longest(a.paths, b.paths))
    assert a.info["best_makespan"] == b.info["best_makespan"]
