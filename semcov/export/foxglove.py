"""A Foxglove layout made for one run: its robots, the topics its MCAP export writes, its map size.

`run_layout(doc)` gives the layout (Foxglove's layout JSON: `configById`, `layout`,
`globalVariables`, `userNodes`, `playbackConfig`) of a plan.json document: one 3D panel following
frame `map` with, per robot R (its ROS name, a colour of matplotlib's tab10 in plan.json's robot
order), its occupancy `/semcov/R/map` (the first robot's shown, the others listed hidden), its
region, coverage path, executed trajectory, pose arrow and replans, and a URDF layer reading
`/semcov/R/robot_description` (links already prefixed `R/`, so no frame prefix); the semantic
classes `/semcov/map_cells`, refused cells, the server's map (hidden); a `foxglove.Grid` layer
covering the map (its size the map's longer side in metres, one division per cell up to 200
divisions, centred on the map); the camera aimed at the map's centre from 1.5 map sides away, far
plane 20 map sides. Two raw-message panels list the class legend and the refused cells' reasons.
Only topics the run's export writes appear (`ros2.run_records`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from semcov.core.errors import SemcovError

TAB10_HEX = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]
MAX_DIVISIONS = 200


def _grid_layer(side_m: float, divisions: int, cx: float, cy: float, cell_m: float) -> dict[str, Any]:
    return {"visible": True, "frameLocked": True, "label": f"Grid ({cell_m:g} m cells)" if divisions else "Grid",
            "instanceId": "semcov-grid", "layerId": "foxglove.Grid", "frameId": "map", "size": side_m,
            "divisions": divisions, "lineWidth": 1, "color": "#248eff40", "position": [cx, cy, 0], "rotation": [0, 0, 0], "order": 1}


def run_layout(doc: dict[str, Any], topics: set[str] | None = None) -> dict[str, Any]:
    """The Foxglove layout of a plan.json document; `topics`: the topics its export writes (by
    default computed with `ros2.run_records`, without wire-log records)."""
    from semcov.export.ros2 import ros_name, run_records

    if topics is None:
        topics = {r.topic for r in run_records(doc)}
    n_rows, n_cols = len(doc["grid"]["classes"]), len(doc["grid"]["classes"][0])
    cell_m = float(doc["grid"]["cell_size_m"])
    width, height = n_cols * cell_m, n_rows * cell_m
    side = max(width, height)
    cx, cy = width / 2, height / 2
    divisions = max(n_rows, n_cols) if max(n_rows, n_cols) <= MAX_DIVISIONS else 0
    grid_layer = _grid_layer(side, divisions or 10, cx, cy, cell_m if divisions else side / 10)

    def occupancy_style(visible: bool, rgb: str = "#000000") -> dict[str, Any]:
        return {"visible": visible, "colorMode": "custom", "minColor": "#ffffff00", "maxColor": rgb + "b0",
                "unknownColor": "#80808060", "invalidColor": "#ff00ffff", "frameLocked": True}

    shown: dict[str, Any] = {
        "/semcov/map": {"visible": False, "colorMode": "raw", "frameLocked": True},
        "/semcov/map_cells": {"visible": True},
        "/semcov/refused_cells": {"visible": True},
        "/semcov/server/map": {"visible": False, "colorMode": "raw", "frameLocked": True},
    }
    transforms: dict[str, Any] = {"frame:map": {"visible": True}}
    layers: dict[str, Any] = {"semcov-grid": grid_layer}
    first = True
    for i, robot in enumerate(doc["robots"]):
        ns = ros_name(robot["name"])
        rgb = TAB10_HEX[i % len(TAB10_HEX)]
        styles = {
            f"/semcov/{ns}/map": occupancy_style(first),
            f"/semcov/{ns}/region": {**occupancy_style(True, rgb), "maxColor": rgb + "59", "unknownColor": "#00000000"},
            f"/semcov/{ns}/coverage_path": {"visible": True, "type": "line", "lineWidth": 0.15, "gradient": [rgb + "99", rgb + "99"]},
            f"/semcov/{ns}/trajectory": {"visible": True, "type": "line", "lineWidth": 0.08, "gradient": [rgb + "ff", rgb + "ff"]},
            f"/semcov/{ns}/pose": {"visible": True, "type": "arrow", "arrowScale": [max(1.0, cell_m), 0.3 * max(1.0, cell_m), 0.3 * max(1.0, cell_m)],
                                   "gradient": [rgb + "ff", rgb + "ff"]},
            f"/semcov/{ns}/replan": {"visible": True, "type": "line", "lineWidth": 0.25, "gradient": ["#ffffffcc", "#ffffffcc"]},
        }
        for topic, style in styles.items():
            if topic in topics:
                shown[topic] = style
        if f"/semcov/{ns}/map" in topics:
            first = False
        if f"/semcov/{ns}/robot_description" in topics:
            layers[f"urdf-{ns}"] = {"visible": True, "frameLocked": True, "label": f"{robot['name']} model", "instanceId": f"urdf-{ns}",
                                    "layerId": "foxglove.Urdf", "sourceType": "topic", "topic": f"/semcov/{ns}/robot_description",
                                    "url": "", "filePath": "", "parameter": "", "framePrefix": "", "displayMode": "visual",
                                    "fallbackColor": rgb, "order": 2 + i}
            for frame in ("odom", "base_link"):
                transforms[f"frame:{ns}/{frame}"] = {"visible": True}
    shown = {t: s for t, s in shown.items() if t in topics}
    three_d = {
        "cameraState": {"distance": 1.5 * side, "perspective": True, "phi": 50, "target": [cx, cy, 0], "targetOffset": [0, 0, 0],
                        "targetOrientation": [0, 0, 0, 1], "thetaOffset": 0, "fovy": 45, "near": max(0.01, side / 2000),
                        "far": 20 * side},
        "followMode": "follow-none", "followTf": "map",
        "scene": {"enableStats": False, "backgroundColor": "#15181c"},
        "transforms": transforms, "topics": shown, "layers": layers,
        "publish": {"type": "point", "poseTopic": "/move_base_simple/goal", "pointTopic": "/clicked_point",
                    "poseEstimateTopic": "/initialpose", "poseEstimateXDeviation": 0.5, "poseEstimateYDeviation": 0.5,
                    "poseEstimateThetaDeviation": 0.26179939},
        "imageMode": {},
    }
    config: dict[str, Any] = {"3D!semcov": three_d}
    side_panels = []
    if "/semcov/semantic_legend" in topics:
        config["RawMessages!semcov-classes"] = {"diffEnabled": False, "diffMethod": "custom", "diffTopicPath": "",
                                                "showFullMessageForDiff": False, "topicPath": "/semcov/semantic_legend.data"}
        side_panels.append("RawMessages!semcov-classes")
    if "/semcov/refused_cells" in topics:
        config["RawMessages!semcov-refused"] = {"diffEnabled": False, "diffMethod": "custom", "diffTopicPath": "",
                                                "showFullMessageForDiff": False, "topicPath": "/semcov/refused_cells.markers[:]{type==9}.text"}
        side_panels.append("RawMessages!semcov-refused")
    layout: Any = "3D!semcov"
    if side_panels:
        right: Any = side_panels[0] if len(side_panels) == 1 else {"first": side_panels[0], "second": side_panels[1], "direction": "column",
                                                                     "splitPercentage": 40}
        layout = {"first": "3D!semcov", "second": right, "direction": "row", "splitPercentage": 72}
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0}, "layout": layout}


def write_layout(run_dir: Path, out: Path | None = None, topics: set[str] | None = None) -> Path:
    """Write the layout of the run in `run_dir` to `out` (default RUN_DIR/foxglove_layout.json)."""
    from semcov.export.ros2 import load_run, run_records

    run_dir = Path(run_dir)
    doc, wire = load_run(run_dir)
    if topics is None:
        topics = {r.topic for r in run_records(doc, wire)}
    out = Path(out) if out is not None else run_dir / "foxglove_layout.json"
    try:
        out.write_text(json.dumps(run_layout(doc, topics), indent=2) + "\n")
    except OSError as e:
        raise SemcovError(f"export: cannot write {out} ({e.strerror})") from None
    return out
