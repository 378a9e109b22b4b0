"""Validation of dynamic feasibility on constructed worlds whose truth is known (dynamics.validation)."""

import numpy as np
import pytest

from dynamics.feasibility import GroundingCache
from dynamics.validation import CASES, judge, run_suite, simulate_accepted

CACHE = GroundingCache()  # shares the Drake models between cases; verdicts are keyed by geometry


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_case_verdict_and_reason(case):
    v = judge(case, CACHE)
    if case.ok:
        assert v.ok and v.reason == "", f"{case.name}: refused ({v.reason}: {v.detail})"
    else:
        assert not v.ok and v.reason == case.reason, f"{case.name}: got {v.reason or 'ok'} ({v.detail})"
        assert v.detail, "a refusal says why in numbers"


def test_accepted_trajectories_were_checked_in_drake():
    for case in CASES:
        if not case.ok or case.what[0] != "transition":
            continue
        v = judge(case, CACHE)
        assert v.trajectory is not None and len(v.trajectory["t"]) > 2
        assert v.planner in ("RRT", "KPIECE1", "EST")
        if "max_error_m" in v.check:  # UAV: closed-loop Drake simulation within tolerance
            assert v.check["max_error_m"] < 0.35 and v.check["saturated_s"] <= 0.05
        else:  # quadruped: every pose passed reach, clearance, swing and torque checks
            assert 0 < v.check["torque_ratio"] < 1 and v.check["poses"] >= 2
        # the trajectory starts at the start waypoint and ends within the goal tolerance of the next
        xyz = v.trajectory["xyz"]
        assert np.hypot(*xyz[0, :2]) < 0.35
        assert abs(np.hypot(*xyz[-1, :2]) - 2.0) < 0.36


def test_suite_has_no_false_accepts_or_rejects():
    report = run_suite(cache=CACHE)
    assert report["cases"] == len(CASES)
    assert (report["false_accepts"], report["false_rejects"], report["wrong_reasons"]) == (0, 0, 0), report["rows"]
    # every accepted trajectory (4 quadruped walks, 3 UAV flights) was executed in Drake within tolerance
    assert report["executed"] == sum(c.ok and c.what[0] == "transition" for c in CASES) == 7
    assert report["execution_failures"] == 0, [r["execution"] for r in report["rows"] if r["execution"]]


@pytest.mark.parametrize("case", [c for c in CASES if c.ok and c.what[0] == "transition"],
                         ids=[c.name for c in CASES if c.ok and c.what[0] == "transition"])
def test_accepted_trajectory_executes_in_drake_within_tolerance(case):
    run = simulate_accepted(case, judge(case, CACHE), CACHE)
    assert run is not None and run["ok"], run
    if run["platform"] == "quadruped":  # the whole trajectory was walked, not a window of it
        length = np.hypot(*np.diff(judge(case, CACHE).trajectory["xyz"][:, :2], axis=0).T).sum()
        assert run["distance_m"] > 0.99 * length and run["swings"] >= 4 * 10
        assert run["max_tracking_error_m"] < 0.10 and run["max_tilt_rad"] < 0.3 and run["max_torque_ratio"] <= 1.0
    else:
        assert run["max_tracking_error_m"] < 0.35 and run["saturated_s"] <= 0.05
