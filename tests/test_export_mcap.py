"""python -m semcov.export mcap: every message read back with the `mcap` reader and decoded with the
ROS 2 decoder of `mcap-ros2-support`, and compared with the run's plan.json (and wire_log.csv).

Frame conventions under test: ROS `map` is x east, y north; a nav_msgs/OccupancyGrid lists its
SOUTH row first, while plan.json's grid has row 0 at the north, so the grid must come out flipped.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from semcov.export.__main__ import main as export_main
from semcov.export.mcap_io import export_run
from semcov.sharing import wire

ROOT = Path(__file__).resolve().parents[1]
MSG = ROOT / "semcov/export/msg"

# plan.json grid (row 0 north), a custom class table with an id above 127
GRID = [[6, 6, 0, -1],
        [6, 200, 6, 6],
        [0, 6, 6, 6]]
CLASSES = [{"id": 0, "name": "water", "color": [30, 110, 220]},
           {"id": 6, "name": "clear_road", "color": [235, 235, 215]},
           {"id": 200, "name": "crater", "description": "a hole", "color": [10, 20, 30]}]
ASSIGN = [[0, 0, 1, -1],
          [0, -1, 1, 1],
          [1, 0, 0, 1]]
CELL = 2.0


def _traj(t, xyz, yaw=None):
    d = {"t": t, "xyz": xyz}
    if yaw is not None:
        d["yaw"] = yaw
    return d


def _plan_doc() -> dict:
    spot_tr = [
        {"from": [2, 1], "to": [2, 2], "status": "accept", "reason": "", "duration_s": 1.0,
         "trajectory": _traj([0.0, 0.5, 1.0], [[3.0, 1.0, 0.0], [4.0, 1.0, 0.0], [5.0, 1.0, 0.0]], [0.0, 0.0, 0.1])},
        {"from": [2, 2], "to": [1, 2], "status": "accept", "reason": "", "duration_s": 2.0,
         "trajectory": _traj([0.0, 1.0, 2.0], [[5.0, 1.0, 0.0], [5.0, 2.0, 0.0], [5.0, 3.0, 0.0]], [0.1, 1.5, 1.571])},
    ]
    hawk_tr = [
        {"from": [0, 2], "to": [0, 3], "status": "accept", "reason": "", "duration_s": 1.5,
         "trajectory": _traj([0.0, 0.75, 1.5], [[5.0, 5.0, 10.0], [5.0, 5.0, 12.0], [7.0, 5.0, 12.0]])},
        {"from": [0, 3], "to": [1, 3], "status": "refuse", "reason": "thrust", "duration_s": 0.0},
        {"from": [0, 3], "to": [1, 3], "status": "accept", "reason": "", "duration_s": 1.0,
         "trajectory": _traj([0.0, 1.0], [[7.0, 5.0, 12.0], [7.0, 3.0, 12.0]])},
    ]
    return {
        "semcov_version": "test",
        "world": {"name": "synthetic", "source": None, "spec": {"name": "synthetic", "classes": CLASSES}},
        "seed": 0,
        "planner": "proposed",
        "grid": {"shape": [3, 4], "cell_size_m": CELL, "classes": GRID},
        "robots": [
            {"name": "spot", "platform": "quadruped", "start": [2, 1], "capabilities": [6],
             "path": [[2, 1], [2, 2], [1, 2], [1, 2], [0, 1]]},
            {"name": "hawk-1", "platform": "uav", "start": [0, 2], "capabilities": [0, 6, 200],
             "path": [[0, 2], [0, 3], [1, 3]]},
        ],
        "assignment": ASSIGN,
        "metrics": {},
        "info": {},
        "dynamics": {
            "robots": [{"name": "spot", "transitions": spot_tr}, {"name": "hawk-1", "transitions": hawk_tr}],
            "removed_cells": [
                {"robot": "spot", "cell": [1, 1], "status": "refuse", "reason": "narrow_gap", "detail": "0.4 m < 0.5 m"},
                {"robot": "hawk-1", "cell": [0, 3], "status": "undecided", "reason": "planner_timeout", "detail": None},
                {"robot": "spot", "cell": [0, 3], "status": "refuse", "reason": "unreachable", "detail": ""},
            ],
            "reasons": {"narrow_gap": "too narrow", "planner_timeout": "no trajectory in budget", "unreachable": "cut off"},
        },
        "mission": {
            "server_accepted": 3,
            "replans": 2,
            "duration_s": 4.0,
            "replan_log": [
                {"t_s": 0.5, "robot": "spot", "kind": "splice", "ms": 1.0, "trigger": "relay", "route": [[2, 2], [1, 2], [1, 3]]},
                {"t_s": 3.1, "robot": "hawk-1", "kind": "regional", "ms": 2.0, "trigger": "observation"},
            ],
        },
    }


def _wire_rows() -> list[tuple[float, str, str, bytes, int]]:
    """A closed loop's wire log: robot 0 corrects cell (1, 1) -> 6; the server relays it (seq 1) to
    both robots, one copy lost; a duplicate uplink is only acknowledged; robot 1 corrects (0, 0) -> 0
    and (2, 3) -> 200 (relayed compact, seq 2), a copy duplicated; a third accepted uplink changes
    nothing and is not relayed."""
    n = 12
    up1 = wire.encode_delta(0, 1, [1 * 4 + 1], [6], n)
    relay1 = wire.encode_delta(wire.SERVER_ID, 1, [5], [6], n)
    up2 = wire.encode_delta(1, 1, [0, 11], [0, 200], n)
    relay2 = wire.encode_compact(wire.SERVER_ID, 2, [0, 11], [0, 200], n, 201)
    up3 = wire.encode_delta(0, 2, [5], [6], n)
    ack = wire.encode_ack(1, [(0, 1)])
    return [
        (1.0, "spot", "server", up1, 1),
        (1.2, "server", "spot", relay1, 1),
        (1.2, "server", "hawk-1", relay1, 0),
        (1.2, "server", "spot", ack, 1),
        (2.0, "spot", "server", up1, 1),
        (2.5, "hawk-1", "server", up2, 1),
        (2.7, "server", "spot", relay2, 2),
        (2.7, "server", "hawk-1", relay2, 1),
        (4.0, "spot", "server", up3, 1),
    ]


def write_synthetic_run(d: Path) -> Path:
    """Write the synthetic closed-loop run (plan.json, wire_log.csv) into the new folder `d`."""
    d.mkdir()
    (d / "plan.json").write_text(json.dumps(_plan_doc()))
    with open(d / "wire_log.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "src", "dst", "type", "nbytes", "copies", "hex"])
        for t, src, dst, data, copies in _wire_rows():
            w.writerow([f"{t:.3f}", src, dst, wire.TYPE_NAMES[data[0] >> 4], len(data), copies, data.hex()])
    return d


@pytest.fixture()
def run_dir(tmp_path) -> Path:
    return write_synthetic_run(tmp_path / "run")


def read_back(path: Path):
    """(messages per topic as [(log_time_ns, decoded)], schema per topic, channel metadata per topic,
    file metadata by name), with the mcap reader and the ROS 2 decoder."""
    msgs: dict[str, list] = defaultdict(list)
    schemas, chan_meta = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            assert schema is not None and channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            msgs[channel.topic].append((message.log_time, decoded))
            schemas[channel.topic] = schema
            chan_meta[channel.topic] = dict(channel.metadata)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return msgs, schemas, chan_meta, meta


@pytest.fixture()
def exported(run_dir):
    out, counts = export_run(run_dir, run_dir / "mission.mcap")
    return read_back(out) + (counts,)


def _center(r, c, n_rows=3):
    return ((c + 0.5) * CELL, (n_rows - r - 0.5) * CELL)


def _xyz(p):
    return (p.position.x, p.position.y, p.position.z)


def _stamp_ns(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


# ---- schemas -------------------------------------------------------------------------------------
def _fields(text: str) -> list[str]:
    out = []
    for line in text.splitlines():
        line = line.split("#")[0].strip()
        if line and "=" not in line:  # constants (int32 CUBE=1) are not fields
            out.append(" ".join(line.split()[:2]))
    return out


def test_shipped_definitions_have_the_ros2_fields():
    """The field lists of the ROS 2 Jazzy definitions, written out here from the ROS 2 interface docs."""
    expect = {
        "nav_msgs/OccupancyGrid": ["std_msgs/Header header", "MapMetaData info", "int8[] data"],
        "nav_msgs/MapMetaData": ["builtin_interfaces/Time map_load_time", "float32 resolution", "uint32 width",
                                 "uint32 height", "geometry_msgs/Pose origin"],
        "nav_msgs/Path": ["std_msgs/Header header", "geometry_msgs/PoseStamped[] poses"],
        "map_msgs/OccupancyGridUpdate": ["std_msgs/Header header", "int32 x", "int32 y", "uint32 width", "uint32 height", "int8[] data"],
        "tf2_msgs/TFMessage": ["geometry_msgs/TransformStamped[] transforms"],
        "geometry_msgs/TransformStamped": ["std_msgs/Header header", "string child_frame_id", "Transform transform"],
        "geometry_msgs/PoseStamped": ["std_msgs/Header header", "Pose pose"],
        "std_msgs/Header": ["builtin_interfaces/Time stamp", "string frame_id"],
        "builtin_interfaces/Time": ["int32 sec", "uint32 nanosec"],
        "visualization_msgs/MarkerArray": ["Marker[] markers"],
        "visualization_msgs/Marker": [
            "std_msgs/Header header", "string ns", "int32 id", "int32 type", "int32 action", "geometry_msgs/Pose pose",
            "geometry_msgs/Vector3 scale", "std_msgs/ColorRGBA color", "builtin_interfaces/Duration lifetime",
            "bool frame_locked", "geometry_msgs/Point[] points", "std_msgs/ColorRGBA[] colors", "string texture_resource",
            "sensor_msgs/CompressedImage texture", "UVCoordinate[] uv_coordinates", "string text", "string mesh_resource",
            "MeshFile mesh_file", "bool mesh_use_embedded_materials"],
        "vision_msgs/LabelInfo": ["std_msgs/Header header", "vision_msgs/VisionClass[] class_map", "float32 threshold"],
        "vision_msgs/VisionClass": ["uint16 class_id", "string class_name"],
    }
    for name, fields in expect.items():
        pkg, t = name.split("/")
        assert _fields((MSG / pkg / f"{t}.msg").read_text()) == fields, name
    assert "int32 TEXT_VIEW_FACING=9" in (MSG / "visualization_msgs/Marker.msg").read_text()
    sources = (MSG / "SOURCES.md").read_text()
    for path in MSG.rglob("*.msg"):
        assert path.relative_to(MSG).as_posix() in sources, f"{path} has no source in SOURCES.md"


def test_schemas_are_the_shipped_definitions_concatenated(exported):
    msgs, schemas, _, _ = exported[:4]
    for topic, schema in schemas.items():
        pkg, kind, name = schema.name.split("/")
        assert kind == "msg"
        sections = schema.data.decode().split("=" * 80 + "\n")
        assert sections[0].rstrip() == (MSG / pkg / f"{name}.msg").read_text().rstrip()
        deps = set()
        for sec in sections[1:]:
            head, body = sec.split("\n", 1)
            assert head.startswith("MSG: ")
            dpkg, dname = head[5:].split("/")
            assert body.rstrip() == (MSG / dpkg / f"{dname}.msg").read_text().rstrip()
            deps.add(head[5:])
        assert "std_msgs/Header" in deps or schema.name in ("tf2_msgs/msg/TFMessage", "visualization_msgs/msg/MarkerArray") or not deps


# ---- the semantic grid ---------------------------------------------------------------------------
def test_semantic_grid_is_flipped_south_row_first(exported):
    msgs = exported[0]
    ((t, grid),) = msgs["/semcov/map"]
    assert t == 0 and grid.header.frame_id == "map"
    assert (grid.info.width, grid.info.height) == (4, 3)
    assert grid.info.resolution == pytest.approx(CELL)
    assert _xyz(grid.info.origin) == (0.0, 0.0, 0.0) and grid.info.origin.orientation.w == 1.0
    data = np.array(grid.data, dtype=np.int64).reshape(3, 4)
    # data row 0 is the south row, i.e. plan.json's last row
    assert data[0].tolist() == [0, 6, 6, 6]
    assert (data[::-1] & 0xFF).tolist() == (np.array(GRID) & 0xFF).tolist()
    # semcov cell (1, 1) is class 200: OccupancyGrid cell x=1, y=3-1-1=1, int8 -56, uint8 200
    assert grid.data[1 * 4 + 1] == 200 - 256 and (grid.data[1 * 4 + 1] & 0xFF) == 200
    # unknown (0, 3) -> north row, x=3: index 2*4+3, value -1
    assert grid.data[2 * 4 + 3] == -1
    # the cell centre of OccupancyGrid cell (x, y) is origin + ((x + 0.5) r, (y + 0.5) r): same metres as semcov
    x, y = 1, 1
    assert ((x + 0.5) * CELL, (y + 0.5) * CELL) == _center(1, 1)


def test_class_table_is_latched(exported):
    msgs, _, chan_meta, meta = exported[:4]
    ((_, table),) = msgs["/semcov/class_table"]
    assert [(c.class_id, c.class_name) for c in table.class_map] == [(0, "water"), (6, "clear_road"), (200, "crater"), (255, "unknown")]
    for topic in ("/semcov/class_table", "/semcov/map", "/semcov/spot/region", "/semcov/refused_cells"):
        assert "durability: transient_local" in chan_meta[topic]["offered_qos_profiles"], topic
    for topic in ("/semcov/spot/pose", "/tf", "/semcov/server/map_updates"):
        assert "durability: volatile" in chan_meta[topic]["offered_qos_profiles"], topic
    assert json.loads(meta["semcov.class_table"]["200"]) == {"name": "crater", "description": "a hole", "color": [10, 20, 30]}
    # the class-coloured cells: one CUBE_LIST per class present, at the cell centres
    ((_, cells),) = msgs["/semcov/map_cells"]
    by_id = {m.id: m for m in cells.markers}
    assert set(by_id) == {0, 6, 200}
    assert [(p.x, p.y) for p in by_id[200].points] == [_center(1, 1)]
    assert (by_id[200].color.r, by_id[200].color.g) == pytest.approx((10 / 255, 20 / 255))
    assert len(by_id[6].points) == sum(v == 6 for row in GRID for v in row)


# ---- regions and coverage paths ------------------------------------------------------------------
def test_regions_and_coverage_paths_match_the_plan(exported):
    msgs = exported[0]
    doc = _plan_doc()
    for i, ns in enumerate(("spot", "hawk_1")):  # "hawk-1" is not a ROS name
        ((_, region),) = msgs[f"/semcov/{ns}/region"]
        data = np.array(region.data).reshape(3, 4)[::-1]
        expect = np.where(np.array(ASSIGN) == i, 100, np.where(np.array(GRID) >= 0, 0, -1))
        assert data.tolist() == expect.tolist()
        ((_, path),) = msgs[f"/semcov/{ns}/coverage_path"]
        cells = doc["robots"][i]["path"]
        assert [(p.pose.position.x, p.pose.position.y) for p in path.poses] == [_center(r, c) for r, c in cells]
        assert all(p.header.frame_id == "map" for p in path.poses)
    # spot's first move is east, then north: heading 0, then pi/2 (the repeated cell keeps pi/2)
    ((_, path),) = msgs["/semcov/spot/coverage_path"]
    yaws = [2 * math.atan2(p.pose.orientation.z, p.pose.orientation.w) for p in path.poses]
    assert yaws[0] == pytest.approx(0.0) and yaws[1] == pytest.approx(math.pi / 2) and yaws[2] == pytest.approx(math.pi / 2)


# ---- grounded trajectories -----------------------------------------------------------------------
def _expected_samples(transitions):
    """The documented rule, written out again: steps one after another, each from the previous
    step's last t; the shared endpoint sample kept once; refused steps skipped."""
    out, offset = [], 0.0
    for tr in transitions:
        tj = tr.get("trajectory")
        if not tj:
            continue
        for k, (t, xyz) in enumerate(zip(tj["t"], tj["xyz"])):
            if out and k == 0:
                continue
            out.append((offset + t, tuple(xyz), tj["yaw"][k] if "yaw" in tj else None))
        offset += tj["t"][-1]
    return out


