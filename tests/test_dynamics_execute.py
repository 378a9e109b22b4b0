"""Executing a grounded plan's accepted steps in Drake (python -m semcov.run.execute)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from dynamics.execute import _spread
from semcov.run.execute import main

ROOT = Path(__file__).resolve().parents[1]
WORLD = ROOT / "worlds" / "dynamics_rubble_gap.yaml"


def test_cli_walks_and_flies_accepted_steps_and_writes_a_report(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "semcov.run.execute", str(WORLD), "--max-steps", "2", "--out", str(tmp_path)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    report = json.loads((tmp_path / "execution.json").read_text())
    # exit status 1 exactly when an executed step left the tolerance
    assert proc.returncode == (1 if report["failures"] else 0), proc.stdout + proc.stderr
    assert report["executed"] == 2 and report["steps"] > 20 and f"executed 2 of {report['steps']}" in proc.stdout
    assert {r["platform"] for r in report["rows"]} == {"quadruped", "uav"}  # each robot keeps its share
    walk = next(r for r in report["rows"] if r["platform"] == "quadruped")
    assert walk["swings"] > 0 and walk["sim_s"] > 1.0 and walk["distance_m"] > 0
    assert walk["ok"] == (walk["reason"] == "") and (walk["ok"] or walk["detail"])


def test_uav_steps_reflown_from_their_recorded_positions_stay_within_tolerance(tmp_path):
    assert main([str(WORLD), "--robot", "hawk", "--max-steps", "3", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "execution.json").read_text())
    assert report["executed"] == 3 and report["failures"] == 0
    assert all(r["ok"] and r["saturated_s"] <= 0.05 for r in report["rows"])  # the default saturation tolerance


@pytest.mark.parametrize("argv, message", [
    (["no/such/world.yaml"], "world file not found"),
    ([str(WORLD), "--robot", "nobody"], "no robot named nobody"),
    ([str(WORLD), "--max-steps", "-1"], "--max-steps"),
    ([str(WORLD), "--workers", "0"], "--workers"),
])
def test_bad_input_exits_2_naming_what_was_wrong(argv, message, capsys, tmp_path):
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "execution.json").exists()


def test_sampling_spreads_steps_over_every_robot_and_is_seeded():
    steps = [(0, k) for k in range(30)] + [(1, k) for k in range(10)]
    chosen = _spread(steps, 8, seed=0)
    assert len(chosen) == 8 and {i for i, _ in chosen} == {0, 1}
    assert chosen == _spread(steps, 8, seed=0) and set(chosen) <= set(steps)
    assert _spread(steps, None, 0) == steps and _spread(steps, 0, 0) == []
