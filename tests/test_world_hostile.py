"""World files a careless or hostile user writes (issue 31): one test per error class, each with a
case just inside and just outside its limit. Every refusal is one SemcovError naming the field
(`python -m semcov.run`: exit 2, one message of at most 2 kB, no output directory)."""

from __future__ import annotations

import gzip
import io
import contextlib
import os
import struct
import zlib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from semcov.config.loading import DEFAULT_LIMITS, check_file, image_size, safe_yaml
from semcov.core.errors import SemcovError
from semcov.planning.registry import PLANNERS, get_planner
from semcov.run import main
from semcov.maps.scenes import SceneParams
from semcov.maps.sources import load_world, world_from_dict
from semcov.config.world import read_world

ROBOTS = [{"name": "spot", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"},
          {"name": "hawk", "platform": "uav", "start": [1, 1], "capabilities": "uav"}]


def doc(**overrides):
    base = {"name": "t", "map": {"inline": [[6, 6], [6, 6]]}, "robots": [dict(r) for r in ROBOTS]}
    base.update(overrides)
    return base


def write(tmp_path: Path, text: str | bytes, name: str = "w.yaml") -> Path:
    p = tmp_path / name
    p.write_bytes(text.encode() if isinstance(text, str) else text)
    return p


GOOD = yaml.safe_dump(doc(), sort_keys=False)


def run(tmp_path: Path, world: Path, *extra: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main([str(world), "--no-dynamics", "--no-figures", "--out", str(tmp_path / "out"), *extra])
    return rc, err.getvalue()


# ------------------------------------------------------------------------------------------ YAML


def test_duplicate_keys_are_refused(tmp_path):
    assert read_world(write(tmp_path, GOOD)).spec.name == "t"
    with pytest.raises(SemcovError, match=r"duplicate key 'robots' at line \d+"):
        read_world(write(tmp_path, GOOD + "robots: []\n"))
    with pytest.raises(SemcovError, match="duplicate key 'a'"):
        safe_yaml("m: {a: 1, a: 2}", "w")


def test_alias_budget_and_expanded_size():
    limits = replace(DEFAULT_LIMITS, yaml_aliases=3, yaml_nodes=100)
    assert safe_yaml("a: &x [1]\nb: [*x, *x, *x]", "w", limits)["b"] == [[1], [1], [1]]  # 3 aliases: inside
    with pytest.raises(SemcovError, match="more than 3 aliases"):
        safe_yaml("a: &x [1]\nb: [*x, *x, *x, *x]", "w", limits)
    bomb = "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
    with pytest.raises(SemcovError, match="more than 100 values .*once aliases are expanded"):
        safe_yaml(bomb, "w", replace(limits, yaml_aliases=100))
    # a long string aliased a few times counts by its length (16 characters a value)
    text = 'a: &s "' + "x" * 480 + '"\nb: [*s, *s]'
    assert len(safe_yaml(text, "w", replace(limits, yaml_nodes=100))["b"]) == 2  # 3 x 31 + 4 = 97 values: inside
    with pytest.raises(SemcovError, match="more than 100 values"):
        safe_yaml(text.replace("[*s, *s]", "[*s, *s, *s]"), "w", replace(limits, yaml_nodes=100))
    # the default budget refuses a nine-level bomb before anything is expanded
    lines = ["l0: &l0 [x, x, x, x, x, x, x, x, x, x]"] + [
        f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 10) + "]" for i in range(1, 9)]
    with pytest.raises(SemcovError, match="aliases"):
        safe_yaml("\n".join(lines), "w")


def test_nesting_depth():
    depth = DEFAULT_LIMITS.yaml_depth
    assert safe_yaml("[" * depth + "]" * depth, "w") is not None  # exactly the limit: inside
    with pytest.raises(SemcovError, match=f"nesting deeper than {depth} levels"):
        safe_yaml("[" * (depth + 1) + "]" * (depth + 1), "w")
    with pytest.raises(SemcovError, match="nesting deeper"):  # PyYAML alone: RecursionError
        safe_yaml("x: " + "[" * 5000 + "]" * 5000, "w")


@pytest.mark.parametrize("text, tag", [
    ("name: !!binary aGk=", "!!binary"), ("profiles: !!set {a, b}", "!!set"),
    ("name: !!python/object/apply:os.getcwd []", "!!python/object/apply:os.getcwd"),
    ("x: !!timestamp 2024-01-01", "!!timestamp"), ("x: !!omap [a: 1]", "!!omap"), ("x: !custom 1", "!custom"),
])
def test_unexpected_tags(text, tag):
    with pytest.raises(SemcovError, match=f"unexpected tag {tag}"):
        safe_yaml(text, "w")


def test_plain_tags_and_dates_stay_data():
    assert safe_yaml("a: !!str 5\nb: !!int '7'\nc: 2024-01-01\nd: .inf", "w") == {"a": "5", "b": 7, "c": "2024-01-01",
                                                                                  "d": float("inf")}


def test_integer_literals_bounded():
    assert safe_yaml(f"s: {2**63 - 1}", "w")["s"] == 2**63 - 1
    with pytest.raises(SemcovError, match="outside int64"):
        safe_yaml(f"s: {2**63}", "w")
    with pytest.raises(SemcovError, match="integer literal of 5000 digits"):
        safe_yaml("s: " + "9" * 5000, "w")


# ------------------------------------------------------------------------------- text and files


@pytest.mark.parametrize("data, match", [
    (b"name: caf\xe9\n", r"not UTF-8 text: byte 0xe9 at offset 9 \(line 1\)"),
    (GOOD.encode("utf-16"), "UTF-16"),
    (gzip.compress(GOOD.encode(), mtime=0), "gzip-compressed"),
])
def test_text_must_be_utf8(tmp_path, data, match):
    with pytest.raises(SemcovError, match=match):
        read_world(write(tmp_path, data))
    assert read_world(write(tmp_path, b"\xef\xbb\xbf" + GOOD.encode())).spec.name == "t"  # a BOM is fine


def test_special_files_refused(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    for path, match in ((fifo, "is a FIFO"), (Path("/dev/zero"), "is a device"), (tmp_path, "is a directory"),
                        (tmp_path / "none", "not found"), (str(tmp_path / "a\x00b"), "NUL byte")):
        with pytest.raises(SemcovError, match=match):
            read_world(path)
    small = write(tmp_path, "x" * 100, "small.txt")
    assert check_file(small, "f", 100) == 100  # at the limit
    with pytest.raises(SemcovError, match="has 100 bytes, over the limit of 99"):
        check_file(small, "f", 99)


@pytest.mark.parametrize("field", ["npy", "mask", "movingai", "key_file"])
def test_map_sources_and_key_files_are_checked_as_files(tmp_path, field):
    sources = {"npy": {"map": {"npy": "/dev/zero"}}, "mask": {"map": {"mask": {"path": "/dev/zero", "rows": 2, "cols": 2}}},
               "movingai": {"map": {"movingai": {"path": "/dev/zero"}}},
               "key_file": {"sharing": {"auth": {"key_file": str(tmp_path)}}}}
    with pytest.raises(SemcovError, match="is a device|is a directory"):
        world_from_dict(doc(**sources[field]), base_dir=tmp_path)


def test_missing_key_file_refused_at_load(tmp_path):
    with pytest.raises(SemcovError, match="sharing.auth.key_file: .*key file not found"):
        world_from_dict(doc(sharing={"auth": {"key_file": "keys.json"}}), base_dir=tmp_path)


# ---------------------------------------------------------------------------------- strict types


@pytest.mark.parametrize("overrides, match", [
    ({"cell_size_m": True}, "cell_size_m: Input should be a valid number"),
    ({"cell_size_m": float("inf")}, "cell_size_m: Input should be a finite number"),
    ({"cell_size_m": float("nan")}, "cell_size_m: Input should be a finite number"),
    ({"seed": -1}, "seed: Input should be greater than or equal to 0"),
    ({"seed": 2**63}, "seed: Input should be less than or equal to"),
    ({"seed": True}, "seed: Input should be a valid integer"),
    ({"robots": [{**ROBOTS[0], "start": [True, False]}]}, r"robots\[0\].start\[0\]: Input should be a valid integer"),
    ({"classes": []}, "classes: List should have at least 1 item"),
    ({"classes": [{"id": 6, "name": "road", "color": [0, 256, 0]}]}, r"classes\[0\].color\[1\]: .*less than or equal to 255"),
    ({"classes": [{"id": 6, "name": "road", "color": [-1, 0, 0]}]}, r"classes\[0\].color\[0\]"),
    ({"output": {"figures": 1}}, "output.figures: Input should be a valid boolean"),
    ({"map": {"scene": {"rows": 20, "cols": 20, "seed": -1}}}, "map.scene.seed"),
    ({"truth": {"misclassified": {"share": float("nan")}}}, "truth.misclassified.share"),
    ({"faults": {"seed": -1}}, "faults.seed"),
    ({"faults": {"until_s": float("inf")}}, "faults.until_s"),
    ({"truth": {"events": [{"t": 1e308, "cells": [[0, 0]], "class": 6}]}}, r"truth.events\[0\].t"),
    ({"sharing": {"speed_cells_per_s": 1e-9}}, "sharing.speed_cells_per_s: Input should be greater than or equal to 0.01"),
    ({"map": {"image": {"path": "x.png", "rows": 2, "cols": 2, "views": True}}}, "views"),
])
def test_strict_types_and_ranges(overrides, match):
    with pytest.raises(SemcovError, match=match):
        world_from_dict(doc(**overrides))


def test_just_inside_the_ranges():
    w = world_from_dict(doc(seed=2**63 - 1, cell_size_m=2, classes=None,
                            sharing={"speed_cells_per_s": 0.01}, faults={"until_s": 86400.0, "seed": 0}))
    assert w.seed == 2**63 - 1 and w.grid.cell_size_m == 2.0
    robots = [{**r, "capabilities": [6]} for r in ROBOTS]
    table = world_from_dict(doc(classes=[{"id": 6, "name": "road", "color": [0, 255, 0]}], robots=robots)).taxonomy
    assert table.classes[0].color == (0, 255, 0)


@pytest.mark.parametrize("params, match", [
    ({"road_spacing": 0}, "road_spacing: expected a finite number >= 1"),
    ({"road_spacing": -6}, "road_spacing"),
    ({"flood_share": float("nan")}, "flood_share"),
    ({"flood_share": 1.01}, "flood_share"),
    ({"road_width": True}, "road_width: expected a number, got True"),
    ({"damage_weights": [0, 0, 0, 0]}, "positive sum"),
    ({"damage_weights": [1, 1]}, "4 weights"),
    ({"bogus": 1}, "unknown scene parameters"),
])
def test_scene_parameters(params, match):
    with pytest.raises(SemcovError, match=match):
        SceneParams.from_dict(params)
    assert SceneParams.from_dict({"road_spacing": 1, "flood_share": 1.0}).road_spacing == 1.0  # at the limits


def test_planner_params_validated_against_declared_parameters():
    with pytest.raises(SemcovError, match=r"unknown parameter\(s\) \['bogus'\] of planner 'proposed'; it accepts none"):
        get_planner("proposed").check_params({"bogus": 1}, code=False)
    with pytest.raises(SemcovError, match=r"unknown parameter\(s\) \['bogus'\] of planner 'balanced'; it accepts \["):
        get_planner("balanced").check_params({"bogus": 1}, code=False)
    with pytest.raises(SemcovError, match="planner.params.max_rounds: Input should be greater than or equal to 1"):
        get_planner("balanced").check_params({"max_rounds": 0}, code=False)
    with pytest.raises(SemcovError, match="planner.params.max_rounds: Input should be a valid integer"):
        get_planner("balanced").check_params({"max_rounds": True}, code=False)
    assert get_planner("balanced").check_params({"max_rounds": 1}, code=False) == {"max_rounds": 1}
    with pytest.raises(SemcovError, match="admitted"):  # code-only arguments never come from a world file
        get_planner("proposed").check_params({"admitted": [[True]]}, code=False)
    assert get_planner("proposed").check_params({"admitted": None}) == {"admitted": None}
    for entry in PLANNERS.values():  # every declared parameter is one the planner function takes
        import inspect

        accepted = set(inspect.signature(entry.plan).parameters)
        assert set(entry.params.model_fields) <= accepted and entry.code_params <= accepted, entry.name


def test_planner_params_through_the_cli(tmp_path):
    world = write(tmp_path, yaml.safe_dump(doc(planner={"name": "proposed", "params": {"bogus": 1}})))
    rc, err = run(tmp_path, world)
    assert rc == 2 and "planner 'proposed'" in err and not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------ budgets


def _png(width: int, height: int) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(b"\x00" * 16)) + chunk(b"IEND", b""))