STANCE_M = 0.426 * math.cos(0.9)  # trunk above the foot plane: thigh and shank 0.213 m at hip 0.9, knee -1.8 rad (the URDF)


def _tf_by_child(msgs):
    """(static transforms by child frame, dynamic transforms by child frame as [(t_ns, transform)])."""
    (static,) = [tf for _, tf in msgs["/tf_static"]]
    statics = {tr.child_frame_id: tr for tr in static.transforms}
    tfs = defaultdict(list)
    for t, tf in msgs["/tf"]:
        (tr,) = tf.transforms
        assert _stamp_ns(tr.header) == t
        tfs[tr.child_frame_id].append((t, tr))
    return statics, tfs


def test_grounded_poses_and_tf_follow_the_trajectories(run_dir):
    """Without a mission there is one clock, the grounded one: steps one after another."""
    doc = json.loads((run_dir / "plan.json").read_text())
    del doc["mission"]
    (run_dir / "plan.json").write_text(json.dumps(doc))
    (run_dir / "wire_log.csv").unlink()
    msgs = read_back(export_run(run_dir)[0])[0]
    statics, tfs = _tf_by_child(msgs)
    for rd, ns in zip(doc["dynamics"]["robots"], ("spot", "hawk_1")):
        expect = _expected_samples(rd["transitions"])
        poses = msgs[f"/semcov/{ns}/pose"]
        odom = statics[f"{ns}/odom"]
        assert odom.header.frame_id == "map"
        start = next(r["start"] for r in doc["robots"] if r["name"] == rd["name"])
        assert (odom.transform.translation.x, odom.transform.translation.y) == _center(*start)
        assert len(poses) == len(expect) == len(tfs[f"{ns}/base_link"])
        for (t, ps), (t_s, xyz, yaw), (t_tf, tr) in zip(poses, expect, tfs[f"{ns}/base_link"]):
            assert t == t_tf == round(t_s * 1e9) == _stamp_ns(ps.header)
            assert tr.header.frame_id == f"{ns}/odom"
            z = STANCE_M if ns == "spot" else xyz[2]  # flat ground under the quadruped's feet; the UAV keeps its altitude
            assert _xyz(ps.pose) == pytest.approx((xyz[0], xyz[1], z), abs=1e-4)
            # map -> odom (a pure translation) then odom -> base_link gives the pose in map
            got = (tr.transform.translation.x + odom.transform.translation.x, tr.transform.translation.y + odom.transform.translation.y,
                   tr.transform.translation.z + odom.transform.translation.z)
            assert got == pytest.approx(_xyz(ps.pose))
            if yaw is not None:
                q = ps.pose.orientation
                assert (q.x, q.y, q.z, q.w) == pytest.approx((0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
        ((_, traj),) = msgs[f"/semcov/{ns}/trajectory"]
        assert [_xyz(p.pose) for p in traj.poses] == [_xyz(p.pose) for _, p in poses]
    # spot: 3 + 2 samples over 3 s; hawk: its refused step adds nothing: 3 + 1 samples over 2.5 s
    assert [t / 1e9 for t, _ in msgs["/semcov/spot/pose"]] == pytest.approx([0, 0.5, 1.0, 2.0, 3.0])
    assert [t / 1e9 for t, _ in msgs["/semcov/hawk_1/pose"]] == pytest.approx([0, 0.75, 1.5, 2.5])
    # hawk records no yaw: heading along the horizontal motion (east first, while climbing too; then south)
    hawk_yaw = [2 * math.atan2(p.pose.orientation.z, p.pose.orientation.w) for _, p in msgs["/semcov/hawk_1/pose"]]
    assert hawk_yaw == pytest.approx([0.0, 0.0, -math.pi / 2, -math.pi / 2])


def test_poses_replay_the_executed_moves_on_the_mission_clock(exported):
    """With a mission, poses are on the simulator's clock (10 Hz, 1 cell/s: a move each second from
    t = 0): spot's moves are (2,1)->(2,2) at 0 s and (2,2)->(1,2) at 1 s along their grounded
    shapes re-timed to 1 s each, then (1,2)->(1,3) of its replan at 0.5 s, a straight line sampled
    every 0.2 s; hawk's two grounded steps at 0 s and 1 s."""
    msgs = exported[0]
    spot = [(t / 1e9, _xyz(p.pose)) for t, p in msgs["/semcov/spot/pose"]]
    expect = [(0.0, (3, 1)), (0.5, (4, 1)), (1.0, (5, 1)), (1.5, (5, 2)), (2.0, (5, 3))]
    expect += [(2.0 + 0.2 * k, (5 + 0.4 * k, 3)) for k in range(1, 6)]
    assert [t for t, _ in spot] == pytest.approx([t for t, _ in expect])
    assert [p[:2] for _, p in spot] == pytest.approx([p for _, p in expect])
    assert all(p[2] == pytest.approx(STANCE_M, abs=1e-4) for _, p in spot)
    hawk = [(t / 1e9, _xyz(p.pose)) for t, p in msgs["/semcov/hawk_1/pose"]]
    assert hawk == pytest.approx([(0.0, (5, 5, 10)), (0.5, (5, 5, 12)), (1.0, (7, 5, 12)), (2.0, (7, 3, 12))])
    ((_, traj),) = msgs["/semcov/spot/trajectory"]
    assert [_xyz(p.pose) for p in traj.poses] == [p for _, p in spot]


def _pose_at(poses, t_ns):
    """(x, y) of a robot at t_ns, linear between the PoseStamped messages around it (the last one after them)."""
    times = [t for t, _ in poses]
    k = int(np.searchsorted(times, t_ns, side="right"))
    if k == 0:
        return poses[0][1].pose.position.x, poses[0][1].pose.position.y
    if k == len(poses):
        return poses[-1][1].pose.position.x, poses[-1][1].pose.position.y
    (t0, p0), (t1, p1) = poses[k - 1], poses[k]
    f = (t_ns - t0) / (t1 - t0)
    a, b = p0.pose.position, p1.pose.position
    return a.x + f * (b.x - a.x), a.y + f * (b.y - a.y)


def replans_within_a_cell(msgs, cell_m):
    """Per replan Path with poses: the distance (m) from its first pose to the robot's pose at its stamp."""
    out = []
    for topic, paths in msgs.items():
        if not topic.endswith("/replan"):
            continue
        poses = msgs[topic[: -len("replan")] + "pose"]
        for t, path in paths:
            if path.poses:
                x, y = _pose_at(poses, t)
                first = path.poses[0].pose.position
                out.append(math.hypot(first.x - x, first.y - y))
    return out


def test_replans_start_where_the_robot_is(exported):
    msgs = exported[0]
    dist = replans_within_a_cell(msgs, CELL)
    assert dist and max(dist) <= CELL


# ---- refused and undecided cells -----------------------------------------------------------------
def test_refused_and_undecided_cells_are_markers_with_reasons(exported):
    msgs = exported[0]
    ((_, arr),) = msgs["/semcov/refused_cells"]
    cubes = [m for m in arr.markers if m.type == 1]
    texts = [m for m in arr.markers if m.type == 9]
    removed = _plan_doc()["dynamics"]["removed_cells"]
    assert len(cubes) == len(texts) == len(removed)
    assert len({(m.ns, m.id) for m in arr.markers}) == len(arr.markers)
    for cube, text, cell in zip(cubes, texts, removed):
        ns = cell["robot"].replace("-", "_")
        assert cube.ns == f"{ns}/{cell['status']}" and cube.header.frame_id == "map"
        assert (cube.pose.position.x, cube.pose.position.y) == _center(*cell["cell"])
        assert (text.pose.position.x, text.pose.position.y) == _center(*cell["cell"])
        assert text.text.splitlines()[0] == f"{cell['robot']} {cell['status']}: {cell['reason']}"
        assert (cube.color.r, cube.color.g) == pytest.approx((1.0, 0.65) if cell["status"] == "undecided" else (0.85, 0.10))
    assert texts[0].text.splitlines()[1] == "0.4 m < 0.5 m"  # the cell's own detail
    assert texts[1].text.splitlines()[1] == "no trajectory in budget"  # no detail: the reason's explanation


# ---- closed loop ---------------------------------------------------------------------------------
def test_corrections_server_maps_and_replans(exported):
    msgs = exported[0]
    updates = msgs["/semcov/server/map_updates"]
    maps = msgs["/semcov/server/map"]
    # two relays (seq 1 and 2), each counted once whatever its copies; the no-change uplink is not one
    assert [t / 1e9 for t, _ in updates] == pytest.approx([1.2, 2.7])
    assert [t / 1e9 for t, _ in maps] == pytest.approx([0.0, 1.2, 2.7])
    server = np.array(GRID)
    server[1, 1] = 6
    _, up = updates[0]
    # cell (1, 1): OccupancyGrid x=1, y=1, a 1x1 box
    assert (up.x, up.y, up.width, up.height, list(up.data)) == (1, 1, 1, 1, [6])
    _, grid1 = maps[1]
    assert (np.array(grid1.data).reshape(3, 4)[::-1] & 0xFF).tolist() == (server & 0xFF).tolist()
    server[0, 0], server[2, 3] = 0, 200
    _, up = updates[1]
    # cells (0, 0) and (2, 3): the whole map is their bounding box, south row first
    assert (up.x, up.y, up.width, up.height) == (0, 0, 4, 3)
    assert (np.array(up.data).reshape(3, 4)[::-1] & 0xFF).tolist() == (server & 0xFF).tolist()
    _, grid2 = maps[2]
    assert list(grid2.data) == list(up.data)
    # replans: one Path each, at its time; the route recorded in replan_log becomes the poses
    spot, hawk = msgs["/semcov/spot/replan"], msgs["/semcov/hawk_1/replan"]
    assert [t / 1e9 for t, _ in spot] == [0.5] and [t / 1e9 for t, _ in hawk] == pytest.approx([3.1])
    assert [(p.pose.position.x, p.pose.position.y) for p in spot[0][1].poses] == [_center(2, 2), _center(1, 2), _center(1, 3)]
    assert hawk[0][1].poses == []


def test_counts_returned_match_what_is_read(exported):
    msgs, counts = exported[0], exported[4]
    assert {t: len(v) for t, v in msgs.items()} == counts


def test_no_closed_loop_topics_without_a_mission(run_dir):
    doc = json.loads((run_dir / "plan.json").read_text())
    del doc["mission"], doc["dynamics"]
    (run_dir / "plan.json").write_text(json.dumps(doc))
    (run_dir / "wire_log.csv").unlink()
    out, counts = export_run(run_dir)
    assert out == run_dir / "mission.mcap"
    assert set(counts) == {"/semcov/map", "/semcov/semantic_legend", "/semcov/class_table", "/semcov/map_cells",
                           "/semcov/spot/map", "/semcov/spot/region", "/semcov/spot/coverage_path",
                           "/semcov/hawk_1/map", "/semcov/hawk_1/region", "/semcov/hawk_1/coverage_path"}


def test_cli(run_dir, tmp_path, capsys):
    assert export_main(["mcap", str(run_dir), "--out", str(tmp_path / "m.mcap")]) == 0
    out = capsys.readouterr().out
    assert "/semcov/server/map_updates" in out and f"wrote {tmp_path / 'm.mcap'}" in out
    assert export_main(["mcap", str(tmp_path / "nowhere")]) == 2
    assert "has no plan.json" in capsys.readouterr().err


def _leaves(node):
    return {node} if isinstance(node, str) else _leaves(node["first"]) | _leaves(node["second"])


def test_layout_is_made_for_the_run(exported, run_dir):
    """The layout written beside the MCAP names only topics the export wrote, every robot of the
    run (its URDF layer, its occupancy, pose and paths), and a grid and camera fitted to its map
    (4 x 3 cells of 2 m: an 8 m grid of 4 divisions centred at (4, 3))."""
    counts = exported[4]
    layout = json.loads((run_dir / "mission.layout.json").read_text())
    assert _leaves(layout["layout"]) == set(layout["configById"])
    three_d = layout["configById"]["3D!semcov"]
    assert set(three_d["topics"]) <= set(counts)
    for ns in ("spot", "hawk_1"):
        for leaf in ("map", "region", "coverage_path", "trajectory", "pose", "replan"):
            assert f"/semcov/{ns}/{leaf}" in three_d["topics"], (ns, leaf)
        urdf = three_d["layers"][f"urdf-{ns}"]
        assert urdf["layerId"] == "foxglove.Urdf" and urdf["sourceType"] == "topic" and urdf["topic"] in counts
    grid = three_d["layers"]["semcov-grid"]
    assert (grid["size"], grid["divisions"], grid["position"][:2]) == (8.0, 4, [4.0, 3.0])
    cam = three_d["cameraState"]
    assert cam["target"][:2] == [4.0, 3.0] and cam["far"] >= 2 * cam["distance"] > 8.0
    for cfg in layout["configById"].values():
        if "topicPath" in cfg:
            assert cfg["topicPath"].split(".")[0] in counts


def test_layout_names_no_robot_of_another_run():
    from semcov.export.foxglove import run_layout
    from semcov.export.ros2 import run_records

    doc = _plan_doc()
    for r, new in zip(doc["robots"], ("alpha", "beta")):
        for rd in doc["dynamics"]["robots"] + doc["dynamics"]["removed_cells"] + doc["mission"]["replan_log"]:
            if rd.get("name") == r["name"]:
                rd["name"] = new
            if rd.get("robot") == r["name"]:
                rd["robot"] = new
        r["name"] = new
    text = json.dumps(run_layout(doc, {rec.topic for rec in run_records(doc)}))
    assert "spot" not in text and "hawk" not in text and "/semcov/alpha/pose" in text and "/semcov/beta/robot_description" in text


def test_docs_layout_is_a_generated_one():
    """docs/foxglove/semcov_mission.json is the generator's layout of a run with robots spot and
    hawk: its per-robot topics are the generator's, its panels all laid out."""
    from semcov.export.foxglove import run_layout

    layout = json.loads((ROOT / "docs/foxglove/semcov_mission.json").read_text())
    assert _leaves(layout["layout"]) == set(layout["configById"])
    names = sorted({t.split("/")[2] for t in layout["configById"]["3D!semcov"]["topics"] if t.count("/") == 3 and "server" not in t})
    assert names == ["hawk", "spot"]
    leaves = {t.split("/")[3] for t in layout["configById"]["3D!semcov"]["topics"] if t.count("/") == 3 and "server" not in t}
    assert leaves == {"map", "region", "coverage_path", "trajectory", "pose", "replan"}
    assert set(run_layout({"grid": {"classes": [[0]], "cell_size_m": 1.0}, "robots": []}, set())["configById"]) == {"3D!semcov"}


# ---- real runs -----------------------------------------------------------------------------------
def _wire_relays(path: Path) -> list[int]:
    """Server relay sequence numbers in a wire log, read from the bytes (docs/wire_format.md)."""
    seqs = []
    with open(path) as f:
        for row in csv.DictReader(f):
            b = bytes.fromhex(row["hex"])
            if b[0] >> 4 in (1, 2, 6) and b[1] == 255:
                seqs.append(int.from_bytes(b[2:4], "big"))
    return sorted(set(seqs))


@pytest.mark.slow
def test_real_closed_loop_run(tmp_path):
    """The faults world's closed loop (capability replans only, ~8 s): every message decodes and
    the counts are the run's."""
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "semcov.run", str(ROOT / "worlds/default_truth_faults.yaml"), "--no-dynamics",
                          "--no-figures", "--out", str(out)], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    res = subprocess.run([sys.executable, "-m", "semcov.export", "mcap", str(out), "--out", str(tmp_path / "m.mcap")],
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    msgs, _, _, meta = read_back(tmp_path / "m.mcap")
    doc = json.loads((out / "plan.json").read_text())
    m = doc["mission"]
    relays = _wire_relays(out / "wire_log.csv")
    assert len(msgs["/semcov/server/map_updates"]) == len(relays) == relays[-1] <= m["server_accepted"]
    assert len(msgs["/semcov/server/map"]) == len(relays) + 1
    assert sum(len(v) for k, v in msgs.items() if k.endswith("/replan")) == m["replans"] == len(m["replan_log"])
    for r in doc["robots"]:
        ((_, path),) = msgs[f"/semcov/{r['name']}/coverage_path"]
        assert len(path.poses) == len(r["path"])
    # the updates replayed on the plan's grid give the server's last map
    grid = np.array(doc["grid"]["classes"])
    state = np.flipud(grid).copy()
    for _, up in msgs["/semcov/server/map_updates"]:
        state[up.y: up.y + up.height, up.x: up.x + up.width] = np.array(up.data).reshape(up.height, up.width)
    assert state.tolist() == np.array(msgs["/semcov/server/map"][-1][1].data).reshape(grid.shape).tolist()
    assert meta["semcov"]["world"] == doc["world"]["name"]


@pytest.mark.slow
@pytest.mark.drake
def test_real_grounded_run(tmp_path):
    """A grounded run (OMPL + Drake, ~30 s): poses per robot and refused cells as in plan.json."""
    out = tmp_path / "run"
    res = subprocess.run([sys.executable, "-m", "semcov.run", str(ROOT / "worlds/dynamics_rubble_gap.yaml"), "--no-figures",
                          "--out", str(out)], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    path, counts = export_run(out)
    msgs, _, _, _ = read_back(path)
    doc = json.loads((out / "plan.json").read_text())
    for rd in doc["dynamics"]["robots"]:
        expect = _expected_samples(rd["transitions"])
        poses = msgs[f"/semcov/{rd['name']}/pose"]
        assert len(poses) == len(expect) > 0
        assert [_xyz(p.pose)[:2] for _, p in poses] == pytest.approx([e[1][:2] for e in expect])
        if rd["platform"] == "uav":  # a UAV keeps its grounded altitude; a ground robot's height follows the terrain
            assert [_xyz(p.pose)[2] for _, p in poses] == pytest.approx([e[1][2] for e in expect])
    ((_, arr),) = msgs["/semcov/refused_cells"]
    assert len(arr.markers) == 2 * len(doc["dynamics"]["removed_cells"])
    assert len(msgs["/tf"]) == sum(len(v) for k, v in msgs.items() if k.endswith("/pose"))


def test_a_hold_takes_no_step_and_an_unreplayable_cell_is_counted():
    """The replay of the simulator's moves (10 Hz, a move each second): a "hold" replan on a move
    tick is the entry rule keeping the robot where it is for that tick; a replan that finds the robot
    elsewhere than replayed is counted, and the robot placed on its cell at the replan's time."""
    from semcov.export.timeline import Move, executed_moves

    doc = _plan_doc()
    del doc["dynamics"]
    doc["mission"]["replan_log"] = [
        {"t_s": 1.0, "robot": "spot", "kind": "safety", "trigger": "hold", "route": [[2, 2], [1, 2], [1, 3]]},
        {"t_s": 2.5, "robot": "hawk-1", "kind": "regional", "trigger": "observation", "route": [[0, 1], [0, 0]]},
    ]
    tl = executed_moves(doc)
    assert tl["spot"].moves == [Move(0.0, 1.0, (2, 1), (2, 2)), Move(2.0, 1.0, (2, 2), (1, 2)), Move(3.0, 1.0, (1, 2), (1, 3))]
    assert tl["spot"].mismatches == 0
    # hawk-1 replayed: (0,2)->(0,3) at 0 s, (0,3)->(1,3) at 1 s, then done; the replan at 2.5 s says (0, 1)
    assert tl["hawk-1"].moves == [Move(0.0, 1.0, (0, 2), (0, 3)), Move(1.0, 1.0, (0, 3), (1, 3)), Move(2.5, 0.0, (0, 1), (0, 1)),
                                  Move(3.0, 1.0, (0, 1), (0, 0))]
    assert tl["hawk-1"].mismatches == 1
