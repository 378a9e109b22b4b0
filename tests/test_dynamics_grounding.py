"""Grounding feedback: refused cells go to another capable robot, a search out of budget is undecided
and never counted as reachable, verdicts are cached, and bad motion limits are reported by field."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from dynamics.cache import GroundingCache
from dynamics.grounders import grounders_for
from dynamics.scene3d import build_scene
from semcov.core.errors import SemcovError
from semcov.pipeline import plan_world
from semcov.maps.sources import world_from_dict

ROOT = Path(__file__).resolve().parents[1]

# a 2 x 4 block of clear road; the east half of the north row is a 0.25 m slab the quadruped
# cannot step onto; the UAV starts next to the quadruped, so by distance it would get the south row
PLATFORM = {
    "name": "slab", "seed": 1, "cell_size_m": 2.0,
    "map": {"inline": [[6, 6, 6, 6], [6, 6, 6, 6]]},
    "robots": [
        {"name": "dog", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
        {"name": "hawk", "platform": "uav", "start": [1, 0], "capabilities": "uav"},
    ],
    "geometry": {"boxes": [{"center_m": [6.0, 3.0], "size_m": [4.0, 2.0], "height_m": 0.25}]},
}


def _ground(doc, cache=None):
    w = world_from_dict(doc)
    return w, plan_world(w, cache=cache if cache is not None else GroundingCache()).grounding


def test_refused_cells_go_to_another_capable_robot():
    w, g = _ground(PLATFORM)
    removed = {tuple(c["cell"]): c for c in g.removed_cells()}
    assert set(removed) == {(0, 2), (0, 3)}
    for c in removed.values():
        assert c["robot"] == "dog" and c["reason"] == "step_height" and c["now_covered_by"] == "hawk"
    owner = g.plan.assignment()
    assert owner[0, 2] == owner[0, 3] == 1
    assert not g.admitted[0, 0, 2] and g.admitted[1, 0, 2]
    assert g.stats["refused_steps_left"] == 0 and g.stats["undecided_steps_left"] == 0
    # without grounding the quadruped would have been given a slab cell
    from semcov.planning.registry import plan_capability_aware

    assert (plan_capability_aware(w.grid, w.team).assignment()[0, 2:] == 0).any()
    # every step of the final paths is a checked, feasible transition
    for rg, path in zip(g.robots, g.plan.paths):
        assert len(rg.transitions) == len(path) - 1
        assert all(v.ok for _, _, v in rg.transitions)


# two 6 m cells with a 25 m mast midway between their centres: each waypoint is 3 m from it (beyond
# the UAV's 2.3 m reach, so 20 m will do), the straight flight passes it within reach, and the way
# round it lies inside the two cells: a search finds it, given the budget
MAST = {
    "name": "mast", "seed": 2, "cell_size_m": 6.0, "map": {"inline": [[6, 6]]},
    "robots": [{"name": "hawk", "platform": "uav", "start": [0, 0], "capabilities": "uav"}],
    "geometry": {"boxes": [{"center_m": [6.0, 3.0], "size_m": [0.2, 0.2], "height_m": 25.0}]},
}


def test_a_search_out_of_budget_is_undecided_and_never_covered():
    doc = json.loads(json.dumps(MAST))
    doc["robots"][0]["motion"] = {"planner": {"time_budget_s": 1e-4}}
    w, g = _ground(doc)
    # the step runs out of budget: undecided, not refused; the cell behind it is not admitted, so
    # the UAV keeps its start cell and the other is not counted as covered
    assert [(c["cell"], c["status"], c["reason"]) for c in g.removed_cells()] == [([0, 1], "undecided", "undecided")]
    assert g.admitted[0].tolist() == [[True, False]] and g.robots[0].transitions == []
    from semcov.pipeline.api import evaluate

    assert evaluate(w, g.plan).coverage_pct == 50.0
    # the optimistic opt-in keeps the cell (the step still reported as undecided)
    doc["grounding"] = {"undecided": "admit"}
    w, g = _ground(doc)
    assert g.removed_cells() == [] and g.admitted[0].all()
    assert [(v.status, v.reason) for _, _, v in g.robots[0].transitions] == [("undecided", "planner_timeout")]
    assert evaluate(w, g.plan).coverage_pct == 100.0
    # with its budget the search finds the way round the mast, and it is flown in Drake
    w, g = _ground(MAST)
    [(_, _, v)] = g.robots[0].transitions
    assert v.status == "accept" and v.planner in ("RRT", "KPIECE1", "EST") and v.check["max_error_m"] < 0.35


def test_cached_recheck_judges_nothing_again():
    cache = GroundingCache()
    _, cold = _ground(PLATFORM, cache)
    misses = cache.misses
    _, warm = _ground(PLATFORM, cache)
    assert cache.misses == misses and cache.hits > 0
    assert cold.stats["cache_misses"] > 0
    assert [c["cell"] for c in warm.removed_cells()] == [c["cell"] for c in cold.removed_cells()]
    for a, b in zip(cold.plan.paths, warm.plan.paths):
        assert np.array_equal(a, b)


@pytest.mark.parametrize(
    "robot, field",
    [
        (0, {"max_step_height_m": -0.1}),
        (0, {"body_width_m": "wide"}),
        (0, {"max_stepheight_m": 0.2}),
        (1, {"max_thrust_per_rotor_n": 1.0}),
        (1, {"planner": {"planner": "SST"}}),
    ],
)
def test_bad_motion_limits_name_the_field(robot, field):
    doc = json.loads(json.dumps(PLATFORM))
    doc["robots"][robot]["motion"] = field
    with pytest.raises(SemcovError) as err:
        world_from_dict(doc)
    name = next(iter(field))
    assert f"robots[{robot}].motion" in str(err.value) and name in str(err.value)


def test_bad_geometry_names_the_field():
    doc = json.loads(json.dumps(PLATFORM))
    doc["geometry"] = {"debris": {"height_m": {"mean": -1}}}
    with pytest.raises(SemcovError, match=r"geometry\.debris\.height_m\.mean"):
        world_from_dict(doc)
    doc["geometry"] = {"elevation_m": [[0, 1]]}
    with pytest.raises(SemcovError, match=r"geometry\.elevation_m: expected 2 rows of 4"):
        world_from_dict(doc)  # refused when the world loads, before any scene is built


def test_cli_records_verdicts_and_no_dynamics_skips(tmp_path):
    world = tmp_path / "slab.yaml"
    world.write_text(yaml.safe_dump(PLATFORM))
    run = lambda *a: subprocess.run([sys.executable, "-m", "semcov.run", str(world), "--no-figures", *a],  # noqa: E731
                                    cwd=ROOT, capture_output=True, text=True, timeout=300)
    res = run("--out", str(tmp_path / "on"))
    assert res.returncode == 0, res.stderr
    assert "dynamics: grounded" in res.stdout
    doc = json.loads((tmp_path / "on" / "plan.json").read_text())
    dyn = doc["dynamics"]
    assert {tuple(c["cell"]) for c in dyn["removed_cells"]} == {(0, 2), (0, 3)}
    assert {c["reason"] for c in dyn["removed_cells"]} == {"step_height"}
    dog = dyn["robots"][0]
    assert dog["cells_refused"] == {"step_height": 2}
    assert dog["cell_verdicts"][0] == ["ok", "ok", "step_height", "step_height"]
    assert dog["cell_verdicts"][1] == ["ok"] * 4
    assert all(t["status"] == "accept" for t in dog["transitions"]) and dog["transitions"][0]["planner"] in ("direct", "RRT", "KPIECE1", "EST")
    assert doc["assignment"][0][2] == 1
    # an accepted UAV segment from plan.json, re-executed in Drake from its recorded trajectory
    from semcov.config.motion import UAVMotion
    from dynamics.uav import UAVModel

    step = next(t for t in dyn["robots"][1]["transitions"] if t["status"] == "accept" and "trajectory" in t)
    tr = step["trajectory"]
    t, xyz = np.array(tr["t"]), np.array(tr["xyz"])
    assert t[0] == 0 and np.all(np.diff(t) > 0) and xyz.shape == (len(t), 3)
    vel = np.gradient(xyz, t, axis=0)
    flown = UAVModel(UAVMotion()).track(t, xyz, vel, np.gradient(vel, t, axis=0))
    assert flown.max_error_m < 0.5, flown
    res = subprocess.run([sys.executable, "-m", "semcov.run", str(world), "--out", str(tmp_path / "fig")],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "fig" / "dynamics.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "fig" / "scene.glb").read_bytes()[:4] == b"glTF"
    res = run("--out", str(tmp_path / "off"), "--no-dynamics")
    assert res.returncode == 0, res.stderr
    doc = json.loads((tmp_path / "off" / "plan.json").read_text())
    assert "dynamics" not in doc and doc["assignment"][0][2] == 0


def test_other_platforms_are_not_grounded_and_say_so():
    doc = json.loads(json.dumps(PLATFORM))
    doc["robots"][1]["platform"] = "other"
    w = world_from_dict(doc)
    scene = build_scene(w.grid, w.geometry, seed=1)
    gs = grounders_for(w.team, scene, GroundingCache())
    assert gs[1] is None and gs[0] is not None
    _, g = _ground(doc)
    assert not g.robots[1].grounded and "hawk" in g.summary() and "not grounded" in g.summary()


@pytest.mark.parametrize("platform", [None, "other"])
def test_motion_limits_without_a_motion_model_are_an_error_naming_the_platform(platform):
    doc = json.loads(json.dumps(PLATFORM))
    robot = doc["robots"][0]
    robot.pop("platform")
    if platform:
        robot["platform"] = platform
    robot["motion"] = {"max_step_height_m": -0.1}
    with pytest.raises(SemcovError, match=r"robots\[0\]\.platform: motion limits are given"):
        world_from_dict(doc)


@pytest.mark.parametrize("resolution", [0.1, 0.05])
def test_a_wall_thinner_than_a_sample_on_a_cell_boundary_is_a_wall(resolution):
    # a 5 cm wide, 1 m tall wall across the whole row, centred on the boundary x = 2 m between
    # cells (0, 0) and (0, 1): no robot steps over it, at either spacing
    doc = {"name": "thin", "seed": 0, "cell_size_m": 2.0, "map": {"inline": [[6, 6]]},
           "robots": [{"name": "dog", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}],
           "geometry": {"resolution_m": resolution, "boxes": [{"center_m": [2.0, 1.0], "size_m": [0.05, 2.0], "height_m": 1.0}]}}
    w = world_from_dict(doc)
    scene = build_scene(w.grid, w.geometry, seed=0)
    assert scene.ground.max() == pytest.approx(1.0)
    dog = grounders_for(w.team, scene, GroundingCache())[0]
    edge = dog.edge((0, 0), (0, 1))
    assert edge.status == "refuse" and edge.reason == "step_height" and edge.value == pytest.approx(1.0, abs=0.01)
    assert edge.place is not None and abs(edge.place[0] - 2.0) < 0.05
    assert dog.cell((0, 0)).ok and dog.cell((0, 1)).ok
