"""Drake contact simulation of the quadruped walking a crawl gait (dynamics.walk)."""

import numpy as np
import pytest

from semcov.config.motion import QuadrupedMotion
from dynamics.quadruped import LEGS, QuadrupedModel
from dynamics.walk import LegIK, WalkConfig, simulate_walk
from semcov.core.errors import SemcovError


@pytest.fixture(scope="module")
def model():
    return QuadrupedModel(QuadrupedMotion())


def flat(x, y):
    return np.zeros_like(np.asarray(x, dtype=float))


def straight(length=1.0):
    x = np.linspace(0.0, length, 30)
    return np.column_stack([x, np.zeros_like(x)])


def test_leg_ik_inverts_the_plants_forward_kinematics(model):
    ik = LegIK(model.plant)
    rng = np.random.default_rng(3)
    plant, ctx = model.plant, model.plant.CreateDefaultContext()
    for leg in LEGS:
        for _ in range(5):
            qleg = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0.4, 1.3), rng.uniform(-2.3, -1.2)])
            q = model.q_nominal.copy()
            q[model.qidx[leg]] = qleg
            plant.SetPositions(ctx, q)
            p = plant.CalcPointsPositions(ctx, model.feet[leg], np.zeros(3), model.trunk.body_frame()).ravel()
            np.testing.assert_allclose(ik.solve(leg, p)[0], qleg, atol=1e-9)


def test_crawl_tracks_a_straight_metre_on_flat_ground(model):
    r = simulate_walk(model, straight(1.0), flat)
    assert r.ok, r
    assert r.max_tracking_error_m < 0.10 and r.max_tilt_rad < 0.3 and r.max_torque_ratio < 1.0
    assert r.min_height_m > 0.2 and r.swings >= 4 * 6  # one leg at a time, >= 6 gait cycles for 1 m
    # the trunk really got there (not a stance hold): it ends within 10 cm of the path's end
    assert abs(r.trunk_xyz[-1, 0] - 1.0) < 0.10 and r.trunk_xyz[:, 0].min() > -0.05


@pytest.mark.parametrize("what", [{"effort_scale": 0.08}, {"trunk_mass_kg": 80.0}], ids=["weak joints", "heavy trunk"])
def test_walk_refused_when_the_joints_cannot_carry_the_robot(model, what):
    r = simulate_walk(model, straight(0.4), flat, WalkConfig(**what))
    assert not r.ok and r.reason in ("torque", "fall"), r
    assert r.detail


def test_bad_input_is_a_semcov_error(model):
    with pytest.raises(SemcovError, match="walk trajectory"):
        simulate_walk(model, np.zeros((5, 4)), flat)
    with pytest.raises(SemcovError, match="dt"):
        simulate_walk(model, straight(), flat, WalkConfig(dt=0.1))


def test_walks_backwards_with_the_mirrored_crawl(model):
    x = np.linspace(0.0, -0.5, 20)
    path = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])  # heading east, moving west
    r = simulate_walk(model, path, flat)
    assert r.ok, r
    assert abs(r.trunk_xyz[-1, 0] + 0.5) < 0.10 and r.max_tracking_error_m < 0.05


def test_turns_on_the_spot(model):
    yaw = np.linspace(0.0, np.pi / 2, 20)
    path = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw])
    r = simulate_walk(model, path, flat)
    assert r.ok, r
    assert r.swings >= 4 * 2  # a quarter turn is strided: at least two gait cycles
    assert np.hypot(*r.trunk_xyz[-1, :2]) < 0.05 and r.distance_m < 1e-6


def test_the_shipped_walked_step_limit_holds_and_the_next_step_fails(model):
    """The step limit grounding takes from dynamics/models/quadruped.walked.json is what the crawl
    walks: from the start offset where the feet meet the edge worst, a step at it is walked
    within tolerance and one 1 cm higher is not (the other offsets are walked by
    `python -m semcov.bench walkable-step`)."""
    from dynamics.quadruped import walked_step_limit
    from dynamics.validation import STEP_OFFSETS_M, walk_onto_step

    limit = walked_step_limit("quadruped.urdf")
    assert limit is not None and 0.10 <= limit <= 0.18
    at = walk_onto_step(limit, model, STEP_OFFSETS_M[1])
    assert at.ok, (at.reason, at.detail)
    above = walk_onto_step(limit + 0.01, model, STEP_OFFSETS_M[1])
    assert not above.ok and above.reason in ("torque", "fall", "tracking"), (above.reason, above.detail)
