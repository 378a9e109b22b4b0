"""The listening bridge: a running mission takes maps and corrections from ROS 2.

`python -m semcov.export bridge WORLD --operator NAME [--keys FILE] [--endpoint LOCATOR]
[--ros-endpoint LOCATOR] [--domain N] [--via zenoh|rclpy]` joins the mission of WORLD as one more
participant of the sharing protocol, an operator: it holds its own key in the mission's key file
(`semcov.sharing.auth`, the entry `robots.NAME`; `python -m semcov.export operator-key KEYS NAME`
adds one, `add_operator_key`), speaks wire format v2 to the edge server
(`python -m semcov.mission.server WORLD --operator NAME`) exactly as a robot does (HELLO, epoch,
authenticated DELTAs, retransmission until acknowledged, DONE), and the server applies its
corrections like a robot's: relayed to every robot, committed to the state file, replanned on.

What it listens to (ROS names; the cell values of `semcov.export.ros2`: OccupancyGrid `data` row 0
is the SOUTH row, frame `map`, origin (0, 0, 0), resolution = the world's cell size in metres):

    /semcov/in/semantic_map  nav_msgs/msg/OccupancyGrid        the semantic grid: `data` read as uint8
                                                                is a class id, 255 (int8 -1) unknown
    /semcov/in/map           nav_msgs/msg/OccupancyGrid        occupancy 0..100, -1 unknown (Nav2)
    /semcov/in/map_updates   map_msgs/msg/OccupancyGridUpdate  a rectangle of class ids (255: keep)

A map received is merged into the mission map as one correction: every cell it knows and that
differs from the bridge's view of the server's map (the relays it received plus its own
corrections). A semantic map gives the class itself. An occupancy map gives no class, so it
corrects only what it contradicts, judged for one robot (`--free-for`, default the team's first):
a cell at or above 65 (Nav2's occupied threshold 0.65) that the robot may occupy, or that is
unknown, becomes `--occupied-class`; a cell at or below 25 (free threshold 0.25) that it may not
occupy, or that is unknown, becomes `--free-class`; cells between, and -1, are left as they are.

Over Zenoh (`--via zenoh`, the default, no ROS 2 installation needed) it subscribes to rmw_zenoh's
key expressions, `<domain>/<topic>/<pkg>::msg::dds_::<Type>_/<type hash>` (`semcov.export.live`:
the same layout the live view publishes on), with the type hash a wildcard, and refuses a sample
whose hash is not the REP 2011 hash of the shipped Jazzy definition; the payload is CDR with its
4-byte encapsulation header (read here by `read_occupancy_grid` / `read_grid_update`, little- or
big-endian). It declares rmw_zenoh liveliness tokens for its node and subscriptions, so `ros2 node
list` and `ros2 topic list` on rmw_zenoh_cpp see it. `--via rclpy` subscribes through a ROS 2 node
(raw CDR, the same readers), and stops with a message saying so when rclpy cannot be imported.

A message that cannot be read (bad CDR, wrong type hash, a grid of another size, resolution or
origin, a class id the world's table lacks, a value outside 0..100) is refused with one log line
naming the topic, the byte or field and what was expected; nothing of it is applied and the bridge
goes on.
"""

from __future__ import annotations

import math
import queue
import struct
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from semcov.core.errors import SemcovError

OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
GRID_UPDATE = "map_msgs/msg/OccupancyGridUpdate"
# ROS topic -> (message type, how its cell values read)
TOPICS: dict[str, tuple[str, str]] = {
    "/semcov/in/semantic_map": (OCCUPANCY_GRID, "semantic"),
    "/semcov/in/map": (OCCUPANCY_GRID, "occupancy"),
    "/semcov/in/map_updates": (GRID_UPDATE, "semantic"),
}
NODE_NAME = "semcov_bridge"
FRAME = "map"
OCCUPIED_THRESHOLD, FREE_THRESHOLD = 65, 25  # Nav2 map_server's occupied_thresh 0.65, free_thresh 0.25, in percent
UNKNOWN_U8 = 255  # int8 -1 read as uint8
MAX_FRAME_ID = 256  # bytes of header.frame_id read at most
DONE_PERIOD_S = 1.0  # wall seconds between DONE announcements while nothing is in flight
DEFAULT_OCCUPIED, DEFAULT_FREE = "building_total_destruction", "clear_road"