def test_image_headers_checked_before_decoding(tmp_path):
    import cv2

    cv2.imwrite(str(tmp_path / "small.png"), np.full((3, 5), 6, np.uint8))
    cv2.imwrite(str(tmp_path / "small.tif"), np.full((3, 5), 6, np.uint8))
    assert image_size(tmp_path / "small.png", "m") == (3, 5) and image_size(tmp_path / "small.tif", "m") == (3, 5)
    (tmp_path / "huge.png").write_bytes(_png(100_000, 100_000))
    with pytest.raises(SemcovError, match=r"map.mask.path: .*declares 100000x100000 = 10000000000 pixels, over the limit"):
        world_from_dict(doc(map={"mask": {"path": "huge.png", "rows": 2, "cols": 2}}), base_dir=tmp_path)
    with pytest.raises(SemcovError, match="map.image.path: .*over the limit"):
        world_from_dict(doc(map={"image": {"path": "huge.png", "rows": 2, "cols": 2}}), base_dir=tmp_path)


def test_npy_headers(tmp_path):
    np.save(tmp_path / "ok.npy", np.full((2, 2), 6, np.int64))
    assert world_from_dict(doc(map={"npy": "ok.npy"}), base_dir=tmp_path).grid.shape == (2, 2)
    np.save(tmp_path / "empty.npy", np.zeros((0, 0), np.int64))
    np.savez(tmp_path / "a.npz", a=np.zeros((2, 2)))
    (tmp_path / "empty.bin").write_bytes(b"")
    np.lib.format.open_memmap(tmp_path / "big.npy", mode="w+", dtype=np.int8, shape=(501, 500))  # header only matters
    for name, match in (("empty.npy", "the array is empty"), ("a.npz", r"zip archive \(.npz\?\)"),
                        ("empty.bin", "not a .npy file .*empty"), ("big.npy", "501x500 = 250500 cells, over the limit of 250000")):
        with pytest.raises(SemcovError, match=match):
            world_from_dict(doc(map={"npy": name}), base_dir=tmp_path)


