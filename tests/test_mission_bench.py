"""The faults and closed-loop benchmark commands run end to end on small settings."""

import json
import subprocess
import sys


def test_faults_bench_small(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "semcov.bench", "faults", "--loss", "0", "0.5", "--delay", "0", "1", "--seeds", "1",
         "--until-s", "120", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600,  # a hang guard, not a speed limit
    )
    assert res.returncode == 0, res.stderr
    runs = json.loads((tmp_path / "faults.json").read_text())["runs"]
    assert len(runs) == 4 and all(r["converged"] and r["maps_equal_server"] for r in runs)
    lossy = [r for r in runs if r["loss"] == 0.5]
    assert all(r["retransmissions"] > 0 for r in lossy) and (tmp_path / "faults.png").exists()


def test_closedloop_bench_small(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "semcov.bench", "closedloop", "--trials", "2", "--repeats", "3", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600,  # a hang guard, not a speed limit
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads((tmp_path / "closedloop.json").read_text())
    assert len(doc["trials"]) == 2 and all(t["conflicts_corrected"] and t["converged"] for t in doc["trials"])
    assert "local replan" in res.stdout and len(doc["replan_200x200_s"]) == 3
