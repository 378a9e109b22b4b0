"""Replanned paths are judged on the geometry of corrected cells (dynamics.scene3d.patch_scene)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from semcov.pipeline.grounding import grounding_session
from semcov.config.motion import geometry_spec, motion_limits
from dynamics.scene3d import build_scene, patch_scene
from semcov.core.grid import SemanticGrid
from semcov.mission.replan import dynamics_path_check
from semcov.maps.sources import world_from_dict

WATER, CLEAR, BLOCKED = 0, 6, 7


def _world(row, geometry=None):
    """A 3 x 5 block of clear road with `row` as its middle row; a quadruped starts at its west end."""
    doc = {
        "name": "corrections", "seed": 3, "cell_size_m": 2.0,
        "map": {"inline": [[CLEAR] * 5, list(row), [CLEAR] * 5]},
        "robots": [{"name": "dog", "platform": "quadruped", "start": [1, 0], "capabilities": "ground"}],
    }
    if geometry is not None:
        doc["geometry"] = geometry
    return world_from_dict(doc)


def _check(world):
    check, _ = dynamics_path_check(grounding_session(world))
    return check


ROUTE = np.array([[1, 0], [1, 1], [1, 2], [1, 3]])


def _fields_differ(a, b):
    n = a.per_cell
    d = (a.ground != b.ground) | (a.top != b.top) | (a.labels != b.labels) | (a.base != b.base)
    return {(int(r) // n, int(c) // n) for r, c in np.argwhere(d)}


@settings(max_examples=15, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 4), st.integers(0, 5), st.integers(0, 9)), min_size=1, max_size=4, unique_by=lambda t: t[:2]))
def test_patch_scene_changes_only_the_corrected_cells_and_is_deterministic(changes):
    rng = np.random.default_rng(0)
    grid = SemanticGrid(rng.integers(0, 10, (5, 6)).astype(np.int16), 1.0)
    geo = geometry_spec({"elevation_m": rng.uniform(0, 2, (5, 6)).tolist()})
    scene = build_scene(grid, geo, seed=4)
    classes = grid.classes.copy()
    for r, c, k in changes:
        classes[r, c] = k
    cells = [(r, c) for r, c, _ in changes]
    patched = patch_scene(scene, classes, cells, geo, seed=4)
    again = patch_scene(scene, classes, cells[::-1], geo, seed=4)
    assert _fields_differ(patched, again) == set()  # same correction, same geometry, in any order
    assert _fields_differ(patched, scene) <= set(cells)
    n = scene.per_cell
    for r, c, k in changes:
        win = scene.cell_window(r, c)
        assert (patched.labels[win] == k).all()
        assert np.array_equal(patched.base[win], scene.base[win])  # slopes stay
        if k == WATER:
            assert np.allclose(patched.ground[win], scene.base[win] - geo.water_depth_m)
        if k == CLEAR:
            assert np.allclose(patched.ground[win], scene.base[win])
    assert patched.per_cell == n and patched.res_m == scene.res_m


def test_patched_cells_match_a_scene_built_with_the_new_class():
    # classes whose geometry has no randomness: the patch equals a scene built from scratch
    world = _world([CLEAR, CLEAR, WATER, CLEAR, CLEAR], {"boxes": [{"center_m": [5.0, 3.0], "size_m": [1.0, 1.0], "height_m": 0.5}]})
    geo = world.geometry
    scene = build_scene(world.grid, geo, seed=world.seed)
    classes = world.grid.classes.copy()
    classes[1, 2], classes[0, 4] = CLEAR, WATER
    patched = patch_scene(scene, classes, [(1, 2), (0, 4)], geo, seed=world.seed)
    fresh = build_scene(SemanticGrid(classes, 2.0), geo, seed=world.seed)
    for cell in [(1, 2), (0, 4)]:
        win = scene.cell_window(*cell)
        assert np.array_equal(patched.ground[win], fresh.ground[win])
        assert np.array_equal(patched.top[win], fresh.top[win])
    assert patched.ground[scene.cell_window(1, 2)].max() == np.float32(0.5)  # the box over (1, 2) stays


def test_debris_correction_refuses_the_step_onto_it():
    step = motion_limits("quadruped", {}).max_step_height_m
    tall = 2.0 * step  # every piece of debris twice what the quadruped steps over
    world = _world([CLEAR] * 5, {"debris": {"pieces_per_cell": 30, "size_m": [0.6, 1.2],
                                            "height_m": {"mean": tall, "std": 0.0, "min": tall, "max": tall}}})
    dog = world.team[0]
    check = _check(world)
    assert len(check(0, dog, ROUTE, world.grid.classes)) == 0  # clear road: every step is fine
    corrected = world.grid.classes.copy()
    corrected[1, 2] = BLOCKED  # the robot saw debris: its map now says blocked road
    assert bool(world.grid.admitted(dog.capabilities)[1, 2]) and BLOCKED in dog.capabilities  # capability alone accepts it
    bad = {tuple(b) for b in check(0, dog, ROUTE, corrected).tolist()}
    assert (1, 2) in bad
    assert not bad & {(1, 0), (1, 1)}
    # the same correction is judged the same way again (memoised scene) and the perceived map still passes
    assert (1, 2) in {tuple(b) for b in check(0, dog, ROUTE, corrected).tolist()}
    assert len(check(0, dog, ROUTE, world.grid.classes)) == 0


def test_receding_flood_makes_the_cell_traversable():
    world = _world([CLEAR, CLEAR, WATER, CLEAR, CLEAR])
    dog = world.team[0]
    check = _check(world)
    # on the perceived scene the road drops into 1 m of water: that step is refused
    assert (1, 2) in {tuple(b) for b in check(0, dog, ROUTE, world.grid.classes).tolist()}
    receded = world.grid.classes.copy()
    receded[1, 2] = CLEAR
    assert len(check(0, dog, ROUTE, receded)) == 0


def test_closed_loop_never_drives_onto_debris_a_receding_flood_left():
    from semcov.pipeline.api import plan
    from semcov.mission.loop import run_world_mission

    step = motion_limits("quadruped", {}).max_step_height_m
    tall = 2.0 * step
    # the map shows water at (1, 2); in truth the flood has gone and left a road blocked by debris
    world = _world([CLEAR, CLEAR, WATER, CLEAR, CLEAR], {"debris": {
        "pieces_per_cell": 30, "size_m": [0.6, 1.2], "height_m": {"mean": tall, "std": 0.0, "min": tall, "max": tall}}})
    world = world_from_dict(dict(world.spec, truth={"cells": [{"cell": [1, 2], "class": BLOCKED}]}))
    f = run_world_mission(world, plan(world)).figures
    assert f["corrections"] >= 1 and f["violations"] == 0 and f["replans"] >= 1
    assert f["dynamics_rejections"] >= 1
    # the dog gains the cell by capability, but the patched geometry keeps it off: 14 of 15 covered
    assert f["robots"][0]["cells_covered"] == 14


def test_closed_loop_never_drives_onto_debris_on_a_road_the_map_shows_clear():
    from semcov.pipeline.api import plan
    from semcov.mission.loop import run_world_mission

    tall = 2.0 * motion_limits("quadruped", {}).max_step_height_m
    # clear road -> blocked road keeps the cell admitted by class; only its new geometry refuses it
    world = _world([CLEAR] * 5, {"debris": {
        "pieces_per_cell": 30, "size_m": [0.6, 1.2], "height_m": {"mean": tall, "std": 0.0, "min": tall, "max": tall}}})
    world = world_from_dict(dict(world.spec, truth={"cells": [{"cell": [1, 2], "class": BLOCKED}]}))
    f = run_world_mission(world, plan(world)).figures
    assert f["corrections"] >= 1 and f["violations"] == 0
    assert f["replans_dynamics"] >= 1 and f["dynamics_rejections"] >= 1
    assert f["robots"][0]["cells_covered"] == 14


@pytest.mark.parametrize("changes, cell_size", [
    ([(0, 0, WATER), (2, 3, BLOCKED), (2, 4, 1), (3, 3, CLEAR)], 1.0),  # a corner, and a cluster beside the box
    ([(4, 4, 1), (3, 1, 8), (0, 4, 1), (1, 1, CLEAR)], 2.0),  # intact buildings at the UAV's start and in a corner
])
def test_grounders_of_a_corrected_map_judge_every_cell_and_step_as_fresh_ones_would(changes, cell_size):
    """Grounders on a patched scene take the session's verdicts away from the corrections: every
    cell, every step both ways and the UAV's required altitudes must equal those of grounders
    built afresh on the same patched scene, which extract and key every verdict's own samples
    (the cache they share is keyed by those samples; a box, slopes and every class)."""
    from dynamics.grounders import grounders_for

    rng = np.random.default_rng(int(cell_size))
    classes0 = rng.integers(5, 10, (5, 5)).astype(np.int16)  # no buildings, but for one of each damage class
    classes0[1, 1], classes0[3, 3], classes0[1, 3] = 2, 3, 4
    classes0[0, 0] = classes0[4, 4] = CLEAR
    world = world_from_dict({
        "name": "inherit", "seed": 5, "cell_size_m": cell_size, "map": {"inline": classes0.tolist()},
        "geometry": {"elevation_m": rng.uniform(0, 0.3, (5, 5)).round(2).tolist(),  # gentle slopes
                     "building_no_damage": {"mean": 12.0, "std": 0.0, "min": 12.0, "max": 12.0},
                     "boxes": [{"center_m": [2.5 * cell_size, 2.5 * cell_size], "size_m": [0.8, 0.6], "height_m": 0.4}]},
        "robots": [{"name": "dog", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
                   # a ceiling of 12.6 m: hovering within 2.3 m of an intact (12 m) building is refused
                   {"name": "uav", "platform": "uav", "start": [4, 4], "capabilities": "uav",
                    "motion": {"flight_altitude_m": 8.0, "max_altitude_m": 12.6}}],
    })
    session = grounding_session(world)
    for g in session.grounders:  # the session has judged everything once on the perceived scene
        for r, c in np.ndindex(5, 5):
            g.cell((r, c))
    classes = world.grid.classes.copy()
    for r, c, k in changes:
        classes[r, c] = k
    patched = session.grounders_on(classes)
    assert all(g._parent is not None for g in patched)  # they do inherit
    fresh = grounders_for(world.team, patched[0].scene, session.cache, world.seed)
    np.testing.assert_array_equal(patched[1].zscene.top, fresh[1].zscene.top)
    pairs = [((r, c), (r + dr, c + dc)) for r, c in np.ndindex(5, 5) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0))
             if 0 <= r + dr < 5 and 0 <= c + dc < 5]
    for g, f in zip(patched, fresh):
        for rc in np.ndindex(5, 5):
            assert (g.cell(rc).status, g.cell(rc).reason) == (f.cell(rc).status, f.cell(rc).reason), (g.platform, rc)
        for a, b in pairs:
            ga, fa = g.edge(a, b), f.edge(a, b)
            assert (ga.status, ga.reason, ga.value) == (fa.status, fa.reason, fa.value), (g.platform, a, b)
