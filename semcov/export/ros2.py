"""A semcov run as ROS 2 messages (plain dicts shaped like the ROS 2 Jazzy message types).

Frames and units. Grids, paths, poses and markers are in frame `map`: x east, y north, z up, metres, origin at the
grid's south-west corner, as in plan.json's `dynamics` section. Grid cells are (row, col) with row 0
at the NORTH edge (plan.json, `semcov.core.grid`); a `nav_msgs/OccupancyGrid` lists its rows from the
SOUTH edge (`data[0]` is the cell at the map origin, row index grows with y). So semcov cell
(r, c) of an R-row grid is OccupancyGrid cell (x=c, y=R-1-r), `data[(R-1-r)*C + c]`.
`info.origin` is the identity pose at (0, 0, 0); `info.resolution` is `cell_size_m`.

Cell values. `/semcov/map` is the SEMANTIC grid, not an occupancy grid: `data` (int8) carries the
class id, ids 0..127 as they are, ids 128..254 as their two's complement (read `data` as uint8 to
get the id back), unknown (-1) as -1, i.e. 255 as uint8; its legend (class id -> name and colour)
is `/semcov/semantic_legend` (std_msgs/String, JSON) and `/semcov/class_table`. Occupancy for
navigation is per robot, `/semcov/R/map`: 0 where the plan admits robot R (free for it), 100 on
known cells it may not occupy, -1 unknown (`semcov.export.occupancy`; at t = 0 the same grids as
the Nav2 files of `python -m semcov.export nav2`; in a closed loop again after every accepted
correction, `occupancy.corrected_values`). A robot's region grid holds 100 on its cells, 0 on the
other known cells and -1 on unknown cells.

Time: one clock (`semcov.export.timeline`). Stamps are seconds since the start of the run (a file
opens at 1970-01-01 00:00:00 in Foxglove), nanosecond integers in the MCAP log times. A closed-loop
run is stamped on the mission simulator's clock, on which its corrections, the server's map and
its replans were logged: the robots' poses replay the moves the mission executed (grounded step
shapes re-timed onto the simulator's move period), so a replan's first cell is where the robot is
at its stamp. A run without a mission has the grounded clock only: a robot's grounded steps one
after another from t = 0 (`trajectory_samples`).

Frames (REP 105): `map` -> `R/odom` (static on /tf_static: the robot's start cell centre at z 0,
heading east) -> `R/base_link` (/tf, one per pose); the links of the robot's URDF (published on
`/semcov/R/robot_description`, names prefixed `R/`, `semcov.export.robot_model`) hang from
`R/base_link` by static transforms on /tf_static at the standing posture. base_link heights
follow the terrain (timeline docstring).

Topics (R = a robot's name made a ROS name by `ros_name`):
    /semcov/map                  nav_msgs/msg/OccupancyGrid     latched, the perceived semantic grid
                                                                (class ids, see above)
    /semcov/semantic_legend      std_msgs/msg/String            latched, JSON {"topic", "encoding",
                                                                "classes": {id: {name, rgb, hex}}}
    /semcov/class_table          vision_msgs/msg/LabelInfo      latched, class id -> class name
    /semcov/map_cells            visualization_msgs/msg/MarkerArray  latched, one CUBE_LIST per class
                                                                in the class colour
    /semcov/R/map                nav_msgs/msg/OccupancyGrid     latched, R's occupancy (0/100/-1) at
                                                                t=0 and after each server map change
    /semcov/R/region             nav_msgs/msg/OccupancyGrid     latched, the robot's region
    /semcov/R/coverage_path      nav_msgs/msg/Path              latched, cell centres of its path, z 0
    /semcov/R/robot_description  std_msgs/msg/String            latched, its URDF
    /semcov/R/trajectory         nav_msgs/msg/Path              latched, every pose of /semcov/R/pose
    /semcov/R/pose               geometry_msgs/msg/PoseStamped  R/base_link in map, one per sample
    /tf                          tf2_msgs/msg/TFMessage         R/odom -> R/base_link, one per pose
    /tf_static                   tf2_msgs/msg/TFMessage         latched, map -> R/odom and the URDF's
                                                                joints
    /semcov/refused_cells        visualization_msgs/msg/MarkerArray  latched, a CUBE and a
                                                                TEXT_VIEW_FACING marker per refused
                                                                or undecided cell
    /semcov/server/map           nav_msgs/msg/OccupancyGrid     closed loop: the server's semantic
                                                                map at t=0 and after each accepted
                                                                correction that changed it
    /semcov/server/map_updates   map_msgs/msg/OccupancyGridUpdate  closed loop: each such correction
    /semcov/R/replan             nav_msgs/msg/Path              closed loop: one per replan, through
                                                                its route (`mission.replan_log[i].route`:
                                                                the robot's cell, then the cells still
                                                                to visit; cell centres, z 0)
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.frames import centre_m
from semcov.export.runfiles import _travel_headings, class_table, load_run, read_wire_log, ros_name, trajectory_samples  # noqa: F401 (re-exported)

FRAME = "map"
NS_PER_S = 1_000_000_000
REGION_ON, REGION_OFF, UNKNOWN_VALUE = 100, 0, -1
REFUSED_RGBA = (0.85, 0.10, 0.10, 0.75)
UNDECIDED_RGBA = (1.00, 0.65, 0.00, 0.75)

# Marker.type and Marker.action constants (visualization_msgs/msg/Marker)
CUBE, CUBE_LIST, TEXT_VIEW_FACING, ADD = 1, 6, 9, 0


@dataclass(frozen=True)
class Record:
    """One message to write.

    Attributes:
        topic: ROS topic name.
        datatype: ROS 2 type, `pkg/msg/Type`.
        t_ns: log and publish time, mission nanoseconds.
        message: the message as nested dicts and lists (field names of the .msg definition).
        latched: published with durability transient_local (a late subscriber gets the last one).
    """

    topic: str
    datatype: str
    t_ns: int
    message: dict[str, Any]
    latched: bool = False


# ---- small builders -----------------------------------------------------------------------------
def to_ns(t_s: float) -> int:
    """Seconds -> integer nanoseconds (rounded to the nearest)."""
    if not math.isfinite(t_s) or t_s < 0:
        raise SemcovError(f"export: mission time {t_s!r} s is not a finite non-negative number")
    return int(round(t_s * NS_PER_S))


def stamp(t_ns: int) -> dict[str, int]:
    """builtin_interfaces/Time of a mission time in nanoseconds."""
    return {"sec": t_ns // NS_PER_S, "nanosec": t_ns % NS_PER_S}


def header(t_ns: int, frame: str = FRAME) -> dict[str, Any]:
    """std_msgs/Header."""
    return {"stamp": stamp(t_ns), "frame_id": frame}


def yaw_quaternion(yaw: float) -> dict[str, float]:
    """geometry_msgs/Quaternion of a rotation by `yaw` rad about +z (counter-clockwise from east)."""
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2.0), "w": math.cos(yaw / 2.0)}


def pose(x: float, y: float, z: float, yaw: float = 0.0) -> dict[str, Any]:
    """geometry_msgs/Pose at (x, y, z) m with heading `yaw` rad."""
    return {"position": {"x": float(x), "y": float(y), "z": float(z)}, "orientation": yaw_quaternion(yaw)}


def cell_center(row: int, col: int, n_rows: int, cell_m: float) -> tuple[float, float]:
    """(x east, y north) in metres of the centre of semcov cell (row, col), row 0 at the north."""
    return centre_m(row, col, n_rows, cell_m)


def grid_data(values: np.ndarray) -> list[int]:
    """OccupancyGrid `data` (int8 list) of an (R, C) array of cell values in semcov order (row 0
    north): rows flipped so that the south row comes first, values above 127 as two's complement."""
    values = np.asarray(values, dtype=np.int64)
    if values.min(initial=0) < -1 or values.max(initial=0) > 254:
        raise SemcovError("export: grid values must lie in -1..254")
    return (np.flipud(values) & 0xFF).astype(np.uint8).view(np.int8).reshape(-1).tolist()  # 200 -> -56


