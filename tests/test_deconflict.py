"""Time-deconfliction (semcov.mission.deconflict, semcov.run.deconfliction), checked by a scan of
the timelines written here without the module: per step a robot occupies the cell it stands on
and the one it stands on a step later; ground robots stay on their last cell for good."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.mission.deconflict import Separation, Track, count_conflicts, deconflict


def scan(timelines, air, uav_sep=1):
    """Independent checker: (pair, step) conflicts among per-step cell lists."""
    bad = 0
    horizon = max(len(t) for t in timelines)
    for a, b in itertools.combinations(range(len(timelines)), 2):
        if air[a] != air[b]:
            continue
        for k in range(horizon):
            if air[a] and (k >= len(timelines[a]) - 1 or k >= len(timelines[b]) - 1):
                continue
            occ = [{t[min(k, len(t) - 1)], t[min(k + 1, len(t) - 1)]} for t in (timelines[a], timelines[b])]
            sep = uav_sep if air[a] else 0
            bad += any(max(abs(p[0] - q[0]), abs(p[1] - q[1])) <= sep for p in occ[0] for q in occ[1])
    return bad


def runs(cells):
    """The cell sequence with repeats collapsed (what a robot covers, in order)."""
    return [c for k, c in enumerate(cells) if k == 0 or c != cells[k - 1]]


def test_crossing_ground_robots_wait_and_keep_their_cells():
    a = [(2, c) for c in range(6)]
    b = [(r, 2) for r in range(6)]
    tracks = [Track("a", a), Track("b", b)]
    assert scan([a, b], [False, False]) > 0
    r = deconflict(tracks)
    assert r.resolved and r.conflicts_before > 0 and r.conflicts_after == 0
    assert scan(r.cells, [False, False]) == 0
    for t, cells in zip(tracks, r.cells):
        assert runs(cells) == runs(list(t.cells))
    assert sorted(r.delays(tracks)) == [0, 2]  # one waits two steps for the other to clear the crossing


def test_follower_keeps_a_cell_gap_one_step_late():
    lead = [(0, c) for c in range(1, 6)]
    follow = [(0, c) for c in range(5)]
    assert scan([lead, follow], [False, False]) > 0  # entering the cell the leader leaves counts
    r = deconflict([Track("lead", lead), Track("follow", follow)])
    assert r.resolved and scan(r.cells, [False, False]) == 0
    assert r.delays([Track("lead", lead), Track("follow", follow)]) == [0, 1]


def test_a_finished_robot_backs_off_a_cell_another_passes_later():
    a = [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (0, 6)]
    b = [(1, 3), (0, 3)]  # b ends on (0, 3) at step 1; a passes it at steps 2-3: b backs off to (1, 3)
    tracks = [Track("a", a), Track("b", b)]
    r = deconflict(tracks, orders=1)
    assert r.priority == (0, 1) and r.resolved and scan(r.cells, [False, False]) == 0
    assert r.retreats == [0, 1] and r.trimmed == [0, 0] and r.cells[1][-1] == (1, 3) and r.cells[0] == a


def test_two_robots_ending_on_one_cell_leave_it_to_one_and_cover_the_same_cells():
    a = [(0, 0), (0, 1), (0, 2), (0, 3)]
    b = [(0, 5), (0, 4), (0, 3)]  # both end on (0, 3) in a one-lane street
    tracks = [Track("a", a), Track("b", b)]
    r = deconflict(tracks, orders=2)
    assert r.resolved and scan(r.cells, [False, False]) == 0 and sum(r.trimmed) == 1
    assert set(r.cells[0]) | set(r.cells[1]) == set(a) | set(b)  # every cell still stood on by someone


def test_head_on_in_a_one_lane_street_is_reported_unresolved():
    street = [(0, c) for c in range(5)]
    tracks = [Track("a", street), Track("b", street[::-1])]
    r = deconflict(tracks, orders=4)
    assert not r.resolved and r.unplaced
    assert r.conflicts_after == scan(r.cells, [False, False]) > 0


@pytest.mark.parametrize("gap,expect", [(2, 0), (1, 1)])
def test_uav_separation_just_inside_and_outside(gap, expect):
    a = [(0, 0), (0, 1), (0, 2)]
    b = [(gap, 0), (gap, 1), (gap, 2)]
    n = count_conflicts([a, b], [True, True], Separation(air_cells=1))
    assert n == scan([a, b], [True, True]) and (n > 0) == bool(expect)
    ground = count_conflicts([a, b], [False, False])  # ground robots side by side do not conflict
    assert ground == scan([a, b], [False, False]) == 0


def test_uav_and_ground_robot_in_one_cell_do_not_conflict():
    a = [(0, c) for c in range(4)]
    assert count_conflicts([a, a], [True, False]) == 0


def brute_earliest(track, others):
    """Earliest end of `track` against fixed ground timelines `others`, waiting and, once done,
    perhaps backing off along its own way, by BFS over (index, step)."""
    horizon = 80
    done = len(track) - 1
    track = list(track) + runs(list(track))[::-1][1:]
    n = len(track)

    def free(cells_at, k):
        return all(not ({o[min(k, len(o) - 1)], o[min(k + 1, len(o) - 1)]} & cells_at) for o in others)

    reach = {0}
    for t in range(horizon):
        for k in sorted(reach):  # done: standing on a cell for good
            if k >= done and all(free({track[k]}, s) for s in range(t, horizon)):
                return t
        nxt = set()
        for k in reach:
            if free({track[k]}, t):
                nxt.add(k)
            if k + 1 < n and free({track[k], track[k + 1]}, t):
                nxt.add(k + 1)
        reach = nxt
    return None


@pytest.mark.parametrize("seed", range(12))
def test_single_robot_search_is_the_earliest_schedule(seed):
    rng = np.random.default_rng(seed)
    shape = (5, 5)

    def walk(start, n):
        out = [start]
        for _ in range(n):
            r, c = out[-1]
            moves = [(r + dr, c + dc) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)) if 0 <= r + dr < 5 and 0 <= c + dc < 5]
            out.append(moves[int(rng.integers(len(moves)))])
        return out

    cells = [tuple(int(v) for v in c) for c in rng.permutation(np.argwhere(np.ones(shape)))[:3]]
    high = walk(cells[0], 14)
    low = walk(cells[1], 8)
    r = deconflict([Track("high", high), Track("low", low)], orders=1, shape=shape)
    assert r.priority == (0, 1)  # the longer track goes first
    want = brute_earliest(low, [r.cells[0]])
    if want is None:
        assert not r.resolved
    else:
        assert r.resolved and len(r.cells[1]) - 1 == want
        assert scan(r.cells, [False, False]) == 0


def test_bad_input_names_the_field():
    with pytest.raises(SemcovError, match="ground_cells"):
        Separation(ground_cells=-1)
    with pytest.raises(SemcovError, match="air_cells"):
        Separation(air_cells=11)
    with pytest.raises(SemcovError, match="orders"):
        deconflict([Track("a", [(0, 0)])], orders=0)
    with pytest.raises(SemcovError, match="empty track"):
        deconflict([Track("a", [])])


def test_plan_json_section_of_a_closed_loop_is_conflict_free():
    from semcov.bench.deconfliction import run_config, world_doc

    doc = world_doc(2, seed=0)  # two UAVs meet head-on mid-mission in this one
    row = run_config(doc)
    assert row["timeline"] == "mission"
    assert row["resolved"] and row["conflicts_before"] > 0
    assert row["scan_after"] == {"ground": 0, "air": 0}


def test_section_schedules_rebuild_the_timelines():
    from semcov.mission.report import closed_loop_section
    from semcov.pipeline import plan_world, world_from_dict
    from semcov.pipeline.api import evaluate
    from semcov.run.deconfliction import deconfliction_section, executed_tracks
    from semcov.run.report import plan_document
    from semcov.bench.deconfliction import world_doc

    world = world_from_dict(world_doc(0, seed=0))
    plan = plan_world(world, dynamics=False).plan
    pdoc = plan_document(world, plan, evaluate(world, plan), extra=closed_loop_section(world, plan, None, figures=False, dynamics=False))
    tracks, step_s, _ = executed_tracks(pdoc)
    sec = deconfliction_section(pdoc)
    timelines = []
    for t, r in zip(tracks, sec["robots"]):
        cells = []
        for t_s, row, col in r["schedule"]:
            while len(cells) < round(t_s / step_s):
                cells.append(cells[-1])
            cells.append((row, col))
        timelines.append(cells)
        got, want = runs(cells), runs(list(t.cells))
        assert got[:len(want)] == want  # the same cells in the same order, then perhaps a way back
        assert got[len(want) - 1:] == want[::-1][:len(got) - len(want) + 1]
        assert r["end_s"] == pytest.approx(step_s * (len(cells) - 1))
        for t_s, row, col, wait_s in r["waits"]:  # it stands on that cell throughout the wait
            k0 = round(t_s / step_s)
            assert all(cells[k] == (row, col) for k in range(k0, k0 + round(wait_s / step_s) + 1))
    air = [t.air for t in tracks]
    assert scan(timelines, air) == 0
    assert sec["conflicts_before"] == scan([list(t.cells) for t in tracks], air)
    assert sum(sec["conflicts_before_by_layer"].values()) == sec["conflicts_before"]
    assert sec["delay_s"] >= 0 and sec["end_after_s"] == pytest.approx(max(r["end_s"] for r in sec["robots"]))


def test_section_reports_waits_and_retreats_in_seconds():
    from semcov.run.deconfliction import section

    a = [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (0, 6)]
    b = [(1, 3), (0, 3)]  # ends on (0, 3) before a passes it: backs off to (1, 3)
    d = [(1, 1), (0, 1)]  # would enter (0, 1) while a is in it: waits two steps
    tracks = [Track("a", a), Track("b", b), Track("d", d)]
    r = deconflict(tracks, orders=1)
    sec = section(tracks, r, 0.5, "plan", Separation())
    assert sec["resolved"] and sec["conflicts_after"] == 0
    assert [x["retreat_cells"] for x in sec["robots"]] == [0, 1, 0]
    assert sec["robots"][2]["waits"] == [[0.0, 1, 1, 1.0]] and sec["robots"][2]["delay_s"] == 1.0
    for t, cells, rob in zip(tracks, r.cells, sec["robots"]):
        assert rob["end_s"] == pytest.approx(0.5 * (len(cells) - 1))
        for t_s, row, col, wait_s in rob["waits"]:
            k0 = round(t_s / 0.5)
            assert all(cells[k] == (row, col) for k in range(k0, k0 + round(wait_s / 0.5) + 1))
    assert sec["delay_s"] == pytest.approx(sec["end_after_s"] - sec["end_before_s"])


@pytest.mark.parametrize("enabled", [True, False])
def test_semcov_run_writes_the_section_unless_disabled(tmp_path, enabled):
    import json
    import subprocess
    import sys

    import yaml

    world = {"name": "street", "seed": 3, "map": {"inline": [[6] * 8, [6] * 8, [6] * 8]},
             "robots": [{"name": f"q{k}", "platform": "quadruped", "start": [k, 0 if k % 2 else 7], "capabilities": "ground"}
                        for k in range(3)] + [{"name": "u", "platform": "uav", "start": [2, 3], "capabilities": "uav"}],
             "operations": {"deconfliction": {"enabled": enabled}}}
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump(world))
    proc = subprocess.run([sys.executable, "-m", "semcov.run", str(path), "--no-dynamics", "--no-figures", "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads((tmp_path / "o" / "plan.json").read_text())
    if not enabled:
        assert "deconfliction" not in doc
        return
    sec = doc["deconfliction"]
    assert sec["timeline"] == "plan" and sec["resolved"]
    timelines = []
    for r in sec["robots"]:
        cells = []
        for t_s, row, col in r["schedule"]:
            while len(cells) < round(t_s / sec["step_s"]):
                cells.append(cells[-1])
            cells.append((row, col))
        timelines.append(cells)
    assert scan(timelines, [r["platform"] == "uav" for r in doc["robots"]]) == 0
