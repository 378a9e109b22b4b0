"""Table II sweep: local pool and Ray give identical records; an interrupted sweep resumes."""

import argparse
import json

import pytest

from semcov.bench import table2
from semcov.bench.executors import evaluate_config, run_local, run_ray

PLANNERS = list(table2.PLANNERS)
PARAMS = {"lsmcpp": {"iterations": 200}}


def _strip(rec):
    rec = json.loads(json.dumps(rec))
    for row in rec["rows"]:
        row.pop("runtime_s", None)
    return rec


def _args(tmp_path, configs, **kw):
    ns = argparse.ArgumentParser()
    table2.add_arguments(ns)
    argv = ["--configs", str(configs), "--out", str(tmp_path), "--workers", "1", "--no-progress", "--lsmcpp-iterations", "200"]
    for k, v in kw.items():
        argv += [f"--{k}", str(v)]
    return ns.parse_args(argv)


def test_local_and_ray_give_identical_results():
    pytest.importorskip("ray")
    jobs = [(k, 0, PLANNERS, PARAMS) for k in range(4)]
    local = sorted((_strip(r) for r in run_local(jobs, workers=2)), key=lambda r: r["config"])
    ray = sorted((_strip(r) for r in run_ray(jobs, num_cpus=2)), key=lambda r: r["config"])
    assert local == ray
    assert local == [_strip(evaluate_config(*job)) for job in jobs]


def test_sweep_resumes_without_recomputing(tmp_path, monkeypatch):
    assert table2.main(_args(tmp_path, 3)) == 0
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 4  # meta + 3 configurations
    seen = []
    real = table2.run_jobs

    def spy(jobs, *a, **k):
        seen.extend(j[0] for j in jobs)
        return real(jobs, *a, **k)

    monkeypatch.setattr(table2, "run_jobs", spy)
    # simulate an interruption that cut the last line short
    path = tmp_path / "results.jsonl"
    path.write_text(path.read_text() + '{"config": 3, "ro')
    assert table2.main(_args(tmp_path, 5)) == 0
    assert seen == [3, 4]
    summary = json.loads((tmp_path / "results.json").read_text())["summary"]
    assert summary["attempted"] == 5
    for name in ("table2.md", "results.csv", "table2.png"):
        assert (tmp_path / name).stat().st_size > 0
    t = summary["table"]
    if summary["common"]:
        assert t["proposed"]["infeasible_allocation_pct"] == 0.0
        assert t["proposed"]["max_infeasible_allocation_pct"] == 0.0
        assert t["mfc"]["infeasible_allocation_pct"] > 0.0


def test_resume_refuses_other_settings(tmp_path):
    from semcov.core.errors import SemcovError

    assert table2.main(_args(tmp_path, 1)) == 0
    with pytest.raises(SemcovError, match="other settings"):
        table2.main(_args(tmp_path, 1, seed=5))


def test_summary_counts_exclusions_and_common_set():
    def row(p, ok, reason=None, cov=50.0, inf=10.0):
        r = {"planner": p, "ok": ok, "reason": reason}
        if ok:
            r.update(coverage_pct=cov, strict_coverage_pct=cov - 1, infeasible_allocation_pct=inf, makespan=10, runtime_s=0.01)
        return r

    planners = ["proposed", "darp"]
    records = {
        0: {"config": 0, "rows": [row("proposed", True, cov=90.0, inf=0.0), row("darp", True, cov=70.0, inf=30.0)], "class_counts": [1] * 11},
        1: {"config": 1, "rows": [row("proposed", True), row("darp", False, "disconnected_free_space")], "class_counts": [1] * 11},
        2: {"config": 2, "rows": [row("proposed", True), row("darp", False, "no_convergence")], "class_counts": [1] * 11},
        3: {"config": 3, "skipped": "no cell admitted", "rows": []},
    }
    s = table2.summarise(records, planners)
    assert s["common"] == 1 and s["common_configs"] == [0]
    assert s["skipped_no_start_cell"] == 1
    assert {(e["planner"], e["reason"]): e["count"] for e in s["exclusions"]} == {
        ("darp", "disconnected_free_space"): 1, ("darp", "no_convergence"): 1}
    assert s["table"]["darp"]["coverage_pct"] == 70.0 and s["table"]["proposed"]["infeasible_allocation_pct"] == 0.0
    md = table2.markdown(s, planners, "test machine", 1.0)
    assert "74.2" in md and "disconnected_free_space x 1" in md


def test_turn_bound_column_and_csv_keep_old_records_readable(tmp_path):
    """The 'mission time / bound with turns' column is the mean of per-configuration ratios; a record
    written before the turn-aware bound existed makes it nan (the other columns stand), and its CSV
    bound columns read nan."""
    import csv
    import math

    def row(p, mission, moves):
        return {"planner": p, "ok": True, "reason": None, "coverage_pct": 90.0, "strict_coverage_pct": 90.0,
                "infeasible_allocation_pct": 0.0, "makespan": moves, "mission_time_s": mission, "runtime_s": 0.01}

    planners = ["balanced", "balanced_steps"]
    new = {"steps": 10, "seconds": 5.0, "seconds_turns": 8.0}
    records = {
        0: {"config": 0, "rows": [row("balanced", 10.0, 14), row("balanced_steps", 12.0, 11)], "lower_bound": new},
        1: {"config": 1, "rows": [row("balanced", 12.0, 16), row("balanced_steps", 16.0, 12)], "lower_bound": dict(new)},
    }
    s = table2.summarise(records, planners)
    # per configuration 10/8 and 12/8 -> 1.375; 12/8 and 16/8 -> 1.75
    assert s["table"]["balanced"]["mission_time_over_turn_bound"] == pytest.approx(1.375)
    assert s["table"]["balanced_steps"]["mission_time_over_turn_bound"] == pytest.approx(1.75)
    assert s["table"]["balanced_steps"]["makespan_over_bound"] == pytest.approx(1.15)
    md = table2.markdown(s, planners, "test machine", 1.0)
    assert "| Mission time / bound | Mission time / bound with turns | Makespan / bound |" in md
    assert "| Balanced, steps (capability-aware, makespan in moves) |" in md and "| 14.0 | 2.80 | 1.75 | 1.15 |" in md
    del records[1]["lower_bound"]["seconds_turns"]  # an old record
    s = table2.summarise(records, planners)
    assert math.isnan(s["table"]["balanced"]["mission_time_over_turn_bound"])
    assert s["table"]["balanced"]["mission_time_over_bound"] == pytest.approx(2.2)
    assert "| 11.0 | 2.20 | nan | 1.50 |" in table2.markdown(s, planners, "test machine", 1.0)
    table2.write_csv(tmp_path / "results.csv", records)
    rows = list(csv.DictReader((tmp_path / "results.csv").open()))
    assert [(r["config"], r["planner"]) for r in rows] == [("0", "balanced"), ("0", "balanced_steps"),
                                                            ("1", "balanced"), ("1", "balanced_steps")]
    assert rows[0]["lower_bound_turns_s"] == "8.0" and rows[0]["lower_bound_s"] == "5.0" and rows[0]["lower_bound_steps"] == "10"
    assert rows[2]["lower_bound_turns_s"] == "nan" and rows[2]["lower_bound_s"] == "5.0"
