"""The 3D scene, the Drake quadruped and quadrotor models, and the OMPL segment planners."""

import math

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings, strategies as st

from dynamics import kinodynamic as kd
from semcov.config.motion import GeometrySpec, QuadrupedMotion, UAVMotion
from dynamics.quadruped import LEGS, QuadrupedModel, simulate_stance
from dynamics.scene3d import build_scene
from dynamics.terrain import extract_patch
from dynamics.uav import UAVModel, climb_time_lower_bound
from semcov.core.grid import SemanticGrid
from semcov.maps.scenes import generate_grid


@pytest.fixture(scope="module")
def quad():
    return QuadrupedModel(QuadrupedMotion())


def test_scene_is_seeded_and_exports_glb(tmp_path):
    grid, _ = generate_grid(8, 8, seed=5, cell_size_m=2.0)
    a, b = build_scene(grid, seed=3), build_scene(grid, seed=3)
    assert np.array_equal(a.ground, b.ground) and np.array_equal(a.top, b.top)
    c = build_scene(grid, seed=4)
    assert not np.array_equal(a.ground, c.ground) or not np.array_equal(a.top, c.top)
    assert a.ground.shape == (160, 160) and a.per_cell == 20
    assert (a.top >= a.ground).all()
    path = a.export_glb(tmp_path / "scene.glb", stride=2)
    mesh = trimesh.load(path, force="mesh")
    # glTF is y-up: loaded with its root node applied, the heights lie along +y (issue 29)
    assert len(mesh.faces) == 2 * 79 * 79 and mesh.bounds[1][1] == pytest.approx(float(a.top[::2, ::2].max()), abs=1e-4)


def test_class_geometry_follows_the_parameters():
    classes = np.array([[1, 4, 7, 8, 0, 6]])
    geo = GeometrySpec(building_no_damage={"mean": 10, "std": 0}, debris={"pieces_per_cell": 30},
                       tree={"canopy_height_m": {"mean": 6, "std": 0}}, water_depth_m=1.5)
    s = build_scene(SemanticGrid(classes, cell_size_m=2.0), geo, seed=0)
    cell = lambda f, c: f[:, c * 20:(c + 1) * 20]  # noqa: E731
    assert np.allclose(cell(s.ground, 0), 10.0)
    assert 0.3 <= cell(s.ground, 1).max() <= 4.0 * 1.0 + 1e-6  # rubble
    debris = cell(s.ground, 2)
    assert 0 < debris.max() <= 0.35 and (debris > 0).mean() > 0.3
    assert np.allclose(cell(s.top, 3), 6.0) and cell(s.ground, 3).max() == pytest.approx(2.0)  # canopy over a trunk
    assert np.allclose(cell(s.ground, 4), -1.5) and np.allclose(cell(s.top, 4), 0.0)
    assert np.allclose(cell(s.ground, 5), 0.0)


def test_quadruped_model_is_a_go1_class_robot(quad):
    assert 12.0 < quad.mass < 14.0
    assert 0.25 < quad.stand_height < 0.32
    assert quad.plant.num_positions() == 7 + 12
    for leg in LEGS:
        assert np.allclose(quad.effort_limits(leg), [23.7, 23.7, 35.55])
    # the step limit follows from reach, clearance, swing and torque checks of the model itself
    assert 0.10 <= quad.step_limit() <= 0.30


def test_quadruped_ik_respects_joint_limits(quad):
    nominal = quad.nominal_feet[0]
    assert quad.leg_ik("FL", nominal).q is not None
    assert quad.leg_ik("FL", nominal + [0, 0, -0.3]).q is None  # beyond full leg extension
    assert quad.leg_ik("FL", nominal + [0, 0, 0.24]).q is None  # knee flexion limit


@settings(max_examples=8, deadline=None)
@given(st.floats(0.0, 0.10))
def test_quadruped_walks_low_steps(quad, h):
    x = np.arange(-0.6, 1.2, 0.05)
    poses = np.column_stack([x, 0 * x, 0 * x])
    check = quad.check_poses(poses, lambda px, py: np.where(np.asarray(px) >= 0.0, h, 0.0))
    assert check.ok, check.detail
    assert check.torque_ratio < 1.0