# ---- CDR ----------------------------------------------------------------------------------------
class _Cdr:
    """A reader of one CDR (XCDR1) payload with its 4-byte encapsulation header: primitives aligned
    to their size, counted from the end of the header; every error names the byte."""

    def __init__(self, payload: bytes, what: str):
        self.data, self.what = bytes(payload), what
        if len(self.data) < 4:
            raise self.error(0, f"{len(self.data)} bytes cannot hold the 4-byte CDR encapsulation header")
        if self.data[0] != 0 or self.data[1] not in (0, 1):
            raise self.error(0, f"encapsulation {self.data[:2].hex()}: expected 0000 (CDR big-endian) or 0001 (little-endian)")
        self.order = "<" if self.data[1] == 1 else ">"
        self.pos = 4

    def error(self, pos: int, text: str) -> SemcovError:
        return SemcovError(f"{self.what}: byte {pos}: {text}")

    def _take(self, fmt: str, size: int, name: str) -> Any:
        self.pos += (-(self.pos - 4)) % size
        if self.pos + size > len(self.data):
            raise self.error(self.pos, f"{name}: the message ends ({len(self.data)} bytes) before this {size}-byte field")
        value = struct.unpack_from(self.order + fmt, self.data, self.pos)[0]
        self.pos += size
        return value

    def u32(self, name: str) -> int:
        return int(self._take("I", 4, name))

    def i32(self, name: str) -> int:
        return int(self._take("i", 4, name))

    def f32(self, name: str) -> float:
        return float(self._take("f", 4, name))

    def f64(self, name: str) -> float:
        return float(self._take("d", 8, name))

    def string(self, name: str, limit: int = MAX_FRAME_ID) -> str:
        at = self.pos
        n = self.u32(name + " length")
        if n == 0 or n > limit + 1:
            raise self.error(at, f"{name}: length {n}; expected 1..{limit + 1} (the text and its NUL)")
        if self.pos + n > len(self.data):
            raise self.error(self.pos, f"{name}: {n} bytes announced, {len(self.data) - self.pos} left")
        raw = self.data[self.pos:self.pos + n]
        if raw[-1] != 0:
            raise self.error(self.pos + n - 1, f"{name}: not NUL-terminated")
        self.pos += n
        try:
            return raw[:-1].decode("utf-8")
        except UnicodeDecodeError:
            raise self.error(self.pos - n, f"{name}: not UTF-8") from None

    def int8s(self, name: str, expected: int) -> np.ndarray:
        at = self.pos
        n = self.u32(name + " length")
        if n != expected:
            raise self.error(at, f"{name}: {n} cells; expected {expected} (width x height)")
        if self.pos + n > len(self.data):
            raise self.error(self.pos, f"{name}: {n} bytes announced, {len(self.data) - self.pos} left")
        out = np.frombuffer(self.data, dtype=np.int8, count=n, offset=self.pos).copy()
        self.pos += n
        return out

    def end(self) -> None:
        if len(self.data) - self.pos > 3:  # at most alignment padding may follow the last field
            raise self.error(self.pos, f"{len(self.data) - self.pos} bytes after the last field")

    def header(self) -> tuple[float, str]:
        """std_msgs/Header: (stamp in s, frame_id)."""
        sec, nsec = self.i32("header.stamp.sec"), self.u32("header.stamp.nanosec")
        return sec + nsec * 1e-9, self.string("header.frame_id")


@dataclass(frozen=True)
class GridMessage:
    """A nav_msgs/OccupancyGrid as read: frame, resolution (m per cell), width (columns) and height
    (rows), origin pose (x, y, z in m; quaternion x, y, z, w) and `data` (int8, row 0 south)."""

    frame_id: str
    resolution: float
    width: int
    height: int
    origin: tuple[float, ...]
    data: np.ndarray


@dataclass(frozen=True)
class GridUpdate:
    """A map_msgs/OccupancyGridUpdate as read: frame, the rectangle's lower-left cell `x` (column)
    and `y` (row counted from the south edge), its `width` x `height` cells, `data` (int8, row 0 south)."""

    frame_id: str
    x: int
    y: int
    width: int
    height: int
    data: np.ndarray


