"""The replay page drawn by a real browser: headless Chromium (software WebGL) takes a screenshot of
`replay_html`'s page on a 40 m, a 150 m and a 512 m map, and its pixels must show the ground and
both robots' trajectory lines.

The scene is a flat ground mesh in one saturated colour (magenta) so that lit ground pixels are
told apart by hue alone; spot's trajectory runs along the map's south-west to north-east diagonal
just above the ground, hawk's along the other diagonal at 10 m. A line is taken as drawn when
pixels of its robot's hue (matplotlib tab10 blue, orange) spread over more than a quarter of the
ground's width on screen (a robot body alone is far smaller). The page's legend is removed first
(it holds squares of the robot colours). And scene.glb loaded by a glTF loader (three.js's, in
the browser) stands upright. Skipped when no headless Chromium is installed (Debian:
`apt-get install chromium-headless-shell`).
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess

import numpy as np
import pytest

from test_export_replay import CELL, _plan

BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser")
WIDTH, HEIGHT = 800, 600


def _browser() -> str:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip(f"no headless Chromium on PATH (looked for {', '.join(BROWSERS)})")


def _hues(png) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(hue in degrees, saturation, value) per pixel of a screenshot."""
    from matplotlib.colors import rgb_to_hsv
    from PIL import Image

    hsv = rgb_to_hsv(np.asarray(Image.open(png).convert("RGB"), dtype=np.float64) / 255.0)
    return hsv[..., 0] * 360.0, hsv[..., 1], hsv[..., 2]


def _page(side_cells: int) -> str:
    from semcov.export.replay import replay_html

    doc = _plan()
    side = side_cells * CELL
    doc["grid"]["classes"] = [[6] * side_cells for _ in range(side_cells)]
    doc["dynamics"]["removed_cells"] = []
    n = 41
    s = np.linspace(0.05 * side, 0.95 * side, n)
    t = np.linspace(0.0, 60.0, n).round(3).tolist()
    doc["dynamics"]["robots"] = [
        {"name": "spot", "transitions": [{"status": "accept", "trajectory": {"t": t, "xyz": [[float(v), float(v), 0.3] for v in s], "yaw": [0.785] * n}}]},
        {"name": "hawk", "transitions": [{"status": "accept", "trajectory": {"t": t, "xyz": [[float(v), float(side - v), 10.0] for v in s]}}]},
    ]
    xs = np.linspace(0.0, side, 11)
    gx, gy = np.meshgrid(xs, xs)
    verts = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(121)])
    idx = np.arange(121).reshape(11, 11)
    faces = np.concatenate([np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel()]),
                            np.column_stack([idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()])])
    page, _ = replay_html(doc, verts, faces, np.tile([1.0, 0.0, 1.0], (121, 1)))
    return re.sub(r'<div id="semcov-legend".*?</div>\n', "", page, flags=re.S)


@pytest.mark.slow
@pytest.mark.drake
@pytest.mark.parametrize("side_cells", [20, 75, 256])  # 40 m, 150 m and 512 m of 2 m cells
def test_browser_draws_the_ground_and_both_paths(side_cells, tmp_path):
    browser = _browser()
    html = tmp_path / "replay.html"
    html.write_text(_page(side_cells))
    png = tmp_path / "shot.png"
    res = subprocess.run([browser, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                          f"--window-size={WIDTH},{HEIGHT}", "--virtual-time-budget=8000", f"--screenshot={png}", html.as_uri()],
                         capture_output=True, text=True, timeout=180)
    assert res.returncode == 0 and png.is_file(), res.stderr[-2000:]
    hue, sat, val = _hues(png)
    ground = (sat > 0.5) & (val > 0.15) & (np.abs(hue - 300.0) < 15.0)
    assert ground.mean() > 0.15, f"ground covers {ground.mean():.1%} of the screenshot"
    cols = np.nonzero(ground.any(axis=0))[0]
    ground_width = cols.max() - cols.min()
    for name, target in (("spot", 205.0), ("hawk", 28.0)):  # tab10 blue (31, 119, 180), orange (255, 127, 14)
        line = (sat > 0.5) & (val > 0.3) & (np.abs(hue - target) < 12.0)
        assert line.sum() > 30, f"{name}: {line.sum()} pixels of its colour"
        xs = np.nonzero(line.any(axis=0))[0]
        assert xs.max() - xs.min() > 0.25 * ground_width, f"{name}: its colour spans {xs.max() - xs.min()} of {ground_width} px"


