"""python -m semcov.export replay and semcov.run --replay: the 3D replay page written by Drake's Meshcat.

What a user depends on: the file opens with no server and no network (every script inline, every
scene command a `data:` URL), each robot's animation track has one keyframe per grounded sample
(round(t * fps) on the robot's grounded clock, the later sample of a shared keyframe winning; the
rule of the module docstring), at the sample's position and heading, the scene mesh is the world's
surface, refused and undecided cells are drawn above it, and a real browser renders a scene.
The page's embedded msgpack commands are decoded here with the `msgpack` package, independently
of Meshcat's JavaScript.
"""

from __future__ import annotations

import base64
import json
import math
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import msgpack
import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.export.__main__ import main as export_main
from semcov.export.replay import write_replay

ROOT = Path(__file__).resolve().parents[1]
FPS = 64
CELL = 2.0
GRID = [[6, 6, 6, 1],
        [6, 6, 6, 1],
        [6, 7, 6, 6]]


def _step(t, xyz, yaw=None):
    traj = {"t": t, "xyz": xyz}
    if yaw is not None:
        traj["yaw"] = yaw
    return {"status": "accept", "reason": "", "trajectory": traj}


def _plan() -> dict:
    spot = [
        _step([0, 0.25, 0.5], [[1, 1, 0], [1.5, 1, 0], [2, 1, 0]], [0, 0, 0]),
        _step([0, 0.25, 0.5], [[2, 1, 0], [2.5, 1, 0], [3, 1, 0]], [0, 0.1, 0.2]),
        {"status": "refuse", "reason": "step_height", "trajectory": None},  # refused: no time, no sample
        # 0.4 / 64 s after the previous sample: the same keyframe (64), which it replaces; 1.6 / 64: keyframe 66
        _step([0, 0.4 / FPS, 1.6 / FPS], [[3, 1, 0], [3, 1.1, 0], [3, 1.3, 0]], [1.0, 1.2, 1.5]),
    ]
    hawk = [  # no yaw: heading of horizontal travel, kept while climbing
        _step([0, 0.5, 1.0], [[7, 5, 10], [8, 5, 10], [9, 5, 10]]),
        _step([0, 0.5, 1.0], [[9, 5, 10], [9, 6, 10], [9, 6, 11]]),
    ]
    removed = [
        {"robot": "spot", "cell": [0, 3], "status": "refuse", "reason": "step_height", "detail": "0.9 m > 0.15 m"},
        {"robot": "spot", "cell": [1, 3], "status": "refuse", "reason": "step_height"},
        {"robot": "hawk", "cell": [0, 0], "status": "undecided", "reason": "ceiling"},
    ]
    return {
        "world": {"name": "replay-test", "spec": {
            "name": "replay-test", "seed": 5, "cell_size_m": CELL,
            "robots": [{"name": "spot", "platform": "quadruped", "motion": {"body_length_m": 0.6, "body_width_m": 0.3}},
                       {"name": "hawk", "platform": "uav", "motion": {"arm_length_m": 0.2}}]}},
        "seed": 5,
        "grid": {"classes": GRID, "cell_size_m": CELL},
        "robots": [{"name": "spot", "platform": "quadruped", "start": [2, 0], "path": [[2, 0], [2, 1]]},
                   {"name": "hawk", "platform": "uav", "start": [0, 0], "path": [[0, 0], [0, 1]]}],
        "assignment": [[1, 1, 1, 1], [0, 0, 1, 1], [0, 0, 0, 0]],
        "dynamics": {"robots": [{"name": "spot", "transitions": spot}, {"name": "hawk", "transitions": hawk}],
                     "removed_cells": removed, "reasons": {"step_height": "a step above the robot's limit"}},
    }


@pytest.fixture()
def run_dir(tmp_path):
    d = tmp_path / "run"
    d.mkdir()
    (d / "plan.json").write_text(json.dumps(_plan()))
    return d


# ---- an independent reading of the page --------------------------------------------------------
class _Refs(HTMLParser):
    """Every src/href attribute and every <script> start tag of a page."""

    def __init__(self):
        super().__init__()
        self.refs, self.scripts = [], []

    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k in ("src", "href", "data", "poster"):
                self.refs.append((tag, k, v))
        if tag == "script":
            self.scripts.append(dict(attrs))


