"""`python -m semcov.bench speed` runs every case and writes them; its world is a valid 20x20 world."""

import json

from semcov.bench.__main__ import main
from semcov.bench.speed import inline_world
from semcov.maps.sources import world_from_dict


def test_speed_benchmark_writes_every_case(tmp_path, capsys):
    assert main(["speed", "--instances", "1", "--repeats", "1", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "speed.json").read_text())
    cases = {"mfc", "mfc tree cover", "lsmcpp", "lsmcpp local search", "load 20x20 inline world (YAML, block style)",
             "load 20x20 inline world (YAML, flow rows)", "world_from_dict 20x20 (no YAML)"}
    assert set(doc["summary"]) == cases and set(doc["per_instance_s"]) == cases
    assert all(len(v) == 1 and v[0] > 0 for v in doc["per_instance_s"].values())
    assert "load average" in capsys.readouterr().out and doc["clock"] == "wall time"
    assert main(["speed", "--instances", "1", "--repeats", "1", "--cpu", "--out", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "speed.json").read_text())["clock"] == "CPU time of this process"


def test_inline_world_is_a_seeded_20x20_world():
    world = world_from_dict(inline_world(20, 20, 3))
    assert world.grid.shape == (20, 20) and [r.start for r in world.team] == [(0, 0), (19, 19)]
    assert inline_world(20, 20, 3) == inline_world(20, 20, 3) != inline_world(20, 20, 4)
