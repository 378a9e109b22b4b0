"""Safe coverage with an imperfect map (semcov.mission.safety, scouting, the mission's ending):
the belief a cell admits a robot is the Bayes posterior written out by hand here; a robot does not
step onto a cell a contradicting reading leaves unconfirmed; a robot that wades into a flood the
map called road is reported stranded and the run exits 4; ownership is searched from where the
robots stand; perfect sensing is left exactly as it was."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from semcov.pipeline.api import plan
from semcov.core.errors import SemcovError
from semcov.mission.loop import run_world_mission
from semcov.core.team import capability_lut
from semcov.mission.robot import ownership
from semcov.mission.safety import EntryRule, TeamBelief
from semcov.run import main as run_main
from semcov.maps.sources import load_world
from semcov.config.world import parse_world
from semcov.core.taxonomy import DEFAULT_PROFILES

ROOT = Path(__file__).resolve().parents[1]
K = 10
ROAD, WATER, TREE = 6, 0, 8


class _Q:  # a robot for capability_lut: only its capability set matters
    def __init__(self, caps):
        self.capabilities = caps


def _belief(classes, error, threshold=0.99, prior=0.9, confirmations=2, posterior=None):
    lut = capability_lut([_Q(DEFAULT_PROFILES["ground"]), _Q(DEFAULT_PROFILES["uav"])], K)
    return TeamBelief(np.asarray(classes), lut, error, EntryRule(threshold, prior, confirmations), posterior)


def _posterior_by_hand(prior_mapped, mapped, readings, p):
    """Bayes over K classes: prior `prior_mapped` on `mapped`, the rest even; each reading right
    with 1 - p, else uniform over the other K - 1 classes."""
    post = np.full(K, (1 - prior_mapped) / (K - 1))
    post[mapped] = prior_mapped
    for r in readings:
        post *= np.where(np.arange(K) == r, 1 - p, p / (K - 1))
    return post / post.sum()


def test_the_belief_is_the_bayes_posterior_of_the_map_and_the_readings():
    b = _belief([[ROAD, ROAD]], 0.05)
    ground = sorted(DEFAULT_PROFILES["ground"])
    assert b.admission(0, np.array([0]))[0] == pytest.approx(_posterior_by_hand(0.9, ROAD, [], 0.05)[ground].sum())
    b.add(0, 1, np.array([0]), np.array([ROAD]))
    b.add(1, 1, np.array([0]), np.array([ROAD]))  # a second robot from the same cell: its own viewpoint
    assert b.admission(0, np.array([0]))[0] == pytest.approx(_posterior_by_hand(0.9, ROAD, [ROAD, ROAD], 0.05)[ground].sum())
    b.add(0, 1, np.array([0]), np.array([ROAD]))  # the same viewpoint again: no news
    assert b.admission(0, np.array([0]))[0] == pytest.approx(_posterior_by_hand(0.9, ROAD, [ROAD, ROAD], 0.05)[ground].sum())
    # a reading of water disagrees with the belief: the cell's readings restart from it
    b.add(0, 3, np.array([0]), np.array([WATER]))
    assert b.admission(0, np.array([0]))[0] == pytest.approx(_posterior_by_hand(0.9, ROAD, [WATER], 0.05)[ground].sum())
    b.add(0, 4, np.array([1]), np.array([-1]))  # the truth has no class there: nobody may enter
    assert b.admission(1, np.array([1]))[0] == 0.0


def test_entry_threshold_just_inside_and_just_outside():
    one_look = _posterior_by_hand(0.9, ROAD, [ROAD], 0.05)[sorted(DEFAULT_PROFILES["ground"])].sum()
    for threshold, expected in ((one_look - 1e-9, True), (one_look + 1e-9, False)):
        b = _belief([[ROAD]], 0.05, threshold=threshold)
        assert not b.may_enter(0, np.array([0]), np.array([ROAD]))[0]  # nobody has looked yet: 0.9
        b.add(0, 5, np.array([0]), np.array([ROAD]))
        assert b.may_enter(0, np.array([0]), np.array([ROAD]))[0] == expected


def test_a_reading_that_contradicts_the_map_needs_the_confirming_viewpoints():
    # the map says road; one viewpoint reads blocked road (also a ground class): likely enough by
    # the numbers, but a surprise, so it takes `confirmations` agreeing viewpoints
    b = _belief([[ROAD]], 0.05, threshold=0.95, confirmations=2)
    b.add(0, 1, np.array([0]), np.array([7]))
    by_hand = _posterior_by_hand(0.9, ROAD, [7], 0.05)[sorted(DEFAULT_PROFILES["ground"])].sum()
    assert b.admission(0, np.array([0]))[0] == pytest.approx(by_hand) and by_hand > 0.95
    assert not b.may_enter(0, np.array([0]), np.array([ROAD]))[0]
    assert b.may_enter(0, np.array([0]), np.array([7]))[0]  # once the map holds it (corrected), it agrees
    b.add(0, 2, np.array([0]), np.array([7]))
    assert b.may_enter(0, np.array([0]), np.array([ROAD]))[0]


def test_an_unsure_posterior_needs_more_than_one_look():
    post = np.full((1, 2, K), 0.4 / (K - 1), dtype=np.float32)
    post[0, :, ROAD] = 0.6
    post[0, 1] = 0.0
    post[0, 1, ROAD] = 1.0
    b = _belief([[ROAD, ROAD]], 0.3, posterior=post)
    # 0.6 prior, one agreeing reading at 30 % error: 0.6 * 0.7 / (0.6 * 0.7 + 0.4 * 0.3 / 9 * ...) < 0.99
    ok = b.one_look_enough(0, np.array([0, 1]), np.array([ROAD, ROAD]))
    assert ok.tolist() == [False, True]


def _corridor_world(tmp_path: Path, safety: bool, confirmations: int, name: str = "corridor") -> Path:
    """A 1x8 road corridor; the truth floods columns 4-7 that the map calls road."""
    text = f"""name: {name}
