"""`python -m semcov.bench city`: the seeded street map it plans and the table it prints."""

import argparse

import numpy as np
import pytest

from semcov.bench import city
from semcov.core.errors import SemcovError


def test_city_map_blocks_roads_and_seed():
    g = city.city_grid(64, 3)
    assert np.array_equal(g.classes, city.city_grid(64, 3).classes)
    assert not np.array_equal(g.classes, city.city_grid(64, 4).classes)
    block = g.classes[4:14, 4:14]  # every block is at least 10 x 10 and starts at (4, 4) + 20 k
    assert np.unique(block).size == 1 and int(block[0, 0]) in (0, 1, 2, 3)
    assert set(np.unique(g.classes[:4, :]).tolist()) <= {6, 8}  # the first rows are street
    street = ~np.isin(g.classes, [0, 1, 2, 3])
    assert 0.0 < float((g.classes[street] == 8).mean()) < 0.08  # about 3 % of the street blocked


def test_city_bench_prints_both_planners(capsys):
    args = argparse.Namespace(size=44, robots=4, seed=0, planners="proposed,balanced", out=None)
    assert city.main(args) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith(("| proposed", "| balanced"))]
    assert len(rows) == 2
    proposed, balanced = (float(r.split("|")[2]) for r in rows)
    assert balanced <= proposed  # the balanced planner is never slower than the proposed one


@pytest.mark.parametrize("kw, match", [({"size": 10}, "--size"), ({"robots": 0}, "--robots"), ({"planners": "nope"}, "--planners")])
def test_bad_arguments_are_named(kw, match):
    args = argparse.Namespace(**{"size": 44, "robots": 4, "seed": 0, "planners": "proposed", "out": None, **kw})
    with pytest.raises(SemcovError, match=match):
        city.main(args)
