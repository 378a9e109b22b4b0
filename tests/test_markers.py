"""The automatic markers of tests/conftest.py: registered, applied, and never naming a test that is gone."""

import ast
import tomllib
from pathlib import Path

from conftest import SLOW, markers_for

TESTS = Path(__file__).resolve().parent


def test_markers_are_registered():
    config = tomllib.loads((TESTS.parent / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert {m.split(":")[0] for m in config["markers"]} == {"slow", "drake", "notebook"}


def test_every_slow_entry_names_an_existing_test():
    for entry in SLOW:
        name, _, function = entry.partition("::")
        path = TESTS / name
        assert path.is_file(), f"SLOW names {name}, which is not in tests/"
        if function:
            defined = {n.name for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.FunctionDef)}
            assert function in defined, f"SLOW names {entry}, which {name} does not define"


def test_markers_follow_imports_and_names(tmp_path):
    assert markers_for(TESTS / "test_notebooks.py", "test_notebook_executes") == {"notebook"}
    assert "drake" in markers_for(TESTS / "test_mission_dynamics_corrections.py", "x")  # imports dynamics
    assert markers_for(TESTS / "test_grid.py", "x") == set()
    lazy = tmp_path / "test_lazy.py"
    lazy.write_text("def test_x():\n    from pydrake.all import MultibodyPlant\n")
    assert markers_for(lazy, "test_x") == {"drake"}
    assert markers_for(TESTS / "test_cli.py", "test_missing_world_file") == {"slow"}
