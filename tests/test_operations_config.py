"""The world file's `operations:` section (semcov.config.operations): deconfliction separations
and the dropout's liveliness and scripted losses, refused with the field named."""

from __future__ import annotations

import pytest

from semcov.config.operations import OperationsSpec
from semcov.core.errors import SemcovError
from semcov.pipeline import world_from_dict


def doc(**operations):
    return {"name": "ops", "map": {"inline": [[6, 6, 6], [6, 6, 6]]},
            "robots": [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
                       {"name": "hawk", "platform": "uav", "start": [1, 2], "capabilities": "uav"}],
            "operations": operations}


def test_defaults_and_a_full_section():
    w = world_from_dict({k: v for k, v in doc().items() if k != "operations"})
    assert w.operations == OperationsSpec()
    assert w.operations.deconfliction.ground_separation_cells == 0 and w.operations.deconfliction.uav_separation_cells == 1
    w = world_from_dict(doc(deconfliction={"uav_separation_cells": 10, "orders": 1},
                            dropout={"heartbeat_s": 1.0, "timeout_s": 1.001,
                                     "lost": [{"robot": "spot", "t": 60, "back": 60.5}, {"robot": "spot", "t": 60.5}]}))
    d = w.operations.dropout
    assert d.timeout_s == 1.001 and [(x.robot, x.t, x.back) for x in d.lost] == [("spot", 60.0, 60.5), ("spot", 60.5, None)]


@pytest.mark.parametrize("ops,field", [
    ({"deconfliction": {"uav_separation_cells": 11}}, "uav_separation_cells"),
    ({"deconfliction": {"ground_separation_cells": -1}}, "ground_separation_cells"),
    ({"deconfliction": {"orders": 0}}, "orders"),
    ({"dropout": {"heartbeat_s": 1.0, "timeout_s": 1.0}}, "timeout_s"),
    ({"dropout": {"lost": [{"robot": "spot", "t": 10.0, "back": 10.0}]}}, "back"),
    ({"dropout": {"lost": [{"robot": "spot", "t": -1.0}]}}, "operations.dropout.lost[0].t"),
    ({"dropout": {"lost": [{"robot": "rex", "t": 1.0}]}}, "operations.dropout.lost[0].robot"),
    ({"dropout": {"lost": [{"robot": "spot", "t": 1.0}, {"robot": "spot", "t": 5.0}]}}, "operations.dropout.lost[1].t"),
    ({"dropout": {"lost": [{"robot": "spot", "t": 1.0, "back": 6.0}, {"robot": "spot", "t": 5.0}]}}, "lost again"),
    ({"dropout": {"timeout": 3.0}}, "timeout"),
])
def test_bad_sections_name_the_field(ops, field):
    with pytest.raises(SemcovError, match=field.replace("[", r"\[").replace("]", r"\]")):
        world_from_dict(doc(**ops))