def read_occupancy_grid(payload: bytes, what: str = OCCUPANCY_GRID, max_cells: int = 1 << 24) -> GridMessage:
    """Read a CDR-encoded nav_msgs/OccupancyGrid (encapsulation header included); SemcovError
    naming the byte and field when it is not one (or holds more than `max_cells` cells)."""
    r = _Cdr(payload, what)
    _, frame = r.header()
    r.i32("info.map_load_time.sec")
    r.u32("info.map_load_time.nanosec")
    resolution = r.f32("info.resolution")
    at = r.pos
    width, height = r.u32("info.width"), r.u32("info.height")
    if width * height > max_cells:
        raise r.error(at, f"info.width x info.height = {width} x {height}: more than {max_cells} cells")
    origin = tuple(r.f64(f"info.origin.{n}") for n in ("position.x", "position.y", "position.z", "orientation.x",
                                                       "orientation.y", "orientation.z", "orientation.w"))
    data = r.int8s("data", width * height)
    r.end()
    return GridMessage(frame, resolution, width, height, origin, data)


def read_grid_update(payload: bytes, what: str = GRID_UPDATE, max_cells: int = 1 << 24) -> GridUpdate:
    """Read a CDR-encoded map_msgs/OccupancyGridUpdate; SemcovError naming the byte and field."""
    r = _Cdr(payload, what)
    _, frame = r.header()
    x, y = r.i32("x"), r.i32("y")
    at = r.pos
    width, height = r.u32("width"), r.u32("height")
    if width * height > max_cells:
        raise r.error(at, f"width x height = {width} x {height}: more than {max_cells} cells")
    data = r.int8s("data", width * height)
    r.end()
    return GridUpdate(frame, x, y, width, height, data)


# ---- messages -> corrections --------------------------------------------------------------------
@dataclass(frozen=True)
class MissionGrid:
    """What an incoming grid must match and how its values become classes: the mission grid's
    `rows` x `cols` cells of `cell_m` metres, the class ids of its table, which classes the robot
    that judges occupancy (`--free-for`) may occupy (`admitted[id]`), and the classes an occupied
    and a free occupancy cell become."""

    rows: int
    cols: int
    cell_m: float
    ids: frozenset[int]
    admitted: np.ndarray
    occupied_class: int
    free_class: int


def _check_frame(frame: str, what: str) -> None:
    if frame != FRAME:
        raise SemcovError(f"{what}: header.frame_id {frame!r}; expected {FRAME!r} (the mission's frame)")


def grid_values(msg: GridMessage, grid: MissionGrid, what: str) -> np.ndarray:
    """The int8 cell values of `msg` as a (rows, cols) array with row 0 at the NORTH edge (the
    semcov orientation); SemcovError unless its frame, size, resolution and origin are the mission's."""
    _check_frame(msg.frame_id, what)
    if (msg.width, msg.height) != (grid.cols, grid.rows):
        raise SemcovError(f"{what}: info.width x info.height {msg.width} x {msg.height}; expected {grid.cols} x {grid.rows} "
                          "(the mission grid's columns x rows)")
    if not math.isfinite(msg.resolution) or abs(msg.resolution - grid.cell_m) > 1e-6 * grid.cell_m:
        raise SemcovError(f"{what}: info.resolution {msg.resolution}; expected {grid.cell_m} (the world's cell size, m)")
    x, y, z, qx, qy, qz, qw = msg.origin
    if max(abs(x), abs(y), abs(z), abs(qx), abs(qy), abs(qz)) > 1e-6 or abs(abs(qw) - 1.0) > 1e-6:
        raise SemcovError(f"{what}: info.origin {list(msg.origin)}; expected position (0, 0, 0) and the identity "
                          "orientation (the mission grid's south-west corner in frame map)")
    return msg.data.reshape(grid.rows, grid.cols)[::-1]


