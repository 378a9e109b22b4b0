"""DARP: connected, balanced regions where it converges; STC covers them; failures are reported."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from semcov.planning.baselines.common import label_components
from semcov.planning.baselines.darp import darp_divide, edt, plan_darp
from semcov.bench.configs import make_config
from semcov.core.grid import SemanticGrid
from semcov.core.plans import PlannerFailure
from semcov.core.team import Robot

ANY = frozenset(range(10))


def _grid(known: np.ndarray) -> SemanticGrid:
    return SemanticGrid(np.where(known, 6, -1).astype(np.int16))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(4, 14), st.integers(4, 14), st.integers(2, 3))
def test_darp_regions_connected_balanced_and_covered(seed, rows, cols, n_robots):
    rng = np.random.default_rng(seed)
    known = rng.random((rows, cols)) < 0.85
    labels, n = label_components(known)
    if n == 0:
        return
    known = labels == 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    cells = np.argwhere(known)
    if len(cells) < 2 * n_robots:
        return
    starts = cells[rng.choice(len(cells), n_robots, replace=False)]
    team = [Robot(f"r{i}", "other", (int(r), int(c)), ANY) for i, (r, c) in enumerate(starts)]
    try:
        plan = plan_darp(_grid(known), team, seed=seed, max_iter=4000)
    except PlannerFailure as e:
        assert e.reason == "no_convergence"
        return
    alloc = plan.allocation
    assert (alloc.sum(axis=0) == known).all()  # a partition of the free cells
    fair = (known.sum() - n_robots) / n_robots
    thr = plan.info["threshold_cells"]
    for i in range(n_robots):
        _, parts = label_components(alloc[i])
        assert parts == 1
        assert abs((alloc[i].sum() - 1) - fair) <= thr + 1e-9
        path = plan.paths[i]
        walked = np.zeros_like(known)
        walked[path[:, 0], path[:, 1]] = True
        assert (walked == alloc[i]).all()
        assert tuple(path[0]) == team[i].start


def test_darp_fails_on_disconnected_free_space():
    known = np.ones((6, 6), dtype=bool)
    known[:, 3] = False
    team = [Robot("a", "other", (0, 0), ANY), Robot("b", "other", (5, 5), ANY)]
    with pytest.raises(PlannerFailure) as err:
        plan_darp(_grid(known), team)
    assert err.value.reason == "disconnected_free_space"


def test_darp_reports_non_convergence_and_shared_roots():
    known = np.ones((8, 8), dtype=bool)
    team = [Robot("a", "other", (0, 0), ANY), Robot("b", "other", (0, 1), ANY)]
    with pytest.raises(PlannerFailure) as err:
        plan_darp(_grid(known), team, max_iter=1, dcells=0)
    assert err.value.reason == "no_convergence"
    with pytest.raises(PlannerFailure) as err:
        plan_darp(_grid(known), [team[0], Robot("c", "other", (0, 0), ANY)])
    assert err.value.reason == "incompatible_roots"


def test_edt_matches_brute_force():
    rng = np.random.default_rng(1)
    inside = rng.random((9, 11)) < 0.1
    inside[4, 5] = True
    d = edt(inside)
    pts = np.argwhere(inside)
    rr, cc = np.mgrid[:9, :11]
    brute = np.sqrt(((rr[..., None] - pts[:, 0]) ** 2 + (cc[..., None] - pts[:, 1]) ** 2).min(axis=-1))
    assert np.allclose(d, brute)


def test_darp_same_seed_same_division_on_bench_scene():
    cfg = make_config(3, 0)
    known = cfg.grid.known
    starts = np.array([r.start for r in cfg.team])
    a = darp_divide(known, starts, np.array([0.5, 0.5]), 2000, 0.01, 1e-4, 2, 7)
    b = darp_divide(known, starts, np.array([0.5, 0.5]), 2000, 0.01, 1e-4, 2, 7)
    assert (a[0] == b[0]).all() and a[1:] == b[1:]
