"""MFC and LS-MCPP under mapping="subcell" (the public reso1 / LS-MCPP mapping of a grid map).

Expected values are derived by hand from the mapping's rules (each known cell a sub-vertex, the
terrain graph the 2 x 2 contraction with parallel edges weighing 1 and single-pair edges 3), or
checked against an independent contraction written here from another characterisation: a terrain
node is a 4-connected component of the known cells inside one 2 x 2 block.
"""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from semcov.planning.baselines.common import label_components
from semcov.planning.baselines.lsmcpp import plan_lsmcpp
from semcov.planning.baselines.mfc import plan_mfc
from semcov.planning.baselines.subcell import build_terrain, weighted_tree_cover
from semcov.bench.configs import make_config
from semcov.core.grid import SemanticGrid
from semcov.planning.metrics import evaluate
from semcov.core.plans import PlannerFailure
from semcov.core.team import Robot

ANY = frozenset(range(10))


def _grid(rows, cols, unknown=()):
    classes = np.full((rows, cols), 6, dtype=np.int16)
    for r, c in unknown:
        classes[r, c] = -1
    return SemanticGrid(classes)


def _team(*starts):
    return [Robot(f"r{i}", "other", tuple(s), ANY) for i, s in enumerate(starts)]


def _check_walks(plan, team, cells):
    """Each walk: from its start back to it, 4-connected steps of one map cell, on `cells` only."""
    for path, robot in zip(plan.paths, team):
        assert tuple(path[0]) == tuple(robot.start) == tuple(path[-1])
        assert cells[path[:, 0], path[:, 1]].all()
        if len(path) > 1:
            assert (np.abs(np.diff(path, axis=0)).sum(axis=1) == 1).all()


# ---- hand-derived instances ----


def test_open_4x4_one_robot_visits_each_cell_once():
    # 4 complete terrain vertices in a 2 x 2 square: one closed STC tour over the 16 map cells,
    # 16 moves, every cell once; the cell mapping walks 2 (16 - 1) = 30 moves on the same grid
    grid, team = _grid(4, 4), _team((0, 0))
    for plan in (plan_mfc(grid, team, mapping="subcell"), plan_lsmcpp(grid, team, mapping="subcell", iterations=200)):
        path = plan.paths[0]
        assert len(path) - 1 == 16
        assert len({tuple(p) for p in path[:-1]}) == 16
        _check_walks(plan, team, grid.known)
        assert plan.allocation[0].all()
    assert len(plan_mfc(grid, team).paths[0]) - 1 == 30


def test_open_4x4_two_robots_hand_derived_cover():
    # roots in blocks (0,0) and (1,1); blocks (0,1) and (1,0) join the contracted root through robot
    # 0 (listed first). B = 1 cuts two heavy subtrees {(0,0),(0,1)} and {(0,0),(1,0)}; robot 1 takes
    # the first (its block (0,1) is 1 away), robot 0 the second: robot 0 covers blocks (0,0), (1,0)
    # (8 cells, tour 8 moves), robot 1 blocks (1,1), (0,1), (0,0) (12 cells, tour 12 moves)
    grid, team = _grid(4, 4), _team((0, 0), (3, 3))
    plan = plan_mfc(grid, team, mapping="subcell")
    assert plan.info["bound"] == 1
    expect0 = np.zeros((4, 4), dtype=bool)
    expect0[:, :2] = True
    expect1 = np.ones((4, 4), dtype=bool)
    expect1[2:, :2] = False
    assert (plan.allocation[0] == expect0).all() and (plan.allocation[1] == expect1).all()
    assert [len(p) - 1 for p in plan.paths] == [8, 12]
    _check_walks(plan, team, grid.known)
    # LS-MCPP starts from that cover and never ends above it (12); 16 cells in two closed tours on a
    # bipartite grid need a tour of at least 8 moves, which dropping robot 1's duplicated block
    # reaches: some seed finds it (the pools drain fast on an instance this small)
    spans = []
    for seed in range(8):
        ls = plan_lsmcpp(grid, team, mapping="subcell", seed=seed)
        spans.append(evaluate(grid, team, ls).makespan)
        assert ls.allocation.any(axis=0).all()
        _check_walks(ls, team, grid.known)
    assert 8 == min(spans) and max(spans) <= 12


