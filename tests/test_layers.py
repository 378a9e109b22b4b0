"""semcov's folders are its layers (docs/architecture.md): a module's folder alone says what it may
import. Read from the sources with `ast` (imports inside functions count: they are dependencies too):
a module imports only its own folder and folders of a lower layer, never a folder beside it on the
same layer (the stages do not know each other), and no group of modules imports itself round in a
cycle. The package root holds only subpackages and its face (`__init__.py`, `__main__.py`)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# (layer, folder, paths) from the bottom; a file belongs to the longest path it lies under
LAYERS: list[tuple[int, str, tuple[str, ...]]] = [
    (0, "core", ("semcov/core",)),
    (1, "config", ("semcov/config",)),
    (2, "maps", ("semcov/maps",)),
    (3, "planning", ("semcov/planning",)),
    (3, "dynamics", ("dynamics",)),
    (3, "perception", ("semcov/perception",)),
    (3, "sharing", ("semcov/sharing",)),
    (4, "pipeline", ("semcov/pipeline",)),
    (5, "mission", ("semcov/mission",)),
    (5, "export", ("semcov/export",)),
    (6, "run", ("semcov/run",)),
    (7, "bench", ("semcov/bench",)),
    (8, "face", ("semcov/__init__.py", "semcov/__main__.py")),
]
PACKAGE_FACE = "semcov"  # semcov/__init__.py: lazy public names, imports nothing of the project when imported


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, known: set[str], name: str | None = None) -> set[str]:
    """The project modules that `path` (module `name`, by default from its place in the tree)
    imports: `from pkg import mod` counts as pkg.mod when that is a module; relative imports resolved."""
    name = name or module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([node.module] if node.module else []))
            for a in node.names:
                out.add(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base)
    return {m for m in out if m in known} - {name}


def layer_of(path: str) -> tuple[int, str]:
    """(layer, folder) of a file, from its path (relative to the repository root) alone."""
    best = max(((len(p), layer, group) for layer, group, paths in LAYERS for p in paths
                if path == p or path.startswith(p + "/")), default=None)
    assert best is not None, f"{path} lies in no layer folder: put it in one (LAYERS, docs/architecture.md)"
    return best[1], best[2]


def project_files() -> list[Path]:
    return [p for d in ("semcov", "dynamics") for p in sorted((ROOT / d).rglob("*.py")) if "__pycache__" not in p.parts]


def project_graph() -> tuple[dict[str, set[str]], dict[str, str]]:
    """(module -> the modules it imports, module -> its path)."""
    files = project_files()
    paths = {module_name(p): p.relative_to(ROOT).as_posix() for p in files}
    known = set(paths)
    return {module_name(p): imported_modules(p, known) for p in files}, paths


def upward_imports(graph: dict[str, set[str]], paths: dict[str, str]) -> list[str]:
    """'a -> b' for every import of a folder above a's, or of another folder on a's layer. Importing
    the package face itself (`from semcov import __version__`) is no edge: it imports nothing."""
    bad = []
    for mod, deps in sorted(graph.items()):
        layer, group = layer_of(paths[mod])
        for dep in sorted(deps - {PACKAGE_FACE}):
            dep_layer, dep_group = layer_of(paths[dep])
            if dep_group != group and dep_layer >= layer:
                bad.append(f"{paths[mod]} ({group}) -> {paths[dep]} ({dep_group})")
    return bad


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_module_lies_in_a_layer_folder():
    for p in project_files():
        layer_of(p.relative_to(ROOT).as_posix())


def test_the_package_root_holds_only_folders_and_its_face():
    loose = sorted(p.name for p in (ROOT / "semcov").glob("*.py") if p.name not in ("__init__.py", "__main__.py"))
    assert loose == [], f"modules in the package root: {loose}; give each a layer folder"


def test_the_package_face_imports_nothing_of_the_project():
    graph, _ = project_graph()
    assert graph[PACKAGE_FACE] == set()


def test_no_module_imports_a_folder_above_or_beside_it():
    assert upward_imports(*project_graph()) == []


def test_no_import_cycles():
    assert cycles(project_graph()[0]) == []


def test_the_checks_see_an_upward_import_a_sideways_one_and_a_cycle():
    paths = {"semcov.core.grid": "semcov/core/grid.py", "semcov.planning.registry": "semcov/planning/registry.py",
             "dynamics.uav": "dynamics/uav.py", "semcov.sharing.wire": "semcov/sharing/wire.py",
             "semcov.maps.scenes": "semcov/maps/scenes.py", "semcov.run.report": "semcov/run/report.py",
             "semcov": "semcov/__init__.py"}
    graph = {"semcov.core.grid": {"semcov.planning.registry"}, "semcov.planning.registry": {"semcov.core.grid"},
             "dynamics.uav": {"semcov.sharing.wire", "semcov.maps.scenes"}, "semcov.sharing.wire": set(),
             "semcov.maps.scenes": set(), "semcov.run.report": {"semcov"}, "semcov": set()}
    assert upward_imports(graph, paths) == ["dynamics/uav.py (dynamics) -> semcov/sharing/wire.py (sharing)",
                                            "semcov/core/grid.py (core) -> semcov/planning/registry.py (planning)"]
    assert cycles(graph) == [["semcov.core.grid", "semcov.planning.registry"]]


@pytest.mark.parametrize("path, expected", [
    ("semcov/core/grid.py", (0, "core")),
    ("semcov/planning/baselines/darp.py", (3, "planning")),
    ("semcov/planning/balanced/__init__.py", (3, "planning")),
    ("dynamics/feasibility.py", (3, "dynamics")),
    ("semcov/pipeline/__init__.py", (4, "pipeline")),
    ("semcov/run/__main__.py", (6, "run")),
    ("semcov/__main__.py", (8, "face")),
])
def test_a_layer_is_read_from_the_path(path, expected):
    assert layer_of(path) == expected


def test_a_file_outside_every_layer_folder_is_refused():
    with pytest.raises(AssertionError, match="lies in no layer folder"):
        layer_of("semcov/loose.py")
    with pytest.raises(AssertionError, match="lies in no layer folder"):
        layer_of("semcov/corex/grid.py")  # a prefix of a folder's name is not the folder


@pytest.mark.parametrize("source, expected", [
    ("from semcov.core.plans import Plan\n", {"semcov.core.plans"}),
    ("def f():\n    from semcov.planning import registry\n", {"semcov.planning.registry"}),
    ("from . import wire\n", {"semcov.sharing.wire"}),
    ("import numpy\n", set()),
])
def test_imports_are_read_from_the_source(tmp_path, source, expected):
    probe = tmp_path / "probe.py"
    probe.write_text(source)
    known = {"semcov", "semcov.core.plans", "semcov.planning", "semcov.planning.registry", "semcov.sharing",
             "semcov.sharing.wire", "semcov.sharing.probe"}
    assert imported_modules(probe, known, "semcov.sharing.probe") == expected
