"""MovingAI `.map` files as a world's map source (`map.movingai`, semcov/maps/movingai.py).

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

from semcov.core.errors import SemcovError
from semcov.maps.movingai import DEFAULT_SYMBOLS, classes_of, parse_map, read_map, symbol_table, write_map
from semcov.core.taxonomy import Taxonomy
from semcov.maps.sources import load_world, world_from_dict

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
    world = world_from_dict(_world(Path("x.map")) | {"map": {"inline": [[6, -1, 1], [0, 6, 6]]}})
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
    # out of bounds / obstacles: unknown, which no robot enters and no baseline plans on
    assert table["O"] == -1 and table["@"] == -1
    assert table["W"] in uav and table["T"] in uav and (table["W"], table["T"]) == (0, 1)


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
    with pytest.raises(SemcovError, match="map.movingai.path: .*MovingAI map .*not found"):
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
    calls passable, trees and water are covered by the UAV alone, and nobody enters a wall."""
    from semcov.pipeline import plan_world

    world = world_from_dict(_world(WORLDS / "movingai_rooms.map"), base_dir=tmp_path)
    plan = plan_world(world, dynamics=False).plan
    symbols = read_map(WORLDS / "movingai_rooms.map")
    assignment = plan.assignment()
    assert set(np.unique(symbols[assignment == 0])) <= set(".GS")
    assert (assignment[np.isin(symbols, ["T", "W"])] == 1).all()
    assert (assignment[symbols == "@"] == -1).all()
    for i, path in enumerate(plan.paths):
        cells = {str(symbols[r, c]) for r, c in np.asarray(path).reshape(-1, 2)}
        assert cells <= (set(".GS") if i == 0 else set(".GSTW"))


# a corridor whose short way round for a robot blind to classes runs through the wall; out of
# bounds ('O') beyond it. Row 1 is the only passage between the two halves.
WALLED = np.array([list("..@@..OO"),
                   list("........"),
                   list("..@@..OO"),
                   list("..@@...O")])


@pytest.mark.parametrize("planner", ["proposed", "balanced", "balanced_steps", "darp", "boustrophedon", "mfc", "lsmcpp"])
def test_no_planner_plans_through_an_out_of_bounds_cell(tmp_path, planner):
    """Every registered planner, the capability-blind baselines included, on maps with `@` and `O`:
    no walk enters one and no allocation holds one; with `@` remapped to a class the UAV admits, the
    same planners do use those cells (so the check can see a walk through a wall)."""
    from semcov.planning.registry import PLANNERS, make_plan
    from semcov.core.plans import PlannerFailure

    assert set(PLANNERS) == {"proposed", "balanced", "balanced_steps", "darp", "boustrophedon", "mfc", "lsmcpp"}
    write_map(tmp_path / "walled.map", WALLED)
    robots = [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
              {"name": "hawk", "platform": "uav", "start": [3, 5], "capabilities": "uav"}]
    maze_robots = [{"name": "spot", "platform": "quadruped", "start": [1, 1], "capabilities": "ground"},
                   {"name": "hawk", "platform": "uav", "start": [9, 9], "capabilities": "uav"}]
    for path, team in ((tmp_path / "walled.map", robots), (WORLDS / "movingai_maze.map", maze_robots),
                       (WORLDS / "movingai_rooms.map", None)):
        symbols = read_map(path)
        world = world_from_dict(_world(path, robots=team), base_dir=tmp_path)
        if team is None:  # rooms: starts apart (the tree-based baselines need one root per robot)
            world = world_from_dict(_world(path, robots=[robots[0] | {"start": [1, 1]}, robots[1] | {"start": [13, 21]}]),
                                    base_dir=tmp_path)
        blocked = np.isin(symbols, ["@", "O"])
        assert blocked.any() and (world.grid.classes[blocked] == -1).all()
        if planner == "darp" and path.name == "movingai_maze.map":
            # the maze's passages form two components once walls are out of bounds: DARP refuses
            with pytest.raises(PlannerFailure, match="2 separate components") as failure:
                make_plan(world.grid, world.team, planner)
            assert failure.value.reason == "disconnected_free_space"
            continue
        plan = make_plan(world.grid, world.team, planner)
        for k, walk in enumerate(plan.paths):
            walk = np.asarray(walk).reshape(-1, 2)
            assert not blocked[walk[:, 0], walk[:, 1]].any(), (path.name, planner, k)
            assert (np.abs(np.diff(walk, axis=0)).sum(axis=1) == 1).all()
        assert not (plan.allocation & blocked[None]).any()
    # the same corridor with walls a UAV may fly over: the planners now use wall cells
    world = world_from_dict(_world(tmp_path / "walled.map", classes={"@": "building_no_damage"}, robots=robots), base_dir=tmp_path)
    plan = make_plan(world.grid, world.team, planner)
    walls = WALLED == "@"
    assert any(walls[np.asarray(w)[:, 0], np.asarray(w)[:, 1]].any() for w in plan.paths)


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
    # the passages reachable from the start (walls split the maze in two) covered by the two
    # together, the walls by neither
    from scipy import ndimage

    parts, _ = ndimage.label(symbols == ".")
    covered = {tuple(c) for r in plan["robots"] for c in r["path"]}
    assert covered == {(int(r), int(c)) for r, c in np.argwhere(parts == parts[1, 1])}
    assert len(covered) < int((symbols == ".").sum())
    assert all(symbols[r, c] == "." for r, c in plan["robots"][0]["path"])