def _embedded_gltf(glb, out):
    """A .gltf (JSON, its one buffer as a base64 data URI) of a .glb file: Drake's Meshcat loads .gltf."""
    import base64
    import json
    import struct

    data = glb.read_bytes()
    json_len, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20:20 + json_len])
    bin_len, _ = struct.unpack_from("<II", data, 20 + json_len)
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(data[28 + json_len:28 + json_len + bin_len]).decode()
    out.write_text(json.dumps(doc))
    return out


def _project(points, eye, target, fov_deg=75.0):
    """Pixel (x, y) of world points (z up) in a WIDTH x HEIGHT perspective view from `eye` to
    `target` with a vertical field of view `fov_deg` (the viewer's camera: three.js, 75 degrees)."""
    f = (target - eye) / np.linalg.norm(target - eye)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    d = points - eye
    xc, yc, zc = d @ r, d @ u, d @ f
    t = math.tan(math.radians(fov_deg) / 2)
    return np.column_stack([(xc / (zc * t * WIDTH / HEIGHT) + 1) / 2 * WIDTH, (1 - yc / (zc * t)) / 2 * HEIGHT])


@pytest.mark.slow
@pytest.mark.drake
def test_a_gltf_loader_shows_scene_glb_upright(tmp_path):
    """scene.glb loaded by three.js's GLTFLoader in the browser (through Drake's Meshcat, which
    turns glTF's y-up into its z-up world) lies where frame map puts it: every pixel the mesh
    covers falls inside the projection of its map-frame vertices, and the flat ground's projection
    is covered. The old z-up file, loaded the same way, stands on its side and fails the check."""
    from matplotlib.path import Path as MPath
    from PIL import Image
    from pydrake.geometry import Mesh, Meshcat, MeshcatParams
    from scipy.spatial import ConvexHull

    from dynamics.scene3d import build_scene
    from semcov.config.motion import geometry_spec
    from semcov.core.grid import SemanticGrid

    browser = _browser()
    scene = build_scene(SemanticGrid(np.array([[6] * 10 + [1] * 2] * 8), 2.0), geometry_spec(None), seed=5)  # buildings on the east side
    scene.export_glb(tmp_path / "scene.glb", stride=4)
    mesh = scene.to_mesh("top", 4)
    mesh.export(tmp_path / "old.glb", file_type="glb")  # the former file: z-up vertices, no root node
    eye, target = np.array([12.0, -20.0, 18.0]), np.array([12.0, 8.0, 0.0])

    def shot(name, path):
        meshcat = Meshcat(MeshcatParams(host="localhost"))
        try:
            for hide in ("/Grid", "/Axes"):
                meshcat.SetProperty(hide, "visible", False)
            if path is not None:
                meshcat.SetObject("/scene", Mesh(str(_embedded_gltf(path, tmp_path / f"{name}.gltf"))))
            meshcat.SetCameraPose(eye.tolist(), target.tolist())
            page = meshcat.StaticHtml()
        finally:
            del meshcat
        (tmp_path / f"{name}.html").write_text(page)
        png = tmp_path / f"{name}.png"
        res = subprocess.run([browser, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                              f"--window-size={WIDTH},{HEIGHT}", "--virtual-time-budget=8000", f"--screenshot={png}",
                              (tmp_path / f"{name}.html").as_uri()], capture_output=True, text=True, timeout=180)
        assert res.returncode == 0 and png.is_file(), res.stderr[-2000:]
        return np.asarray(Image.open(png).convert("RGB"), dtype=np.float64)

    background = shot("background", None)
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    pixels = np.column_stack([xx.ravel() + 0.5, yy.ravel() + 0.5])

    def region(points):
        p = _project(points, eye, target)
        return MPath(p[ConvexHull(p).vertices]).contains_points(pixels).reshape(HEIGHT, WIDTH)

    everything, ground = region(mesh.vertices), region(mesh.vertices[mesh.vertices[:, 2] < 0.5])
    result = {}
    for name in ("scene", "old"):
        drawn = np.abs(shot(name, tmp_path / f"{name}.glb") - background).max(axis=2) > 30
        drawn[:30] = False  # the viewer's "Open Controls" bar
        result[name] = ((drawn & everything).sum() / drawn.sum(), (drawn & ground).sum() / ground.sum())
    inside, covered = result["scene"]
    assert inside > 0.98 and covered > 0.95, result
    assert result["old"][0] < 0.9, result  # the check tells a file on its side apart