def occupancy_grid(values: np.ndarray, cell_m: float, t_ns: int) -> dict[str, Any]:
    """nav_msgs/OccupancyGrid of `values` (R, C), semcov row order, `cell_m` metres per cell."""
    n_rows, n_cols = values.shape
    return {
        "header": header(t_ns),
        "info": {
            "map_load_time": stamp(t_ns),
            "resolution": float(cell_m),
            "width": int(n_cols),
            "height": int(n_rows),
            "origin": pose(0.0, 0.0, 0.0),
        },
        "data": grid_data(values),
    }


def grid_update(values: np.ndarray, cells: np.ndarray, t_ns: int) -> dict[str, Any]:
    """map_msgs/OccupancyGridUpdate: the bounding box of the changed `cells` (row-major semcov
    indices), in OccupancyGrid cell coordinates (x = column, y = rows from the south), and the
    values of the whole box after the change (`values`, semcov order), south row first."""
    n_rows, n_cols = values.shape
    rows, cols = np.divmod(np.asarray(cells, dtype=np.int64), n_cols)
    r0, r1, c0, c1 = int(rows.min()), int(rows.max()), int(cols.min()), int(cols.max())
    return {
        "header": header(t_ns),
        "x": c0,
        "y": n_rows - 1 - r1,
        "width": c1 - c0 + 1,
        "height": r1 - r0 + 1,
        "data": grid_data(values[r0 : r1 + 1, c0 : c1 + 1]),
    }