map: {{inline: [[6, 6, 6, 6, 6, 6, 6, 6]]}}
robots: [{{name: spot, platform: quadruped, start: [0, 0], capabilities: ground}}]
truth:
  cells: [{{cell: [0, 4], class: 0}}, {{cell: [0, 5], class: 0}}, {{cell: [0, 6], class: 0}}, {{cell: [0, 7], class: 0}}]
sharing: {{sensor_confirmations: {confirmations}}}
safety: {{enabled: {str(safety).lower()}}}
output: {{figures: false}}
"""
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    return path


def test_a_robot_that_wades_into_a_flood_read_as_road_is_stranded_and_the_run_exits_4(tmp_path, capsys):
    # without the entry rule, with three viewpoints needed to correct the map (and no misreadings),
    # the robot walks on: it reads (0, 4) from (0, 3) only once before stepping in, and so on for
    # every flooded cell, each correction coming one cell too late; it ends on (0, 7), the last
    # flooded cell, which its map still calls road (seen from two viewpoints only): 4 violations.
    world = load_world(_corridor_world(tmp_path, safety=False, confirmations=3))
    s = run_world_mission(world, plan(world), use_dynamics=False).summary()
    assert s["violations"] == 4
    assert not s["converged"] and s["end"]["status"] == "incomplete" and s["end"]["stranded"] == ["spot"]
    assert any("stranded" in r for r in s["end"]["reasons"])
    code = run_main([str(tmp_path / "corridor.yaml"), "--out", str(tmp_path / "out"), "--no-dynamics", "--no-figures"])
    assert code == 4
    assert "stranded" in capsys.readouterr().err


def test_the_entry_rule_keeps_the_robot_out_of_the_flood_and_the_mission_completes(tmp_path):
    world = load_world(_corridor_world(tmp_path, safety=True, confirmations=3))
    s = run_world_mission(world, plan(world), use_dynamics=False).summary()
    assert s["violations"] == 0 and s["converged"] and s["end"]["status"] == "complete"
    assert s["coverage_of_all_reachable_truth_pct"] == 100.0  # columns 0-3, the only dry ones
    assert s["safety"]["holds"] >= 1 and s["safety"]["decisions"].get("give up", 0) >= 1


def test_a_cell_flooded_under_the_robot_is_a_violation_and_it_takes_the_way_out(tmp_path):
    text = """name: rising
map: {inline: [[6, 6, 6, 6, 6, 6]]}
robots: [{name: spot, platform: quadruped, start: [0, 0], capabilities: ground}]
truth:
  events: [{t: 1.5, region: [0, 1, 0, 2], class: 0, label: flood rises}]