def test_declared_grid_sizes(tmp_path):
    rows = DEFAULT_LIMITS.cells // 500
    with pytest.raises(SemcovError, match=r"map.scene: 100000x100000 = 10000000000 cells, over the limit"):
        world_from_dict(doc(map={"scene": {"rows": 100_000, "cols": 100_000}}))
    with pytest.raises(SemcovError, match=rf"map.scene: {rows + 1}x500"):
        world_from_dict(doc(map={"scene": {"rows": rows + 1, "cols": 500}}))
    with pytest.raises(SemcovError, match="map.scene.pixels_per_cell: expected at most 64, got 1000"):
        world_from_dict(doc(map={"scene": {"rows": 20, "cols": 20, "pixels_per_cell": 1000}}))
    with pytest.raises(SemcovError, match="render 25600000 pixels"):  # 20x20 cells at 64 ppc is inside, 2000 x 2000 at 8 not
        from semcov.config.world import parse_world
        from semcov.maps.sources import load_map

        load_map(parse_world(doc(map={"scene": {"rows": 400, "cols": 250, "pixels_per_cell": 16}}),
                             limits=replace(DEFAULT_LIMITS, pixels=25_599_999)))
    # the command-line override lets a bigger map through
    world = write(tmp_path, yaml.safe_dump(doc(map={"inline": [[6] * 30] * 30})))
    assert run(tmp_path, world, "--max-cells", "899")[0] == 2
    assert run(tmp_path, world, "--max-cells", "900")[0] == 0