def transform(t_ns: int, parent: str, child: str, xyz: tuple[float, float, float], rotation: dict[str, float]) -> dict[str, Any]:
    """geometry_msgs/TransformStamped of frame `child` in frame `parent` (translation m, rotation
    a geometry_msgs/Quaternion)."""
    x, y, z = xyz
    return {"header": header(t_ns, parent), "child_frame_id": child,
            "transform": {"translation": {"x": float(x), "y": float(y), "z": float(z)}, "rotation": rotation}}


def pose_stamped(t_ns: int, x: float, y: float, z: float, yaw: float) -> dict[str, Any]:
    """geometry_msgs/PoseStamped in frame map."""
    return {"header": header(t_ns), "pose": pose(x, y, z, yaw)}


def cells_path(cells: Iterable[Iterable[int]], n_rows: int, cell_m: float, t_ns: int) -> dict[str, Any]:
    """nav_msgs/Path through the centres of `cells` (row, col) at z 0, each pose heading to the next
    cell (the last keeps the previous heading); every pose stamped `t_ns`."""
    pts = [cell_center(int(r), int(c), n_rows, cell_m) for r, c in cells]
    poses, yaw = [], 0.0
    for i, (x, y) in enumerate(pts):
        if i + 1 < len(pts):
            nx, ny = pts[i + 1]
            if (nx, ny) != (x, y):
                yaw = math.atan2(ny - y, nx - x)
        poses.append(pose_stamped(t_ns, x, y, 0.0, yaw))
    return {"header": header(t_ns), "poses": poses}


def color(rgba: tuple[float, float, float, float]) -> dict[str, float]:
    """std_msgs/ColorRGBA, components 0..1."""
    r, g, b, a = rgba
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


@dataclass(frozen=True)
class Shape:
    """A marker's look: visualization_msgs/Marker `type`, `scale` (metres, x y z) and colour (RGBA 0..1)."""

    mtype: int
    scale: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


def marker(t_ns: int, ns: str, mid: int, at: dict[str, Any], shape: Shape, text: str = "",
           points: list[dict[str, float]] | None = None) -> dict[str, Any]:
    """visualization_msgs/Marker (action ADD, lives forever), every field given: namespace `ns`,
    id `mid`, pose `at` in frame `map`, `shape`, `text` and `points` (metres, frame `map`)."""
    scale = shape.scale
    return {
        "header": header(t_ns),
        "ns": ns,
        "id": int(mid),
        "type": int(shape.mtype),
        "action": ADD,
        "pose": at,
        "scale": {"x": float(scale[0]), "y": float(scale[1]), "z": float(scale[2])},
        "color": color(shape.rgba),
        "lifetime": {"sec": 0, "nanosec": 0},
        "frame_locked": False,
        "points": points or [],
        "colors": [],
        "texture_resource": "",
        "texture": {"header": header(t_ns, ""), "format": "", "data": b""},
        "uv_coordinates": [],
        "text": text,
        "mesh_resource": "",
        "mesh_file": {"filename": "", "data": b""},
        "mesh_use_embedded_materials": False,
    }


