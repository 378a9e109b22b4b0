"""The planner registry: every entry is a `Planner` (seed, admitted and options in one signature);
capability-blind planners refuse grounding feedback, capability-aware ones honour it."""

import inspect

import numpy as np
import pytest

from semcov.bench.configs import make_config
from semcov.core.grid import SemanticGrid
from semcov.core.plans import PlannerFailure
from semcov.core.team import Robot, admitted_masks
from semcov.planning.registry import PLANNERS, Planner, make_plan


def test_every_entry_is_a_planner_with_its_function_signature():
    for entry in PLANNERS.values():
        planner: Planner = entry.plan
        assert inspect.signature(planner) == inspect.signature(entry.function), entry.name
        assert ("admitted" in inspect.signature(entry.function).parameters) == entry.capability_aware, entry.name


def test_blind_planners_refuse_admitted_and_plan_without_it():
    grid = SemanticGrid(np.full((6, 7), 6, dtype=np.int16))  # one known class everywhere
    team = [Robot("a", "other", (0, 0), frozenset(range(10))), Robot("b", "other", (5, 6), frozenset(range(10)))]
    admitted = admitted_masks(grid, team)
    for name in ("darp", "boustrophedon", "mfc", "lsmcpp"):
        entry = PLANNERS[name]
        with pytest.raises(PlannerFailure, match="capability-blind planner takes no admitted cells"):
            entry.plan(grid, team, seed=3, admitted=admitted)
        params = {"iterations": 50} if name == "lsmcpp" else {}
        via = entry.plan(grid, team, seed=3, admitted=None, **params)
        direct = entry.function(grid, team, seed=3, **params)
        assert (via.allocation == direct.allocation).all()
        assert all((p == q).all() for p, q in zip(via.paths, direct.paths))


def test_aware_planner_honours_admitted():
    cfg = make_config(1, 0)
    team = list(cfg.team)
    admitted = admitted_masks(cfg.grid, team)
    r, c = team[0].start
    cells = np.argwhere(admitted[0])
    far = tuple(max(cells.tolist(), key=lambda rc: abs(rc[0] - r) + abs(rc[1] - c)))
    admitted[0][far] = False  # robot 0 may no longer enter its farthest cell
    plan = make_plan(cfg.grid, team, "proposed", admitted=admitted)
    assert not plan.allocation[0][far]
    assert not any(tuple(p) == far for p in plan.paths[0].tolist())
    assert make_plan(cfg.grid, team, "proposed").allocation.any(axis=0)[far]  # someone covers it without the override
