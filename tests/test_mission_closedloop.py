"""Closed loop on the default truth world: conflicts corrected by deltas and local replans."""

import json
import subprocess
import sys

import numpy as np
import pytest

from semcov.pipeline.api import plan
from semcov.core.errors import SemcovError
from semcov.mission.loop import run_world_mission
from semcov.mission.replan import splice_route
from semcov.sharing.faults import FaultPlan, LinkFaults
from semcov.maps.sources import load_world, world_from_dict

WORLD = "worlds/default_truth.yaml"


@pytest.fixture(scope="module")
def world():
    return load_world(WORLD)


def test_default_truth_world_closed_loop(world):
    r = run_world_mission(world, plan(world))
    s = r.summary()
    assert s["conflicts"] > 0 and s["conflicts_corrected"] and s["violations"] == 0
    assert s["converged"] and s["maps_equal_server"]
    assert s["replans"] > 0 and s["corrections"] == s["server_accepted"]
    assert s["coverage_achieved_pct"] + 1e-9 >= s["coverage_floor_pct"]
    b = s["bytes_per_policy"]
    assert b["delta_uplink_on_wire"] == b["event_triggered_delta_model"] < b["event_triggered_full_map"] < b["periodic_full_map"]


def test_faults_do_not_lose_corrections(world):
    p = plan(world)
    faults = FaultPlan(LinkFaults(loss=0.4, delay_s=1.0, jitter_s=1.0, reorder=0.2, duplicate=0.1), until_s=150, seed=3)
    s = run_world_mission(world, p, faults=faults, use_dynamics=False).summary()  # protocol only
    assert s["converged"] and s["maps_equal_server"] and s["violations"] == 0
    assert s["server_accepted"] == s["corrections"] == s["accepted_log_len"]
    assert s["messages_lost"] > 0 and s["server_duplicates"] > 0


def test_splice_reroutes_around_a_blocked_cell():
    allowed = np.ones((5, 5), bool)
    route = np.array([[0, 1], [0, 2], [0, 3], [0, 4]])
    allowed[0, 2] = False
    new = splice_route(allowed, (0, 0), route)
    assert not any((c == [0, 2]).all() for c in new) and (new[-1] == [0, 4]).all()
    steps = np.abs(np.diff(np.vstack([[0, 0], new]), axis=0)).sum(axis=1)
    assert (steps == 1).all()


@pytest.mark.parametrize("route, expected", [
    ([[0, 1], [0, 0], [1, 0]], [[1, 0]]),  # the walk came back to the robot's cell through the blocked one
    ([[1, 0], [1, 1], [1, 0], [2, 0]], [[1, 0], [2, 0]]),  # ... or to the cell before the blocked one
    ([[0, 1]], []),  # nothing left but the blocked cell
])
def test_splice_route_never_waits_in_place(route, expected):
    allowed = np.ones((3, 3), bool)
    allowed[0, 1] = allowed[1, 1] = False
    new = splice_route(allowed, (0, 0), np.array(route))
    assert new.tolist() == expected


