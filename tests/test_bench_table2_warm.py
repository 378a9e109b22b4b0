"""`python -m semcov.bench warm` (run by `make setup`): after it, planning compiles nothing.

Each subprocess gets a fresh `NUMBA_CACHE_DIR`, so the test sees exactly what numba writes: the
warm run fills it, and a later process that plans and scores the same way adds no compiled entry
(`.nbc`) and no index (`.nbi`) to it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from semcov.bench.__main__ import main as bench_main

ROOT = Path(__file__).resolve().parents[1]

PLAN = """
from semcov.bench.executors import evaluate_config
rec = evaluate_config(3, 0, ["boustrophedon"], {})
assert all(row["ok"] for row in rec["rows"]), rec
print("planned")
"""


def _cache(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc")}


def _run(argv: list[str], cache: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    return subprocess.run([sys.executable, *argv], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)


@pytest.mark.slow
def test_warm_cache_leaves_nothing_to_compile(tmp_path):
    cache = tmp_path / "numba"
    warm = _run(["-m", "semcov.bench", "warm", "--planners", "boustrophedon"], cache)
    assert warm.returncode == 0, warm.stderr
    assert "boustrophedon: first plan" in warm.stdout
    filled = _cache(cache)
    assert any(f.endswith(".nbc") for f in filled)  # kernels were compiled into this folder
    again = _run(["-c", PLAN], cache)
    assert again.returncode == 0 and "planned" in again.stdout, again.stderr
    assert _cache(cache) == filled  # nothing new compiled
    # without the warm run, the same plan compiles into an empty cache
    cold = tmp_path / "cold"
    first = _run(["-c", PLAN], cold)
    assert first.returncode == 0, first.stderr
    assert any(f.endswith(".nbc") for f in _cache(cold))


def test_warm_refuses_unknown_planners_and_bad_counts(capsys):
    assert bench_main(["warm", "--planners", "proposed,nope"]) == 2
    assert "unknown planners ['nope']" in capsys.readouterr().err
    assert bench_main(["warm", "--max-configs", "0"]) == 2
    assert "--max-configs: expected at least 1, got 0" in capsys.readouterr().err