def test_obstacle_cell_makes_an_incomplete_terrain_vertex():
    # cell (1,1) unknown: block (0,0) keeps an L of three sub-vertices, its edges to (0,1) and (1,0)
    # have one facing pair each (single, weight 3), the other two edges are parallel (weight 1)
    grid, team = _grid(4, 4, unknown=[(1, 1)]), _team((0, 0))
    terrain = build_terrain("mfc", grid, team)
    node = {tuple(terrain.node_block[k]): k for k in range(terrain.n_nodes)}
    assert terrain.n_nodes == 4
    got = {(int(a), int(b), int(w)) for a, b, w in terrain.edges}
    n00, n01, n10, n11 = node[0, 0], node[0, 1], node[1, 0], node[1, 1]
    want = {(min(n00, n01), max(n00, n01), 3), (min(n00, n10), max(n00, n10), 3),
            (min(n01, n11), max(n01, n11), 1), (min(n10, n11), max(n10, n11), 1)}
    assert got == want
    # ESTC: rings 4 + 4 + 4 + 4, the L joined by a single pair (+2): 18 moves over 15 cells; the
    # obstacle is never entered (the cell mapping walks 2 (15 - 1) = 28)
    plan = plan_mfc(grid, team, mapping="subcell")
    assert len(plan.paths[0]) - 1 == 18
    assert plan.allocation[0].sum() == 15 and not plan.allocation[0][1, 1]
    _check_walks(plan, team, grid.known)
    assert len(plan_mfc(grid, team).paths[0]) - 1 == 28


def test_roots_in_one_terrain_vertex_fail_and_just_outside_plan():
    grid = _grid(4, 4)
    same_block = _team((0, 0), (1, 1))
    for planner in (lambda t: plan_mfc(grid, t, mapping="subcell"), lambda t: plan_lsmcpp(grid, t, mapping="subcell")):
        with pytest.raises(PlannerFailure) as err:
            planner(same_block)
        assert err.value.reason == "incompatible_roots"
        assert "terrain vertex" in str(err.value)
        # the next block over is a different terrain vertex
        plan = planner(_team((0, 1), (0, 2)))
        assert plan.allocation.any(axis=0).all()
    # the cell mapping takes both (distinct cells)
    assert plan_mfc(grid, same_block).allocation.any(axis=0).all()
    # a block holding only a diagonal pair is two terrain vertices: one start on each is fine
    diag = _grid(4, 4, unknown=[(0, 0), (1, 1)])
    terrain = build_terrain("mfc", diag, _team((0, 1), (1, 0)))
    assert terrain.roots[0] != terrain.roots[1]
    plan = plan_mfc(diag, _team((0, 1), (1, 0)), mapping="subcell")
    assert plan.allocation.any(axis=0).sum() == 14


def test_bad_parameters():
    grid, team = _grid(4, 4), _team((0, 0))
    for call in (lambda: plan_mfc(grid, team, mapping="quarter"),
                 lambda: plan_mfc(grid, team, mapping="subcell", spanning_tree="bfs"),
                 lambda: plan_lsmcpp(grid, team, mapping="quarter"),
                 lambda: plan_lsmcpp(grid, team, mapping="subcell", granularity="cell")):
        with pytest.raises(PlannerFailure) as err:
            call()
        assert err.value.reason == "bad_parameters"


def test_cell_mapping_is_the_default():
    cfg = make_config(3, 0)
    team = list(cfg.team)
    for a, b in ((plan_mfc(cfg.grid, team), plan_mfc(cfg.grid, team, mapping="cell")),
                 (plan_lsmcpp(cfg.grid, team, seed=3, iterations=300),
                  plan_lsmcpp(cfg.grid, team, seed=3, iterations=300, mapping="cell"))):
        assert (a.allocation == b.allocation).all()
        assert all((p == q).all() for p, q in itertools.zip_longest(a.paths, b.paths))


# ---- against an independent contraction, random grids ----


