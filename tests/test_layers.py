"""semcov's layers point one way (docs/architecture.md): read from the sources with `ast`, no module
imports a layer above its own, no stage package imports another stage package, and no group of
modules imports itself round in a cycle. Imports inside functions count: they are dependencies too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# (layer, group, module prefixes) from the bottom; a module belongs to the longest prefix it matches
LAYERS: list[tuple[int, str, tuple[str, ...]]] = [
    (0, "core", ("semcov.errors", "semcov.taxonomy", "semcov.grid", "semcov.team", "semcov.plans", "semcov.gridsearch",
                 "semcov.frames", "semcov.scenes", "semcov.movingai")),
    (1, "config", ("semcov.config", "semcov.world")),
    (2, "perception", ("semcov.perception",)),
    (2, "planning", ("semcov.coverage", "semcov.decompose", "semcov.planners", "semcov.planners_balanced", "semcov.baselines",
                     "semcov.metrics", "semcov.viz")),
    (2, "dynamics", ("dynamics",)),
    (2, "sharing", ("semcov.sharing",)),
    (3, "pipeline", ("semcov.pipeline",)),
    (4, "mission", ("semcov.mission",)),
    (5, "top", ("semcov", "semcov.api", "semcov.run", "semcov.report", "semcov.execute", "semcov.cli", "semcov.bench",
                "semcov.export")),
]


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


def layer_of(module: str) -> tuple[int, str]:
    best = max(((len(p), layer, group) for layer, group, prefixes in LAYERS for p in prefixes
                if module == p or module.startswith(p + ".")), default=None)
    assert best is not None, f"{module} is in no layer: add it to LAYERS (and docs/architecture.md)"
    return best[1], best[2]


def project_graph() -> dict[str, set[str]]:
    files = [p for d in ("semcov", "dynamics") for p in sorted((ROOT / d).rglob("*.py")) if "__pycache__" not in p.parts]
    known = {module_name(p) for p in files}
    return {module_name(p): imported_modules(p, known) for p in files}


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """'a -> b' for every import of a higher layer, or of another package of the same stage layer."""
    bad = []
    for mod, deps in graph.items():
        layer, group = layer_of(mod)
        for dep in sorted(deps):
            dep_layer, dep_group = layer_of(dep)
            if dep_layer > layer or (dep_layer == layer and dep_group != group and layer == 2):
                bad.append(f"{mod} ({group}) -> {dep} ({dep_group})")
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


def test_every_module_has_a_layer():
    for mod in project_graph():
        layer_of(mod)


def test_no_module_imports_a_layer_above_it():
    assert upward_imports(project_graph()) == []


def test_no_import_cycles():
    assert cycles(project_graph()) == []


def test_the_checks_see_an_upward_import_and_a_cycle(tmp_path):
    graph = {"semcov.grid": {"semcov.planners"}, "semcov.planners": {"semcov.grid"}, "dynamics.uav": {"semcov.sharing.wire"},
             "semcov.sharing.wire": set()}
    assert upward_imports(graph) == ["semcov.grid (core) -> semcov.planners (planning)",
                                     "dynamics.uav (dynamics) -> semcov.sharing.wire (sharing)"]
    assert cycles(graph) == [["semcov.grid", "semcov.planners"]]


@pytest.mark.parametrize("source, expected", [
    ("from semcov.plans import Plan\n", {"semcov.plans"}),
    ("def f():\n    from semcov import planners\n", {"semcov.planners"}),
    ("from . import wire\n", {"semcov.sharing.wire"}),
    ("import numpy\n", set()),
])
def test_imports_are_read_from_the_source(tmp_path, source, expected):
    probe = tmp_path / "probe.py"
    probe.write_text(source)
    known = {"semcov", "semcov.plans", "semcov.planners", "semcov.sharing", "semcov.sharing.wire", "semcov.sharing.probe"}
    assert imported_modules(probe, known, "semcov.sharing.probe") == expected
