"""The perception-through-world-files benchmark: worlds written from held-out-style scenes, planned,
and judged against their truth; a refused world is reported as refused, never as covered."""

import json

import numpy as np
import pytest

from semcov.bench.__main__ import main as bench_main
from semcov.bench.perception_worlds import GRID_CELLS, _starts
from semcov.core.grid import cell_histogram
from semcov.core.taxonomy import DEFAULT_PROFILES


def test_starts_are_chosen_on_the_truth():
    truth = np.full((40, 40), 1, np.int16)  # intact buildings everywhere (UAV only)
    truth[2:4, 30:32] = 6  # one cell of clear road: cell (1, 15) of the 20 x 20 grid
    truth[36:40, 0:4] = 8  # trees: ground only, so never the UAV's start
    spot, hawk = _starts(truth)
    assert spot == [1, 15]
    # the UAV-admitted cells farthest from spot (Manhattan 31) are (17, 0) and (19, 2), the tree cells
    # (18..19, 0..1) excluded; the first in row order wins
    assert hawk == [17, 0]
    # a far cell only half UAV-admitted (half trees) is passed over for a pure one
    truth = np.full((40, 40), 1, np.int16)
    truth[0:2, 0:2] = 6
    truth[38:40, 38] = 8  # cell (19, 19): 2 of 4 pixels trees
    spot, hawk = _starts(truth)
    assert spot == [0, 0] and hawk in ([18, 19], [19, 18]) and hawk == [18, 19]
    # so is a far cell half unlabelled (an occluder: no terrain in the image), though its labelled half is pure
    truth[38:40, 38] = -1
    spot, hawk = _starts(truth)
    assert hawk == [18, 19]
    truth[38:40, 38] = 1
    truth[39, 38] = -1  # one of its 4 pixels unlabelled: 75 % UAV terrain, still passed over
    assert _starts(truth)[1] == [18, 19]


def test_worlds_are_written_planned_and_scored(tmp_path, capsys):
    out = tmp_path / "pw"
    assert bench_main(["perception-worlds", "--style", "riverside", "--worlds", "1", "--size", "160", "--out", str(out)]) == 0
    doc = json.loads((out / "riverside" / "results.json").read_text())
    row, summary = doc["rows"][0], doc["summary"]
    world = json.loads("\n".join((out / "riverside" / "world_5000000.yaml").read_text().splitlines()[1:]))
    # the world file names the scene's resolution and its truth, and spot starts on truly walkable ground
    assert world["map"]["image"]["truth"] == "scene_5000000_truth.png" and world["map"]["image"]["gsd_m"] > 0
    import cv2

    truth = cv2.imread(str(out / "riverside" / "scene_5000000_truth.png"), cv2.IMREAD_UNCHANGED).astype(np.int16)
    truth[truth == 255] = -1
    hist = cell_histogram(truth, GRID_CELLS, GRID_CELLS, 10)
    r, c = world["robots"][0]["start"]
    assert hist[r, c].argmax() in DEFAULT_PROFILES["ground"]
    if row["refused"] is None:
        assert row["unsafe_cells_pct"] == pytest.approx(100 * row["unsafe_cells"] / GRID_CELLS ** 2)
        assert 0 <= row["truly_reachable_covered_pct"] <= 100
        # the closed loop ran in the labelled world: a robot senses the cell it steps onto first
        assert world["truth"] == {} and row["mission_violations"] == 0
        assert 0 <= row["mission_covered_pct"] <= 100
    assert summary["worlds"] == 1 and "| riverside | 1 |" in (out / "riverside" / "table.md").read_text()


def test_a_refused_world_counts_as_uncovered(tmp_path, capsys):
    # at confidence 1.0 every pixel is unsure, so every cell is unknown and spot's start is refused
    out = tmp_path / "pw"
    assert bench_main(["perception-worlds", "--worlds", "1", "--size", "96", "--min-confidence", "1.0", "--out", str(out)]) == 0
    doc = json.loads((out / "organic" / "results.json").read_text())
    assert doc["rows"][0]["refused"] and doc["summary"]["refused"] == 1
    assert doc["summary"]["truly_reachable_covered_pct_mean"] == 0.0
    assert "refused" in capsys.readouterr().out
    assert bench_main(["perception-worlds", "--worlds", "0", "--out", str(out)]) == 2
    assert bench_main(["perception-worlds", "--weights", str(tmp_path / "none.pt"), "--out", str(out)]) == 2


def test_imperfect_sensing_is_written_into_the_worlds_and_reported(tmp_path):
    out = tmp_path / "pw"
    assert bench_main(["perception-worlds", "--style", "riverside", "--worlds", "1", "--size", "160", "--sensor-error", "0.2",
                       "--sensor-confirmations", "2", "--out", str(out)]) == 0
    world = json.loads("\n".join((out / "riverside" / "world_5000000.yaml").read_text().splitlines()[1:]))
    assert world["sharing"] == {"sensor_error": 0.2, "sensor_confirmations": 2}
    doc = json.loads((out / "riverside" / "results.json").read_text())
    assert doc["summary"]["sensor_error"] == 0.2 and "mission_final_map_wrong_cells" in doc["rows"][0]
    assert "| 0.2 / 2 |" in (out / "riverside" / "table.md").read_text()
    assert bench_main(["perception-worlds", "--sensor-error", "1.5", "--out", str(out)]) == 2
    assert bench_main(["perception-worlds", "--sensor-confirmations", "0", "--out", str(out)]) == 2
