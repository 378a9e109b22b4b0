"""World files: valid sources load; every user mistake gets one precise SemcovError."""

import textwrap

import cv2
import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.maps.sources import load_world, world_from_dict

ROBOTS = [
    {"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
    {"name": "hawk", "platform": "uav", "start": [1, 2], "capabilities": [0, 6]},
]


def doc(**overrides):
    base = {"name": "t", "map": {"inline": [[6, 6, 0], [6, 8, 6]]}, "robots": [dict(r) for r in ROBOTS]}
    base.update(overrides)
    return base


def test_inline_world_builds_team_in_file_order():
    world = world_from_dict(doc())
    assert world.grid.shape == (2, 3)
    assert [r.name for r in world.team] == ["spot", "hawk"]
    assert world.team[0].capabilities == frozenset({6, 7, 8})
    assert world.team[1].capabilities == frozenset({0, 6})


def test_npy_mask_and_scene_sources_relative_to_world_file(tmp_path):
    np.save(tmp_path / "g.npy", np.array([[6, 6, 0], [6, 8, 6]]))
    mask = np.full((20, 30), 6, np.uint8)
    mask[:, 20:] = 0
    mask[:5, :5] = 255  # unlabelled corner
    cv2.imwrite(str(tmp_path / "labels.png"), mask)
    for source, shape in (
        ("npy: g.npy", (2, 3)),
        ("mask: {path: labels.png, rows: 2, cols: 3}", (2, 3)),
        ("scene: {rows: 12, cols: 9, seed: 4}", (12, 9)),
    ):
        (tmp_path / "sub").mkdir(exist_ok=True)
        path = tmp_path / "w.yaml"
        path.write_text(
            textwrap.dedent(
                f"""
                name: t
                map:
                  {source}
                robots:
                  - {{name: hawk, platform: uav, start: [1, 0], capabilities: uav}}
                """
            )
        )
        world = load_world(path)
        assert world.grid.shape == shape
    assert load_world(path).grid.classes.tolist() == load_world(path).grid.classes.tolist()  # seeded
    mask[0, 29] = 10  # one pixel of a label the taxonomy does not have (ids 0..9, 255 unlabelled)
    cv2.imwrite(str(tmp_path / "labels.png"), mask)
    path.write_text("map: {mask: {path: labels.png, rows: 2, cols: 3}}\n"
                    "robots: [{name: hawk, platform: uav, start: [1, 0], capabilities: uav}]\n")
    with pytest.raises(SemcovError, match=r"map.mask.path .*labels.png: label values 10 \(0.17 % of the pixels\)"):
        load_world(path)
    cv2.imwrite(str(tmp_path / "labels.jpg"), mask)
    path.write_text(path.read_text().replace("labels.png", "labels.jpg"))
    with pytest.raises(SemcovError, match=r"map.mask.path: label mask .*labels.jpg is a JPEG"):
        load_world(path)


def test_custom_class_table_and_profiles():
    world = world_from_dict(
        doc(
            classes=[{"id": 0, "name": "free"}, {"id": 1, "name": "wall"}],
            profiles={"walker": [0]},
            map={"inline": [[0, 1], [0, 0]]},
            robots=[{"name": "w", "start": [0, 0], "capabilities": "walker"}],
        )
    )
    assert world.team[0].capabilities == frozenset({0})
    assert "ground" not in world.taxonomy.profiles  # its classes are not in this table


@pytest.mark.parametrize(
    "overrides, expected",
    [
        ({"mapp": {}}, r"mapp: unknown field"),
        ({"map": {"inline": [[6, 6], [6]]}}, r"map.inline: expected a non-empty rectangular"),
        ({"map": {"inline": [[6, 42], [6, 6]]}}, r"map.inline: class ids \[42\] are not in the class table"),
        ({"map": {}}, r"map: .*exactly one of inline, npy, mask, scene"),
        ({"map": {"inline": [[6]], "npy": "x.npy"}}, r"exactly one of"),
        ({"map": {"npy": "missing.npy"}}, r"map.npy: cannot load"),
        ({"robots": []}, r"robots: .*at least 1"),
        ({"robots": [{**ROBOTS[0], "start": [5, 0]}]}, r"robots\[0\] \(spot\).start: cell \[5, 0\] is outside the 2x3 grid"),
        ({"robots": [{**ROBOTS[0], "start": [0, 2]}]}, r"robots\[0\] \(spot\).start: cell \[0, 2\] has class 0"),
        ({"robots": [{**ROBOTS[0], "capabilities": []}]}, r"robots\[0\].capabilities: capability set is empty"),
        ({"robots": [{**ROBOTS[0], "capabilities": "wheels"}]}, r"unknown profile 'wheels'"),
        ({"robots": [{**ROBOTS[0], "capabilities": [6, 11]}]}, r"class ids \[11\] are not in the class table"),
        ({"robots": [ROBOTS[0], {**ROBOTS[1], "name": "spot"}]}, r"robots\[1\] \(spot\).name: duplicate robot name"),
        ({"robots": [{**ROBOTS[0], "platform": "boat"}]}, r"robots\[0\].platform: .*quadruped"),
        ({"robots": [{**ROBOTS[0], "start": [0]}]}, r"robots\[0\].start"),
        ({"robots": [{**ROBOTS[0], "speed": 3}]}, r"robots\[0\].speed: unknown field"),
        ({"cell_size_m": -1}, r"cell_size_m: .*greater than 0"),
        ({"profiles": {"p": [99]}}, r"profiles.p: class ids \[99\]"),
    ],
)
def test_bad_world_gets_one_precise_message(overrides, expected):
    with pytest.raises(SemcovError, match=expected):
        world_from_dict(doc(**overrides))


def test_file_level_errors(tmp_path):
    with pytest.raises(SemcovError, match="world file not found"):
        load_world(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(SemcovError, match="not valid YAML"):
        load_world(bad)
    bad.write_text("- just a list\n")
    with pytest.raises(SemcovError, match="expected a mapping"):
        load_world(bad)
