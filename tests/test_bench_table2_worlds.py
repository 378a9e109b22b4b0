"""`python -m semcov.bench table2 --worlds DIR`: every planner on a folder of the user's world files.

Expected values come from planning each world directly (`load_world` + `make_plan` with the world's
seed) and scoring the plans here with plain numpy (makespan: longest walk in moves; coverage: known
cells allocated to a robot whose capability set admits them, over known cells)."""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from semcov.bench import table2
from semcov.bench.__main__ import main as bench_main
from semcov.planning.registry import make_plan
from semcov.maps.sources import load_world

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "tests" / "data" / "table2_worlds"
PLANNERS = list(table2.PLANNERS)
ITER = 200  # LS-MCPP iterations, as in tests/test_bench_table2.py

INLINE = {
    "name": "inline ford",
    "seed": 7,
    "cell_size_m": 2.5,
    "map": {"inline": [
        [6, 6, 6, 0, 6, 6, 8, 6],
        [6, 1, 6, 0, 6, 1, 1, 6],
        [6, 1, 6, 0, 6, 6, 6, 6],
        [6, 6, 6, 0, 0, 6, -1, 6],
        [8, 8, 6, 6, 0, 6, 6, 6],
        [6, 6, 6, 6, 0, 6, 2, 6],
    ]},
    "robots": [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
               {"name": "hawk", "platform": "uav", "start": [5, 7], "capabilities": "uav"}],
}
ISLANDS = {
    "name": "islands",
    "seed": 2,
    "cell_size_m": 1.5,
    "map": {"movingai": {"path": "islands.map", "classes": {"T": "tree"}}},
    "robots": [{"name": "spot", "platform": "quadruped", "start": [4, 0], "capabilities": "ground"},
               {"name": "hawk", "platform": "uav", "start": [0, 13], "capabilities": "uav"},
               {"name": "spot-2", "platform": "quadruped", "start": [9, 3], "capabilities": "ground"}],
}