def commands(page: str) -> list[dict]:
    """The scene commands embedded in the page (base64 msgpack in data: URLs), decoded; typed arrays
    (msgpack extension types 0x16 Uint32Array, 0x17 Float32Array) as numpy arrays."""
    kinds = {0x16: np.uint32, 0x17: np.float32, 0x12: np.uint8}

    def ext(code, data):
        return np.frombuffer(data, dtype=kinds[code]) if code in kinds else msgpack.ExtType(code, data)

    blobs = re.findall(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]*)"\)', page)
    return [msgpack.unpackb(base64.b64decode(b), ext_hook=ext, strict_map_key=False) for b in blobs]


def objects(cmds: list[dict]) -> dict[str, dict]:
    return {c["path"]: c["object"] for c in cmds if c["type"] == "set_object"}


def animations(cmds: list[dict]) -> tuple[dict[str, dict[str, list]], dict]:
    """(path -> track name -> keys, the command itself) of the page's set_animation command."""
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    return {a["path"]: {t["name"]: t["keys"] for t in a["clip"]["tracks"]} for a in anim["animations"]}, anim


def mesh_positions(obj: dict) -> np.ndarray:
    return obj["geometries"][0]["data"]["attributes"]["position"]["array"].reshape(-1, 3)


def expected_keys(transitions: list[dict], fps: float = FPS) -> dict[int, tuple[tuple[float, float, float], float]]:
    """keyframe -> (xyz, heading) of a robot's grounded steps, by the documented rule, written
    out here: steps one after another (each from the previous step's last t), a sample at or before
    the previous one dropped, heading the recorded yaw or else the direction of the next horizontal
    move (kept while not moving horizontally), keyframe round(t * fps), the later sample winning."""
    samples, offset, last = [], 0.0, -1.0
    for tr in transitions:
        traj = tr.get("trajectory")
        if not traj:
            continue
        for k, t in enumerate(traj["t"]):
            if offset + t > last + 1e-9:
                samples.append([offset + t, tuple(map(float, traj["xyz"][k])), traj["yaw"][k] if "yaw" in traj else None])
                last = offset + t
        offset += traj["t"][-1]
    moves = [math.atan2(b[1][1] - a[1][1], b[1][0] - a[1][0]) if math.dist(a[1][:2], b[1][:2]) > 1e-6 else None
             for a, b in zip(samples, samples[1:])] + [None]
    head = next((m for m in moves if m is not None), 0.0)
    out = {}
    for s, m in zip(samples, moves):
        head = head if m is None else m
        out[round(s[0] * fps)] = (s[1], s[2] if s[2] is not None else head)
    return out


# ---- the synthetic run ---------------------------------------------------------------------------
@pytest.fixture()
def page(run_dir):
    out, summary = write_replay(run_dir)
    assert out == run_dir / "replay.html"
    return out.read_text(), summary


def test_page_is_self_contained(page):
    text, _ = page
    refs = _Refs()
    refs.feed(text)
    assert refs.refs == []  # no src=, href=: nothing loaded from anywhere
    assert refs.scripts and all("src" not in s for s in refs.scripts)
    literal_fetches = re.findall(r'fetch\("([^"]*)"', text)
    assert len(literal_fetches) >= 8 and all(u.startswith("data:") for u in literal_fetches)
    # nor from script: no source assigned a remote address (three.js's WebXR button has an <a href>
    # to a web page, a link a user may click, which loads nothing)
    assert not re.search(r"""\bsrc\s*=\s*["'](?:https?:)?//""", text)
    assert not re.search(r"""(?:fetch|Worker|importScripts|open)\(\s*["'](?:https?:)?//""", text)
    assert not re.search(r"""url\(\s*["']?https?:""", text)
    assert not re.search(r"""\bimport\s*\(?\s*["']https?:""", text)


def test_robot_tracks_have_the_keyframes_of_the_plan(page):
    text, summary = page
    tracks, anim = animations(commands(text))
    assert anim["options"]["play"] is True
    doc = _plan()
    # by hand: spot 7 samples after the shared endpoints are dropped, two of them in keyframe 64;
    # hawk 5 samples, 0.5 s apart
    assert summary["keyframes"] == {"spot": 6, "hawk": 5}
    for rd in doc["dynamics"]["robots"]:
        want = expected_keys(rd["transitions"])
        got = tracks[f"/semcov/robots/{rd['name']}"]
        assert len(got[".position"]) == len(got[".quaternion"]) == len(want) == summary["keyframes"][rd["name"]]
        assert [k["time"] for k in got[".position"]] == sorted(want)
        np.testing.assert_allclose([k["value"] for k in got[".position"]], [want[f][0] for f in sorted(want)], atol=1e-12)
        quats = [[0.0, 0.0, math.sin(want[f][1] / 2), math.cos(want[f][1] / 2)] for f in sorted(want)]  # x, y, z, w
        np.testing.assert_allclose([k["value"] for k in got[".quaternion"]], quats, atol=1e-9)
    spot = dict((k["time"], k["value"]) for k in tracks["/semcov/robots/spot"][".position"])
    assert spot[64] == pytest.approx([3, 1.1, 0]) and spot[66] == pytest.approx([3, 1.3, 0])
    hawk = [k["value"] for k in tracks["/semcov/robots/hawk"][".quaternion"]]
    assert hawk[0] == pytest.approx([0, 0, 0, 1]) and hawk[-1] == pytest.approx([0, 0, math.sqrt(0.5), math.sqrt(0.5)])