def _reference_contraction(known):
    """Terrain nodes (frozensets of map cells) and weighted edges, from scratch: a node is a
    4-connected component of the known cells of one 2 x 2 block; two nodes are joined by the
    number of grid edges between them (2 parallel, 1 single); weights shifted as the public code."""
    rows, cols = known.shape
    nodes = []
    for br in range((rows + 1) // 2):
        for bc in range((cols + 1) // 2):
            cells = [(r, c) for r in range(2 * br, min(2 * br + 2, rows)) for c in range(2 * bc, min(2 * bc + 2, cols))
                     if known[r, c]]
            left = set(cells)
            while left:
                comp, stack = set(), [left.pop()]
                while stack:
                    r, c = stack.pop()
                    comp.add((r, c))
                    for nb in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
                        if nb in left:
                            left.remove(nb)
                            stack.append(nb)
                nodes.append(frozenset(comp))
    owner = {cell: k for k, comp in enumerate(nodes) for cell in comp}
    count = {}
    for (r, c), k in owner.items():
        for nb in ((r + 1, c), (r, c + 1)):
            if nb in owner and owner[nb] != k:
                key = frozenset((nodes[k], nodes[owner[nb]]))
                count[key] = count.get(key, 0) + 1
    raw = {key: (0 if v == 2 else 2) for key, v in count.items()}
    shift = min(raw.values(), default=1) - 1
    return set(nodes), {key: w - shift for key, w in raw.items()}


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 9), st.integers(1, 9), st.floats(0.5, 1.0))
def test_contraction_matches_independent_reference(seed, rows, cols, density):
    rng = np.random.default_rng(seed)
    classes = np.where(rng.random((rows, cols)) < density, 6, -1).astype(np.int16)
    grid = SemanticGrid(classes)
    if not grid.known.any():
        return
    cells = np.argwhere(grid.known)
    team = _team(cells[int(rng.integers(len(cells)))])
    terrain = build_terrain("mfc", grid, team)
    labels, _ = label_components(grid.known)
    rooted = labels == labels[tuple(team[0].start)]
    want_nodes, want_edges = _reference_contraction(rooted)
    subs_of = {k: frozenset(map(tuple, np.argwhere(terrain.node_of == k))) for k in range(terrain.n_nodes)}
    assert set(subs_of.values()) == want_nodes
    got_edges = {frozenset((subs_of[int(a)], subs_of[int(b)])): int(w) for a, b, w in terrain.edges}
    assert got_edges == want_edges
    assert terrain.unrooted == int((grid.known & ~rooted).sum())


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 9), st.integers(2, 9), st.integers(1, 3))
def test_subcell_plans_cover_the_rooted_cells_with_valid_walks(seed, rows, cols, n_robots):
    rng = np.random.default_rng(seed)
    classes = np.where(rng.random((rows, cols)) < 0.8, 6, -1).astype(np.int16)
    grid = SemanticGrid(classes)
    cells = np.argwhere(grid.known)
    blocks = {}
    for r, c in cells[rng.permutation(len(cells))]:
        blocks.setdefault((r // 2, c // 2), (int(r), int(c)))
    starts = list(blocks.values())[:n_robots]
    if not starts:
        return
    team = _team(*starts)
    labels, _ = label_components(grid.known)
    rooted = np.isin(labels, [labels[s] for s in starts])
    terrain = build_terrain("mfc", grid, team)
    cover, info = weighted_tree_cover(terrain)
    for i in range(len(team)):
        # each robot's node set holds its root and is connected at map-cell level
        assert cover[i, terrain.roots[i]]
        assert label_components(terrain.subs_of(cover[i]))[1] == 1
        assert info["tree_weights"][i] < 4 * max(info["bound"], 1)
    mfc = plan_mfc(grid, team, mapping="subcell")
    ls = plan_lsmcpp(grid, team, mapping="subcell", seed=int(seed % 1000), iterations=150)
    for plan in (mfc, ls):
        _check_walks(plan, team, rooted)
        assert (plan.allocation.any(axis=0) == rooted).all()
        assert plan.info["uncovered_unrooted"] == int((grid.known & ~rooted).sum())
    assert ls.info["best_makespan"] <= ls.info["initial_makespan"] == max(mfc.info["subcell_tour_moves"])
    assert max(ls.info["subcell_tour_moves"]) == ls.info["best_makespan"]


def test_bench_configs_subcell_mode_plans():
    for k in range(3):
        cfg = make_config(k, 0)
        team = list(cfg.team)
        try:
            plan = plan_lsmcpp(cfg.grid, team, mapping="subcell", seed=k)
        except PlannerFailure as err:
            assert err.reason == "incompatible_roots"
            continue
        mfc = plan_mfc(cfg.grid, team, mapping="subcell")
        _check_walks(plan, team, cfg.grid.known)
        assert (plan.allocation.any(axis=0) == mfc.allocation.any(axis=0)).all()
        assert plan.info["params"]["mapping"] == "subcell"
        assert plan.info["best_makespan"] <= plan.info["initial_makespan"]
