"""Closed-loop replans record their route in plan.json, and the MCAP export's replan Paths carry it.

Checked on the default closed-loop world (worlds/default_truth.yaml) run through the CLI. Where
each route must start is derived from the simulator's clock, not from the code under test: the
loop ticks at `sharing.f_hz`, a robot moves one cell along its route on every `f_hz /
speed_cells_per_s`-th tick (tick 0 included), and replans happen within a tick before the moves of
that tick. So between a replan at tick a and the robot's next replan at tick b it has taken the
moves of the ticks in [a, b) that are multiples of that period, along the route replan a gave it
(before its first replan: along plan.json's coverage path), and stands still at the route's end.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from test_export_mcap import read_back, replans_within_a_cell

ROOT = Path(__file__).resolve().parents[1]
WORLD = ROOT / "worlds/default_truth.yaml"


def _run(tmp_path: Path, *flags: str) -> Path:
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "semcov.run", str(WORLD), "--no-figures", "--mcap", "--out", str(out), *flags],
                         capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    return out


def _check_routes(out: Path) -> None:
    doc = json.loads((out / "plan.json").read_text())
    sharing = yaml.safe_load(WORLD.read_text())["sharing"]
    f_hz, speed = float(sharing["f_hz"]), float(sharing["speed_cells_per_s"])
    period = max(1, round(f_hz / speed))
    log = doc["mission"]["replan_log"]
    assert len(log) == doc["mission"]["replans"] > 0
    last = {r["name"]: (0, [tuple(c) for c in r["path"]]) for r in doc["robots"]}  # tick 0: at the start of its path
    shape = (len(doc["grid"]["classes"]), len(doc["grid"]["classes"][0]))
    stays = 0
    for e in log:
        route = [tuple(c) for c in e["route"]]
        assert route, e
        assert all(0 <= r < shape[0] and 0 <= c < shape[1] for r, c in route)
        steps = [abs(a[0] - b[0]) + abs(a[1] - b[1]) for a, b in zip(route, route[1:])]
        assert all(s <= 1 for s in steps), (e["robot"], e["t_s"], steps)  # 4-connected: no jump, no diagonal
        stays += steps.count(0)
        tick = round(e["t_s"] * f_hz)
        assert tick == pytest.approx(e["t_s"] * f_hz, abs=1e-6)
        a, prev = last[e["robot"]]
        moves = sum(1 for k in range(a, tick) if k % period == 0)
        assert route[0] == prev[min(moves, len(prev) - 1)], (e["robot"], e["t_s"])
        last[e["robot"]] = (tick, route)

    msgs, _, _, meta = read_back(out / "mission.mcap")
    assert meta["semcov"]["replan_routes"] == "recorded"
    n_rows = shape[0]
    cell = float(doc["grid"]["cell_size_m"])
    for name in {e["robot"] for e in log}:
        paths = msgs[f"/semcov/{name}/replan"]
        mine = [e for e in log if e["robot"] == name]
        assert len(paths) == len(mine)
        for (t_ns, path), e in zip(paths, mine):  # same order: both sorted by time, stable
            assert t_ns == round(e["t_s"] * 1e9)
            assert len(path.poses) == len(e["route"])
            got = [(p.pose.position.x, p.pose.position.y) for p in path.poses]
            assert got == pytest.approx([((c + 0.5) * cell, (n_rows - r - 0.5) * cell) for r, c in e["route"]])
    # one clock: each replan's first pose is within one cell of the robot's pose at its stamp, and
    # the export's replay of the executed moves met every logged replan on its cell
    dist = replans_within_a_cell(msgs, cell)
    assert len(dist) == len(log) and max(dist) <= cell
    assert all(" 0 replans off the replayed cell" in part for part in meta["semcov"]["executed_timeline"].split(";"))
    # the duplicates are splice_route's: a detour into a cell that became blocked and back leaves
    # the cell before it twice in a row (the robot waits one move there); never more than a few
    assert stays <= len(log)


@pytest.mark.slow
def test_replan_routes_capability_only(tmp_path):
    """Closed loop with capability constraints only (`--no-dynamics`, ~13 s)."""
    _check_routes(_run(tmp_path, "--no-dynamics"))


@pytest.mark.slow
@pytest.mark.drake
def test_replan_routes_grounded(tmp_path):
    """Grounded run: replanned routes pass the dynamics check (~35 s with a warm grounding cache)."""
    _check_routes(_run(tmp_path))