def test_scene_is_the_worlds_surface_and_removed_cells_stand_above_it(page):
    from semcov.config.motion import geometry_spec
    from dynamics.scene3d import build_scene
    from semcov.core.grid import SemanticGrid

    text, summary = page
    objs = objects(commands(text))
    scene = build_scene(SemanticGrid(np.array(GRID), CELL), geometry_spec(None), seed=5)
    want = scene.to_mesh("top", 1).vertices
    got = mesh_positions(objs["/semcov/scene"])
    assert summary["scene"].startswith("rebuilt") and got.shape == want.shape
    assert np.allclose(got, want, atol=1e-5)
    assert got[:, 2].max() > 2.0  # the buildings of column 3 stand up
    spot, hawk = mesh_positions(objs["/semcov/removed/spot/refuse"]), mesh_positions(objs["/semcov/removed/hawk/undecided"])
    assert len(spot) == 2 * 8 and len(hawk) == 8 and summary["removed_cells"] == 3
    for r, c, slab in ((0, 3, spot[:8]), (1, 3, spot[8:]), (0, 0, hawk)):
        x0, y0 = c * CELL, (len(GRID) - 1 - r) * CELL
        inside = (want[:, 0] > x0) & (want[:, 0] < x0 + CELL) & (want[:, 1] > y0) & (want[:, 1] < y0 + CELL)
        assert slab[:, 2].min() > want[inside, 2].max()  # above everything in its cell
        assert slab[:, 0].min() > x0 and slab[:, 0].max() < x0 + CELL and slab[:, 1].min() > y0 and slab[:, 1].max() < y0 + CELL
    for reason in ("step_height", "ceiling"):
        assert reason in text  # the legend
    assert {"/semcov/robots/spot/body", "/semcov/robots/hawk/body", "/semcov/trajectories/spot", "/semcov/trajectories/hawk"} <= set(objs)


def test_scene_glb_is_read_when_the_run_wrote_one(run_dir):
    import trimesh

    from semcov.config.motion import geometry_spec
    from dynamics.scene3d import build_scene
    from semcov.core.grid import SemanticGrid

    scene = build_scene(SemanticGrid(np.array(GRID), CELL), geometry_spec(None), seed=5)
    scene.export_glb(run_dir / "scene.glb", stride=4)
    out, summary = write_replay(run_dir, run_dir / "other.html")
    got = mesh_positions(objects(commands(out.read_text()))["/semcov/scene"])
    assert summary["scene"] == "scene.glb"
    # the replay draws the surface in frame map (z up), whatever the file's root node does for glTF
    assert np.allclose(got, scene.to_mesh("top", 4).vertices, atol=1e-5)
    assert got[:, 2].max() == pytest.approx(float(scene.top[::4, ::4].max()), abs=1e-4)
    del trimesh


def _glb_json(path):
    """The JSON chunk of a GLB file (glTF 2.0 binary: 12-byte header, then chunks of length, type, data)."""
    import struct

    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data)
    chunk_len, chunk_type = struct.unpack_from("<II", data, 12)
    assert chunk_type == 0x4E4F534A  # "JSON"
    return json.loads(data[20:20 + chunk_len])