# ---- reading a run directory --------------------------------------------------------------------
def server_relays(rows: list[dict[str, Any]], shape: tuple[int, int], classes: Iterable[int], num_classes: int) -> list[tuple[float, int, np.ndarray, np.ndarray]]:
    """The server's accepted map changes from a wire log: (t_s, server seq unwrapped, cells
    row-major, classes), once each, in order. The server relays each accepted correction that
    changed its map to every robot as a DELTA from sender 255; a relay lost on the wire still
    happened at the server, so every logged copy counts, and copies to several robots count once."""
    from semcov.sharing import wire

    out: list[tuple[float, int, np.ndarray, np.ndarray]] = []
    last = 0
    seen: set[int] = set()
    ids = list(classes)
    for row in rows:
        if row["src"] != "server" or row["type"] not in ("DELTA", "DELTA_WIDE", "DELTA_COMPACT"):
            continue
        msg = wire.decode(row["data"], shape, ids, num_classes)
        if msg.sender != wire.SERVER_ID:
            continue
        seq = last + wire.seq_diff(msg.seq, last & 0xFFFF)
        if seq in seen:
            continue
        seen.add(seq)
        last = max(last, seq)
        out.append((row["t_s"], seq, msg.cells.copy(), msg.classes.astype(np.int64)))
    out.sort(key=lambda r: r[1])
    return out


# ---- the records of a run -----------------------------------------------------------------------
@dataclass
class _Run:
    """What every part of `run_records` reads of a plan.json document: the semantic grid (class
    ids, row 0 north), its cell size (m), the robots' entries and their ROS names, the class table."""

    doc: dict[str, Any]
    grid: np.ndarray
    cell_m: float
    robots: list[dict[str, Any]]
    names: list[str]
    table: Sequence[Any]

    @property
    def n_rows(self) -> int:
        return int(self.grid.shape[0])

    @functools.cached_property
    def _ns_of(self) -> dict[str, str]:
        return {r["name"]: n for r, n in zip(self.robots, self.names)}

    def ns(self, robot: str) -> str:
        """The ROS name of robot `robot` (its plan.json name)."""
        return self._ns_of.get(robot, ros_name(robot))


def run_records(doc: dict[str, Any], wire_rows: list[dict[str, Any]] | None = None) -> list[Record]:
    """Every message of a run (plan.json document and, for closed-loop runs, its wire-log rows),
    sorted by time (stable: latched messages first at t = 0)."""
    robots = doc["robots"]
    names = [ros_name(r["name"]) for r in robots]
    if len(set(names)) != len(names):
        raise SemcovError(f"export: robot names {[r['name'] for r in robots]} collide as ROS names {names}")
    run = _Run(doc, np.asarray(doc["grid"]["classes"], dtype=np.int64), float(doc["grid"]["cell_size_m"]),
               robots, names, class_table(doc))
    from semcov.export import occupancy

    occ = occupancy.occupancy_values(doc)
    recs = _map_records(run) + _region_records(run, occ) + _robot_records(run) + _refused_records(run)
    recs += _mission_records(run, occ, wire_rows)
    order_of = {id(r): i for i, r in enumerate(recs)}
    recs.sort(key=lambda r: (r.t_ns, order_of[id(r)]))
    return recs


def _map_records(run: _Run) -> list[Record]:
    """The semantic grid, its class table, one CUBE_LIST per class and the JSON legend (latched)."""
    grid, cell_m, table = run.grid, run.cell_m, run.table
    recs = [Record("/semcov/map", "nav_msgs/msg/OccupancyGrid", 0, occupancy_grid(grid, cell_m, 0), latched=True)]
    recs.append(Record("/semcov/class_table", "vision_msgs/msg/LabelInfo", 0, {
        "header": header(0),
        "class_map": [{"class_id": c.id, "class_name": c.name} for c in table] + [{"class_id": 255, "class_name": "unknown"}],
        "threshold": 0.0,
    }, latched=True))
    cubes = []
    for c in table:
        rr, cc = np.nonzero(grid == c.id)
        if rr.size == 0:
            continue
        pts = [{"x": x, "y": y, "z": 0.0} for x, y in (cell_center(int(r), int(k), run.n_rows, cell_m) for r, k in zip(rr, cc))]
        rgba = (c.color[0] / 255.0, c.color[1] / 255.0, c.color[2] / 255.0, 1.0)
        cubes.append(marker(0, f"class/{c.name}", c.id, pose(0, 0, 0), Shape(CUBE_LIST, (cell_m, cell_m, 0.05), rgba), points=pts))
    recs.append(Record("/semcov/map_cells", "visualization_msgs/msg/MarkerArray", 0, {"markers": cubes}, latched=True))
    legend = {str(c.id): {"name": c.name, "rgb": list(c.color), "hex": "#%02x%02x%02x" % tuple(c.color)} for c in table}
    legend["255"] = {"name": "unknown", "rgb": [128, 128, 128], "hex": "#808080"}
    recs.append(Record("/semcov/semantic_legend", "std_msgs/msg/String", 0, {"data": json.dumps(
        {"topic": "/semcov/map", "encoding": "OccupancyGrid data read as uint8 is the class id; 255 (int8 -1) unknown",
         "classes": legend}, sort_keys=True)}, latched=True))
    return recs