output: {figures: false}
"""
    (tmp_path / "rising.yaml").write_text(text)
    world = load_world(tmp_path / "rising.yaml")
    s = run_world_mission(world, plan(world), use_dynamics=False).summary()
    # at 1.5 s the robot stands on (0, 2) (moves at 0 s and 1 s): the water rises under it
    assert s["violations"] == 1
    assert s["converged"] and s["end"]["status"] == "complete"  # it walks out east and covers (0, 3)-(0, 5)


def test_ownership_is_searched_from_where_the_robots_stand():
    # robot 0 started at (0, 0) and now stands at (0, 3); (0, 1) has turned to water behind it
    local = np.full((1, 6), ROAD, dtype=np.int16)
    local[0, 1] = WATER
    lut = capability_lut([_Q(DEFAULT_PROFILES["ground"])], K)
    owner0 = np.zeros(6, dtype=np.int64)
    from_start = ownership(local, owner0, lut, np.array([[0, 0]]))
    from_here = ownership(local, owner0, lut, np.array([[0, 3]]))
    assert from_start[2:].tolist() == [-1, -1, -1, -1]  # cut off from its start cell
    assert from_here[2:].tolist() == [0, 0, 0, 0]


def test_perfect_sensing_is_unchanged_by_the_entry_rule():
    world = load_world(ROOT / "worlds" / "default_truth.yaml")
    p = plan(world)
    on = run_world_mission(world, p, use_dynamics=False)
    off = run_world_mission(world, p, use_dynamics=False, safety=None)
    assert on.figures["safety"]["holds"] == 0 and on.figures["scouting"]["served_waiting"] == 0
    assert on.duration_s == off.duration_s and on.figures["violations"] == off.figures["violations"] == 0
    assert [rp.route for rp in on.replans] == [rp.route for rp in off.replans]


def test_with_misreadings_the_entry_rule_removes_the_violations():
    world = load_world(ROOT / "worlds" / "default_truth.yaml")
    p = plan(world)
    kw = dict(use_dynamics=False, sensor_error=0.05, sensor_confirmations=2)
    on = run_world_mission(world, p, **kw).summary()
    off = run_world_mission(world, p, safety=None, **kw).summary()
    assert off["violations"] >= 5 and on["violations"] == 0
    assert on["coverage_of_all_reachable_truth_pct"] >= 99.0
    assert on["end"]["status"] != "out of time"
    # whatever is left uncovered is accounted for by a reason
    e = on["end"]
    assert e["uncovered_reachable_cells"] == (e["unconfirmed_cells"] + e["behind_unconfirmed_cells"] + e["off_map_cells"]
                                              + e["cut_off_cells"] + e["other_uncovered_cells"])
    assert (e["uncovered_reachable_cells"] == 0) == on["converged"]


@pytest.mark.parametrize("field, value", [("entry_threshold", 1.0), ("entry_threshold", 0.0), ("map_prior", 1.5),
                                          ("scout_horizon", 0), ("bogus", 1)])
def test_bad_safety_settings_are_refused(field, value):
    doc = {"map": {"inline": [[6, 6]]}, "robots": [{"name": "a", "start": [0, 0], "capabilities": "ground"}],
           "safety": {field: value}}
    with pytest.raises(SemcovError, match=f"safety.{field}"):
        parse_world(doc)


def test_scouting_reads_unsure_cells_ahead_of_the_ground_robot(tmp_path):
    text = """name: scouted
map: {inline: [[6, 6, 6, 6, 6, 6, 6, 6], [6, 6, 6, 6, 6, 6, 6, 6]]}
robots:
  - {name: spot, platform: quadruped, start: [1, 0], capabilities: ground}
  - {name: hawk, platform: uav, start: [0, 0], capabilities: uav}
truth: {}
sharing: {sensor_error: 0.3, sensor_confirmations: 2}
safety: {planning_threshold: 0}  # plan every cell the map admits: the scouts are to read the unsure ones
output: {figures: false}
"""
    (tmp_path / "scouted.yaml").write_text(text)
    world = load_world(tmp_path / "scouted.yaml")
    post = np.full((2, 8, K), 0.4 / (K - 1), dtype=np.float32)
    post[..., ROAD] = 0.6  # the segmenter was unsure everywhere
    world = replace(world, grid=replace(world.grid, posterior=post))
    p = plan(world)
    on = run_world_mission(world, p, use_dynamics=False).summary()
    off = run_world_mission(world, p, use_dynamics=False, scout=False).summary()
    assert on["scouting"]["served_ahead"] >= 1 and on["scouting"]["lead_s_min"] > 0
    assert off["scouting"] is None
    assert on["violations"] == off["violations"] == 0


def test_a_robot_with_no_second_viewpoint_enters_what_is_probable_enough(tmp_path):
    # a UAV in a 1x5 corridor the map calls buildings (class 1) and the truth road (6), both of
    # which a UAV may enter; with two confirmations needed and no second viewpoint to be had in a
    # corridor, each reading of road contradicts the map unconfirmed; its probability (perfect
    # sensing) is 1, so the robot enters on it rather than giving the corridor up
    text = """name: corridor-uav
map: {inline: [[6, 1, 1, 1, 1]]}
robots: [{name: hawk, platform: uav, start: [0, 0], capabilities: uav}]
truth:
  cells: [{cell: [0, 1], class: 6}, {cell: [0, 2], class: 6}, {cell: [0, 3], class: 6}, {cell: [0, 4], class: 6}]
sharing: {sensor_confirmations: 2}
output: {figures: false}
"""
    (tmp_path / "c.yaml").write_text(text)
    world = load_world(tmp_path / "c.yaml")
    s = run_world_mission(world, plan(world), use_dynamics=False).summary()
    assert s["violations"] == 0 and s["coverage_of_all_reachable_truth_pct"] == 100.0 and s["converged"]
    assert s["safety"]["decisions"].get("accept", 0) >= 1
