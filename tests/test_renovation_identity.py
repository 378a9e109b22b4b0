"""Behaviour identity across a reorganisation of the modules (issue 25): plans, grounding verdicts,
figures and a slice of the Table II sweep hash to the digests in tests/data/renovation_digests.json,
which were computed from the code before any module moved.

Only names that stay valid when modules move are used: the CLIs (`python -m semcov.run`,
`python -m semcov.bench table2`) in subprocesses, and the public `semcov` API. Worlds with a `truth:`
section (closed loop, wire bytes) are left out: their outputs may change for other reasons; so are
timings, versions, cache counters and file paths. Caches are off (SEMCOV_GROUNDING_CACHE,
SEMCOV_SEGMENTATION_CACHE), so every verdict and segmentation is computed, not read back.

Regenerate the digests (only when a change of behaviour is intended, and say so in the commit):
    .venv/bin/python tests/test_renovation_identity.py --write
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DIGESTS = ROOT / "tests" / "data" / "renovation_digests.json"

# (world file, with motion grounding): worlds without a `truth:` section that run in seconds
WORLDS = [("default.yaml", True), ("river_crossing.yaml", True), ("dynamics_rubble_gap.yaml", True),
          ("aerial_block.yaml", False)]
TABLE2 = ["--configs", "4", "--seed", "0", "--workers", "1", "--no-progress", "--lsmcpp-iterations", "200",
          "--planners", "proposed,balanced,balanced_steps,darp,boustrophedon,lsmcpp,mfc"]
API_WORLD = "river_crossing.yaml"

# subprocesses ground three worlds with OMPL + Drake (about 20-25 s on the loaded 2-core machine)
pytestmark = [pytest.mark.slow, pytest.mark.drake]


def _sha(value) -> str:
    """SHA-256 (hex) of a JSON value, keys sorted (floats by repr: bit-exact)."""
    return hashlib.sha256(json.dumps(value, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def _env() -> dict[str, str]:
    return dict(os.environ, SEMCOV_GROUNDING_CACHE="off", SEMCOV_SEGMENTATION_CACHE="off", PYTHONHASHSEED="0")


def _plan_part(doc: dict) -> dict:
    """What a plan is: grid, robots' paths, assignment and metrics (no planning time)."""
    metrics = {k: v for k, v in doc["metrics"].items() if k != "runtime_s"}
    robots = [{k: r[k] for k in ("name", "platform", "start", "capabilities", "path")} for r in doc["robots"]]
    return {"planner": doc["planner"], "seed": doc["seed"], "grid": doc["grid"], "robots": robots,
            "assignment": doc["assignment"], "metrics": metrics}


def _verdict_part(doc: dict) -> dict | None:
    """Grounding: rounds, removed cells, per-robot verdicts and transitions (no stats: timings, cache)."""
    dyn = doc.get("dynamics")
    return None if dyn is None else {k: v for k, v in dyn.items() if k != "stats"}


def _table2_part(results_jsonl: Path) -> list:
    records = [json.loads(line) for line in results_jsonl.read_text().splitlines()[1:]]
    out = []
    for rec in sorted(records, key=lambda r: r["config"]):
        rows = [{k: v for k, v in row.items() if k != "runtime_s"} for row in rec["rows"]]
        out.append({"config": rec["config"], "seed": rec["seed"], "scene_seed": rec["scene_seed"],
                    "class_counts": rec["class_counts"], "starts": rec["starts"], "lower_bound": rec["lower_bound"],
                    "rows": rows})
    return out


def _api_part() -> dict:
    """Every registered planner through the public API on one inline world (no grounding)."""
    import semcov

    world = semcov.load_world(ROOT / "worlds" / API_WORLD)
    out = {}
    for name in semcov.planner_names():
        plan = semcov.plan(world, planner=name, seed=0)
        metrics = {k: v for k, v in json.loads(json.dumps(semcov.evaluate(world, plan).__dict__, default=_plain)).items()
                   if k != "runtime_s"}
        out[name] = _sha({"paths": [p.tolist() for p in plan.paths], "assignment": plan.assignment().tolist(),
                          "metrics": metrics})
    return out


def _plain(x):
    return x.tolist() if hasattr(x, "tolist") else str(x)


def compute_digests() -> dict:
    """Run the CLIs (in parallel subprocesses) and the API; return the digests by name."""
    env = _env()
    with tempfile.TemporaryDirectory(prefix="semcov-identity-") as tmp:
        tmp_path = Path(tmp)
        procs = []
        for world, dynamics in WORLDS:
            cmd = [sys.executable, "-m", "semcov.run", str(ROOT / "worlds" / world), "--out", str(tmp_path / world)]
            if not dynamics:
                cmd.append("--no-dynamics")
            procs.append((world, subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                                  stderr=subprocess.PIPE, text=True)))
        t2 = subprocess.Popen([sys.executable, "-m", "semcov.bench", "table2", *TABLE2, "--out", str(tmp_path / "t2")],
                              cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        digests: dict = {"plans": {}, "verdicts": {}, "figures": {}}
        digests["api"] = _api_part()
        for world, proc in procs:
            _, err = proc.communicate(timeout=300)
            assert proc.returncode == 0, f"semcov.run {world}: exit {proc.returncode}\n{err[-2000:]}"
            doc = json.loads((tmp_path / world / "plan.json").read_text())
            digests["plans"][world] = _sha(_plan_part(doc))
            verdicts = _verdict_part(doc)
            if verdicts is not None:
                digests["verdicts"][world] = _sha(verdicts)
            for png in sorted((tmp_path / world).glob("*.png")):
                digests["figures"][f"{world}/{png.name}"] = hashlib.sha256(png.read_bytes()).hexdigest()
        _, err = t2.communicate(timeout=300)
        assert t2.returncode == 0, f"semcov.bench table2: exit {t2.returncode}\n{err[-2000:]}"
        digests["table2"] = _sha(_table2_part(tmp_path / "t2" / "results.jsonl"))
    return digests


@pytest.fixture(scope="module")
def digests() -> dict:
    return compute_digests()


@pytest.mark.parametrize("section", ["plans", "verdicts", "figures", "table2", "api"])
def test_outputs_match_the_digests_from_before_the_move(digests, section):
    expected = json.loads(DIGESTS.read_text())[section]
    assert digests[section] == expected, f"{section} changed: " + (
        ", ".join(k for k in sorted(set(expected) | set(digests[section]))
                  if expected.get(k) != digests[section].get(k)) if isinstance(expected, dict) else section)


def test_the_digests_cover_grounding_figures_and_every_planner():
    stored = json.loads(DIGESTS.read_text())
    assert "default.yaml" in stored["verdicts"]  # the default world is grounded
    assert set(stored["plans"]) == {w for w, _ in WORLDS}
    assert len(stored["figures"]) >= 3 * len(WORLDS)
    assert len(stored["api"]) >= 6


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_renovation_identity.py --write")
    DIGESTS.parent.mkdir(parents=True, exist_ok=True)
    DIGESTS.write_text(json.dumps(compute_digests(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {DIGESTS}")
