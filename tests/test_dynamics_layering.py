"""`dynamics` judges and never plans: read from its sources, it imports nothing of the planners,
the baselines, the pipeline, the mission or the sharing protocol (only the bottom layer of semcov:
core types, errors and the world schema)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ALLOWED = {"semcov.errors", "semcov.grid", "semcov.plan", "semcov.team", "semcov.taxonomy", "semcov.world"}


def _semcov_imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "semcov"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "semcov":
            out.add(node.module)
    return out


def test_dynamics_imports_no_planner_mission_or_sharing_module():
    found = {p.name: _semcov_imports(p) for p in sorted((ROOT / "dynamics").glob("*.py"))}
    assert found, "no dynamics sources found"
    bad = {name: sorted(mods - ALLOWED) for name, mods in found.items() if mods - ALLOWED}
    assert bad == {}


def test_the_check_sees_an_upward_import(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("import numpy\nfrom semcov.planners import plan_capability_aware\nfrom semcov.grid import SemanticGrid\n")
    assert _semcov_imports(probe) - ALLOWED == {"semcov.planners"}