def test_local_replan_200x200_is_local():
    """On a 200 x 200 map a blocked cell in the middle of a long route is repaired locally: the
    rest of the route is kept as it was, only a short detour through admitted cells replaces each
    pass of the blocked cell, and the repair is deterministic. (Its speed is measured by
    `python -m semcov.bench closedloop`, not asserted here.)"""
    from semcov.bench.core import random_team
    from semcov.planning.registry import plan_capability_aware
    from semcov.maps.scenes import generate_grid

    grid, _ = generate_grid(200, 200, seed=1, pixels_per_cell=2)
    team = random_team(grid, 8, 1)
    p = plan_capability_aware(grid, team)
    allowed = grid.admitted(team[0].capabilities)
    start = tuple(int(v) for v in p.paths[0][0])
    route = p.paths[0][1:]
    assert len(route) > 100, "a long route, so that locality means something"
    k = len(route) // 2
    bad = tuple(int(v) for v in route[k])
    blocked = allowed.copy()
    blocked[bad] = False
    new = splice_route(blocked, start, route)
    assert new is not None
    assert np.array_equal(new, splice_route(blocked, start, route))
    cells = [tuple(int(v) for v in c) for c in new]
    assert bad not in cells and all(blocked[c] for c in cells)
    steps = np.abs(np.diff(np.vstack([start, new]), axis=0)).sum(axis=1)
    assert (steps == 1).all(), "still a 4-connected walk"
    # the walk may pass the blocked cell more than once: the route between those passes is kept
    # verbatim and in order, and each pass is replaced by a short detour (the seeded instance
    # passes it twice and needs 19 and 19 cells)
    visits = [i for i, c in enumerate(map(tuple, route.tolist())) if c == bad]
    bounds = [-1, *visits, len(route)]
    kept = [route[a + 1:b] for a, b in zip(bounds[:-1], bounds[1:])]
    pos, detours = len(kept[0]), []
    assert np.array_equal(new[:pos], kept[0])
    for piece in kept[1:]:
        d = next((d for d in range(61) if np.array_equal(new[pos + d: pos + d + len(piece)], piece)), None)
        assert d is not None, f"the route after a pass of the blocked cell is not resumed within 60 cells of {pos}"
        detours.append(d)
        pos += d + len(piece)
    assert pos == len(new) and len(detours) == len(visits) and all(0 < d <= 60 for d in detours)


def test_truth_cell_off_grid_is_a_precise_error():
    doc = {"map": {"inline": [[6, 6], [6, 6]]}, "robots": [{"name": "a", "start": [0, 0], "capabilities": "ground"}],
           "truth": {"cells": [{"cell": [5, 0], "class": 4}]}}
    with pytest.raises(SemcovError, match=r"truth.cells\[0\].cell: cell \[5, 0\] is outside the 2x2 grid"):
        world_from_dict(doc)


def test_run_cli_reports_closed_loop(tmp_path):
    out = tmp_path / "o"
    # --no-dynamics: the OMPL/Drake grounding of the initial plan is tested by the dynamics suite
    res = subprocess.run([sys.executable, "-m", "semcov.run", WORLD, "--out", str(out), "--no-dynamics"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "closed loop:" in res.stdout and (out / "timeline.png").exists()
    m = json.loads((out / "plan.json").read_text())["mission"]
    assert m["conflicts_pct_of_assigned"] > 0 and "bytes_per_policy" in m and m["replans"] > 0
    # the wire log holds every message; each uplink DELTA is 4 header bytes + 3 per cell, as documented
    from semcov.sharing import wire

    rows = [line.split(",") for line in (out / "wire_log.csv").read_text().splitlines()[1:]]
    ups = [r for r in rows if r[2] == "server" and r[3] == "DELTA"]
    assert len(ups) >= m["corrections"]
    for r in ups:
        data = bytes.fromhex(r[6])
        msg = wire.decode(data, (20, 20))
        assert len(data) == int(r[4]) == 4 + 3 * msg.cells.size and data[0] == 0x11


def test_dynamics_refusals_are_never_driven(world):
    """A path check that refuses cells: robots never enter them, and refused cells are handed on."""
    p = plan(world)
    refused = {tuple(map(int, p.paths[0][len(p.paths[0]) // 2])), tuple(map(int, p.paths[0][len(p.paths[0]) // 3]))}

    def check(index, robot, cells, classes):
        if index != 0:
            return np.zeros((0, 2), dtype=np.int64)
        return np.array([c for c in map(tuple, cells.tolist()) if c in refused], dtype=np.int64).reshape(-1, 2)

    def cell_ok():
        ok = np.ones((len(world.team), *world.grid.shape), dtype=bool)
        for rc in refused:
            ok[0][rc] = False
        return ok

    check.cell_ok = cell_ok
    import semcov.mission.robot as robot_mod

    visits = []
    orig = robot_mod.MissionRobot.step

    def spy(self, truth_classes, t=0.0):
        moved = orig(self, truth_classes, t)
        if moved and self.index == 0:
            visits.append(self.pos)
        return moved

    robot_mod.MissionRobot.step = spy
    try:
        s = run_world_mission(world, p, path_check=(check, "test refusals")).summary()
    finally:
        robot_mod.MissionRobot.step = orig
    assert s["dynamics_checked"] and s["converged"]
    assert not refused & set(visits)
