"""MovingAI `.map` files as a world's map source (`map.movingai`, semcov/movingai.py).

The maps in worlds/movingai_*.map are drawn for these tests (not benchmark files)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from semcov.errors import SemcovError
from semcov.movingai import DEFAULT_SYMBOLS, classes_of, parse_map, read_map, symbol_table, write_map
from semcov.taxonomy import Taxonomy
from semcov.world import load_world, world_from_dict

ROOT = Path(__file__).resolve().parents[1]
WORLDS = ROOT / "worlds"


def _world(map_path: Path, classes=None, robots=None, **extra) -> dict:
    src = {"path": str(map_path)}
    if classes is not None:
        src["classes"] = classes
    return {
        "name": "movingai",
        "cell_size_m": 1.5,
        "map": {"movingai": src},
        "robots": robots or [{"name": "spot", "platform": "quadruped", "start": [1, 1], "capabilities": "ground"},
                             {"name": "hawk", "platform": "uav", "start": [1, 1], "capabilities": "uav"}],
        **extra,
    }


def test_the_three_fixtures_read_with_their_header_dimensions():
    for name, shape in (("rooms", (16, 24)), ("maze", (11, 11)), ("islands", (10, 14))):
        symbols = read_map(WORLDS / f"movingai_{name}.map")
        assert symbols.shape == shape
        assert set(np.unique(symbols)) <= set(DEFAULT_SYMBOLS)
    # islands is written with CRLF line ends
    assert b"\r\n" in (WORLDS / "movingai_islands.map").read_bytes()


def test_first_map_line_is_row_0_north():
    text = "type octile\nheight 2\nwidth 3\nmap\n.@T\nW..\n"
    symbols = parse_map(text)
    assert symbols.tolist() == [[".", "@", "T"], ["W", ".", "."]]
    world = world_from_dict(_world(Path("x.map")) | {"map": {"inline": [[6, 1, 1], [0, 6, 6]]}})
    assert world.grid.classes.tolist() == classes_of(symbols, symbol_table({}, world.taxonomy)).tolist()
    # semcov puts row 0 at the north: cell (0, 0) has the larger y of the two rows
    assert world.grid.cell_center_m(np.array(0), np.array(0))[1] > world.grid.cell_center_m(np.array(1), np.array(0))[1]


def test_default_table_keeps_movingai_passability_for_the_ground_profile():
    tax = Taxonomy()
    ground, uav = tax.profiles["ground"], tax.profiles["uav"]
    table = symbol_table({}, tax)
    for s in ".GS":
        assert table[s] in ground
    for s in "@OTW":
        assert table[s] not in ground
    assert table["O"] == -1  # out of bounds: unknown, outside the coverage denominator
    assert table["@"] in uav and table["W"] in uav and table["T"] in uav


def test_world_loads_a_movingai_map(tmp_path):
    world = world_from_dict(_world(WORLDS / "movingai_rooms.map"), base_dir=tmp_path)
    symbols = read_map(WORLDS / "movingai_rooms.map")
    assert world.grid.shape == (16, 24) and world.grid.cell_size_m == 1.5
    for s, cls in DEFAULT_SYMBOLS.items():
        assert (world.grid.classes[symbols == s] == cls).all()
    assert world.spec["map"]["movingai"]["path"].endswith("movingai_rooms.map")


def test_relative_path_and_overrides_from_a_world_file(tmp_path):
    write_map(tmp_path / "m.map", np.array([list(".T@"), list("W.X")]))
    doc = _world(Path("m.map"), classes={"T": "tree", "@": 4, "X": "unknown"},
                 robots=[{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}])
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(doc))
    world = load_world(tmp_path / "w.yaml")
    assert world.grid.classes.tolist() == [[6, 8, 4], [0, 6, -1]]


def test_a_custom_class_table_and_its_names(tmp_path):
    write_map(tmp_path / "m.map", np.array([list("..#"), list(".##")]))
    doc = _world(Path("m.map"), classes={"#": "rock", ".": "ground"},
                 robots=[{"name": "r", "platform": "quadruped", "start": [0, 0], "capabilities": [0]}])
    doc["classes"] = [{"id": 0, "name": "ground"}, {"id": 1, "name": "rock"}]
    world = world_from_dict(doc, base_dir=tmp_path)
    assert world.grid.classes.tolist() == [[0, 0, 1], [0, 1, 1]]


@pytest.mark.parametrize("text, message", [
    ("type octile\nheight 2\nwidth 2\n", "no 'map' line"),
    ("type octile\nheight 2\nwidth 2\n..\n..\n", "line 4: expected one of type, height, width or 'map'"),
    ("type octile\nwidth 2\nmap\n..\n", "header lacks height"),
    ("type tile\nheight 1\nwidth 2\nmap\n..\n", "type 'tile' is not supported"),
    ("type octile\nheight two\nwidth 2\nmap\n..\n", "height 'two' is not an integer"),
    ("type octile\nheight 0\nwidth 2\nmap\n", "height must be positive"),
    ("type octile\nheight 3\nwidth 2\nmap\n..\n..\n", "header says height 3 but 2 map rows follow"),
    ("type octile\nheight 2\nwidth 2\nmap\n..\n...\n", r"line 6 \(map row 1\) has 3 cells, the header says width 2"),
    ("type octile\nheight 1\nwidth 2\ncolour red\nmap\n..\n", "line 4: expected one of type, height, width"),
])
def test_malformed_files_are_refused_with_the_line(text, message):
    with pytest.raises(SemcovError, match=message):
        parse_map(text)


def test_unmapped_symbols_and_bad_overrides_name_the_field(tmp_path):
    write_map(tmp_path / "m.map", np.array([list("..?"), list("?.!")]))
    with pytest.raises(SemcovError, match=r"symbol '!' \(1 cells, first at row 1, col 2\) has no class.*also unmapped: '\?'"):
        world_from_dict(_world(Path("m.map")), base_dir=tmp_path)
    for classes, message in (({"??": 1}, "key '\\?\\?' must be one map character"),
                             ({"?": "lava"}, r"map.movingai.classes.\?: class 'lava' is not in the class table"),
                             ({"?": 42}, r"map.movingai.classes.\?: class id 42 is not in the class table")):
        with pytest.raises(SemcovError, match=message):
            world_from_dict(_world(Path("m.map"), classes=classes), base_dir=tmp_path)
    with pytest.raises(SemcovError, match="map.movingai.path: .*MovingAI map not found"):
        world_from_dict(_world(Path("absent.map")), base_dir=tmp_path)
    with pytest.raises(SemcovError, match="unknown field"):
        world_from_dict(_world(Path("m.map")) | {"map": {"movingai": {"path": "m.map", "colours": {}}}}, base_dir=tmp_path)
    with pytest.raises(SemcovError, match="exactly one of .*movingai"):
        world_from_dict(_world(Path("m.map")) | {"map": {"movingai": {"path": "m.map"}, "inline": [[6]]}}, base_dir=tmp_path)


def test_a_start_on_a_wall_is_refused():
    robots = [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}]
    with pytest.raises(SemcovError, match="robots"):
        world_from_dict(_world(WORLDS / "movingai_maze.map", robots=robots))


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(1, 9), st.data())
def test_write_then_read_gives_the_same_symbols(tmp_path_factory, height, width, data):
    cells = data.draw(st.lists(st.sampled_from(sorted(DEFAULT_SYMBOLS)), min_size=height * width, max_size=height * width))
    symbols = np.array(cells).reshape(height, width)
    path = tmp_path_factory.mktemp("m") / "m.map"
    write_map(path, symbols)
    assert read_map(path).tolist() == symbols.tolist()


def test_a_movingai_world_plans(tmp_path):
    """Planned without motion grounding: the ground robot's region and path hold only cells MovingAI
    calls passable, and walls are covered by the UAV alone."""
    from semcov.pipeline import plan_world

    world = world_from_dict(_world(WORLDS / "movingai_rooms.map"), base_dir=tmp_path)
    plan = plan_world(world, dynamics=False).plan
    symbols = read_map(WORLDS / "movingai_rooms.map")
    assignment = plan.assignment()
    assert set(np.unique(symbols[assignment == 0])) <= set(".GS")
    assert (assignment[symbols == "@"] == 1).all()
    for r, c in np.asarray(plan.paths[0]).reshape(-1, 2):
        assert symbols[r, c] in ".GS"


@pytest.mark.slow
def test_semcov_run_plans_a_movingai_world_file(tmp_path):
    """The CLI on a world file that names a .map by a relative path (~8 s: a subprocess)."""
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps/maze.map").write_bytes((WORLDS / "movingai_maze.map").read_bytes())
    doc = _world(Path("maps/maze.map"))
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(doc))
    res = subprocess.run([sys.executable, "-m", "semcov.run", str(tmp_path / "w.yaml"), "--no-dynamics", "--no-figures",
                          "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    plan = json.loads((tmp_path / "out/plan.json").read_text())
    symbols = read_map(WORLDS / "movingai_maze.map")
    assert plan["grid"]["classes"] == classes_of(symbols, DEFAULT_SYMBOLS).tolist()
    # walls and passages all covered by the two together; the ground robot walks passages only
    covered = {tuple(c) for r in plan["robots"] for c in r["path"]}
    assert covered == {(r, c) for r in range(11) for c in range(11)}
    assert all(symbols[r, c] == "." for r, c in plan["robots"][0]["path"])