def test_scene_glb_is_y_up(tmp_path):
    """glTF is y-up: the node holding the mesh carries a matrix taking map's up (+z) to +y, east (+x)
    to +x; loaded with its node transforms applied (as a glTF viewer shows it, here trimesh), the
    heights are along +y and the map's 8 x 6 m extent lies in x and -z."""
    import trimesh

    from semcov.config.motion import geometry_spec
    from dynamics.scene3d import build_scene
    from semcov.core.grid import SemanticGrid

    scene = build_scene(SemanticGrid(np.array(GRID), CELL), geometry_spec(None), seed=5)
    path = scene.export_glb(tmp_path / "scene.glb", stride=4)
    gltf = _glb_json(path)
    mesh_nodes = [n for n in gltf["nodes"] if "mesh" in n]
    assert len(mesh_nodes) == 1
    chain = [mesh_nodes[0]]  # the node and its parents, up to a scene root
    while True:
        parent = [n for n in gltf["nodes"] if gltf["nodes"].index(chain[-1]) in n.get("children", [])]
        if not parent:
            break
        chain.append(parent[0])
    m = np.eye(4)
    for node in chain:
        local = np.array(node.get("matrix", np.eye(4).reshape(-1).tolist()), dtype=np.float64).reshape(4, 4).T  # column-major
        assert "rotation" not in node or "matrix" not in node
        m = local @ m
    up, east, north = m[:3, :3] @ [0, 0, 1], m[:3, :3] @ [1, 0, 0], m[:3, :3] @ [0, 1, 0]
    assert np.allclose(up, [0, 1, 0]) and np.allclose(east, [1, 0, 0]) and np.allclose(north, [0, 0, -1])
    viewed = trimesh.load(path, force="mesh")
    lo, hi = viewed.bounds
    assert hi[1] == pytest.approx(float(scene.top[::4, ::4].max()), abs=1e-4)
    assert lo[0] >= 0 and hi[0] <= 4 * CELL and lo[2] >= -3 * CELL - 1e-6 and hi[2] <= 1e-6


def test_fps_sets_the_keyframes(run_dir):
    out, summary = write_replay(run_dir, fps=2.0)  # 0.5 s keyframes: spot's samples at 1.0, 1.006, 1.025 s share one
    tracks, anim = animations(commands(out.read_text()))
    assert summary["keyframes"]["spot"] == len(expected_keys(_plan()["dynamics"]["robots"][0]["transitions"], 2.0)) == 3
    assert [k["time"] for k in tracks["/semcov/robots/spot"][".position"]] == [0, 1, 2]


def test_bad_input_is_refused(run_dir, tmp_path, capsys):
    doc = _plan()
    for tr in doc["dynamics"]["robots"]:
        tr["transitions"] = [{"status": "refuse", "reason": "x", "trajectory": None}]
    (run_dir / "plan.json").write_text(json.dumps(doc))
    with pytest.raises(SemcovError, match="no grounded trajectory"):
        write_replay(run_dir)
    del doc["dynamics"]
    (run_dir / "plan.json").write_text(json.dumps(doc))
    assert export_main(["replay", str(run_dir)]) == 2
    assert "no grounded trajectory" in capsys.readouterr().err
    assert export_main(["replay", str(tmp_path / "nowhere")]) == 2
    assert "has no plan.json" in capsys.readouterr().err
    (run_dir / "plan.json").write_text(json.dumps(_plan()))
    for fps in ("0", "-1", "nan"):
        assert export_main(["replay", str(run_dir), "--fps", fps]) == 2
        assert "fps must be a positive number" in capsys.readouterr().err
    assert export_main(["replay", str(run_dir), "--fps", "0.001", "--out", str(tmp_path / "r.html")]) == 0  # just above 0
    assert "spot: 1 keyframes" in capsys.readouterr().out