def _region_records(run: _Run, occ: np.ndarray) -> list[Record]:
    """Per robot: its occupancy `occ[i]` (0/100/-1), its region and its coverage path (latched)."""
    assignment = np.asarray(run.doc["assignment"], dtype=np.int64)
    known = run.grid >= 0
    recs: list[Record] = []
    for i, (r, ns) in enumerate(zip(run.robots, run.names)):
        region = np.where(assignment == i, REGION_ON, np.where(known, REGION_OFF, UNKNOWN_VALUE))
        recs.append(Record(f"/semcov/{ns}/map", "nav_msgs/msg/OccupancyGrid", 0, occupancy_grid(occ[i], run.cell_m, 0), latched=True))
        recs.append(Record(f"/semcov/{ns}/region", "nav_msgs/msg/OccupancyGrid", 0, occupancy_grid(region, run.cell_m, 0), latched=True))
        recs.append(Record(f"/semcov/{ns}/coverage_path", "nav_msgs/msg/Path", 0, cells_path(r["path"], run.n_rows, run.cell_m, 0), latched=True))
    return recs


def _robot_records(run: _Run) -> list[Record]:
    """Per robot with poses: its URDF, poses and /tf on the one clock, its trajectory; then the
    static frames of every robot (map -> R/odom and the URDF's joints) on /tf_static."""
    from semcov.export import robot_model
    from semcov.export.timeline import robot_poses

    doc, n_rows, cell_m = run.doc, run.n_rows, run.cell_m
    spec_robots = {sr.get("name"): sr for sr in ((doc.get("world") or {}).get("spec") or {}).get("robots", []) if isinstance(sr, dict)}
    recs: list[Record] = []
    statics: list[dict[str, Any]] = []
    for name, tl in robot_poses(doc).items():
        ns = run.ns(name)
        info: dict[str, Any] = next((r for r in run.robots if r["name"] == name), {})
        platform = str(info.get("platform", "other"))
        urdf = robot_model.robot_urdf(ns, platform, (spec_robots.get(name) or {}).get("motion"))
        recs.append(Record(f"/semcov/{ns}/robot_description", "std_msgs/msg/String", 0, {"data": urdf}, latched=True))
        if "start" in info:
            x0, y0 = cell_center(int(info["start"][0]), int(info["start"][1]), n_rows, cell_m)
        else:  # a grounded robot plan.json's team does not list: odom where its first pose is
            x0, y0 = tl.poses[0][1][0], tl.poses[0][1][1]
        statics.append(transform(0, FRAME, f"{ns}/odom", (x0, y0, 0.0), yaw_quaternion(0.0)))
        for parent, child, rot, xyz in robot_model.static_transforms(ns, urdf, platform):
            statics.append(transform(0, parent, child, (float(xyz[0]), float(xyz[1]), float(xyz[2])), robot_model.quaternion(rot)))
        poses = []
        for t_s, (x, y, z), yaw in tl.poses:
            t_ns = to_ns(t_s)
            ps = pose_stamped(t_ns, x, y, z, yaw)
            poses.append(ps)
            recs.append(Record(f"/semcov/{ns}/pose", "geometry_msgs/msg/PoseStamped", t_ns, ps))
            recs.append(Record("/tf", "tf2_msgs/msg/TFMessage", t_ns, {"transforms": [
                transform(t_ns, f"{ns}/odom", f"{ns}/base_link", (x - x0, y - y0, z), yaw_quaternion(yaw))]}))
        if poses:
            recs.append(Record(f"/semcov/{ns}/trajectory", "nav_msgs/msg/Path", 0, {"header": header(0), "poses": poses}, latched=True))
    if statics:
        recs.append(Record("/tf_static", "tf2_msgs/msg/TFMessage", 0, {"transforms": statics}, latched=True))
    return recs


