"""A grounded run as a 3D replay: one self-contained HTML page written by Drake's Meshcat.

`write_replay(run_dir)` reads a `python -m semcov.run` output directory and writes `replay.html`:
Drake's `pydrake.geometry.Meshcat` is filled with the scene and the robots, the robots' motion is
recorded into a Meshcat animation (`StartRecording`, `SetTransform(..., time_in_recording)`,
`PublishRecording`) and `Meshcat.StaticHtml()` gives the page: the viewer's JavaScript inline and
every scene command embedded as a base64 msgpack `data:` URL, so the file opens in a browser with
no server and no network.

What the page shows (frame `map`: x east, y north, z up, metres, origin at the grid's south-west
corner, as plan.json's `dynamics` section and `semcov.export.ros2`):
  /semcov/scene                the world's surface mesh (the `top` height field of
                               `dynamics.scene3d.Scene3D`, coloured by class): the scene given,
                               else RUN_DIR/scene.glb (its mesh's own vertices, frame map; the
                               file's root node that turns it y-up for glTF is left out), else
                               rebuilt from plan.json's world spec
                               (grid, geometry, seed), the same scene the run grounded on;
  /semcov/robots/<name>        each robot, moving along its grounded trajectory: a 0.3 m tall box
                               standing on the trajectory point (quadruped: its body length x width,
                               scaled up to at least 0.35 cell wide so it is visible on a large map)
                               or a disc centred on it (UAV: its rotor span, same minimum);
  /semcov/trajectories/<name>  the whole grounded trajectory as a line in the robot's colour;
  /semcov/removed/<name>/<status>  one flat slab per refused (red) or undecided (orange) cell of
                               `dynamics.removed_cells`, just above the cell's highest surface,
                               one layer per robot; the page's legend lists the reasons.

Camera. The viewer's camera looks at the map's centre from south-south-east and above, its near
and far planes fitted to the scene (`camera_fit`): far beyond the farthest corner of the scene's
box, so a 512 m map is drawn whole (the viewer's default far plane is 100 m).

Time. Each robot's track is its grounded trajectory on its own clock (the grounded steps one after
another from t = 0, `semcov.export.ros2.trajectory_samples`, the clock of the MCAP export's poses).
A sample at t seconds is keyframe round(t * fps) of the animation (default fps 64, a power of two,
so the keyframe times are exact binary fractions); two samples that round to the same keyframe keep
the later one. Every robot track therefore has `len({round(t * fps)})` keyframes on `.position`
and on `.quaternion`. Headings are those of the MCAP export (recorded yaw, else the direction of
horizontal travel).
"""

from __future__ import annotations

import html
import json
import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from semcov.core.errors import SemcovError
from semcov.export.ros2 import REFUSED_RGBA, UNDECIDED_RGBA, class_table, load_run, trajectory_samples

FPS = 64.0
MAX_SIDE_VERTICES = 200  # the scene mesh keeps at most this many vertices along its longer side
MIN_BODY_CELLS = 0.35  # robots are drawn at least this many cells wide
SLAB_M = 0.15  # thickness of a refused-cell slab (m)
TAB10 = [(0.122, 0.467, 0.706), (1.0, 0.498, 0.055), (0.173, 0.627, 0.173), (0.839, 0.153, 0.157), (0.580, 0.404, 0.741),
         (0.549, 0.337, 0.294), (0.890, 0.467, 0.761), (0.498, 0.498, 0.498), (0.737, 0.741, 0.133), (0.090, 0.745, 0.812)]


CAMERA_PATH = "/Cameras/default/rotated/<object>"  # the viewer's perspective camera (three.js)


def camera_fit(vertices: np.ndarray, extent: np.ndarray, top_m: float) -> tuple[float, float, list[float]]:
    """(near m, far m, eye position m in frame map) of a camera looking at the map's centre that
    sees the whole scene: the eye 1.08 "reaches" from the centre (reach: the map's longer side, or
    1.2 x the highest surface or robot if that is more), south-south-east and above; far: the
    eye's distance to the farthest corner of the scene's bounding box (map extent, lowest and
    highest z) times 1.5; near: far / 10^5, at most 0.1 m (three.js depth precision)."""
    reach = max(float(extent.max()), 1.2 * top_m, 1e-3)
    centre = np.array([extent[0] / 2, extent[1] / 2, 0.0])
    eye = centre + np.array([0.2, -0.8, 0.7]) * reach
    z_lo = min(float(vertices[:, 2].min(initial=0.0)), 0.0)
    z_hi = max(float(vertices[:, 2].max(initial=0.0)), top_m)
    corners = np.array([[x, y, z] for x in (0.0, extent[0]) for y in (0.0, extent[1]) for z in (z_lo, z_hi)])
    far = 1.5 * float(np.linalg.norm(corners - eye, axis=1).max())
    return min(0.1, far * 1e-5), far, eye.tolist()


