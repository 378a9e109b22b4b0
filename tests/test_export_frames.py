"""REP 105 frames of the MCAP export: map -> R/odom -> R/base_link, the URDF on
/semcov/R/robot_description with its joints on /tf_static, and base_link heights that follow the
terrain under the quadruped's feet. Read back with the `mcap` reader and the ROS 2 decoder; the
URDF parsed here with ElementTree; the expected heights from a scene built here and from the
quadruped's geometry written out by hand from its URDF (thigh and shank 0.213 m, hips at
(+-0.1881, +-0.04675) with a 0.08 m hip offset, standing posture hip 0, flexion 0.9, knee -1.8 rad:
each foot straight below its hip, 0.426 cos 0.9 m down), and cross-checked against the Drake
model (`dynamics.quadruped.QuadrupedModel`)."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from collections import defaultdict

import numpy as np
import pytest

from semcov.export.mcap_io import export_run
from test_export_mcap import read_back, write_synthetic_run

FEET_XY = [(0.1881, 0.12675), (0.1881, -0.12675), (-0.1881, 0.12675), (-0.1881, -0.12675)]
STANCE_M = 0.426 * math.cos(0.9)


def _tree(msgs):
    """child frame -> (parent frame, translation, quaternion) of every static transform, and the
    dynamic transforms by child frame as [(t_ns, parent, translation, quaternion)]."""
    statics = {}
    for _, tf in msgs["/tf_static"]:
        for tr in tf.transforms:
            t, q = tr.transform.translation, tr.transform.rotation
            assert tr.child_frame_id not in statics, f"{tr.child_frame_id} has two static parents"
            statics[tr.child_frame_id] = (tr.header.frame_id, np.array([t.x, t.y, t.z]), np.array([q.x, q.y, q.z, q.w]))
    dynamic = defaultdict(list)
    for t_ns, tf in msgs["/tf"]:
        for tr in tf.transforms:
            t, q = tr.transform.translation, tr.transform.rotation
            dynamic[tr.child_frame_id].append((t_ns, tr.header.frame_id, np.array([t.x, t.y, t.z]), np.array([q.x, q.y, q.z, q.w])))
    return statics, dynamic


def _rot(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.fixture()
def msgs(tmp_path):
    run = write_synthetic_run(tmp_path / "run")
    path, _ = export_run(run)
    return read_back(path)


def test_tf_static_is_latched_and_the_tree_is_rep105(msgs):
    msgs, _, chan_meta, _ = msgs
    assert len(msgs["/tf_static"]) == 1 and msgs["/tf_static"][0][0] == 0
    assert "durability: transient_local" in chan_meta["/tf_static"]["offered_qos_profiles"]
    assert "durability: transient_local" in chan_meta["/semcov/spot/robot_description"]["offered_qos_profiles"]
    statics, dynamic = _tree(msgs)
    for ns in ("spot", "hawk_1"):
        assert statics[f"{ns}/odom"][0] == "map"
        assert {p for _, p, _, _ in dynamic[f"{ns}/base_link"]} == {f"{ns}/odom"}
        assert f"{ns}/base_link" not in statics
    # every frame reaches map through one parent each
    parents = {c: p for c, (p, _, _) in statics.items()} | {c: v[0][1] for c, v in dynamic.items()}
    for frame in parents:
        seen, f = set(), frame
        while f != "map":
            assert f not in seen and f in parents, frame
            seen.add(f)
            f = parents[f]


def test_robot_description_is_the_urdf_on_tf_static(msgs):
    msgs = msgs[0]
    statics, _ = _tree(msgs)
    for ns, platform in (("spot", "quadruped"), ("hawk_1", "uav")):
        ((_, desc),) = msgs[f"/semcov/{ns}/robot_description"]
        robot = ET.fromstring(desc.data)
        links = [el.get("name") for el in robot.findall("link")]
        joints = robot.findall("joint")
        assert links and all(name.startswith(f"{ns}/") for name in links)
        children = {j.find("child").get("link") for j in joints}
        assert [n for n in links if n not in children] == [f"{ns}/base_link"]  # the URDF's root is base_link
        for j in joints:
            parent, child = j.find("parent").get("link"), j.find("child").get("link")
            assert statics[child][0] == parent
            xyz = [float(v) for v in (j.find("origin").get("xyz") or "0 0 0").split()]
            assert statics[child][1] == pytest.approx(xyz)
            if j.get("type") == "fixed":
                assert statics[child][2] == pytest.approx([0, 0, 0, 1])
        if platform == "quadruped":
            assert len(links) == 1 + 1 + 4 * 4  # base_link, trunk, four legs of hip, thigh, calf, foot
            feet = []
            for leg in ("FL", "FR", "RL", "RR"):  # compose the static chain from base_link down to the foot
                f, r, t = f"{ns}/{leg}_foot", np.eye(3), np.zeros(3)
                while f != f"{ns}/base_link":
                    parent, tr, q = statics[f]
                    t = _rot(q) @ t + tr
                    r = _rot(q) @ r
                    f = parent
                feet.append(t)
            assert np.array(feet)[:, :2] == pytest.approx(np.array(FEET_XY), abs=1e-4)
            assert np.array(feet)[:, 2] == pytest.approx([-STANCE_M] * 4, abs=1e-4)
        else:
            rotors = [statics[n][1] for n in links if "rotor" in n]
            assert len(rotors) == 4 and all(math.hypot(p[0], p[1]) == pytest.approx(0.15, abs=1e-3) for p in rotors)


def _debris_doc() -> dict:
    """A 3 x 4 grid of 2 m cells, default classes: blocked road (7, debris) along the middle row;
    spot walks it west to east on the grounded clock (no mission)."""
    grid = [[6, 6, 6, 6], [7, 7, 7, 7], [6, 6, 6, 6]]
    xs = np.linspace(1.0, 7.0, 61)
    traj = {"t": (xs - 1.0).round(3).tolist(), "xyz": [[float(x), 3.0, 0.0] for x in xs], "yaw": [0.0] * len(xs)}
    return {
        "semcov_version": "test", "seed": 3, "planner": "proposed",
        "world": {"name": "debris", "source": None, "spec": {"name": "debris", "geometry": {"debris": {"pieces_per_cell": 12}}}},
        "grid": {"shape": [3, 4], "cell_size_m": 2.0, "classes": grid},
        "robots": [{"name": "spot", "platform": "quadruped", "start": [1, 0], "capabilities": [6, 7], "path": [[1, 0], [1, 1], [1, 2], [1, 3]]}],
        "assignment": [[0] * 4] * 3, "metrics": {}, "info": {},
        "dynamics": {"robots": [{"name": "spot", "transitions": [{"from": [1, 0], "to": [1, 3], "status": "accept", "trajectory": traj}]}],
                     "removed_cells": []},
    }


def test_quadruped_stands_on_the_debris_under_its_feet(tmp_path):
    from dynamics.scene3d import build_scene
    from semcov.config.motion import geometry_spec
    from semcov.core.grid import SemanticGrid

    doc = _debris_doc()
    run = tmp_path / "run"
    run.mkdir()
    (run / "plan.json").write_text(json.dumps(doc))
    msgs = read_back(export_run(run)[0])[0]
    scene = build_scene(SemanticGrid(np.array(doc["grid"]["classes"]), 2.0), geometry_spec(doc["world"]["spec"]["geometry"]), seed=3)
    ground, res = scene.ground, scene.res_m
    n = ground.shape[0]
    poses = [p.pose for _, p in msgs["/semcov/spot/pose"]]
    assert len(poses) == 61
    lifted = 0
    for p in poses:
        x, y = p.position.x, p.position.y
        feet = [ground[n - 1 - int(math.floor((y + fy) / res)), int(math.floor((x + fx) / res))] for fx, fy in FEET_XY]
        assert p.position.z == pytest.approx(float(np.mean(feet)) + STANCE_M, abs=1e-5)
        lifted += np.mean(feet) > 0.05
    assert lifted > 10  # the debris lifts the robot over much of the walk (the old export kept z = 0)


@pytest.mark.drake
def test_stance_matches_the_drake_model():
    """The export's standing-posture feet and trunk height are those of the Drake model the grounding uses."""
    from dynamics.quadruped import FOOT_RADIUS, QuadrupedModel
    from semcov.config.motion import QuadrupedMotion
    from semcov.export.robot_model import foot_points, parse_joints, quadruped_urdf_text, stance_height_m

    model = QuadrupedModel(QuadrupedMotion())
    root, joints = parse_joints(quadruped_urdf_text())
    assert foot_points(root, joints) == pytest.approx(model.nominal_feet, abs=1e-6)
    # body_frame puts the trunk at (foot plane) + stand_height - FOOT_RADIUS
    assert stance_height_m() == pytest.approx(model.stand_height - FOOT_RADIUS, abs=1e-6)
