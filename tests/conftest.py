"""Shared test helpers: reference implementations written independently of the compiled kernels,
and the automatic pytest markers (slow, drake, notebook; registered in pyproject.toml)."""

from __future__ import annotations

import ast
import functools
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st

from semcov.core.grid import SemanticGrid
from semcov.core.taxonomy import DEFAULT_PROFILES
from semcov.core.team import Robot


def reference_bfs(allowed: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Plain-Python BFS distances (-1 unreachable) for cross-checking the compiled one."""
    n_rows, n_cols = allowed.shape
    dist = np.full(allowed.shape, -1, dtype=np.int64)
    if not allowed[start]:
        return dist
    dist[start] = 0
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
            if 0 <= rr < n_rows and 0 <= cc < n_cols and allowed[rr, cc] and dist[rr, cc] < 0:
                dist[rr, cc] = dist[r, c] + 1
                queue.append((rr, cc))
    return dist


@st.composite
def grids_and_teams(draw, max_side: int = 12, max_robots: int = 4):
    """A random grid (classes -1..9) and a team whose starts lie on cells their own sets admit."""
    rows = draw(st.integers(1, max_side))
    cols = draw(st.integers(1, max_side))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    weights = np.array([1, 1, 1, 1, 1, 1, 1, 7, 1.5, 1.5, 0.5])  # unknown, classes 0..9
    classes = rng.choice(np.arange(-1, 10), size=(rows, cols), p=weights / weights.sum())
    # make sure class 6 (admitted by both default profiles) appears so starts exist
    classes[rng.integers(rows), rng.integers(cols)] = 6
    grid = SemanticGrid(classes.astype(np.int16))
    n = draw(st.integers(1, max_robots))
    team = []
    for i in range(n):
        kind = draw(st.sampled_from(["ground", "uav", "custom"]))
        caps = DEFAULT_PROFILES.get(kind) or frozenset(draw(st.sets(st.integers(0, 9), min_size=1, max_size=6)) | {6})
        cells = np.argwhere(grid.admitted(caps))
        r, c = cells[draw(st.integers(0, len(cells) - 1))]
        team.append(Robot(f"r{i}", "quadruped" if kind == "ground" else "uav", (int(r), int(c)), frozenset(caps)))
    return grid, team


def reference_coverage(allowed: np.ndarray, region: np.ndarray, start: tuple[int, int]) -> list[tuple[int, int]]:
    """Plain-Python greedy coverage with the documented tie-breaks (nearest uncovered target by
    Manhattan distance, ties to the smallest (row, col); A* ordered by (f, h, row-major index))."""
    import heapq

    n_rows, n_cols = allowed.shape
    todo = {tuple(map(int, c)) for c in np.argwhere(region & allowed)}
    todo.discard(start)
    path, cur = [start], start
    while todo:
        target = min(todo, key=lambda t: (abs(t[0] - cur[0]) + abs(t[1] - cur[1]), t))
        h = lambda c, target=target: abs(c[0] - target[0]) + abs(c[1] - target[1])  # noqa: E731
        g, parent, heap = {cur: 0}, {cur: None}, [(h(cur), h(cur), cur[0] * n_cols + cur[1])]
        while heap:
            f, hh, idx = heapq.heappop(heap)
            cell = divmod(idx, n_cols)
            if f > g[cell] + h(cell):
                continue
            if cell == target:
                break
            r, c = cell
            for nb in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= nb[0] < n_rows and 0 <= nb[1] < n_cols and allowed[nb] and g[cell] + 1 < g.get(nb, 1 << 60):
                    g[nb], parent[nb] = g[cell] + 1, cell
                    heapq.heappush(heap, (g[nb] + h(nb), h(nb), nb[0] * n_cols + nb[1]))
        if target not in parent:
            todo.discard(target)
            continue
        segment, cell = [], target
        while cell != cur:
            segment.append(cell)
            cell = parent[cell]
        for cell in reversed(segment):
            path.append(cell)
            todo.discard(cell)
        cur = target
    return path


# --- markers ------------------------------------------------------------------------------------
# drake:    the test file imports pydrake or the dynamics package (anywhere in the file, function
#           bodies included), or is one of the tests/test_dynamics_*.py files.
# notebook: tests/test_notebooks.py (executes every notebook).
# slow:     the tests below, by file or file::function (every parametrisation), picked from
#           `pytest --durations=0` and `--durations=40` on the fast lane; the seconds in brackets
#           are wall time on the 2-core machine while other work loaded it (load 3-5), about twice
#           what it takes alone.
# `make test` runs all of them; `make test-fast` deselects the three markers.
DRAKE_MODULES = frozenset({"pydrake", "dynamics"})
NOTEBOOK_FILES = frozenset({"test_notebooks.py"})
SLOW: frozenset[str] = frozenset({
    "test_bench_table2.py::test_local_and_ray_give_identical_results",  # starts a Ray cluster [232 s]
    "test_bench_table2.py::test_sweep_resumes_without_recomputing",  # two sweeps [7 s]
    "test_bench_table2.py::test_resume_refuses_other_settings",  # [2 s, but the fast lane is at 60 s]
    "test_mission_bench.py::test_faults_bench_small",  # grounded plan + fault sweep [120 s]
    "test_mission_bench.py::test_closedloop_bench_small",  # [17 s]
    "test_mission_closedloop.py::test_default_truth_world_closed_loop",  # grounds the replans (Drake) [102 s]
    "test_mission_closedloop.py::test_run_cli_reports_closed_loop",  # [37 s]
    # every example world grounded (Drake) [32-95 s each]; the other tests start `python -m
    # semcov.run` (3-4 s of imports each) [5-20 s each]
    "test_cli.py",
    "test_sharing_zenoh.py",  # server and agent processes over loopback Zenoh [7-95 s each]
    "test_perception_model.py::test_short_training_run_lowers_the_loss",  # [49 s]
    "test_baselines_lsmcpp.py::test_lsmcpp_never_worse_than_mfc_and_covers",  # [23 s]
    "test_sharing_wire.py::test_fuzz_roundtrip_and_single_byte_mutations",  # [7.6 s]
    "test_sharing_payload.py::test_cli_prints_table",  # a subprocess [6.8 s]
})


@functools.cache
def _imported_roots(path: Path) -> frozenset[str]:
    """Top-level names of every module the file imports (statically, at any depth)."""
    try:
        tree = ast.parse(path.read_text(), filename=str(path))
    except (OSError, SyntaxError):
        return frozenset()
    roots: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return frozenset(roots)


def markers_for(path: Path, function: str) -> set[str]:
    """The automatic markers of test `function` (without its parametrisation) in file `path`."""
    marks = set()
    if path.name.startswith("test_dynamics_") or _imported_roots(path) & DRAKE_MODULES:
        marks.add("drake")
    if path.name in NOTEBOOK_FILES:
        marks.add("notebook")
    if path.name in SLOW or f"{path.name}::{function}" in SLOW:
        marks.add("slow")
    return marks


# Order: the files that take longest start first (longest-processing-time scheduling), so the two
# xdist workers of `make test` (--dist loadfile --no-loadscope-reorder) finish together instead of
# one waiting on a long file handed out last. Seconds of each file from `pytest --durations=0` on
# the quiet 2-core machine (2026-12-18); unlisted files follow in collection order.
FILE_SECONDS: dict[str, float] = {
    "test_dynamics_validation.py": 130, "test_notebooks.py": 260, "test_sharing_zenoh.py": 225, "test_cli.py": 175,
    "test_dynamics_walk.py": 100, "test_bench_table2_ray.py": 80, "test_packaging.py": 80, "test_mission_bench.py": 75,
    "test_export_replan.py": 50, "test_mission_closedloop.py": 33, "test_bench_table2.py": 30, "test_export_replay.py": 30,
    "test_dynamics_determinism.py": 26, "test_bench_table2_warm.py": 21, "test_perception_model.py": 20,
    "test_perception_styles.py": 20, "test_dynamics_grounding.py": 16, "test_mission_dynamics_corrections.py": 15,
}


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda item: -FILE_SECONDS.get(Path(str(item.path)).name, 0.0))  # stable: a file's tests keep their order
    for item in items:
        function = getattr(item, "originalname", None) or item.name.split("[")[0]
        for mark in sorted(markers_for(Path(str(item.path)), function)):
            item.add_marker(getattr(pytest.mark, mark))
