"""Resolution sweep: argument parsing, monotone fidelity, the predicted-mask path, outputs."""

import argparse
import json

import pytest

from semcov.bench import resolution
from semcov.core.errors import SemcovError


def _args(tmp_path, **kw):
    parser = argparse.ArgumentParser()
    resolution.add_arguments(parser)
    args = parser.parse_args([])
    for k, v in {"scenes": 2, "sizes": "8,16,32", "image_px": 320, "masks": "truth", "out": tmp_path, **kw}.items():
        setattr(args, k, v)
    return args


def test_parse_sizes():
    assert resolution.parse_sizes("8..40") == [8, 12, 16, 20, 24, 28, 32, 36, 40]
    assert resolution.parse_sizes("8..20:5") == [8, 13, 18, 20]
    assert resolution.parse_sizes("20,8") == [8, 20]
    for bad in ("x", "1..4", ""):
        with pytest.raises(SemcovError, match="--sizes"):
            resolution.parse_sizes(bad)


def test_fidelity_improves_with_resolution_and_makespan_grows(tmp_path):
    result = resolution.run_sweep(_args(tmp_path), progress=False)
    rows = result["rows"]
    imp = [r["impurity_pct"] for r in rows]
    hid = [r["hidden_ground_pct"] for r in rows]
    mk = [r["makespan"] for r in rows]
    assert imp[0] > imp[1] > imp[2] > 0
    assert hid[0] > hid[2]
    assert mk[0] < mk[1] < mk[2]


def test_predicted_masks_and_outputs(tmp_path, capsys):
    args = _args(tmp_path, scenes=1, sizes="8,20", masks="truth,predicted")
    assert resolution.main(args) == 0
    doc = json.loads((tmp_path / "resolution.json").read_text())
    kinds = {r["masks"] for r in doc["rows"]}
    assert kinds == {"truth", "predicted"}
    assert all(50 < v <= 100 for v in doc["cell_agreement_pct"].values())
    assert (tmp_path / "resolution.png").stat().st_size > 10_000
    assert "paper" in capsys.readouterr().out


def test_bad_masks_argument(tmp_path):
    with pytest.raises(SemcovError, match="--masks"):
        resolution.run_sweep(_args(tmp_path, masks="truth,yolo"), progress=False)
