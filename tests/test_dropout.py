"""A robot lost mid-mission (semcov.mission.dropout): the handover and rejoin rules on hand-made
grids, liveliness just inside and outside its timeout, and the in-process closed loop with a robot
lost at half time, checked against its replayed timeline."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml

from semcov.core.errors import SemcovError
from semcov.mission.dropout import Liveliness, Loss, hand_over, rejoin

# classes: 6 road (both), 8 stairs (ground robots only), 1 water (UAVs only); lut index = class + 1
LUT = np.zeros((3, 11), dtype=bool)
LUT[0, [7, 9]] = True  # robot 0 ground: road, stairs
LUT[1, [7, 9]] = True  # robot 1 ground
LUT[2, [7, 2]] = True  # robot 2 UAV: road, water


def test_hand_over_gives_each_cell_to_the_nearest_survivor_that_may_enter_it():
    classes = np.array([[6, 6, 6, 6, 6],
                        [8, 6, 6, 6, 1]])
    owner = np.array([0, 0, 0, 2, 2,
                      0, 0, 0, 2, 2])
    visited = np.zeros(classes.shape, dtype=bool)
    visited[0, 0] = True
    positions = np.array([[0, 0], [1, 1], [0, 4]])
    h = hand_over(classes, LUT, owner, visited, 0, positions, np.array([True, True, True]))
    want = owner.copy()
    # robot 0's unvisited cells: (0,1) (0,2) (1,0) (1,1) (1,2); robot 1 stands on (1,1)
    want[[1, 2, 5, 6, 7]] = [1, 1, 1, 1, 1]
    assert h.owner.tolist() == want.tolist() and h.uncovered.size == 0
    assert sorted(h.moved.tolist()) == [1, 2, 5, 6, 7] and h.owner[0] == 0  # a visited cell stays


def test_cells_no_survivor_may_enter_are_reported_with_their_classes():
    classes = np.array([[6, 6, 8, 8]])
    owner = np.array([0, 0, 0, 0])
    positions = np.array([[0, 0], [0, 0], [0, 1]])
    alive = np.array([True, False, True])  # robot 1 is lost too: stairs are left to nobody
    h = hand_over(classes, LUT, owner, np.zeros(classes.shape, bool), 0, positions, alive)
    assert h.owner.tolist() == [2, 2, -1, -1]
    assert h.uncovered.tolist() == [[0, 2], [0, 3]] and h.uncovered_classes.tolist() == [8, 8]


def test_a_cell_behind_one_no_survivor_may_cross_is_left_uncovered():
    classes = np.array([[6, 1, 6]])  # water between: the ground survivor cannot get past it
    owner = np.array([0, 0, 0])
    positions = np.array([[0, 0], [0, 0], [0, 0]])
    h = hand_over(classes, LUT, owner, np.zeros(classes.shape, bool), 0, positions, np.array([True, True, False]))
    assert h.owner.tolist() == [1, -1, -1] and h.uncovered.tolist() == [[0, 1], [0, 2]]


def test_rejoin_takes_what_it_reaches_strictly_sooner():
    classes = np.full((1, 6), 6)
    owner = np.array([1, 1, 1, 1, 1, -1])
    positions = np.array([[0, 4], [0, 0], [0, 0]])
    alive = np.array([False, True, False])
    h = rejoin(classes, LUT, owner, np.zeros(classes.shape, bool), 0, positions, alive)
    # robot 0 at col 4, robot 1 at col 0: col 2 is a tie (2 steps each) and stays with robot 1
    assert h.owner.tolist() == [1, 1, 1, 0, 0, 0] and sorted(h.moved.tolist()) == [3, 4, 5]


def test_liveliness_declares_a_silent_robot_after_the_timeout_and_welcomes_it_back():
    live = Liveliness(2, (Loss(0, 10.0, 20.0),), heartbeat_s=1.0, timeout_s=3.0)
    declared = {}
    for tick in range(260):
        t = tick / 10
        lost, back = live.update(t)
        for i in lost:
            declared.setdefault("lost", t)
        for i in back:
            declared.setdefault("back", t)
    # last heartbeat heard at 9 s; lost once more than 3 s passed: at 12.1 s, not at 12.0 s
    assert declared == {"lost": pytest.approx(12.1), "back": pytest.approx(20.0)}
    assert live.silent(0, 19.99) and not live.silent(0, 20.0) and not live.silent(1, 15.0)


@pytest.mark.parametrize("back,declared", [(12.0, False), (12.1, True)])
def test_a_silence_is_a_loss_once_the_timeout_since_the_last_heartbeat_passed(back, declared):
    live = Liveliness(1, (Loss(0, 10.0, back),), heartbeat_s=1.0, timeout_s=3.0)  # last heartbeat heard at 9 s
    assert any(live.update(k / 10)[0] for k in range(200)) == declared


def test_bad_liveliness_input():
    with pytest.raises(SemcovError, match="heartbeat_s < timeout_s"):
        Liveliness(1, (), heartbeat_s=3.0, timeout_s=3.0)
    with pytest.raises(SemcovError, match="team has 1 robots"):
        Liveliness(1, (Loss(1, 0.0),))
    with pytest.raises(SemcovError, match="positions"):
        hand_over(np.zeros((1, 2), int), LUT, np.zeros(2, int), np.zeros((1, 2), bool), 0, np.zeros((2, 2), int), np.ones(3, bool))


@pytest.mark.parametrize("index", [0, 3])  # in 3 the others are done when the lost one falls silent: the team waits for the timeout
def test_closed_loop_with_a_robot_lost_at_half_time_covers_what_the_survivors_reach(index):
    from semcov.bench.dropout import _doc, run_config

    row = run_config(_doc(index, 0))
    assert row["cells_handed_over"] > 0
    assert row["survivor_reachable_uncovered"] == 0 and row["status"] == "complete"
    assert row["ratio"] <= 1.25


def _world(lost):
    # a corridor of road, a stairs pocket only the ground robot may enter, water only the UAV may
    return {"name": "dropout", "seed": 1, "cell_size_m": 2.0,
            "map": {"inline": [[6, 6, 6, 6, 6, 6, 8, 8],
                               [6, 6, 6, 6, 6, 6, 8, 8],
                               [1, 1, 6, 6, 6, 6, 6, 6]]},
            "robots": [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
                       {"name": "hawk", "platform": "uav", "start": [2, 0], "capabilities": "uav"}],
            "truth": {}, "operations": {"dropout": {"lost": lost}}}


def test_run_exits_4_when_cells_only_the_lost_robot_could_take_stay_uncovered(tmp_path):
    world = tmp_path / "w.yaml"
    world.write_text(yaml.safe_dump(_world([{"robot": "spot", "t": 1.0}])))
    proc = subprocess.run([sys.executable, "-m", "semcov.run", str(world), "--no-dynamics", "--no-figures",
                           "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 4, proc.stderr[-2000:]
    assert "no surviving robot can take" in proc.stderr
    import json

    doc = json.loads((tmp_path / "out" / "plan.json").read_text())
    d = doc["mission"]["dropout"]
    assert d["declared"][0]["robot"] == "spot" and d["declared"][0]["kind"] == "lost"
    assert d["uncovered_classes"] == {"8": 4} and all(doc["grid"]["classes"][r][c] == 8 for r, c in d["uncovered_cells"])


def test_a_robot_that_comes_back_rejoins_and_the_mission_completes():
    from semcov.mission.loop import run_world_mission
    from semcov.pipeline import plan_world, world_from_dict

    world = world_from_dict(_world([{"robot": "spot", "t": 1.0, "back": 8.0}]))
    plan = plan_world(world, dynamics=False).plan
    m = run_world_mission(world, plan, use_dynamics=False)
    kinds = [(e["robot"], e["kind"]) for e in m.figures["dropout"]["declared"]]
    assert kinds == [("spot", "lost"), ("spot", "back")]
    assert m.converged and m.figures["end"]["status"] == "complete"
    back = [rp for rp in m.replans if rp.robot == 0 and rp.trigger == "back"]
    assert back and back[0].route[0] == list(m.replans[[rp.trigger for rp in m.replans].index("silent")].route[0])


def test_with_every_robot_lost_the_mission_ends_and_lists_every_cell_left():
    from semcov.mission.loop import run_world_mission
    from semcov.pipeline import plan_world, world_from_dict

    world = world_from_dict(_world([{"robot": "spot", "t": 1.0}, {"robot": "hawk", "t": 2.0}]))
    m = run_world_mission(world, plan_world(world, dynamics=False).plan, use_dynamics=False)
    d = m.figures["dropout"]
    assert not m.converged and m.figures["end"]["status"] == "incomplete"
    assert m.duration_s == pytest.approx(4.1)  # hawk: last heartbeat at 1 s, declared once more than 3 s passed
    visited = {tuple(c) for rp in m.replans for c in rp.route[:1]}  # where each stood when it fell silent
    cells = {(r, c) for r in range(3) for c in range(8)}
    assert {tuple(c) for c in d["uncovered_cells"]} <= cells - visited
    assert sum(d["uncovered_classes"].values()) == len(d["uncovered_cells"]) >= 16