def test_mission_time_bounded():
    truth = {"cells": [], "events": [{"t": 10.0, "cells": [[0, 0]], "class": 6}]}
    world_from_dict(doc(truth=truth, sharing={"speed_cells_per_s": 0.01}))  # 4 cells: 1270 s at 10 Hz, inside
    with pytest.raises(SemcovError, match="sharing: the closed loop may run .* ticks, over the limit"):
        world_from_dict(doc(map={"inline": [[6] * 100] * 100}, robots=[{**ROBOTS[0]}], truth=truth,
                            sharing={"speed_cells_per_s": 0.01}))
    with pytest.raises(SemcovError, match="sharing.max_time_s"):
        world_from_dict(doc(truth=truth, sharing={"max_time_s": float("inf")}))


def test_geometry_and_motion(tmp_path):
    with pytest.raises(SemcovError, match="elevation_m: expected a non-empty rectangular"):
        world_from_dict(doc(geometry={"elevation_m": [[0.0, 1.0], [0.0]]}))
    with pytest.raises(SemcovError, match=r"geometry.elevation_m: expected 2 rows of 2 heights"):
        world_from_dict(doc(geometry={"elevation_m": [[0.0, 1.0, 2.0], [0.0, 1.0, 2.0]]}))
    assert world_from_dict(doc(geometry={"elevation_m": [[0.0, 1.0], [0.0, 1.0]]})).geometry.elevation_m is not None
    with pytest.raises(SemcovError, match=r"robots\[0\].motion.model"):
        world_from_dict(doc(robots=[{**ROBOTS[0], "motion": {"model": "../../etc/passwd"}}, ROBOTS[1]]))
    with pytest.raises(SemcovError, match="no URDF 'missing.urdf'"):
        world_from_dict(doc(robots=[{**ROBOTS[0], "motion": {"model": "missing.urdf"}}, ROBOTS[1]]))


