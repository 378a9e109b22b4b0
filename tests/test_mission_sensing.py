"""Imperfect on-board sensing in the closed loop (semcov.mission.sensing): misreadings at the
configured rate, uniform over the other classes and repeated from one viewpoint; corrections only
once enough viewpoints agree; a mission with misreadings reports them, keeps fewer of them out of
the shared map with more confirmations, and still ends (unconverged) when they never settle."""

from pathlib import Path

import numpy as np
import pytest

from semcov.pipeline.api import plan
from semcov.core.errors import SemcovError
from semcov.mission.loop import run_world_mission
from semcov.mission.sensing import CellReader, SensorModel
from semcov.run import EXIT_UNCONVERGED
from semcov.run import main as run_main
from semcov.maps.sources import load_world

ROOT = Path(__file__).resolve().parents[1]
K = 10


def _truth(rows: int = 40, cols: int = 40, seed: int = 0) -> np.ndarray:
    truth = np.random.default_rng(seed).integers(0, K, (rows, cols)).astype(np.int16)
    truth[0, :] = -1  # a row whose truth is unknown
    return truth


def test_perfect_sensing_reports_exactly_the_cells_the_map_has_wrong():
    truth = _truth()
    local = truth.copy()
    local[5, 5], local[6, 4] = (truth[5, 5] + 1) % K, (truth[6, 4] + 3) % K
    reader = CellReader(SensorModel(radius=1), 0, truth.shape, K)
    cells, classes = reader.contradictions(truth, (5, 5), local)
    assert sorted(cells.tolist()) == [5 * 40 + 5, 6 * 40 + 4] and classes.tolist() == [truth[5, 5], truth[6, 4]]
    assert reader.contradictions(truth, (30, 30), local)[0].size == 0  # far from both


def test_misreadings_come_at_the_rate_set_uniform_over_the_other_classes_and_repeat_per_viewpoint():
    truth = _truth()
    p = 0.1
    reader = CellReader(SensorModel(radius=2, error=p, seed=7), 3, truth.shape, K)
    wrong_classes = []
    for r in range(2, 38, 1):
        for c in range(2, 38, 5):
            cells, read = reader.read(truth, (r, c))
            true = truth.reshape(-1)[cells]
            again = reader.read(truth, (r, c))[1]
            assert np.array_equal(read, again)  # the same viewpoint reads the same way
            assert (read[true < 0] == -1).all()  # unknown truth reads unknown
            wrong = (read != true) & (true >= 0)
            wrong_classes += ((read[wrong] - true[wrong]) % K).tolist()
    n = reader.readings
    assert n > 4000
    sigma = (p * (1 - p) / n) ** 0.5
    assert abs(reader.misreadings / n - p) < 4 * sigma  # first looks only: repeats are not counted twice
    shifts = np.bincount(wrong_classes, minlength=K)
    assert shifts[0] == 0  # a misreading is never the true class
    expected = len(wrong_classes) / (K - 1)
    assert np.all(np.abs(shifts[1:] - expected) < 5 * expected**0.5)  # each other class about equally often
    other = CellReader(SensorModel(radius=2, error=p, seed=8), 3, truth.shape, K)
    assert not np.array_equal(other.read(truth, (10, 10))[1], reader.read(truth, (10, 10))[1])  # the seed matters


def test_a_correction_needs_the_configured_number_of_agreeing_viewpoints():
    truth = np.full((5, 5), 6, np.int16)
    local = truth.copy()
    local[2, 2] = 0  # the map says water; the cell is clear road
    reader = CellReader(SensorModel(radius=1, confirmations=2), 0, truth.shape, K)
    for _ in range(10):  # one viewpoint, however often it looks
        assert reader.contradictions(truth, (1, 1), local)[0].size == 0
    cells, classes = reader.contradictions(truth, (1, 2), local)  # a second viewpoint agrees
    assert cells.tolist() == [12] and classes.tolist() == [6]
    truth[2, 2] = 7  # the world changes: the count starts again
    assert reader.contradictions(truth, (1, 2), local)[0].size == 0
    assert reader.contradictions(truth, (1, 3), local)[0].tolist() == [12]


@pytest.mark.parametrize("field, value", [("radius", 0), ("error", 1.5), ("error", -0.1), ("confirmations", 0)])
def test_bad_sensor_settings_are_refused(field, value):
    with pytest.raises(SemcovError, match=f"sensor_{field}"):
        SensorModel(**{field: value})


@pytest.fixture(scope="module")
def world():
    return load_world(ROOT / "worlds" / "default_truth.yaml")


@pytest.fixture(scope="module")
def runs(world):
    """Mission summaries at 5 % misreadings with 1 and 2 confirming viewpoints, and with perfect sensing."""
    p = plan(world)
    out = {k: run_world_mission(world, p, use_dynamics=False, sensor_error=0.05, sensor_confirmations=k).summary() for k in (1, 2)}
    out[0] = run_world_mission(world, p, use_dynamics=False).summary()
    return out


def test_more_confirmations_keep_misreadings_out_of_the_shared_map(runs):
    one, two = runs[1]["sensor"], runs[2]["sensor"]
    assert one["misreadings"] > 0 and one["falsely_corrected_cells"] > 0
    # two viewpoints misreading one cell as the same wrong class: about 0.05^2 / 9 per pair of looks
    assert two["falsely_corrected_cells"] <= 0.1 * one["falsely_corrected_cells"]
    assert two["server_map_wrong_cells"] <= one["server_map_wrong_cells"]
    # single readings flip cells back and forth (the mission does not converge); with two the map
    # settles (what the entry rule left unconfirmed is reported, tests/test_mission_safety.py)
    assert not runs[1]["converged"] and runs[1]["end"]["reasons"] and runs[2]["end"]["status"] != "out of time"
    assert runs[2]["coverage_of_all_reachable_truth_pct"] >= 99.0 and runs[2]["violations"] == 0
    perfect = runs[0]
    assert perfect["converged"] and perfect["sensor"]["falsely_corrected_cells"] == 0 and perfect["sensor"]["server_map_wrong_cells"] == 0


def test_a_mission_whose_misreadings_never_settle_ends_unconverged_within_the_cap(world, runs, tmp_path, capsys):
    # one viewpoint's misreading of a cell undoes the correction made from another, and back: the
    # routes never settle (with two confirmations they do, test above)
    s = runs[1]
    cells = world.grid.shape[0] * world.grid.shape[1]
    assert not s["converged"]
    assert s["duration_s"] <= 3.0 * cells + 90.0 + 60.0 + 0.1  # the cap: speed 1 cell/s, last event at 90 s, no faults
    text = (ROOT / "worlds" / "default_truth.yaml").read_text()
    text = text.replace("sensor_radius: 1,", "sensor_radius: 1, sensor_error: 0.05,").replace("default_truth.keys.json",
                                                                                          str(ROOT / "worlds" / "default_truth.keys.json"))
    assert "sensor_error: 0.05" in text
    (tmp_path / "noisy.yaml").write_text(text)
    code = run_main([str(tmp_path / "noisy.yaml"), "--out", str(tmp_path / "out"), "--no-dynamics", "--no-figures"])
    assert code == EXIT_UNCONVERGED == 4
    captured = capsys.readouterr()
    assert "sensing: error 0.05 per reading" in captured.out and "did not converge" in captured.err
    assert (tmp_path / "out" / "plan.json").exists()