# ---- a real grounded run, and a real browser -----------------------------------------------------
@pytest.fixture(scope="module")
def grounded(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay") / "run"
    res = subprocess.run([sys.executable, "-m", "semcov.run", str(ROOT / "worlds/dynamics_rubble_gap.yaml"), "--no-figures",
                          "--replay", "--out", str(out)], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    return out


@pytest.mark.slow
@pytest.mark.drake
def test_run_writes_the_replay_of_its_grounded_run(grounded):
    doc = json.loads((grounded / "plan.json").read_text())
    text = (grounded / "replay.html").read_text()
    tracks, _ = animations(commands(text))
    for rd in doc["dynamics"]["robots"]:
        want = expected_keys(rd["transitions"])
        got = tracks[f"/semcov/robots/{rd['name']}"]
        assert len(got[".position"]) == len(got[".quaternion"]) == len(want) > 100
        np.testing.assert_allclose([k["value"] for k in got[".position"]], [want[f][0] for f in sorted(want)], atol=1e-9)
    objs = objects(commands(text))
    removed = doc["dynamics"]["removed_cells"]
    assert sum(len(mesh_positions(o)) for p, o in objs.items() if p.startswith("/semcov/removed/")) == 8 * len(removed) > 0
    assert "the run's scene" in text  # semcov.run hands over the scene it grounded on


def _browser() -> str | None:
    return next((b for b in ("chromium-headless-shell", "chromium", "chromium-browser") if shutil.which(b)), None)


def _screenshot(browser: str, html: Path, png: Path) -> np.ndarray:
    from PIL import Image

    flags = [] if browser.endswith("headless-shell") else ["--headless"]
    res = subprocess.run([browser, *flags, "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                          "--window-size=480,360", "--virtual-time-budget=3000", f"--screenshot={png}", html.as_uri()],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and png.is_file(), res.stderr[-2000:]
    return np.asarray(Image.open(png).convert("RGB")).astype(np.int64)


@pytest.mark.slow
@pytest.mark.drake
@pytest.mark.skipif(_browser() is None, reason="no headless chromium on this machine (apt-get install chromium-headless-shell)")
def test_page_renders_a_scene_in_a_headless_browser(grounded, tmp_path):
    """Debian's chromium (software WebGL, SwiftShader) loads the page, runs it for 3 s of virtual
    time and takes a screenshot; the same page with its scene commands taken out is the blank
    viewer. The scene must change a large part of the picture and bring the refused cells' red."""
    browser = _browser()
    page = (grounded / "replay.html").read_text()
    blank = tmp_path / "blank.html"
    blank.write_text(re.sub(r'fetch\("data:application/octet-binary;base64,[^"]*"\)', 'Promise.reject("removed")', page))
    shot = _screenshot(browser, grounded / "replay.html", tmp_path / "replay.png")
    empty = _screenshot(browser, blank, tmp_path / "blank.png")
    legend_free = (slice(0, 220), slice(None))  # the legend sits at the bottom left
    changed = (np.abs(shot - empty).sum(axis=2) > 30)[legend_free].mean()
    assert changed > 0.05, changed
    assert len(np.unique(shot.reshape(-1, 3), axis=0)) > 200  # shaded geometry, not a flat fill
    r, g, b = (shot[legend_free][..., k] for k in range(3))
    assert ((r > 2 * g + 20) & (r > 2 * b + 20)).sum() > 100  # the refused cells' slabs


def test_run_replay_without_grounding_fails_and_leaves_no_output(tmp_path, capsys):
    from semcov.run import main as run_main

    out = tmp_path / "run"
    assert run_main([str(ROOT / "worlds/default.yaml"), "--no-dynamics", "--no-figures", "--replay", "--out", str(out)]) == 2
    assert "no grounded trajectory" in capsys.readouterr().err
    assert not out.exists()


def _camera(cmds):
    """(eye in frame map, near, far) of the page's camera: the viewer's camera object lives in a
    y-up frame, (x, y, z) there is map (x, -z, y)."""
    props = {c["property"]: c["value"] for c in cmds if c["type"] == "set_property" and c["path"] == "/Cameras/default/rotated/<object>"}
    x, y, z = props["position"]
    return np.array([x, -z, y]), props["near"], props["far"]


@pytest.mark.parametrize("side_cells", [20, 75, 256])  # 40 m, 150 m and 512 m maps of 2 m cells
def test_camera_sees_the_whole_scene(side_cells):
    """The far plane lies beyond the farthest corner of the scene's box (ground, buildings, robots)
    from the eye, the near plane in front of it and close enough for the robots, on small and large
    maps (the viewer's default far plane is 100 m)."""
    from semcov.export.replay import replay_html

    doc = _plan()
    doc["grid"]["classes"] = [[6] * side_cells for _ in range(side_cells)]
    side = side_cells * CELL
    xs = np.linspace(0.0, side, 11)
    gx, gy = np.meshgrid(xs, xs)
    verts = np.column_stack([gx.ravel(), gy.ravel(), np.where(gx.ravel() > side / 2, 12.0, -1.5)])  # a 12 m block, a 1.5 m pool
    idx = np.arange(121).reshape(11, 11)
    faces = np.concatenate([np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel()]),
                            np.column_stack([idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()])])
    page, _ = replay_html(doc, verts, faces, np.full((121, 3), 0.5))
    eye, near, far = _camera(commands(page))
    corners = np.array([[x, y, z] for x in (0, side) for y in (0, side) for z in (-1.5, 12.0)])
    assert far > np.linalg.norm(corners - eye, axis=1).max()
    closest = float(np.linalg.norm(eye - np.array([side / 2, side / 2, 0.0])))
    assert 0 < near < 0.1 * closest and near <= 0.1 and far / near <= 1e6
