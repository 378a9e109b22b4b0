"""Per-robot occupancy: the `/semcov/<robot>/map` grids of the MCAP export and the Nav2 map files of
`python -m semcov.export nav2`, read back as nav2_map_server reads them.

The reader below is written from the map_server file format rules (nav2_map_server `map_io.cpp`,
loadMapYaml / loadMapFromFile), not from the code under test: the YAML's `image` is relative to the
YAML; `resolution` metres per pixel; `origin` [x, y, yaw] of the lower-left pixel; `negate` 0
reads a pixel's shade s = value / maxval as occupancy occ = 1 - s (negate 1: occ = s); in mode
`trinary` a cell is 100 when occ > occupied_thresh, 0 when occ < free_thresh, -1 otherwise; image
row y (0 at the top) becomes OccupancyGrid row height - 1 - y. The truth the grids are compared with
is the planner's own admitted masks (`semcov.core.team.admitted_masks` of the world loaded again), or,
for the synthetic grounded run, the masks worked out by hand below.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from semcov.core.errors import SemcovError
from semcov.export.__main__ import main as export_main
from semcov.export.mcap_io import export_run
from semcov.export.occupancy import write_nav2
from test_export_mcap import GRID, read_back, write_synthetic_run

ROOT = Path(__file__).resolve().parents[1]


def read_pgm(path: Path) -> tuple[int, int, int, np.ndarray]:
    """(width, height, maxval, pixels (height, width)) of a binary PGM (P5), comments allowed in the header."""
    data = path.read_bytes()
    tokens: list[str] = []
    i = 0
    while len(tokens) < 4:
        while data[i : i + 1].isspace():
            i += 1
        if data[i : i + 1] == b"#":
            while data[i : i + 1] not in (b"\n", b"\r"):
                i += 1
            continue
        j = i
        while not data[j : j + 1].isspace():
            j += 1
        tokens.append(data[i:j].decode("ascii"))
        i = j
    assert tokens[0] == "P5", "map_server's images here are binary greyscale PGM"
    width, height, maxval = (int(t) for t in tokens[1:])
    i += 1  # exactly one whitespace byte after maxval
    assert maxval < 256
    pixels = np.frombuffer(data[i : i + width * height], dtype=np.uint8)
    assert pixels.size == width * height and len(data) == i + width * height
    return width, height, maxval, pixels.reshape(height, width)


def load_map(yaml_path: Path) -> dict:
    """What map_server makes of a map YAML: the OccupancyGrid's info and data (row 0 south)."""
    doc = yaml.safe_load(yaml_path.read_text())
    for key in ("image", "resolution", "origin", "occupied_thresh", "free_thresh", "negate"):
        assert key in doc, key
    assert doc.get("mode", "trinary") == "trinary"
    assert len(doc["origin"]) == 3
    assert 0.0 <= doc["free_thresh"] < doc["occupied_thresh"] <= 1.0
    image = Path(doc["image"])
    image = image if image.is_absolute() else yaml_path.parent / image
    width, height, maxval, pixels = read_pgm(image)
    shade = pixels.astype(np.float64) / maxval
    occ = shade if doc["negate"] else 1.0 - shade
    cell = np.where(occ > doc["occupied_thresh"], 100, np.where(occ < doc["free_thresh"], 0, -1))
    data = np.empty(width * height, dtype=np.int64)
    for y in range(height):
        for x in range(width):
            data[width * (height - y - 1) + x] = cell[y, x]
    return {"width": width, "height": height, "resolution": float(doc["resolution"]), "origin": [float(v) for v in doc["origin"]],
            "data": data, "thresholds": (doc["free_thresh"], doc["occupied_thresh"]), "pixels": pixels, "maxval": maxval}


def as_semcov(data: np.ndarray, n_rows: int, n_cols: int) -> np.ndarray:
    """OccupancyGrid data (row 0 south) as an (R, C) array in plan.json's row order (row 0 north)."""
    return np.asarray(data).reshape(n_rows, n_cols)[::-1]


