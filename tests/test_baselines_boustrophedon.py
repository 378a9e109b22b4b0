"""Modified boustrophedon: equal contiguous column bands, alternating sweep, capability-blind."""

import numpy as np

from semcov.planning.baselines.boustrophedon import column_bands, plan_boustrophedon, sweep_order
from semcov.bench.configs import make_config
from semcov.core.grid import SemanticGrid
from semcov.core.team import Robot


def test_bands_equal_and_contiguous():
    assert column_bands(20, 2) == [(0, 10), (10, 20)]
    assert column_bands(7, 3) == [(0, 3), (3, 5), (5, 7)]


def test_sweep_alternates_rows():
    targets = np.ones((3, 4), dtype=bool)
    order = sweep_order(targets, (0, 0))
    assert order[:4].tolist() == [[0, 0], [0, 1], [0, 2], [0, 3]]
    assert order[4:8].tolist() == [[1, 3], [1, 2], [1, 1], [1, 0]]
    assert sweep_order(targets, (2, 3))[0].tolist() == [2, 3]


def test_plan_ignores_capabilities_and_walks_known_cells():
    cfg = make_config(1, 0)
    team = list(cfg.team)
    plan = plan_boustrophedon(cfg.grid, team)
    known = cfg.grid.known
    cols = sorted(range(2), key=lambda i: team[i].start[1])
    for k, i in enumerate(cols):
        lo, hi = column_bands(20, 2)[k]
        assert not plan.allocation[i][:, :lo].any() and not plan.allocation[i][:, hi:].any()
        path = plan.paths[i]
        assert tuple(path[0]) == team[i].start
        assert known[path[:, 0], path[:, 1]].all()
        assert (np.abs(np.diff(path, axis=0)).sum(axis=1) == 1).all()
    # on a fully known grid every cell is allocated, whatever the capabilities
    grid = SemanticGrid(np.full((6, 6), 8, dtype=np.int16))
    plan = plan_boustrophedon(grid, [Robot("g", "quadruped", (0, 0), frozenset({8})), Robot("u", "uav", (5, 5), frozenset({0}))])
    assert plan.allocation.sum() == 36 and (plan.allocation.sum(axis=0) == 1).all()
