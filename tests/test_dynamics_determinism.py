"""Reproducible motion grounding: same world seed, same verdicts and trajectories, in any process,
whatever was planned before (per-segment OMPL seeds, deterministic propagation budgets)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from dynamics import kinodynamic as kd
from dynamics.cache import GroundingCache
from dynamics.grounders import grounders_for
from semcov.config.motion import PlannerSettings, QuadrupedMotion
from dynamics.scene3d import build_scene
from dynamics.terrain import FootprintLimits, extract_patch, quadruped_cspace, support_maps
from semcov.core.grid import SemanticGrid
from semcov.maps.sources import world_from_dict

ROOT = Path(__file__).resolve().parents[1]

# a 2 x 3 block: clear road, blocked road (debris) and trees, so that segments differ
ROW = {
    "name": "determinism", "seed": 5, "cell_size_m": 2.0,
    "map": {"inline": [[6, 7, 6], [6, 6, 8]]},
    "robots": [
        {"name": "dog", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
        {"name": "hawk", "platform": "uav", "start": [1, 0], "capabilities": "uav"},
    ],
}


def _ground_in_subprocess(out: Path) -> dict:
    env = dict(os.environ, SEMCOV_GROUNDING_CACHE="off")
    res = subprocess.run([sys.executable, "-m", "semcov.run", str(ROOT / "worlds" / "dynamics_rubble_gap.yaml"),
                          "--no-figures", "--out", str(out)], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=600)  # a hang guard, not a speed limit
    assert res.returncode == 0, res.stderr
    dyn = json.loads((out / "plan.json").read_text())["dynamics"]
    dyn.pop("stats")  # wall-clock timings and cache counters
    return dyn


def test_same_seed_same_grounding_in_fresh_processes(tmp_path):
    a = _ground_in_subprocess(tmp_path / "a")
    b = _ground_in_subprocess(tmp_path / "b")
    steps = [t for r in a["robots"] for t in r["transitions"] if t.get("trajectory")]
    assert len(steps) > 20  # the comparison covers real trajectories
    assert a["removed_cells"] == b["removed_cells"]
    assert a == b


def _transition_alone_and_after(world, first, second):
    scene = build_scene(world.grid, world.geometry, seed=world.seed, taxonomy=world.taxonomy)
    alone = grounders_for(world.team, scene, GroundingCache(), world.seed)
    after = grounders_for(world.team, scene, GroundingCache(), world.seed)
    out = []
    for i in range(len(world.team)):
        v_alone = alone[i].transition(*second)
        after[i].transition(*first)
        v_after = after[i].transition(*second)
        out.append((v_alone, v_after))
    return out


def test_a_segment_does_not_depend_on_what_was_planned_before():
    world = world_from_dict(ROW)
    first, second = ((1, 0), (1, 1)), ((0, 0), (0, 1))
    scene = build_scene(world.grid, world.geometry, seed=world.seed, taxonomy=world.taxonomy)
    assert extract_patch(scene, *first, 0.5).key() != extract_patch(scene, *second, 0.5).key()
    for v_alone, v_after in _transition_alone_and_after(world, first, second):
        assert (v_alone.ok, v_alone.reason, v_alone.detail) == (v_after.ok, v_after.reason, v_after.detail)
        assert v_alone.trajectory is not None and v_alone.reason == ""
        for k in ("t", "xyz"):
            np.testing.assert_array_equal(v_alone.trajectory[k], v_after.trajectory[k])


def _segment(seed: int, settings: PlannerSettings | None = None) -> kd.Segment:
    grid = SemanticGrid(np.full((1, 2), 6), cell_size_m=2.0)
    patch = extract_patch(build_scene(grid, seed=0), (0, 0), (0, 1), 0.5)
    lim = QuadrupedMotion(planner=settings or PlannerSettings())
    cs = quadruped_cspace(patch, support_maps(patch, 0.15, lim.wall_height_m), FootprintLimits.of(lim, 0.15, 0.342))
    start = (1.0, 1.0, 0.0)
    return kd.plan_quadruped_segment(patch, cs, lim, start, seed=seed)


def test_seeds_decide_the_segment_and_the_budget_is_counted_not_timed(monkeypatch):
    s1, other, s2 = _segment(11), _segment(12), _segment(11)
    assert s1.status == "exact" and s1.stop == "solved" and s1.seed == 11
    np.testing.assert_array_equal(s1.states, s2.states)
    np.testing.assert_array_equal(s1.controls, s2.controls)
    assert s1.propagations == s2.propagations
    assert other.states.shape != s1.states.shape or not np.array_equal(other.states, s1.states)
    # a tiny propagation budget with a generous wall clock: a deterministic time-out
    monkeypatch.setattr(kd, "PROPAGATIONS_PER_SECOND", 40)
    t1, t2 = _segment(11, PlannerSettings(time_budget_s=1.0)), _segment(11, PlannerSettings(time_budget_s=1.0))
    assert t1.status == t2.status == "timeout" and t1.stop == t2.stop == "budget"
    assert 40 <= t1.propagations == t2.propagations
    assert "propagation steps" in t1.describe_timeout(PlannerSettings(time_budget_s=1.0))
    assert kd.segment_seed(5, "quadruped", "abc", 0) == kd.segment_seed(5, "quadruped", "abc", 0)
    assert kd.segment_seed(5, "quadruped", "abc", 0) != kd.segment_seed(6, "quadruped", "abc", 0)