def test_cuda_on_a_cpu_only_torch(tmp_path):
    torch = pytest.importorskip("torch")
    import cv2

    cv2.imwrite(str(tmp_path / "img.png"), np.zeros((8, 8, 3), np.uint8))
    image = {"path": "img.png", "rows": 2, "cols": 2, "device": "cuda"}
    if torch.cuda.is_available():
        image["device"] = f"cuda:{torch.cuda.device_count()}"
        match = "CUDA device"
    else:
        match = "sees no CUDA GPU"
    with pytest.raises(SemcovError, match=f"map.image.device: .*{match}"):
        world_from_dict(doc(map={"image": image}), base_dir=tmp_path)
    with pytest.raises(SemcovError, match="map.image.device"):
        world_from_dict(doc(map={"image": {**image, "device": "tpu"}}), base_dir=tmp_path)


# ----------------------------------------------------------------------------------- messages


def test_messages_are_short(tmp_path):
    huge = "x" * 1_000_000
    world = write(tmp_path, yaml.safe_dump(doc(name=huge, robots=[{**ROBOTS[0], "platform": huge}])))
    rc, err = run(tmp_path, world)
    assert rc == 2 and len(err.encode()) <= 2048 and err.count("error: ") == 1
    many = write(tmp_path, yaml.safe_dump(doc(**{f"bogus{i}": i for i in range(500)})), "many.yaml")
    rc, err = run(tmp_path, many)
    assert rc == 2 and len(err.encode()) <= 2048 and "more errors" in err


def test_native_library_output_folded_into_the_message(tmp_path):
    (tmp_path / "bad.png").write_bytes(_png(4, 4)[:40] + b"garbage")  # a valid header, broken data
    world = write(tmp_path, yaml.safe_dump(doc(map={"mask": {"path": "bad.png", "rows": 2, "cols": 2}})))
    r, w = os.pipe()
    saved = os.dup(2)
    os.dup2(w, 2)
    try:
        rc, err = run(tmp_path, world)
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(w)
    with os.fdopen(r, "rb") as f:
        raw = f.read()
    assert rc == 2 and err.startswith("error: ") and "map.mask.path" in err
    assert raw == b""  # nothing from libpng or OpenCV reached file descriptor 2


def test_example_worlds_still_load():
    for name in ("default.yaml", "default_truth.yaml", "default_truth_faults.yaml", "river_crossing.yaml",
                 "dynamics_rubble_gap.yaml"):
        assert load_world(Path(__file__).resolve().parents[1] / "worlds" / name).grid.shape[0] > 0


def test_inline_keys_are_hex_of_16_to_64_bytes():
    keys = {"server": "ab" * 16, "robots": {"spot": "cd" * 64}}
    assert world_from_dict(doc(sharing={"auth": {"keys": keys}})).sharing.auth.keys.server == "ab" * 16
    for bad in ("zz" * 16, "ab" * 15, "ab" * 65, "abc"):
        with pytest.raises(SemcovError, match="sharing.auth.keys.server"):
            world_from_dict(doc(sharing={"auth": {"keys": {"server": bad}}}))


def test_the_pixel_budget_reaches_the_aerial_image_read_of_a_world():
    """--max-pixels applies where map.image is segmented too (aero1_480.jpg: 480 x 360 = 172,800 px)."""
    from semcov.config.loading import Limits
    from semcov.perception.segmenters import read_aerial

    photo = Path(__file__).parent / "data" / "real_photos" / "aero1_480.jpg"
    assert read_aerial(photo, "map.image.path", Limits(pixels=480 * 360))[0].shape == (360, 480, 3)
    with pytest.raises(SemcovError, match="map.image.path"):
        read_aerial(photo, "map.image.path", Limits(pixels=480 * 360 - 1))