def _args(out: Path, *argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    table2.add_arguments(parser)
    return parser.parse_args(["--out", str(out), "--workers", "1", "--no-progress", "--lsmcpp-iterations", str(ITER), *argv])


def _folder(tmp_path: Path) -> Path:
    folder = tmp_path / "worlds"
    folder.mkdir()
    shutil.copy(ROOT / "worlds" / "movingai_islands.map", folder / "islands.map")
    (folder / "islands.yaml").write_text(yaml.safe_dump(ISLANDS))
    (folder / "ford.yaml").write_text(yaml.safe_dump(INLINE))
    (folder / "notes.txt").write_text("not a world")
    return folder


def _direct(world_file: Path, planner: str) -> tuple[int, float]:
    """(makespan in moves, coverage %) of `planner` on the world, computed here."""
    world = load_world(world_file)
    params = {"iterations": ITER} if planner == "lsmcpp" else {}
    plan = make_plan(world.grid, list(world.team), planner, seed=world.seed, **params)
    makespan = max(len(p) - 1 for p in plan.paths)
    classes = world.grid.classes
    known = classes >= 0
    good = np.zeros(classes.shape, bool)
    for i, robot in enumerate(world.team):
        good |= plan.allocation[i] & np.isin(classes, sorted(robot.capabilities))
    return makespan, 100.0 * (good & known).sum() / known.sum()


def _csv(out: Path) -> dict[tuple[str, str], dict]:
    with (out / "results.csv").open() as fh:
        return {(r["world"], r["planner"]): r for r in csv.DictReader(fh)}


def test_worlds_folder_gives_the_planners_own_results(tmp_path):
    folder = _folder(tmp_path)
    out = tmp_path / "out"
    assert table2.main(_args(out, "--worlds", str(folder))) == 0
    rows = _csv(out)
    assert {w for w, _ in rows} == {"ford.yaml", "islands.yaml"}  # notes.txt is no world
    for world in ("ford.yaml", "islands.yaml"):
        for p in PLANNERS:
            row = rows[(world, p)]
            makespan, coverage = _direct(folder / world, p)
            assert row["ok"] == "True", (world, p, row["reason"])
            assert int(float(row["makespan"])) == makespan, (world, p)
            assert float(row["coverage_pct"]) == pytest.approx(coverage, abs=1e-9), (world, p)
    # the capability-aware planners cover every known cell some capable robot admits (both maps
    # are connected for their profiles), the blind boustrophedon does not
    assert float(rows[("islands.yaml", "proposed")]["coverage_pct"]) == pytest.approx(100.0)
    assert float(rows[("islands.yaml", "boustrophedon")]["infeasible_allocation_pct"]) > 0.0
    md = (out / "table2.md").read_text()
    assert "Table II on 2 worlds" in md and "| islands.yaml | 10 x 14 | Proposed" in md
    assert "Paper coverage" not in md  # the paper's 20 x 20 figures do not apply to users' maps
    summary = json.loads((out / "results.json").read_text())["summary"]
    assert summary["common"] == 2 and summary["common_configs"] == ["ford.yaml", "islands.yaml"]
    mean = np.mean([_direct(folder / w, "balanced")[0] for w in ("ford.yaml", "islands.yaml")])
    assert summary["table"]["balanced"]["makespan"] == pytest.approx(mean)
    assert (out / "table2.png").stat().st_size > 0


def test_shipped_movingai_worlds_plan(tmp_path):
    out = tmp_path / "out"
    assert table2.main(_args(out, "--worlds", str(SHIPPED), "--planners", "proposed,balanced")) == 0
    rows = _csv(out)
    assert sorted({w for w, _ in rows}) == ["maze.yaml", "rooms.yaml"]
    for (world, p), row in rows.items():
        assert row["ok"] == "True"
        assert float(row["infeasible_allocation_pct"]) == 0.0
        assert (int(float(row["makespan"])), float(row["coverage_pct"])) == pytest.approx(_direct(SHIPPED / world, p))


def test_rerun_recomputes_only_new_or_changed_worlds(tmp_path, monkeypatch):
    folder = _folder(tmp_path)
    out = tmp_path / "out"
    argv = ("--worlds", str(folder), "--planners", "proposed,boustrophedon")
    assert table2.main(_args(out, *argv)) == 0
    seen: list[str] = []
    real = table2.run_jobs

    def spy(jobs, *a, **k):
        seen.extend(j.name for j in jobs)
        return real(jobs, *a, **k)

    monkeypatch.setattr(table2, "run_jobs", spy)
    assert table2.main(_args(out, *argv)) == 0
    assert seen == []  # nothing changed: all resumed
    first = _csv(out)
    # a robot moved in the world file: that world only
    doc = dict(INLINE, robots=[INLINE["robots"][0], {**INLINE["robots"][1], "start": [0, 7]}])
    (folder / "ford.yaml").write_text(yaml.safe_dump(doc))
    assert table2.main(_args(out, *argv)) == 0
    assert seen == ["ford.yaml"]
    assert _csv(out)[("islands.yaml", "proposed")]["makespan"] == first[("islands.yaml", "proposed")]["makespan"]
    # the .map file edited (the world file unchanged): that world only
    seen.clear()
    text = (folder / "islands.map").read_text()
    (folder / "islands.map").write_text(text.replace("TT....\n", "......\n", 1))
    assert table2.main(_args(out, *argv)) == 0
    assert seen == ["islands.yaml"]
    # a new world file
    seen.clear()
    (folder / "ford2.yaml").write_text(yaml.safe_dump(dict(INLINE, seed=8)))
    assert table2.main(_args(out, *argv)) == 0
    assert seen == ["ford2.yaml"]
    assert sorted({w for w, _ in _csv(out)}) == ["ford.yaml", "ford2.yaml", "islands.yaml"]


def _exit(argv: list[str], capsys) -> tuple[int, str]:
    rc = bench_main(["table2", "--no-progress", "--workers", "1", *argv])
    return rc, capsys.readouterr().err


def test_bad_worlds_folders_exit_2_naming_what_is_wrong(tmp_path, capsys):
    out = str(tmp_path / "out")
    rc, err = _exit(["--worlds", str(tmp_path / "nowhere"), "--out", out], capsys)
    assert rc == 2 and "nowhere: no such directory" in err
    (tmp_path / "file.yaml").write_text(yaml.safe_dump(INLINE))
    rc, err = _exit(["--worlds", str(tmp_path / "file.yaml"), "--out", out], capsys)
    assert rc == 2 and "file.yaml: not a directory" in err
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "readme.md").write_text("no worlds here")
    rc, err = _exit(["--worlds", str(empty), "--out", out], capsys)
    assert rc == 2 and "no world files" in err and "empty" in err
    # one good world, one whose robot starts on a wall of the MovingAI map
    folder = _folder(tmp_path)
    bad = dict(ISLANDS, robots=[{"name": "spot", "platform": "quadruped", "start": [4, 11], "capabilities": "ground"}])
    (folder / "walled.yaml").write_text(yaml.safe_dump(bad))
    rc, err = _exit(["--worlds", str(folder), "--out", out], capsys)
    assert rc == 2 and "walled.yaml" in err and "robots" in err
    # a world naming a map file that is not there
    (folder / "walled.yaml").write_text(yaml.safe_dump(dict(ISLANDS, map={"movingai": {"path": "gone.map"}})))
    rc, err = _exit(["--worlds", str(folder), "--out", out], capsys)
    assert rc == 2 and "walled.yaml" in err and "gone.map" in err
    assert not (tmp_path / "out").exists()  # nothing ran