def semantic_corrections(values: np.ndarray, current: np.ndarray, grid: MissionGrid, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(flat cells, classes) where the class ids `values` (int8 read as uint8, (rows, cols), row 0
    north; 255 unknown: left as it is) differ from `current`; SemcovError naming the first cell
    whose id is not in the class table."""
    cls = values.astype(np.uint8).astype(np.int16)
    known = cls != UNKNOWN_U8
    bad = known & ~np.isin(cls, sorted(grid.ids))
    if bad.any():
        r, c = (int(v) for v in np.argwhere(bad)[0])
        raise SemcovError(f"{what}: cell (row {r}, col {c}) holds class id {int(cls[r, c])}; expected one of "
                          f"{sorted(grid.ids)} or 255 (unknown) ({int(bad.sum())} such cells)")
    change = known & (cls != current)
    flat = np.flatnonzero(change)
    return flat.astype(np.int64), cls.reshape(-1)[flat]


def occupancy_corrections(values: np.ndarray, current: np.ndarray, grid: MissionGrid, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(flat cells, classes) an occupancy grid (0..100, -1 unknown; (rows, cols), row 0 north)
    contradicts in `current` (module docstring: the thresholds, `grid.occupied_class` and
    `grid.free_class`); SemcovError naming the first value outside -1..100."""
    v = values.astype(np.int16)
    bad = (v < -1) | (v > 100)
    if bad.any():
        r, c = (int(k) for k in np.argwhere(bad)[0])
        raise SemcovError(f"{what}: cell (row {r}, col {c}) holds {int(v[r, c])}; expected an occupancy 0..100 or -1 (unknown)")
    unknown_now = current < 0
    admitted_now = ~unknown_now & grid.admitted[np.clip(current, 0, len(grid.admitted) - 1)]
    to_occupied = (v >= OCCUPIED_THRESHOLD) & (unknown_now | admitted_now) & (current != grid.occupied_class)
    to_free = (v >= 0) & (v <= FREE_THRESHOLD) & (unknown_now | ~admitted_now) & (current != grid.free_class)
    classes = np.where(to_occupied, grid.occupied_class, grid.free_class).astype(np.int16)
    flat = np.flatnonzero(to_occupied | to_free)
    return flat.astype(np.int64), classes.reshape(-1)[flat]


def update_corrections(msg: GridUpdate, current: np.ndarray, grid: MissionGrid, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(flat cells, classes) of an OccupancyGridUpdate of class ids: its rectangle (x columns from
    the west, y rows from the SOUTH edge) must lie inside the mission grid; 255 keeps a cell."""
    _check_frame(msg.frame_id, what)
    if msg.x < 0 or msg.y < 0 or msg.x + msg.width > grid.cols or msg.y + msg.height > grid.rows:
        raise SemcovError(f"{what}: rectangle x {msg.x}, y {msg.y}, {msg.width} x {msg.height} cells; expected it inside "
                          f"the {grid.cols} x {grid.rows} mission grid (x + width <= {grid.cols}, y + height <= {grid.rows})")
    block = msg.data.reshape(msg.height, msg.width)[::-1]  # row 0 north
    top = grid.rows - (msg.y + msg.height)
    window = current[top:top + msg.height, msg.x:msg.x + msg.width]
    cells, classes = semantic_corrections(block, window, grid, what)
    rr, cc = np.divmod(cells, max(msg.width, 1))
    return ((rr + top) * grid.cols + cc + msg.x).astype(np.int64), classes


def corrections_of(topic: str, payload: bytes, current: np.ndarray, grid: MissionGrid) -> tuple[np.ndarray, np.ndarray]:
    """(flat cells, classes) that the CDR `payload` received on ROS topic `topic` (one of `TOPICS`)
    changes in the mission map `current` ((rows, cols), row 0 north); SemcovError when it is refused."""
    datatype, reading = TOPICS[topic]
    what = f"{topic} ({datatype})"
    if datatype == GRID_UPDATE:
        return update_corrections(read_grid_update(payload, what), current, grid, what)
    values = grid_values(read_occupancy_grid(payload, what), grid, what)
    if reading == "semantic":
        return semantic_corrections(values, current, grid, what)
    return occupancy_corrections(values, current, grid, what)


# ---- rmw_zenoh names ----------------------------------------------------------------------------
def subscription_keyexpr(domain: int, topic: str) -> str:
    """The key expression the bridge subscribes to for `topic`: rmw_zenoh's data key with the
    type hash a wildcard (the hash is checked per sample, `check_keyexpr`)."""
    from semcov.export.live import topic_keyexpr

    return topic_keyexpr(domain, topic, TOPICS[topic][0], "*")


def check_keyexpr(key: str, domain: int, topic: str) -> None:
    """SemcovError unless `key` is rmw_zenoh's data key of `topic` with the REP 2011 hash of the
    shipped definition of its type."""
    from semcov.export.live import topic_keyexpr, type_hash

    datatype = TOPICS[topic][0]
    want = topic_keyexpr(domain, topic, datatype, type_hash(datatype))
    if key != want:
        got = key.rsplit("/", 1)[-1]
        raise SemcovError(f"{topic} ({datatype}): key expression {key!r}: type hash {got}; expected {want.rsplit('/', 1)[-1]} "
                          "(ROS 2 Jazzy's definition)")


def subscription_token(domain: int, zid: str, entity_id: int, topic: str) -> str:
    """rmw_zenoh liveliness key expression of one of the bridge's subscriptions (entity kind `MS`,
    reliable, volatile, keep-last 10)."""
    from semcov.export.live import ADMIN_SPACE, dds_type_name, mangle, qos_keyexpr, type_hash

    datatype = TOPICS[topic][0]
    return (f"{ADMIN_SPACE}/{domain}/{zid}/0/{entity_id}/MS/%/%/{NODE_NAME}/{mangle(topic)}/"
            f"{dds_type_name(datatype)}/{type_hash(datatype)}/{qos_keyexpr(False)}")


# ---- the bridge ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class BridgeOptions:
    """How the bridge joins a mission and where it listens.

    Attributes:
        operator: its participant name (a key `robots.<operator>` in the key file).
        operators: every operator the server was started with (`--operator`, in that order; the
            participant ids follow the team's); default: `operator` alone.
        key: mission key (the key-expression prefix of the sharing protocol).
        keys: key file (default: the world's sharing.auth).
        endpoint: the server's Zenoh locator (default: the world's sharing.endpoint).
        ros_endpoint: the Zenoh router of the ROS 2 graph (rmw_zenohd listens on port 7447).
        domain: ROS domain id, 0..232.
        via: "zenoh" (rmw_zenoh key expressions) or "rclpy" (a ROS 2 node).
        zenoh_auth: Zenoh login to the server with the operator's key.
        occupied_class / free_class: class ids (or names) occupancy cells become (None: the module's defaults).
        free_for: the robot whose capabilities say what is free in an occupancy map (None: the first).
        max_wall_s: how long the bridge runs (s).
    """

    operator: str
    operators: tuple[str, ...] = ()
    key: str = "mission"
    keys: Path | None = None
    endpoint: str | None = None
    ros_endpoint: str = "tcp/127.0.0.1:7447"
    domain: int = 0
    via: str = "zenoh"
    zenoh_auth: bool = True
    occupied_class: str | None = None
    free_class: str | None = None
    free_for: str | None = None
    max_wall_s: float = 600.0


def _class_id(spec: str | None, default: str, names: dict[str, int], ids: frozenset[int], flag: str) -> int:
    value = default if spec is None else spec
    if value in names:
        return names[value]
    if value.isdigit() and int(value) in ids:
        return int(value)
    raise SemcovError(f"{flag}: {value!r} is no class of the world's table; expected a name of {sorted(names)} or an id of {sorted(ids)}")


def participants(team: list[str], options: BridgeOptions) -> list[str]:
    """Every participant of the mission in the server's order: the team, then the operators;
    SemcovError when the operator is not among them or a name is taken twice."""
    operators = list(options.operators or (options.operator,))
    if options.operator not in operators:
        raise SemcovError(f"--operators: {operators} does not name --operator {options.operator!r}")
    names = list(team) + operators
    if len(set(names)) != len(names):
        raise SemcovError(f"--operator/--operators: {operators} repeats a name or takes one of the team {list(team)}")
    if len(names) > 255:
        raise SemcovError(f"--operators: {len(names)} participants; the wire format numbers at most 255")
    return names


def check_options(options: BridgeOptions) -> None:
    """SemcovError naming the option that is out of range."""
    if isinstance(options.domain, bool) or not isinstance(options.domain, int) or not 0 <= options.domain <= 232:
        raise SemcovError(f"--domain: expected a ROS domain id 0..232, got {options.domain!r}")
    if options.via not in ("zenoh", "rclpy"):
        raise SemcovError(f"--via: expected 'zenoh' or 'rclpy', got {options.via!r}")
    if not math.isfinite(options.max_wall_s) or options.max_wall_s <= 0:
        raise SemcovError(f"--max-wall-s: expected a positive number of seconds, got {options.max_wall_s}")


@dataclass
class Bridge:
    """The bridge's protocol side, no network: the mission grid it checks messages against, its
    sharing endpoint (participant `index`) and counters. `receive` takes one ROS sample; the
    endpoint's outgoing messages are drained by the caller (`run_bridge`)."""

    grid: MissionGrid
    endpoint: Any  # semcov.sharing.endpoint.RobotEndpoint
    index: int
    domain: int = 0
    log: Callable[[str], None] = print
    max_payload: int = 1 << 26
    applied: int = 0
    refused: int = 0
    cells_sent: int = 0
    outbox: list[bytes] = field(default_factory=list)

    def receive(self, topic: str, payload: bytes, now: float, key: str | None = None) -> bool:
        """One sample of `topic` (CDR bytes; `key`: the Zenoh key expression it came on, checked);
        its corrections are queued in `outbox`. Returns whether it was applied; a refused sample
        is logged with the reason and changes nothing."""
        try:
            if key is not None:
                check_keyexpr(key, self.domain, topic)
            if len(payload) > self.max_payload:
                raise SemcovError(f"{topic}: more than {self.max_payload} bytes; expected at most that for this grid")
            cells, classes = corrections_of(topic, payload, self.endpoint.local, self.grid)
        except SemcovError as e:
            self.refused += 1
            self.log(f"bridge: refused {topic}: {e}")
            return False
        self.applied += 1
        if cells.size == 0:
            self.log(f"bridge: {topic}: nothing differs from the mission map")
            return True
        out = self.endpoint.correct(cells, classes, now)
        if out:
            self.outbox.append(out)
        self.cells_sent += int(cells.size)
        self.log(f"bridge: {topic}: correction {self.endpoint.next_seq - 1} of {cells.size} cells sent")
        return True


def mission_grid(world: Any, options: BridgeOptions) -> MissionGrid:
    """The `MissionGrid` of a loaded world under `options` (its classes for occupancy cells, the
    robot that judges them); SemcovError naming the option."""
    tax = world.taxonomy
    names = {c.name: c.id for c in tax.classes}
    ids = frozenset(tax.ids)
    team = {r.name: r for r in world.team}
    judge = options.free_for or world.team[0].name
    if judge not in team:
        raise SemcovError(f"--free-for: {judge!r} is not in the world's team {list(team)}")
    admitted = np.zeros(tax.num_classes, dtype=bool)
    admitted[sorted(team[judge].capabilities)] = True
    occupied = _class_id(options.occupied_class, DEFAULT_OCCUPIED, names, ids, "--occupied-class")
    free = _class_id(options.free_class, DEFAULT_FREE, names, ids, "--free-class")
    if admitted[occupied] or not admitted[free]:
        raise SemcovError(f"--occupied-class {occupied} / --free-class {free}: expected a class robot {judge!r} may not "
                          f"occupy and one it may (its capabilities: {sorted(team[judge].capabilities)})")
    rows, cols = (int(v) for v in world.grid.shape)
    return MissionGrid(rows, cols, float(world.grid.cell_size_m), ids, admitted, occupied, free)


def open_bridge(world: Any, options: BridgeOptions, log: Callable[[str], None] = print) -> tuple[Bridge, Any, list[str]]:
    """(the `Bridge`, its keyring, every participant's name) of a loaded `world`: the operator's
    sharing endpoint (wire v2, epoch learnt from the server) over the world's codec; SemcovError
    for bad options or keys. Opens nothing on the network."""
    from semcov.pipeline.sharing import keyring_for_world, world_codec
    from semcov.sharing.auth import Security
    from semcov.sharing.endpoint import EndpointConfig, RobotEndpoint

    check_options(options)
    names = participants([r.name for r in world.team], options)
    keyring = keyring_for_world(world, options.keys)
    if keyring is None:
        raise SemcovError("--keys: no key file (the mission authenticates every message; give --keys FILE with a key "
                          f"robots.{options.operator} for the operator, or sharing.auth in the world)")
    keyring.robot(options.operator)
    grid = mission_grid(world, options)
    codec = world_codec(world, version=2)
    index = names.index(options.operator)
    s = world.sharing
    ep = RobotEndpoint(index, world.grid.classes, codec, EndpointConfig(rto_s=s.rto_s, hold_bytes=s.hold_bytes),
                       security=Security(keyring, options.key, names), epoch=None)
    return Bridge(grid, ep, index, options.domain, log, max_payload=max_payload(grid)), keyring, names


def max_payload(grid: MissionGrid) -> int:
    """The longest CDR payload a message of the mission grid can take (bytes): every cell once,
    plus the encapsulation, header (frame_id at most `MAX_FRAME_ID` bytes) and map metadata."""
    return 4 + 8 + 4 + MAX_FRAME_ID + 1 + 8 + 4 + 8 + 4 + 7 * 8 + 4 + grid.rows * grid.cols + 8


class _Inbox:
    """ROS samples handed from the subscribers' threads to the bridge's loop: (topic, key, bytes),
    at most `limit` waiting (more are dropped and counted)."""

    def __init__(self, limit: int = 64):
        self.q: queue.Queue[tuple[str, str | None, bytes]] = queue.Queue(maxsize=limit)
        self.dropped = 0

    def put(self, topic: str, key: str | None, payload: bytes) -> None:
        try:
            self.q.put_nowait((topic, key, payload))
        except queue.Full:
            self.dropped += 1

    def drain(self) -> list[tuple[str, str | None, bytes]]:
        out = []
        while True:
            try:
                out.append(self.q.get_nowait())
            except queue.Empty:
                return out


def _listen_zenoh(options: BridgeOptions, inbox: _Inbox, max_bytes: int) -> Callable[[], None]:
    """Subscribe on the ROS 2 graph's Zenoh router to every topic of `TOPICS` (rmw_zenoh key
    expressions, liveliness tokens declared); returns the function that closes it all."""
    from semcov.export.live import ADMIN_SPACE, open_peer

    session = open_peer(options.ros_endpoint)
    zid = str(session.info.zid())
    held: list[Any] = [session.liveliness().declare_token(f"{ADMIN_SPACE}/{options.domain}/{zid}/0/0/NN/%/%/{NODE_NAME}")]
    for k, topic in enumerate(TOPICS, start=1):
        def cb(sample: Any, topic: str = topic) -> None:
            data = bytes(sample.payload.to_bytes())
            inbox.put(topic, str(sample.key_expr), data[:max_bytes + 1])  # one byte over the limit is enough to refuse it
        held.append(session.declare_subscriber(subscription_keyexpr(options.domain, topic), cb))
        held.append(session.liveliness().declare_token(subscription_token(options.domain, zid, k, topic)))

    def close() -> None:
        for h in reversed(held):
            try:
                h.undeclare()
            except Exception:  # already gone with its session
                pass
        session.close()

    return close


def require_rclpy() -> None:
    """SemcovError saying what to do when ROS 2's Python client library (rclpy, with nav_msgs and
    map_msgs) cannot be imported here."""
    try:
        import map_msgs.msg  # type: ignore[import-not-found]  # noqa: F401
        import nav_msgs.msg  # type: ignore[import-not-found]  # noqa: F401
        import rclpy  # type: ignore[import-not-found]  # noqa: F401
    except ImportError as e:
        raise SemcovError(f"--via rclpy: ROS 2's Python client library is not importable here ({e}); source a ROS 2 "
                          "installation (e.g. /opt/ros/jazzy/setup.bash) or use --via zenoh, which needs none") from None


def _listen_rclpy(options: BridgeOptions, inbox: _Inbox) -> Callable[[], None]:
    """Subscribe through a ROS 2 node (rclpy; raw CDR handed to the same readers); SemcovError
    saying so when rclpy cannot be imported. Returns the function that stops the node."""
    require_rclpy()
    import rclpy  # type: ignore[import-not-found]
    from map_msgs.msg import OccupancyGridUpdate  # type: ignore[import-not-found]
    from nav_msgs.msg import OccupancyGrid  # type: ignore[import-not-found]
    from rclpy.executors import SingleThreadedExecutor  # type: ignore[import-not-found]

    types = {OCCUPANCY_GRID: OccupancyGrid, GRID_UPDATE: OccupancyGridUpdate}
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node(NODE_NAME, context=context)
    for topic, (datatype, _) in TOPICS.items():
        node.create_subscription(types[datatype], topic, lambda raw, topic=topic: inbox.put(topic, None, bytes(raw)), 10, raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()

    def close() -> None:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        thread.join(timeout=2.0)

    return close


@dataclass(frozen=True)
class BridgeReport:
    """What one `run_bridge` did: samples applied and refused, cells it sent as corrections, its
    corrections the server acknowledged, samples dropped while the loop was busy, wall seconds."""

    applied: int
    refused: int
    cells_sent: int
    corrections: int
    accepted: int
    dropped: int
    wall_s: float


def run_bridge(world: Any, options: BridgeOptions, log: Callable[[str], None] = print,
               stop: threading.Event | None = None) -> BridgeReport:
    """Join `world`'s mission as operator `options.operator` and apply what ROS 2 publishes on
    `TOPICS` until `options.max_wall_s` passes or `stop` is set. SemcovError for bad options, keys
    or an unreachable endpoint; a bad message is logged and refused, never raised."""
    from semcov.sharing.zenoh_transport import SERVER, ZenohOptions, ZenohTransport

    bridge, keyring, names = open_bridge(world, options, log)
    if options.via == "rclpy":
        require_rclpy()  # before connecting anywhere
    ep = bridge.endpoint
    inbox = _Inbox()
    endpoint = options.endpoint or world.sharing.endpoint
    bus = ZenohTransport(options.operator, options.key, endpoint, None, keyring=keyring,
                         options=ZenohOptions(max_message_bytes=ep.codec.max_bytes, zenoh_auth=options.zenoh_auth))
    try:
        close = _listen_rclpy(options, inbox) if options.via == "rclpy" else _listen_zenoh(options, inbox, bridge.max_payload)
    except BaseException:
        bus.close()
        raise
    stop = stop or threading.Event()
    t0 = time.monotonic()
    where = options.ros_endpoint if options.via == "zenoh" else "rclpy"
    log(f"bridge: listening as {options.operator} (participant {bridge.index} of {len(names)}) on {where}, domain "
        f"{options.domain}, topics {', '.join(TOPICS)}; mission server {endpoint}, key {options.key}")
    accepted, next_done = 0, 0.0
    try:
        while not stop.is_set() and time.monotonic() - t0 < options.max_wall_s:
            now = time.monotonic() - t0
            for channel, data in bus.deliver(now):
                ep.receive(data, now, broadcast=channel == "bcast")
            for topic, key, payload in inbox.drain():
                bridge.receive(topic, payload, now, key)
            for out in bridge.outbox + ep.due(now):
                if out:
                    bus.send(options.operator, SERVER, out, now)
            bridge.outbox.clear()
            if ep.acked > accepted:
                accepted = ep.acked
                log(f"bridge: the server accepted corrections 1..{accepted} of {options.operator}")
            if ep.ready and now >= next_done and all(p.acked for p in ep.pending.values()):
                bus.send(options.operator, SERVER, ep.done_message(), now)  # nothing in flight: never holds the mission up
                next_done = now + DONE_PERIOD_S
            time.sleep(0.005)
    finally:
        close()
        bus.close()
    return BridgeReport(bridge.applied, bridge.refused, bridge.cells_sent, ep.next_seq - 1, accepted, inbox.dropped,
                        time.monotonic() - t0)


def add_operator_key(path: Path, name: str, nbytes: int = 32) -> None:
    """Add a fresh key `robots.<name>` for an operator to the key file `path` (every other field kept
    as it is; mode 0600, replaced atomically by `semcov.sharing.auth.write_keys`); SemcovError if the
    file is not a key file, already holds the name, or the name cannot be used over Zenoh."""
    import secrets

    from semcov.config.loading import load_yaml_file
    from semcov.sharing.auth import Keyring, write_keys
    from semcov.sharing.zenoh_transport import check_names

    check_names([name])
    raw = load_yaml_file(Path(path), str(path), what="key file")
    Keyring.from_doc(raw, str(path))  # a valid key file before
    doc = dict(raw)
    robots = dict(doc.get("robots") or {})
    if name in robots:
        raise SemcovError(f"{path}: robots.{name} exists; an operator takes a name of its own")
    robots[name] = secrets.token_bytes(nbytes).hex()
    doc["robots"] = robots
    Keyring.from_doc(doc, str(path))  # and after
    write_keys(doc, path, force=True)
