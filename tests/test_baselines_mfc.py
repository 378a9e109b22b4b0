"""MFC: the trees cover every vertex of the shared graph, each holds its robot's start."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from semcov.planning.baselines.common import label_components
from semcov.planning.baselines.mfc import plan_mfc, rooted_tree_cover, split_tree
from semcov.bench.configs import make_config
from semcov.core.grid import SemanticGrid
from semcov.core.plans import PlannerFailure
from semcov.core.team import Robot

ANY = frozenset(range(10))


def _connected(mask):
    return label_components(mask)[1] == 1


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 14), st.integers(3, 14), st.integers(1, 4), st.sampled_from(["bfs", "kruskal"]))
def test_tree_cover_covers_every_vertex_from_its_root(seed, rows, cols, n_robots, tree):
    rng = np.random.default_rng(seed)
    graph = rng.random((rows, cols)) < 0.8
    labels, n = label_components(graph)
    if n == 0:
        return
    graph = labels == 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    cells = np.argwhere(graph)
    if len(cells) < n_robots:
        return
    starts = cells[rng.choice(len(cells), n_robots, replace=False)]
    cover, info = rooted_tree_cover(graph, starts, tree=tree)
    assert (cover.any(axis=0) == graph).all()
    assert not (cover & ~graph).any()
    for i, (r, c) in enumerate(starts):
        assert cover[i, r, c]
        assert _connected(cover[i])
        # the 4-approximation: every tree weighs less than 4B
        assert cover[i].sum() - 1 < 4 * max(info["bound"], 1)


def test_split_tree_weights():
    # a path 0-1-2-...-9 rooted at 0, plus a star 10..14 hanging from 5
    children = {k: [k + 1] for k in range(9)}
    children[5] = [6, 10, 11, 12, 13, 14]
    for bound in (1, 2, 3, 4, 5, 7):
        rest, heavy = split_tree(children, 0, bound)
        assert len(rest) - 1 < bound
        for h in heavy:
            assert bound <= len(h) - 1 < 2 * bound
        assert set(rest).union(*map(set, heavy)) == set(range(15))


def test_mfc_plan_on_bench_scene_covers_rooted_cells():
    cfg = make_config(5, 0)
    plan = plan_mfc(cfg.grid, list(cfg.team))
    covered = plan.allocation.any(axis=0)
    assert covered.sum() + plan.info["uncovered_unrooted"] == cfg.grid.known.sum()
    for i, robot in enumerate(cfg.team):
        assert tuple(plan.paths[i][0]) == robot.start


def test_mfc_kruskal_option_and_bad_tree():
    cfg = make_config(6, 0)
    plan = plan_mfc(cfg.grid, list(cfg.team), spanning_tree="kruskal")
    assert plan.allocation.any(axis=0).sum() + plan.info["uncovered_unrooted"] == cfg.grid.known.sum()
    with pytest.raises(PlannerFailure) as err:
        plan_mfc(cfg.grid, list(cfg.team), spanning_tree="prim")
    assert err.value.reason == "bad_parameters"


def test_mfc_rejects_shared_roots():
    grid = SemanticGrid(np.full((5, 5), 6, dtype=np.int16))
    team = [Robot("a", "other", (1, 1), ANY), Robot("b", "other", (1, 1), ANY)]
    with pytest.raises(PlannerFailure) as err:
        plan_mfc(grid, team)
    assert err.value.reason == "incompatible_roots"
