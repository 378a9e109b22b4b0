"""Shortcutting and retiming of quadruped segments: the result stays in the C-space, keeps its
end positions, respects the unicycle limits and turns less than the RRT's trajectory."""

import math

import numpy as np

import dynamics.kinodynamic as kd
from semcov.config.motion import QuadrupedMotion
from dynamics.scene3d import build_scene
from dynamics.shortcut import DubinsPieces, retime, shortcut
from dynamics.terrain import YAW_BINS, FootprintLimits, extract_patch, quadruped_cspace, support_maps
from semcov.core.grid import SemanticGrid

LIM = QuadrupedMotion()


def _total_turn(states: np.ndarray) -> float:
    return float(np.abs(np.diff(np.unwrap(states[:, 2]))).sum())


def _assert_within_limits(times, states, lim=LIM):
    dt = np.diff(times)
    assert np.all(dt > 0) and np.all(np.isfinite(times))
    v = states[:, 3]
    assert v[0] == 0.0 and v[-1] == 0.0
    assert v.max() <= lim.max_speed_mps + 1e-9 and v.min() >= -0.5 * lim.max_speed_mps - 1e-9
    assert np.abs(np.diff(v) / dt).max() <= lim.max_accel_mps2 + 1e-6
    yaw_rate = np.abs((np.diff(states[:, 2]) + math.pi) % (2 * math.pi) - math.pi) / dt
    assert yaw_rate.max() <= lim.max_yaw_rate_rps + 1e-6
    # the distance covered in each interval is what the speeds at its ends give
    d = np.hypot(*np.diff(states[:, :2], axis=0).T)
    np.testing.assert_allclose(d, 0.5 * np.abs(v[:-1] + v[1:]) * dt, atol=1e-6)


def test_dubins_pieces_join_the_poses_with_curves_no_tighter_than_the_radius():
    dubins = DubinsPieces(0.3)
    a, b = np.array([0.0, 0.0, 0.0]), np.array([1.0, 1.0, math.pi / 2])
    p = dubins.poses(a, b)
    np.testing.assert_allclose(p[0], a)
    np.testing.assert_allclose(p[-1, :2], b[:2], atol=1e-9)
    assert math.isclose(math.remainder(p[-1, 2] - b[2], 2 * math.pi), 0.0, abs_tol=1e-6)
    step = np.hypot(*np.diff(p[:, :2], axis=0).T)
    assert step.max() <= 0.02 + 1e-9
    assert np.abs(np.diff(p[:, 2])).max() / step.min() <= 1 / 0.3 + 1e-3  # curvature <= 1 / radius
    # forward only: every step goes the way the robot faces
    heading = np.column_stack([np.cos(p[:-1, 2]), np.sin(p[:-1, 2])])
    assert (np.sum(np.diff(p[:, :2], axis=0) * heading, axis=1) > 0).all()
    assert math.isclose(dubins.length(a, b), step.sum(), rel_tol=1e-3)


def test_shortcut_straightens_a_wiggle_but_never_enters_forbidden_poses():
    s = np.linspace(0.0, 1.0, 200)
    wiggle = np.column_stack([3.0 * s, 0.5 * np.sin(6 * math.pi * s), np.arctan2(np.gradient(0.5 * np.sin(6 * math.pi * s)), np.gradient(3.0 * s))])
    wiggle[[0, -1], 2] = 0.0
    free = lambda p: np.ones(len(p), dtype=bool)  # noqa: E731
    out = shortcut(wiggle, free, seed=3, radius_m=0.3)
    np.testing.assert_allclose(out[[0, -1]], wiggle[[0, -1]], atol=1e-12)
    assert _total_turn(out) < 0.5 * _total_turn(wiggle)
    # the goal heading is free: arriving facing elsewhere, the shortcut does not turn to it
    wiggle[-1, 2] = 2.0
    out = shortcut(wiggle, free, seed=3, radius_m=0.3)
    np.testing.assert_allclose(out[-1], [3.0, 0.0, 0.0], atol=1e-9)
    # a U-shaped path around a wall that blocks the straight line: the result keeps off the wall
    up, across, down = (np.linspace(0, 1, 50) for _ in range(3))
    u_path = np.vstack([np.column_stack([0 * up, up, 0 * up + math.pi / 2]),
                        np.column_stack([3 * across, 0 * across + 1, 0 * across]),
                        np.column_stack([0 * down + 3, 1 - down, 0 * down - math.pi / 2])])
    wall = lambda p: ~((np.abs(p[:, 0] - 1.5) < 0.1) & (p[:, 1] < 0.8))  # noqa: E731
    assert wall(u_path).all()
    kept = shortcut(u_path, wall, seed=3, radius_m=0.3)
    assert wall(kept).all() and len(kept) != len(u_path)
    np.testing.assert_allclose(kept[[0, -1], :2], u_path[[0, -1], :2])
    assert kept[0, 2] == u_path[0, 2]
    np.testing.assert_array_equal(kept, shortcut(u_path, wall, seed=3, radius_m=0.3))


def test_retime_respects_the_limits_and_gives_short_pieces_a_finite_duration():
    a, b = np.array([0.0, 0.0, 0.0]), np.array([2.0, 0.5, 1.0])
    times, states, controls = retime(DubinsPieces(0.3).poses(a, b), LIM)
    _assert_within_limits(times, states)  # including the yaw rate on the curves
    # never faster than the limits allow: turning and walking at full limits is a lower bound
    assert times[-1] >= math.hypot(2.0, 0.5) / LIM.max_speed_mps
    # a 1 cm move between two turns on the spot must start and stop inside itself
    tiny = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.5], [0.01, 0.0, 0.5], [0.01, 0.0, 0.0]])
    t2, s2, _ = retime(tiny, LIM)
    _assert_within_limits(t2, s2)
    assert t2[-1] < 2 * 0.5 / LIM.max_yaw_rate_rps + 2 * math.sqrt(0.01 / LIM.max_accel_mps2) + 1e-6
    assert controls.shape == (len(states) - 1, 2)


def test_planned_quadruped_segments_are_shortcut_inside_the_cspace():
    grid = SemanticGrid(np.full((1, 2), 6), cell_size_m=2.0)
    patch = extract_patch(build_scene(grid, seed=0), (0, 0), (0, 1), 0.5)
    cs = quadruped_cspace(patch, support_maps(patch, 0.15, LIM.wall_height_m), FootprintLimits.of(LIM, 0.15, 0.342))
    seg = kd.plan_quadruped_segment(patch, cs, LIM, (1.0, 1.0, 0.0), seed=4)
    assert seg.status == "exact"
    _assert_within_limits(seg.times, seg.states)
    res = patch.res
    k = np.rint((seg.states[:, 2] % math.pi) / (math.pi / YAW_BINS)).astype(int) % YAW_BINS
    assert cs[k, (seg.states[:, 0] / res).astype(int), (seg.states[:, 1] / res).astype(int)].all()
    # on open ground the shortcut walks nearly straight: 2 m apart, little turning
    assert _total_turn(seg.states) < 1.0
