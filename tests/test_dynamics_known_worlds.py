"""Whole-world grounding on small world files whose dynamic truth is known (tests/worlds/*.yaml),
loaded and grounded exactly as `python -m semcov.run` does."""

from pathlib import Path

import pytest

from dynamics.cache import GroundingCache
from dynamics.grounders import grounders_for
from semcov.pipeline import plan_world
from semcov.maps.sources import load_world

WORLDS = Path(__file__).parent / "worlds"


def grounded(name: str):
    world = load_world(WORLDS / f"{name}.yaml")
    g = plan_world(world, cache=GroundingCache()).grounding
    assert g is not None
    removed = {(c["robot"], tuple(c["cell"])): (c["reason"], c["now_covered_by"]) for c in g.removed_cells()}
    return g, removed


def test_stairs_climbed_and_a_ledge_above_the_step_height_handed_to_the_uav():
    g, removed = grounded("stairs")
    assert removed == {("dog", (0, 4)): ("step_height", "bird")}
    assert all(v.ok for _, _, v in g.robots[0].transitions)  # the 6 cm stairs are climbed


def test_a_wide_opening_passes_a_narrow_one_and_a_solid_wall_do_not():
    g, removed = grounded("corridor")
    assert removed[("dog", (2, 1))][0] == "narrow_gap"  # 0.20 m opening, 0.30 m body
    assert removed[("dog", (1, 1))][0] == "step_height"  # a solid 1 m wall
    assert ("dog", (0, 1)) not in removed  # the 0.50 m opening is walked
    dog = g.robots[0]
    assert any(b == (0, 1) and v.ok and not v.reason for _, b, v in dog.transitions)


def test_a_walkable_ramp_is_used_and_a_too_steep_one_refused():
    g, removed = grounded("ramps")
    assert not removed  # every cell stays reachable over the 14 deg ramp
    dog = g.robots[0]
    world = load_world(WORLDS / "ramps.yaml")
    quad = grounders_for(world.team, g.scene, GroundingCache(), seed=world.seed)[0]
    steep = quad.edge((1, 1), (1, 2))
    assert not steep.ok and steep.reason == "slope"
    assert quad.edge((0, 1), (0, 2)).ok
    steps = [(a, b) for a, b, _ in dog.transitions]
    assert ((1, 1), (1, 2)) not in steps and ((1, 2), (1, 1)) not in steps  # the path detours
    assert all(v.ok for _, _, v in dog.transitions)


@pytest.mark.parametrize("cell, ok", [((0, 1), True), ((0, 3), False)], ids=["17 m overflown", "23 m blocks"])
def test_buildings_against_the_uav_altitude(cell, ok):
    g, removed = grounded("towers")
    assert (("bird", cell) not in removed) == ok
    if not ok:
        assert removed[("bird", cell)][0] == "ceiling"