def _refused_records(run: _Run) -> list[Record]:
    """A CUBE and a TEXT_VIEW_FACING marker per cell grounding refused or left undecided (latched);
    none for a run without grounding."""
    dyn = run.doc.get("dynamics") or {}
    if "removed_cells" not in dyn:
        return []
    cell_m = run.cell_m
    reasons = dyn.get("reasons", {})
    markers = []
    order = {r["name"]: i for i, r in enumerate(run.robots)}
    for k, cell in enumerate(dyn["removed_cells"]):
        row, col = (int(v) for v in cell["cell"])
        x, y = cell_center(row, col, run.n_rows, cell_m)
        ns = run.ns(cell["robot"])
        status, reason = cell["status"], cell["reason"]
        rgba = UNDECIDED_RGBA if status == "undecided" else REFUSED_RGBA
        z = 0.1 + 0.2 * order.get(cell["robot"], 0)  # one layer per robot: several may refuse one cell
        detail = cell.get("detail") or reasons.get(reason, "")
        text = f"{cell['robot']} {status}: {reason}" + (f"\n{detail}" if detail else "")
        markers.append(marker(0, f"{ns}/{status}", 2 * k, pose(x, y, z), Shape(CUBE, (0.9 * cell_m, 0.9 * cell_m, 0.1), rgba)))
        markers.append(marker(0, f"{ns}/{status}/reason", 2 * k + 1, pose(x, y, z + 0.5),
                              Shape(TEXT_VIEW_FACING, (0.0, 0.0, 0.3 * cell_m), (1.0, 1.0, 1.0, 1.0)), text=text))
    return [Record("/semcov/refused_cells", "visualization_msgs/msg/MarkerArray", 0, {"markers": markers}, latched=True)]


def _mission_records(run: _Run, occ: np.ndarray, wire_rows: list[dict[str, Any]] | None) -> list[Record]:
    """A closed loop's server map (t = 0 and after each accepted correction that changed it, with
    its update and every robot's occupancy then) and its replans; none for a run without a mission."""
    from semcov.export import occupancy

    doc, grid, cell_m, n_rows = run.doc, run.grid, run.cell_m, run.n_rows
    mission = doc.get("mission")
    if mission is None:
        return []
    server = grid.copy()
    recs = [Record("/semcov/server/map", "nav_msgs/msg/OccupancyGrid", 0, occupancy_grid(server, cell_m, 0), latched=True)]
    if wire_rows is not None:
        ids = [c.id for c in run.table]
        changed = np.zeros(grid.shape, dtype=bool)
        for t_s, _seq, cells, cls in server_relays(wire_rows, (n_rows, int(grid.shape[1])), ids, max(ids) + 1):
            t_ns = to_ns(t_s)
            server.reshape(-1)[cells] = cls
            changed.reshape(-1)[cells] = True
            recs.append(Record("/semcov/server/map_updates", "map_msgs/msg/OccupancyGridUpdate", t_ns, grid_update(server, cells, t_ns)))
            recs.append(Record("/semcov/server/map", "nav_msgs/msg/OccupancyGrid", t_ns, occupancy_grid(server, cell_m, t_ns), latched=True))
            now = occupancy.corrected_values(doc, occ, server, changed)
            for i, ns in enumerate(run.names):
                recs.append(Record(f"/semcov/{ns}/map", "nav_msgs/msg/OccupancyGrid", t_ns, occupancy_grid(now[i], cell_m, t_ns), latched=True))
    for rp in mission.get("replan_log", []):
        t_ns = to_ns(float(rp["t_s"]))
        ns = run.ns(rp["robot"])
        recs.append(Record(f"/semcov/{ns}/replan", "nav_msgs/msg/Path", t_ns, cells_path(rp.get("route", []), n_rows, cell_m, t_ns)))
    return recs