def keyframe(t_s: float, fps: float = FPS) -> int:
    """Animation keyframe of a sample at `t_s` seconds of a robot's grounded clock."""
    return int(round(t_s * fps))


def robot_tracks(doc: dict[str, Any], fps: float = FPS) -> dict[str, list[tuple[int, tuple[float, float, float], float]]]:
    """Per robot name: its keyframes (frame, (x, y, z) m, yaw rad), frames strictly increasing,
    from plan.json's grounded trajectories; robots without a grounded sample are left out."""
    out = {}
    for rd in (doc.get("dynamics") or {}).get("robots", []):
        frames: dict[int, tuple[tuple[float, float, float], float]] = {}
        for t_s, xyz, yaw in trajectory_samples(rd.get("transitions", [])):
            frames[keyframe(t_s, fps)] = (xyz, yaw)  # the later sample of one keyframe wins
        if frames:
            out[rd["name"]] = [(f, xyz, yaw) for f, (xyz, yaw) in sorted(frames.items())]
    return out


def scene_mesh(run_dir: Path | None, doc: dict[str, Any], scene=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(vertices (N, 3) m, faces (M, 3), colours (N, 3) in 0..1, where from) of the run's surface:
    `scene` (a `Scene3D`) if given, else RUN_DIR/scene.glb, else the scene rebuilt from plan.json."""
    import trimesh

    table = class_table(doc)
    if scene is not None:
        source = "the run's scene"
    elif run_dir is not None and (Path(run_dir) / "scene.glb").is_file():
        path = Path(run_dir) / "scene.glb"
        try:
            loaded = trimesh.load(path, force="scene")
        except Exception as e:  # trimesh raises many types on a corrupt file
            raise SemcovError(f"replay: cannot read {path}: {e}") from None
        if len(loaded.geometry) != 1:
            raise SemcovError(f"replay: {path} holds {len(loaded.geometry)} meshes, expected the one surface semcov.run writes")
        # the mesh's own vertices are in frame map (z up); the file's root node only turns it y-up for glTF viewers
        mesh = next(iter(loaded.geometry.values()))
        colors = np.asarray(mesh.visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0 if mesh.visual.kind == "vertex" \
            else np.full((len(mesh.vertices), 3), 0.6)
        return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64), colors, "scene.glb"
    else:
        from semcov.config.motion import geometry_spec
        from dynamics.scene3d import build_scene
        from semcov.core.grid import SemanticGrid

        spec = (doc.get("world") or {}).get("spec") or {}
        grid = SemanticGrid(np.asarray(doc["grid"]["classes"], dtype=np.int16), float(doc["grid"]["cell_size_m"]))
        scene = build_scene(grid, geometry_spec(spec.get("geometry")), seed=int(doc.get("seed", 0)), taxonomy=_taxonomy(table))
        source = "rebuilt from plan.json (grid, geometry, seed)"
    stride = max(1, -(-max(scene.ground.shape) // MAX_SIDE_VERTICES))
    mesh = scene.to_mesh("top", stride, _taxonomy(table))
    colors = np.asarray(mesh.visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64), colors, source


def _taxonomy(table):
    """A Taxonomy of the run's class table (colours and class names only: no profiles)."""
    from semcov.core.taxonomy import Taxonomy

    return Taxonomy(classes=tuple(table), profiles={})


def _slabs(cells: list[tuple[int, int]], n_rows: int, cell_m: float, top_z: np.ndarray, dz: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (8K, 3), faces (12K, 3)) of one flat box per cell, 0.9 cell wide, its bottom `dz`
    above the cell's highest surface `top_z[r, c]`."""
    unit = np.array([[x, y, z] for z in (0, 1) for y in (-0.5, 0.5) for x in (-0.5, 0.5)], dtype=np.float64)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tri = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], dtype=np.int64)
    verts, faces = [], []
    for k, (r, c) in enumerate(cells):
        centre = np.array([(c + 0.5) * cell_m, (n_rows - r - 0.5) * cell_m, top_z[r, c] + dz])
        verts.append(centre + unit * np.array([0.9 * cell_m, 0.9 * cell_m, SLAB_M]))
        faces.append(tri + 8 * k)
    return np.concatenate(verts), np.concatenate(faces)