def test_quadruped_refuses_a_step_beyond_the_model(quad):
    x = np.arange(-0.6, 1.2, 0.05)
    poses = np.column_stack([x, 0 * x, 0 * x])
    check = quad.check_poses(poses, lambda px, py: np.where(np.asarray(px) >= 0.0, 0.28, 0.0))
    assert not check.ok and check.reason in ("swing", "leg_collision", "foothold")


def test_uav_tracks_a_nominal_hop_and_saturates_on_an_aggressive_one():
    m = UAVModel(UAVMotion())
    t = np.linspace(0, 2.0, 41)
    s, sd, sdd = 3 * (t / 2) ** 2 - 2 * (t / 2) ** 3, 1.5 * t - 0.75 * t**2, 1.5 - 1.5 * t
    hop = np.array([2.0, 0.0, 0.5])
    ok = m.track(t, np.outer(s, hop) + [0, 0, 12], np.outer(sd, hop), np.outer(sdd, hop))
    assert ok.ok and ok.max_error_m < 0.2 and ok.saturated_s == 0
    climb = np.array([0.5, 0.0, 12.0])  # 12 m up in 2 s: ~18 m/s^2 at the start
    bad = m.track(t, np.outer(s, climb) + [0, 0, 12], np.outer(sd, climb), np.outer(sdd, climb))
    assert not bad.ok and bad.reason == "thrust" and bad.peak_thrust_n > m.limits.max_thrust_per_rotor_n


def test_climb_bound_is_a_lower_bound_of_the_reduced_model():
    lim = UAVMotion()
    ode = kd.uav_ode(lim)
    x = np.zeros(7)
    t = 0.0
    while x[2] < 5.0:
        x = np.asarray(ode(x, [0, 0, 100.0], 0.01))
        t += 0.01
    assert t >= climb_time_lower_bound(5.0, lim) - 0.02


def test_ompl_segments_respect_the_limits():
    grid = SemanticGrid(np.full((1, 2), 6), cell_size_m=2.0)
    scene = build_scene(grid, seed=0)
    patch = extract_patch(scene, (0, 0), (0, 1), 0.5)
    assert set(kd.available_planners()) >= {"RRT"}
    lim = QuadrupedMotion()
    from dynamics.terrain import FootprintLimits, quadruped_cspace, support_maps

    cs = quadruped_cspace(patch, support_maps(patch, 0.15, lim.wall_height_m), FootprintLimits.of(lim, 0.15, 0.342))
    seg = kd.plan_quadruped_segment(patch, cs, lim, (1.0, 1.0, 0.0))
    assert seg.status == "exact" and seg.planner == "RRT"
    assert np.abs(seg.states[:, 3]).max() <= lim.max_speed_mps + 1e-9
    assert np.abs(seg.controls[:, 1]).max() <= lim.max_yaw_rate_rps + 1e-9
    assert math.hypot(seg.states[-1, 0] - 3.0, seg.states[-1, 1] - 1.0) <= lim.planner.goal_tolerance_m
    assert np.all(np.diff(seg.times) > 0)


def test_stance_simulation_holds_the_robot_and_fails_with_weak_joints(quad):
    flat = lambda x, y: 0.0 * np.asarray(x)  # noqa: E731
    ok = simulate_stance(quad, np.array([0.0, 0.0, 0.3]), flat)
    assert ok["ok"] and ok["drift_m"] < 0.03
    weak = simulate_stance(quad, np.array([0.0, 0.0, 0.3]), flat, gains=(5.0, 0.5))
    assert not weak["ok"] and weak["drift_m"] > 0.05


@pytest.mark.parametrize("reach, res", [(2.3, 0.1), (0.45, 0.05), (0.05, 0.1)])
def test_uav_reach_maximum_equals_the_plain_disc_filter(reach, res):
    from scipy import ndimage

    from dynamics.grounders import _max_over, _reach_kernel

    field = np.random.default_rng(1).random((60, 45)).astype(np.float32) * 20
    kernel = _reach_kernel(reach, res)
    assert kernel[kernel.shape[0] // 2].all()  # the centre row spans the whole kernel
    assert np.array_equal(_max_over(field, kernel), ndimage.maximum_filter(field, footprint=kernel, mode="nearest"))
