"""The listening bridge (`python -m semcov.export bridge`, issue 29 item 7): ROS 2 maps and
corrections into a running mission.

The CDR payloads under test are written by `mcap_ros2`'s encoder from the shipped ROS 2 Jazzy
`.msg` definitions (not by the code under test), or laid out by hand with `struct`; the expected
mission maps are computed here from the message with the ROS convention (OccupancyGrid row 0 is
the SOUTH row) written out independently. Over Zenoh on loopback: the edge server started with
`--operator ros`, the bridge as its own process, ROS samples put on rmw_zenoh's key expressions by
a plain Zenoh session; the server's final map is read from its --out file."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.export import bridge as br
from semcov.export import msgdefs
from test_sharing_zenoh import Node, _free_port

ROOT = Path(__file__).resolve().parents[1]
WORLD = ROOT / "worlds/default_truth.yaml"
TEAM = ("spot", "hawk")
IDS = frozenset(range(10))
ROWS, COLS, CELL = 3, 4, 2.0
GROUND = np.zeros(10, bool)
GROUND[[6, 7, 8]] = True  # the default taxonomy's ground profile


def _encoder(datatype: str):
    from mcap_ros2._dynamic import serialize_dynamic

    name = msgdefs.schema_name(datatype)
    return serialize_dynamic(name, msgdefs.concatenated(name))[name]


def _header(frame="map"):
    return {"stamp": {"sec": 7, "nanosec": 5}, "frame_id": frame}


def grid_msg(values_south_first, width, height, resolution=CELL, frame="map", origin=(0.0, 0.0, 0.0), qw=1.0) -> bytes:
    """A CDR nav_msgs/OccupancyGrid (mcap_ros2's encoder): `values_south_first` row-major, row 0 south."""
    return bytes(_encoder(br.OCCUPANCY_GRID)({
        "header": _header(frame),
        "info": {"map_load_time": {"sec": 0, "nanosec": 0}, "resolution": resolution, "width": width, "height": height,
                 "origin": {"position": {"x": origin[0], "y": origin[1], "z": origin[2]},
                            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": qw}}},
        "data": [int(v) for v in np.asarray(values_south_first).reshape(-1)],
    }))


def update_msg(x, y, width, height, values_south_first, frame="map") -> bytes:
    """A CDR map_msgs/OccupancyGridUpdate (mcap_ros2's encoder)."""
    return bytes(_encoder(br.GRID_UPDATE)({"header": _header(frame), "x": x, "y": y, "width": width, "height": height,
                                           "data": [int(v) for v in np.asarray(values_south_first).reshape(-1)]}))


def _int8(v: int) -> int:
    return v - 256 if v > 127 else v


def mission(occupied=4, free=6) -> br.MissionGrid:
    return br.MissionGrid(ROWS, COLS, CELL, IDS, GROUND, occupied, free)


# ---- CDR readers against an independent encoder ---------------------------------------------------
def test_occupancy_grid_read_back_field_for_field():
    values = np.arange(12, dtype=np.int8).reshape(3, 4) - 1  # -1 .. 10
    payload = grid_msg(values, 4, 3, resolution=0.05, origin=(0.0, 0.0, 0.0))
    msg = br.read_occupancy_grid(payload)
    assert (msg.frame_id, msg.width, msg.height) == ("map", 4, 3)
    assert msg.resolution == pytest.approx(0.05, rel=1e-7)  # float32 on the wire
    assert msg.origin == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    assert msg.data.tolist() == values.reshape(-1).tolist()


def test_grid_update_read_back_little_and_big_endian():
    payload = update_msg(1, 2, 2, 1, [6, -1])
    u = br.read_grid_update(payload)
    assert (u.frame_id, u.x, u.y, u.width, u.height, u.data.tolist()) == ("map", 1, 2, 2, 1, [6, -1])
    # the same message laid out by hand, big-endian: header, 'map\0' (4 + 4 bytes), x, y, width, height, data
    be = (b"\x00\x00\x00\x00" + struct.pack(">iI", 7, 5) + struct.pack(">I", 4) + b"map\x00"
          + struct.pack(">iiII", 1, 2, 2, 1) + struct.pack(">I", 2) + bytes([6, 255]))
    v = br.read_grid_update(be)
    assert (v.x, v.y, v.width, v.height, v.data.tolist()) == (1, 2, 2, 1, [6, -1])


@pytest.mark.parametrize("cut", [0, 3, 4, 11, 20, 40])
def test_truncated_payloads_are_refused_naming_a_byte(cut):
    payload = grid_msg(np.zeros((3, 4)), 4, 3)
    with pytest.raises(SemcovError, match=r"byte \d+"):
        br.read_occupancy_grid(payload[:cut])
    with pytest.raises(SemcovError, match=r"byte \d+"):
        br.read_occupancy_grid(payload[:-1])  # one data byte short


def test_malformed_headers_and_lengths_are_refused():
    payload = bytearray(grid_msg(np.zeros((3, 4)), 4, 3))
    with pytest.raises(SemcovError, match="encapsulation"):
        br.read_occupancy_grid(bytes([0, 7]) + bytes(payload[2:]))
    with pytest.raises(SemcovError, match="after the last field"):
        br.read_occupancy_grid(bytes(payload) + b"\x00" * 4)
    assert br.read_occupancy_grid(bytes(payload) + b"\x00" * 3).width == 4  # alignment padding is allowed
    with pytest.raises(SemcovError, match="expected 12"):  # data length not width x height
        br.read_occupancy_grid(grid_msg(np.zeros(11), 4, 3))
    with pytest.raises(SemcovError, match="more than 11 cells"):
        br.read_occupancy_grid(bytes(payload), max_cells=11)
    assert br.read_occupancy_grid(bytes(payload), max_cells=12).height == 3


# ---- messages -> corrections ---------------------------------------------------------------------
def test_semantic_map_is_flipped_and_merged_where_it_differs():
    current = np.full((ROWS, COLS), 6, np.int16)
    south_first = np.full((ROWS, COLS), -1, np.int16)  # unknown everywhere: leave as is
    south_first[0, 0] = 4  # south-west corner: semcov cell (row 2, col 0)
    south_first[2, 3] = 6  # north-east corner, same class as now: no correction
    south_first[1, 2] = 0  # middle row: semcov (row 1, col 2)
    payload = grid_msg(south_first, COLS, ROWS)
    cells, classes = br.corrections_of("/semcov/in/semantic_map", payload, current, mission())
    assert sorted(zip(cells.tolist(), classes.tolist())) == sorted([(2 * COLS + 0, 4), (1 * COLS + 2, 0)])


def test_semantic_map_with_an_id_outside_the_table_is_refused():
    values = np.full((ROWS, COLS), -1, np.int16)
    values[1, 1] = 10  # ids 0..9 only
    with pytest.raises(SemcovError, match=r"cell \(row 1, col 1\) holds class id 10"):
        br.corrections_of("/semcov/in/semantic_map", grid_msg(values, COLS, ROWS), np.zeros((ROWS, COLS), np.int16), mission())
    values[1, 1] = 9
    cells, classes = br.corrections_of("/semcov/in/semantic_map", grid_msg(values, COLS, ROWS), np.zeros((ROWS, COLS), np.int16), mission())
    assert cells.tolist() == [1 * COLS + 1] and classes.tolist() == [9]


@pytest.mark.parametrize("field,payload,match", [
    ("width", lambda: grid_msg(np.zeros((3, 5)), 5, 3), "expected 4 x 3"),
    ("resolution", lambda: grid_msg(np.zeros((3, 4)), 4, 3, resolution=2.01), "info.resolution"),
    ("origin", lambda: grid_msg(np.zeros((3, 4)), 4, 3, origin=(1.0, 0.0, 0.0)), "info.origin"),
    ("orientation", lambda: grid_msg(np.zeros((3, 4)), 4, 3, qw=0.5), "info.origin"),
    ("frame", lambda: grid_msg(np.zeros((3, 4)), 4, 3, frame="odom"), "header.frame_id 'odom'"),
])
def test_grids_of_another_geometry_are_refused(field, payload, match):
    with pytest.raises(SemcovError, match=match):
        br.corrections_of("/semcov/in/map", payload(), np.full((ROWS, COLS), 6, np.int16), mission())


def test_occupancy_thresholds_just_inside_and_outside():
    # current classes (semcov orientation, row 0 north): ground may occupy 6 and 7, not 4; -1 unknown
    current = np.array([[6, 6, 6, 6], [4, 4, 4, 4], [-1, -1, 7, 7]], np.int16)
    north_first = np.array([[64, 65, 100, -1],    # free for ground: 65 and 100 are occupied; 64 between
                            [25, 26, 0, -1],      # not admitted: 25 and 0 are free; 26 between
                            [65, 0, 30, 24]], np.int16)  # unknown: 65 -> occupied, 0 -> free; admitted 7 stays
    payload = grid_msg(north_first[::-1], COLS, ROWS)
    cells, classes = br.corrections_of("/semcov/in/map", payload, current, mission(occupied=4, free=6))
    want = {(0, 1): 4, (0, 2): 4, (1, 0): 6, (1, 2): 6, (2, 0): 4, (2, 1): 6}
    assert dict(zip(cells.tolist(), classes.tolist())) == {r * COLS + c: k for (r, c), k in want.items()}
    bad = north_first.copy()
    bad[2, 3] = 101
    with pytest.raises(SemcovError, match=r"holds 101; expected an occupancy 0..100"):
        br.corrections_of("/semcov/in/map", grid_msg(bad[::-1], COLS, ROWS), current, mission())
    bad[2, 3] = -2
    with pytest.raises(SemcovError, match=r"holds -2"):
        br.corrections_of("/semcov/in/map", grid_msg(bad[::-1], COLS, ROWS), current, mission())


def test_update_rectangle_just_inside_and_outside_the_grid():
    current = np.full((ROWS, COLS), 6, np.int16)
    # the north-east 2 x 2 block: x = 2..3, y = 1..2 (rows from the south); data row 0 = y 1 (semcov row 1)
    payload = update_msg(2, 1, 2, 2, [4, _int8(255), 0, 8])
    cells, classes = br.corrections_of("/semcov/in/map_updates", payload, current, mission())
    assert dict(zip(cells.tolist(), classes.tolist())) == {1 * COLS + 2: 4, 0 * COLS + 2: 0, 0 * COLS + 3: 8}
    for x, y, w, h in ((3, 1, 2, 2), (2, 2, 2, 2), (-1, 0, 1, 1), (0, -1, 1, 1)):
        with pytest.raises(SemcovError, match="inside"):
            br.corrections_of("/semcov/in/map_updates", update_msg(x, y, w, h, [6] * (w * h)), current, mission())


def test_key_expression_hash_is_checked():
    from semcov.export.live import type_hash

    good = f"0/semcov/in/map/nav_msgs::msg::dds_::OccupancyGrid_/{type_hash(br.OCCUPANCY_GRID)}"
    br.check_keyexpr(good, 0, "/semcov/in/map")
    assert br.subscription_keyexpr(3, "/semcov/in/map") == "3/semcov/in/map/nav_msgs::msg::dds_::OccupancyGrid_/*"
    with pytest.raises(SemcovError, match="type hash RIHS01_00"):
        br.check_keyexpr(good.rsplit("/", 1)[0] + "/RIHS01_" + "0" * 64, 0, "/semcov/in/map")


def test_rclpy_missing_is_said_clearly():
    import importlib.util

    if importlib.util.find_spec("rclpy") is not None:
        pytest.skip("rclpy is importable here: the Zenoh path is what this test checks")
    with pytest.raises(SemcovError, match=r"--via rclpy: ROS 2's Python client library is not importable"):
        br._listen_rclpy(br.BridgeOptions("ros", via="rclpy"), br._Inbox())


def test_participants_and_options():
    assert br.participants(["spot", "hawk"], br.BridgeOptions("ros")) == ["spot", "hawk", "ros"]
    assert br.participants(["spot"], br.BridgeOptions("b", ("a", "b"))) == ["spot", "a", "b"]
    with pytest.raises(SemcovError, match="takes one of the team"):
        br.participants(["spot", "hawk"], br.BridgeOptions("spot"))
    with pytest.raises(SemcovError, match="does not name"):
        br.participants(["spot"], br.BridgeOptions("ros", ("a",)))
    for domain, ok in ((0, True), (232, True), (233, False), (-1, False)):
        if ok:
            br.check_options(br.BridgeOptions("ros", domain=domain))
        else:
            with pytest.raises(SemcovError, match="--domain"):
                br.check_options(br.BridgeOptions("ros", domain=domain))


def test_operator_key_is_added_to_a_key_file(tmp_path, capsys):
    from semcov.export.__main__ import main
    from semcov.sharing import auth

    keys = tmp_path / "keys.json"
    auth.write_keys(auth.generate(list(TEAM)), keys)
    before = auth.Keyring.load(keys)
    assert main(["operator-key", str(keys), "ros"]) == 0
    after = auth.Keyring.load(keys)
    assert after.server == before.server and {n: after.robot(n) for n in TEAM} == dict(before.robots)
    assert len(after.robot("ros")) == 32 and after.robot("ros") not in (after.server, *before.robots.values())
    assert keys.stat().st_mode & 0o777 == 0o600
    assert main(["operator-key", str(keys), "ros"]) == 2  # taken
    assert main(["operator-key", str(keys), "server"]) == 2  # not a usable name
    err = capsys.readouterr().err
    assert "robots.ros exists" in err and "cannot be used over Zenoh" in err
    assert auth.Keyring.load(keys).robots == after.robots  # nothing half-written


# ---- over Zenoh on loopback ------------------------------------------------------------------------
class Proc(Node):
    """A `python -m MODULE ...` process whose output a thread collects (test_sharing_zenoh's Node)."""

    def __init__(self, *args: str):
        self.p = subprocess.Popen([sys.executable, "-m", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def stop(self) -> int:
        """SIGTERM, then its exit status."""
        if self.p.poll() is None:
            self.p.terminate()
        return self.wait(timeout=60)


def _wait_for_subscriptions(session, domain: int, timeout: float = 60.0) -> None:
    """Until the ROS graph (liveliness) shows the bridge's node and its three subscriptions."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        keys = [str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{domain}/**", timeout=2.0) if r.ok is not None]
        subs = [k for k in keys if f"/MS/%/%/{br.NODE_NAME}/" in k]
        if len(subs) == len(br.TOPICS) and any(k.endswith(f"/NN/%/%/{br.NODE_NAME}") for k in keys):
            time.sleep(0.5)
            return
        time.sleep(0.2)
    raise AssertionError("the bridge's subscriptions never showed in the ROS graph")


def test_bridge_over_zenoh_loopback(tmp_path):
    """A correction and a semantic map put on rmw_zenoh's key expressions reach the server as the
    operator's corrections, are accepted and change its map; a malformed message, a grid of another
    size and a wrong type hash are refused with one log line each and nothing crashes."""
    pytest.importorskip("zenoh")
    from semcov.export.live import attachment, type_hash
    from semcov.pipeline import load_world
    from semcov.sharing import auth
    from semcov.sharing.zenoh_transport import open_session

    world = load_world(WORLD)
    grid0 = world.grid.classes.astype(int)
    rows, cols = grid0.shape
    ids = sorted(world.taxonomy.ids)
    a, b, c = (ids[(ids.index(int(v)) + 1) % len(ids)] if v >= 0 else ids[0] for v in (grid0[-1, 0], grid0[-1, 1], grid0[0, -1]))
    keys = tmp_path / "keys.json"
    auth.write_keys(auth.generate(list(TEAM)), keys)
    assert subprocess.run([sys.executable, "-m", "semcov.export", "operator-key", str(keys), "ros"], cwd=ROOT).returncode == 0
    mission_ep, ros_ep = f"tcp/127.0.0.1:{_free_port()}", f"tcp/127.0.0.1:{_free_port()}"
    ros = open_session("peer", listen=[ros_ep])  # stands in for rmw_zenohd: the ROS graph's Zenoh node
    server = Proc("semcov.mission.server", str(WORLD), "--endpoint", mission_ep, "--key", "t", "--keys", str(keys),
                  "--state", str(tmp_path / "s.sqlite"), "--operator", "ros", "--max-wall-s", "300", "--speedup", "60",
                  "--out", str(tmp_path / "s.json"))
    bridge = None
    try:
        server.wait_for("listening", timeout=180)
        bridge = Proc("semcov.export", "bridge", str(WORLD), "--operator", "ros", "--keys", str(keys), "--key", "t",
                      "--endpoint", mission_ep, "--ros-endpoint", ros_ep, "--max-wall-s", "240")
        bridge.wait_for("bridge: listening", timeout=180)
        _wait_for_subscriptions(ros, 0)

        def put(topic: str, payload: bytes, hash_: str | None = None) -> None:
            datatype = br.TOPICS[topic][0]
            key = f"0/{topic.strip('/')}/{msgdefs.schema_name(datatype).replace('/msg/', '::msg::dds_::')}_/{hash_ or type_hash(datatype)}"
            ros.put(key, payload, attachment=attachment(1, time.time_ns(), bytes(16)))

        put("/semcov/in/map_updates", b"\x00\x01\x00\x00garbage")
        bridge.wait_for("refused /semcov/in/map_updates")
        put("/semcov/in/semantic_map", grid_msg(np.full((rows, cols + 1), -1), cols + 1, rows, resolution=world.grid.cell_size_m))
        bridge.wait_for("refused /semcov/in/semantic_map")
        put("/semcov/in/map_updates", update_msg(0, 0, 1, 1, [4]), hash_="RIHS01_" + "ab" * 32)
        bridge.wait_for("type hash RIHS01_abab")
        # a correction: 2 x 1 cells at the south-west corner (y 0 = semcov's last row) become other classes
        put("/semcov/in/map_updates", update_msg(0, 0, 2, 1, [a, b]))
        bridge.wait_for("accepted corrections 1..1")
        # a semantic map: unknown everywhere but the north-east corner (semcov row 0, last column)
        south_first = np.full((rows, cols), -1)
        south_first[rows - 1, cols - 1] = c
        put("/semcov/in/semantic_map", grid_msg(south_first, cols, rows, resolution=world.grid.cell_size_m))
        bridge.wait_for("accepted corrections 1..2")
    finally:
        if bridge is not None:
            assert bridge.stop() == 0, bridge.log
        code = server.stop()
        ros.close()
    out = json.loads((tmp_path / "s.json").read_text())
    want = grid0.copy()
    want[rows - 1, 0], want[rows - 1, 1], want[0, cols - 1] = a, b, c
    assert code == 3, server.log  # ended by SIGTERM: no robot of the team ran
    assert np.array_equal(np.asarray(out["map"]), want), (np.argwhere(np.asarray(out["map"]) != want), server.log)
    assert out["accepted_through"]["ros"] == 2 and out["accepted"] == 2 and out["rejected"] == 0, out
    assert bridge.log.count("bridge: refused") == 3, bridge.log
    assert "garbage" not in bridge.log and "Traceback" not in bridge.log + server.log
    assert "bridge: 2 messages applied, 3 refused" in bridge.log, bridge.log