@pytest.mark.parametrize("extra, what", [
    (["--configs", "10"], "--configs"),
    (["--seed", "0"], "--seed"),  # even the default value, given explicitly
    (["--configs", "5", "--seed", "1"], "--configs and --seed"),
])
def test_sweep_options_with_worlds_are_refused(tmp_path, capsys, extra, what):
    rc, err = _exit(["--worlds", str(SHIPPED), "--out", str(tmp_path / "out"), *extra], capsys)
    assert rc == 2 and f"--worlds: {what} cannot apply" in err


def test_address_without_ray_is_refused(tmp_path, capsys):
    rc, err = _exit(["--configs", "1", "--address", "127.0.0.1:6379", "--out", str(tmp_path / "out")], capsys)
    assert rc == 2 and "--address: applies only with --executor ray" in err


def test_worlds_results_do_not_mix_with_a_sweep(tmp_path, capsys):
    out = tmp_path / "out"
    assert table2.main(_args(out, "--configs", "1", "--planners", "proposed")) == 0
    rc, err = _exit(["--worlds", str(SHIPPED), "--planners", "proposed", "--out", str(out)], capsys)
    assert rc == 2 and "other settings" in err


def test_every_file_map_source_loads_relative_to_its_world(tmp_path):
    import cv2

    folder = tmp_path / "worlds"
    (folder / "maps").mkdir(parents=True)
    classes = np.array(INLINE["map"]["inline"], dtype=np.int64)
    np.save(folder / "maps" / "ford.npy", classes)
    labels = np.kron(np.where(classes < 0, 0, classes), np.ones((4, 4), dtype=np.int64)).astype(np.uint8)
    cv2.imwrite(str(folder / "maps" / "ford_mask.png"), labels)
    docs = {
        "npy.yaml": dict(INLINE, map={"npy": "maps/ford.npy"}),
        "mask.yaml": dict(INLINE, map={"mask": {"path": "maps/ford_mask.png", "rows": 6, "cols": 8}}),
        "scene.yaml": dict(INLINE, map={"scene": {"rows": 12, "cols": 12, "seed": 4}},
                           robots=[{"name": "hawk", "platform": "uav", "start": [0, 0], "capabilities": list(range(10))}]),
    }
    for name, doc in docs.items():
        (folder / name).write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    assert table2.main(_args(out, "--worlds", str(folder), "--planners", "proposed,balanced")) == 0
    rows = _csv(out)
    assert sorted({w for w, _ in rows}) == ["mask.yaml", "npy.yaml", "scene.yaml"]
    for (world, p), row in rows.items():
        assert row["ok"] == "True"
        assert (int(float(row["makespan"])), float(row["coverage_pct"])) == pytest.approx(_direct(folder / world, p))
    assert rows[("npy.yaml", "proposed")]["makespan"] == _csv_inline(tmp_path)


def _csv_inline(tmp_path: Path) -> str:
    """Makespan of the proposed planner on the same map given inline (the npy world's twin)."""
    folder = tmp_path / "inline"
    folder.mkdir()
    (folder / "ford.yaml").write_text(yaml.safe_dump(INLINE))
    assert table2.main(_args(tmp_path / "out_inline", "--worlds", str(folder), "--planners", "proposed")) == 0
    return _csv(tmp_path / "out_inline")[("ford.yaml", "proposed")]["makespan"]
