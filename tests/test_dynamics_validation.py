"""Contact simulation agrees with acceptance: every accepted transition of the validation worlds
(dynamics.cases) is executed in Drake; a quadruped walks its whole trajectory, a UAV re-flies it.

The verdicts of every case against its physical truth are asserted in test_dynamics_limits.py;
here the accepted steps are run, so an acceptance the dynamics cannot honour fails."""

import numpy as np
import pytest

from dynamics.cases import ALL_CASES
from dynamics.cache import GroundingCache
from dynamics.validation import judge, run_suite, simulate_accepted

CACHE = GroundingCache()  # shares the Drake models between cases; verdicts are keyed by geometry
ACCEPTED_STEPS = tuple(c for c in ALL_CASES if c.ok and c.what[0] == "transition")


def test_there_are_accepted_steps_of_both_platforms_on_uneven_ground():
    platforms = {c.doc["robots"][0]["platform"] for c in ACCEPTED_STEPS}
    assert platforms == {"quadruped", "uav"}
    uneven = [c for c in ACCEPTED_STEPS if c.doc["robots"][0]["platform"] == "quadruped" and c.doc["geometry"]]
    assert len(uneven) >= 10


@pytest.mark.parametrize("case", ACCEPTED_STEPS, ids=[c.name for c in ACCEPTED_STEPS])
def test_accepted_step_was_checked_in_drake_and_executes_within_tolerance(case):
    v = judge(case, CACHE)
    assert v.status == "accept", f"{case.name}: {v.status} {v.reason}: {v.detail}"
    assert v.trajectory is not None and len(v.trajectory["t"]) > 2
    assert v.planner in ("RRT", "KPIECE1", "EST", "direct")
    size = case.doc["cell_size_m"]
    xyz = v.trajectory["xyz"]  # starts at the start waypoint, ends within the goal tolerance of the next
    assert np.hypot(*xyz[0, :2]) < 0.35
    assert abs(np.hypot(*xyz[-1, :2]) - size) < 0.36
    run = simulate_accepted(case, v, CACHE)
    if not case.walk:  # a quadruped step on flat open ground (see dynamics.cases.Case)
        assert run is None and case.doc["robots"][0]["platform"] == "quadruped"
        return
    assert run is not None and run["ok"], run
    if run["platform"] == "quadruped":  # every pose passed the checks, and the whole trajectory was walked
        assert 0 < v.check["torque_ratio"] < 1 and v.check["poses"] >= 2
        length = np.hypot(*np.diff(xyz[:, :2], axis=0).T).sum()
        assert run["distance_m"] > 0.99 * length
        assert run["max_tracking_error_m"] < 0.10 and run["max_tilt_rad"] < 0.3 and run["max_torque_ratio"] <= 1.0
    else:  # closed-loop Drake flights, planned and re-flown, within tolerance and thrust
        assert v.check["max_error_m"] < 0.35 and v.check["saturated_s"] <= 0.05
        assert run["max_tracking_error_m"] < 0.35 and run["saturated_s"] <= 0.05


def test_suite_counts_the_accepted_steps_and_their_executions():
    # the counting of run_suite on one step of each kind (a quadruped walk, a UAV flight, a flat
    # quadruped step that is not walked); every step's own execution is the test above
    kinds = {(c.doc["robots"][0]["platform"], c.walk): c for c in reversed(ACCEPTED_STEPS)}
    steps = tuple(kinds[k] for k in (("quadruped", True), ("uav", True), ("quadruped", False)))
    report = run_suite(steps, cache=CACHE)
    assert report["cases"] == 3
    assert (report["false_accepts"], report["false_rejects"], report["wrong_reasons"], report["undecided"]) == (0, 0, 0, 0)
    assert report["executed"] == 2 and report["execution_failures"] == 0