def _cell_tops(vertices: np.ndarray, n_rows: int, n_cols: int, cell_m: float) -> np.ndarray:
    """(R, C) highest mesh vertex z (m) over each cell (0 where no vertex falls in it)."""
    cols = np.clip((vertices[:, 0] // cell_m).astype(np.int64), 0, n_cols - 1)
    rows = np.clip(n_rows - 1 - (vertices[:, 1] // cell_m).astype(np.int64), 0, n_rows - 1)
    top = np.full(n_rows * n_cols, -np.inf)
    np.maximum.at(top, rows * n_cols + cols, vertices[:, 2])
    top[~np.isfinite(top)] = 0.0
    return top.reshape(n_rows, n_cols)


def replay_html(doc: dict[str, Any], vertices: np.ndarray, faces: np.ndarray, colors: np.ndarray, *, fps: float = FPS,
                scene_source: str = "") -> tuple[str, dict[str, Any]]:
    """The replay page of a plan.json document over a scene mesh (vertices (N, 3) m in frame map,
    faces (M, 3), per-vertex colours (N, 3) in 0..1), and a summary: per robot its keyframe count,
    removed cells, fps. SemcovError if no robot has a grounded trajectory."""
    from pydrake.geometry import Box, Cylinder, Meshcat, MeshcatParams, Rgba
    from pydrake.math import RigidTransform, RotationMatrix

    if not math.isfinite(fps) or fps <= 0:
        raise SemcovError(f"replay: fps must be a positive number, got {fps!r}")
    tracks = robot_tracks(doc, fps)
    if not tracks:
        raise SemcovError("replay: the run has no grounded trajectory (plan.json has no dynamics section with a grounded step; "
                          "run python -m semcov.run without --no-dynamics)")
    grid = np.asarray(doc["grid"]["classes"])
    n_rows, n_cols = grid.shape
    cell_m = float(doc["grid"]["cell_size_m"])
    robots = doc["robots"]
    order = {r["name"]: i for i, r in enumerate(robots)}
    spec_robots = {r.get("name"): r for r in ((doc.get("world") or {}).get("spec") or {}).get("robots", [])}

    try:
        meshcat = Meshcat(MeshcatParams(host="localhost"))
    except RuntimeError as e:
        raise SemcovError(f"replay: Drake's Meshcat could not start its local server: {e}") from None
    try:
        meshcat.SetProperty("/Grid", "visible", False)
        meshcat.SetTriangleColorMesh("/semcov/scene", np.asfortranarray(vertices.T), np.asfortranarray(faces.T.astype(np.int32)),
                                     np.asfortranarray(np.clip(colors, 0, 1).T))
        for name, keys in tracks.items():
            i = order.get(name, len(order))
            rgb = TAB10[i % 10]
            pts = np.array([xyz for _, xyz, _ in keys], dtype=np.float64)
            meshcat.SetLine(f"/semcov/trajectories/{name}", np.asfortranarray(pts.T), 2.0, Rgba(*rgb, 1.0))
            motion = (spec_robots.get(name) or {}).get("motion") or {}
            platform = robots[i]["platform"] if i < len(robots) else ""
            least = MIN_BODY_CELLS * cell_m
            if platform == "uav":
                span = 2 * float(motion.get("arm_length_m", 0.15)) + 0.1
                shape = Cylinder(max(span, least) / 2, 0.15)
            else:
                length, width = float(motion.get("body_length_m", 0.6)), float(motion.get("body_width_m", 0.3))
                scale = max(1.0, least / width)
                shape = Box(length * scale, width * scale, 0.3)
            meshcat.SetObject(f"/semcov/robots/{name}/body", shape, Rgba(*rgb, 1.0))
            if platform != "uav":  # the box stands on the trajectory point (the quadruped's is at ground level)
                meshcat.SetTransform(f"/semcov/robots/{name}/body", RigidTransform([0.0, 0.0, 0.15]))
        removed = (doc.get("dynamics") or {}).get("removed_cells", [])
        groups: dict[tuple[str, str], list[tuple[int, int]]] = {}
        for cell in removed:
            groups.setdefault((cell["robot"], cell["status"]), []).append((int(cell["cell"][0]), int(cell["cell"][1])))
        tops = _cell_tops(vertices, n_rows, n_cols, cell_m)
        for (name, status), cells in sorted(groups.items()):
            v, f = _slabs(cells, n_rows, cell_m, tops, 0.05 + 0.2 * order.get(name, 0))
            rgba = UNDECIDED_RGBA if status == "undecided" else REFUSED_RGBA
            meshcat.SetTriangleColorMesh(f"/semcov/removed/{name}/{status}", np.asfortranarray(v.T),
                                         np.asfortranarray(f.T.astype(np.int32)), np.asfortranarray(np.tile(rgba[:3], (len(v), 1)).T))
        extent = np.array([n_cols * cell_m, n_rows * cell_m])
        target = [extent[0] / 2, extent[1] / 2, 0.0]
        heights = [float(vertices[:, 2].max(initial=0.0))] + [max(p[2] for _, p, _ in keys) for keys in tracks.values()]
        near, far, eye = camera_fit(vertices, extent, max(heights))
        meshcat.SetCameraPose(eye, target)
        meshcat.SetProperty(CAMERA_PATH, "near", near)
        meshcat.SetProperty(CAMERA_PATH, "far", far)

        meshcat.StartRecording(fps, False)
        for name, keys in tracks.items():
            for frame, xyz, yaw in keys:
                meshcat.SetTransform(f"/semcov/robots/{name}", RigidTransform(RotationMatrix.MakeZRotation(yaw), list(xyz)),
                                     time_in_recording=frame / fps)
        meshcat.StopRecording()
        meshcat.PublishRecording()
        page = meshcat.StaticHtml()
    finally:
        del meshcat
    summary = {"fps": fps, "keyframes": {name: len(keys) for name, keys in tracks.items()},
               "duration_s": {name: keys[-1][0] / fps for name, keys in tracks.items()},
               "removed_cells": len(removed), "scene": scene_source, "scene_triangles": int(len(faces))}
    return _with_legend(page, doc, tracks, removed, summary), summary


def _with_legend(page: str, doc: dict[str, Any], tracks, removed, summary) -> str:
    """The page with a small fixed legend (robots and their colours, refused and undecided cells
    by reason) before </body>, and the summary as a JSON comment for tools."""
    order = {r["name"]: i for i, r in enumerate(doc["robots"])}
    reasons = Counter((c["robot"], c["status"], c["reason"]) for c in removed)
    rows = []
    for name, keys in tracks.items():
        r, g, b = (int(255 * v) for v in TAB10[order.get(name, 0) % 10])
        rows.append(f'<div><span style="display:inline-block;width:10px;height:10px;background:rgb({r},{g},{b})"></span> '
                    f"{html.escape(name)}: {len(keys)} keyframes, {summary['duration_s'][name]:.1f} s</div>")
    for (name, status, reason), n in sorted(reasons.items()):
        colour = "#ffa600" if status == "undecided" else "#d91a1a"
        rows.append(f'<div><span style="color:{colour}">&#9632;</span> {html.escape(name)} {html.escape(status)}: '
                    f"{html.escape(reason)} ({n} cells)</div>")
    world = html.escape(str((doc.get("world") or {}).get("name", "")))
    legend = (f'<div id="semcov-legend" style="position:fixed;left:8px;bottom:8px;background:rgba(255,255,255,0.85);'
              f'font:12px sans-serif;padding:6px;max-height:40vh;overflow:auto">'
              f"<b>semcov replay {world}</b> (grounded clocks; animation controls: Open Controls &gt; Animation)"
              + "".join(rows) + "</div>\n")
    meta = "<!-- semcov-replay " + json.dumps(summary, sort_keys=True).replace("--", "- -") + " -->\n"
    at = page.rfind("</body>")
    if at < 0:
        raise SemcovError("replay: Meshcat's page has no </body>")
    return page[:at] + legend + meta + page[at:]


def write_replay(run_dir: str | Path, out: str | Path | None = None, *, scene=None, fps: float = FPS) -> tuple[Path, dict[str, Any]]:
    """Write the replay page of the run in `run_dir` (plan.json, and scene.glb if there) to `out`
    (default RUN_DIR/replay.html); returns (path, summary). `scene`: the run's `Scene3D` (used by
    `semcov.run --replay`, which has it in memory); otherwise scene.glb, else rebuilt."""
    run_dir = Path(run_dir)
    doc, _ = load_run(run_dir)
    vertices, faces, colors, source = scene_mesh(run_dir, doc, scene)
    page, summary = replay_html(doc, vertices, faces, colors, fps=fps, scene_source=source)
    out = Path(out) if out is not None else run_dir / "replay.html"
    try:
        out.write_text(page)
    except OSError as e:
        raise SemcovError(f"replay: cannot write {out}: {e}") from None
    return out, summary