# the synthetic grounded run (test_export_mcap): spot may occupy class 6 only; of those cells only
# the five 4-connected to its start (2, 1) are reachable ((0,0), (0,1), (1,0) are an island cut off
# by water and the crater); hawk-1 may occupy every class; (0, 3) is unknown
SPOT = [[100, 100, 100, -1],
        [100, 100, 0, 0],
        [100, 0, 0, 0]]
HAWK = [[0, 0, 0, -1],
        [0, 0, 0, 0],
        [0, 0, 0, 0]]


@pytest.fixture()
def run_dir(tmp_path) -> Path:
    return write_synthetic_run(tmp_path / "run")


def test_nav2_files_load_as_map_server_reads_them(run_dir, capsys):
    assert export_main(["nav2", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert "spot.yaml: 5 free, 6 not admitted, 1 unknown cells" in out
    folder = run_dir / "nav2"
    assert sorted(p.name for p in folder.iterdir()) == ["hawk_1.pgm", "hawk_1.yaml", "spot.pgm", "spot.yaml"]
    for name, expect in (("spot", SPOT), ("hawk_1", HAWK)):
        m = load_map(folder / f"{name}.yaml")
        assert (m["width"], m["height"]) == (4, 3)
        assert m["resolution"] == 2.0 and m["origin"] == [0.0, 0.0, 0.0]
        assert as_semcov(m["data"], 3, 4).tolist() == expect
        # the first image row is the north row: spot's unknown corner (0, 3) is the top-right pixel
        assert m["pixels"][0, 3] == m["pixels"][m["pixels"] != 254].max()
        # every value written sits well inside its class: 10+ grey levels from both thresholds
        free_t, occ_t = m["thresholds"]
        for p in np.unique(m["pixels"]):
            occ = 1.0 - p / m["maxval"]
            assert min(abs(occ - free_t), abs(occ - occ_t)) * m["maxval"] >= 10, p


def test_mcap_occupancy_matches_the_nav2_files(run_dir):
    path, _ = export_run(run_dir)
    msgs = read_back(path)[0]
    write_nav2(run_dir)
    for name, expect in (("spot", SPOT), ("hawk_1", HAWK)):
        t0, grid = msgs[f"/semcov/{name}/map"][0]
        assert t0 == 0 and grid.header.frame_id == "map" and grid.info.resolution == 2.0
        assert as_semcov(grid.data, 3, 4).tolist() == expect
        assert as_semcov(grid.data, 3, 4).tolist() == as_semcov(load_map(run_dir / "nav2" / f"{name}.yaml")["data"], 3, 4).tolist()
    # the semantic grid keeps the class ids, its legend on its own topic
    ((_, sem),) = msgs["/semcov/map"]
    assert (as_semcov(sem.data, 3, 4) & 0xFF).tolist() == (np.array(GRID) & 0xFF).tolist()
    ((_, legend),) = msgs["/semcov/semantic_legend"]
    classes = json.loads(legend.data)["classes"]
    assert classes["200"] == {"name": "crater", "rgb": [10, 20, 30], "hex": "#0a141e"} and classes["255"]["name"] == "unknown"


def test_occupancy_follows_the_servers_corrections(run_dir):
    """The closed loop's relays (test_export_mcap: (1, 1) -> 6 at 1.2 s; (0, 0) -> 0 and (2, 3) -> 200
    at 2.7 s) republish each robot's occupancy: a corrected cell by its new class, the rest as planned."""
    msgs = read_back(export_run(run_dir)[0])[0]
    spot = [(t / 1e9, as_semcov(g.data, 3, 4).tolist()) for t, g in msgs["/semcov/spot/map"]]
    hawk = [(t / 1e9, as_semcov(g.data, 3, 4).tolist()) for t, g in msgs["/semcov/hawk_1/map"]]
    assert [t for t, _ in spot] == pytest.approx([0.0, 1.2, 2.7]) == [t for t, _ in hawk]
    after1 = np.array(SPOT)
    after1[1, 1] = 0  # now clear road: spot may go there
    after2 = after1.copy()
    after2[2, 3] = 100  # now a crater: spot may not; (0, 0) water stays closed to it
    assert spot[1][1] == after1.tolist() and spot[2][1] == after2.tolist()
    assert hawk[1][1] == hawk[2][1] == HAWK  # hawk-1 may occupy all three classes


def test_without_dynamics_the_capability_set_is_the_mask(run_dir):
    """Without grounding, every cell of spot's class set is free for it, the island included."""
    doc = json.loads((run_dir / "plan.json").read_text())
    del doc["dynamics"]
    (run_dir / "plan.json").write_text(json.dumps(doc))
    folder, summary = write_nav2(run_dir, run_dir / "maps")
    got = as_semcov(load_map(folder / "spot.yaml")["data"], 3, 4)
    assert got.tolist() == np.where(np.array(GRID) == 6, 0, np.where(np.array(GRID) >= 0, 100, -1)).tolist()
    assert (summary["spot"].free, summary["spot"].not_admitted, summary["spot"].unknown) == (8, 3, 1)


def test_bad_input_names_the_field_and_writes_nothing(run_dir, tmp_path, capsys):
    doc = json.loads((run_dir / "plan.json").read_text())
    doc["robots"][1]["capabilities"] = "uav"
    (run_dir / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(SemcovError, match=r"robots\[1\]\.capabilities must be a list of class ids"):
        write_nav2(run_dir, tmp_path / "out")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    doc["robots"][1]["capabilities"] = [0]
    doc["dynamics"]["removed_cells"][0]["cell"] = [3, 0]  # just outside the 3-row grid
    (run_dir / "plan.json").write_text(json.dumps(doc))
    assert export_main(["nav2", str(run_dir), "--out", str(tmp_path / "out")]) == 2
    assert "removed_cells[0].cell [3, 0] lies outside the 3 x 4 grid" in capsys.readouterr().err
    doc["dynamics"]["removed_cells"][0]["cell"] = [2, 3]  # just inside
    (run_dir / "plan.json").write_text(json.dumps(doc))
    assert export_main(["nav2", str(run_dir), "--out", str(tmp_path / "out")]) == 0
    assert export_main(["nav2", str(tmp_path / "nowhere")]) == 2
    assert "has no plan.json" in capsys.readouterr().err


@pytest.mark.slow
def test_real_run_grids_are_the_planners_admitted_masks(tmp_path):
    """The default closed-loop world, capability constraints only (~15 s): each robot's Nav2 map and
    MCAP occupancy grid equal `semcov.core.team.admitted_masks` of the world loaded again, cell for cell."""
    from semcov.pipeline import load_world
    from semcov.core.team import admitted_masks

    world_path = ROOT / "worlds/default_truth.yaml"
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "semcov.run", str(world_path), "--no-dynamics", "--no-figures", "--mcap", "--out", str(out)],
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    res = subprocess.run([sys.executable, "-m", "semcov.export", "nav2", str(out)], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    world = load_world(world_path)
    masks = admitted_masks(world.grid, world.team)
    truth = np.where(masks, 0, np.where(world.grid.known, 100, -1))
    msgs = read_back(out / "mission.mcap")[0]
    n_rows, n_cols = world.grid.shape
    for robot, expect in zip(world.team, truth):
        m = load_map(out / "nav2" / f"{robot.name}.yaml")
        assert m["resolution"] == world.grid.cell_size_m and (m["width"], m["height"]) == (n_cols, n_rows)
        assert (as_semcov(m["data"], n_rows, n_cols) == expect).all(), robot.name
        t0, grid = msgs[f"/semcov/{robot.name}/map"][0]  # the plan's; later ones follow the corrections
        assert t0 == 0 and (as_semcov(grid.data, n_rows, n_cols) == expect).all(), robot.name
        assert len(msgs[f"/semcov/{robot.name}/map"]) == len(msgs["/semcov/server/map"])
        assert (expect == 0).any() and (expect == 100).any()
