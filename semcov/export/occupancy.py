"""Per-robot occupancy of a run: where each robot may be, as ROS occupancy values and as Nav2 map files.

A robot's occupancy grid is what its planner let it occupy (the plan's admitted mask), in the
values of `nav_msgs/OccupancyGrid`: 0 free for that robot, 100 not admitted, -1 unknown (the
cell has no class). The admitted mask of robot i is:

  - its capability set: the known cells whose class id is in plan.json's `robots[i].capabilities`
    (`semcov.core.grid.SemanticGrid.admitted`, `semcov.core.team.admitted_masks`);
  - in a grounded run (plan.json has a `dynamics` section and the robot is `grounded`), what the
    grounding kept of that (`dynamics.feasibility.GroundingSession.admitted`): the capability
    cells 4-connected to the robot's start through capability cells, less the cells grounding
    took from it (`dynamics.removed_cells` of that robot: refused, unreachable, or undecided
    where undecided steps are excluded). Cells of the capability set that no capability path
    joins to the start are not admitted (100): the robot cannot get there.

Nav2 map files (`write_nav2`). Per robot `<R>.yaml` and `<R>.pgm` (R: the robot's ROS name,
`ros2.ros_name`), in the format `nav2_map_server` reads (`map_io.cpp`, loadMapYaml /
loadMapFromFile): a binary greyscale PGM (P5, maxval 255) whose FIRST row is the map's TOP
(north, highest y) row, pixel x = column; a YAML with `image` (the PGM's file name, relative to
the YAML), `mode: trinary`, `resolution` (metres per pixel = `cell_size_m`), `origin` [x, y, yaw]
of the lower-left corner of the lower-left pixel in frame `map` ([0, 0, 0]: the grid's south-west
corner), `negate: 0`, `occupied_thresh`, `free_thresh`. Pixel values: 254 free, 0 not admitted,
205 unknown (the values map_saver writes). map_server reads a pixel p as occ = 1 - p / 255 (negate
0) and gives 100 where occ > occupied_thresh, 0 where occ < free_thresh, -1 otherwise, so the
thresholds are chosen with margin on both sides of every written value: 254 -> occ 0.0039 <
free_thresh 0.1 (free); 205 -> occ 0.196 in [0.1, 0.65] (unknown); 0 -> occ 1.0 > 0.65 (occupied).
(map_saver's own default free_thresh, 0.25, would read its 205 back as free.)
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semcov.core.errors import SemcovError

FREE, NOT_ADMITTED, UNKNOWN = 0, 100, -1
PGM_FREE, PGM_OCCUPIED, PGM_UNKNOWN = 254, 0, 205
OCCUPIED_THRESH, FREE_THRESH = 0.65, 0.1


def _grid(doc: dict[str, Any]) -> np.ndarray:
    """plan.json's class grid (R, C) int64, -1 unknown; SemcovError when it is not a 2-D grid."""
    grid = np.asarray(doc["grid"]["classes"])
    if grid.ndim != 2 or grid.size == 0 or not np.issubdtype(grid.dtype, np.integer):
        raise SemcovError("export: plan.json grid.classes must be a non-empty list of rows of integer class ids")
    return grid.astype(np.int64)


def _connected(mask: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """(R, C) bool: cells of `mask` 4-connected to `start` through `mask` cells (the start counts
    as in the mask, as the robot stands there)."""
    from semcov.core.gridsearch import bfs_distance

    ok = mask.copy()
    ok[start] = True
    return bfs_distance(ok, int(start[0]), int(start[1])) >= 0


def admitted_masks(doc: dict[str, Any]) -> np.ndarray:
    """(N, R, C) bool: per robot of plan.json (in its order), the cells the plan admits it to (see
    the module docstring: capability set, less what grounding took in a grounded run)."""
    grid = _grid(doc)
    n_rows, n_cols = grid.shape
    dyn = doc.get("dynamics") or {}
    grounded = {rd.get("name"): bool(rd.get("grounded", True)) for rd in dyn.get("robots", [])}
    removed: dict[str, list[tuple[int, int]]] = {}
    for k, cell in enumerate(dyn.get("removed_cells", [])):
        try:
            r, c = (int(v) for v in cell["cell"])
        except (KeyError, TypeError, ValueError):
            raise SemcovError(f"export: plan.json dynamics.removed_cells[{k}].cell must be [row, col]") from None
        if not (0 <= r < n_rows and 0 <= c < n_cols):
            raise SemcovError(f"export: plan.json dynamics.removed_cells[{k}].cell {[r, c]} lies outside the {n_rows} x {n_cols} grid")
        removed.setdefault(str(cell.get("robot")), []).append((r, c))
    out = np.zeros((len(doc["robots"]), n_rows, n_cols), dtype=bool)
    for i, robot in enumerate(doc["robots"]):
        caps = robot.get("capabilities")
        if not isinstance(caps, list) or not all(isinstance(v, int) for v in caps):
            raise SemcovError(f"export: plan.json robots[{i}].capabilities must be a list of class ids")
        mask = np.isin(grid, caps) & (grid >= 0)
        name = robot["name"]
        if dyn and grounded.get(name, False):
            start = tuple(int(v) for v in robot["start"])
            mask = mask & _connected(mask, start)  # type: ignore[arg-type]
            for r, c in removed.get(name, []):
                mask[r, c] = False
        out[i] = mask
    return out


def occupancy_values(doc: dict[str, Any]) -> np.ndarray:
    """(N, R, C) int8 per robot, semcov row order (row 0 north): 0 admitted, 100 known and not
    admitted, -1 unknown."""
    grid = _grid(doc)
    masks = admitted_masks(doc)
    return np.where(masks, FREE, np.where(grid >= 0, NOT_ADMITTED, UNKNOWN)).astype(np.int8)


def corrected_values(doc: dict[str, Any], planned: np.ndarray, classes: np.ndarray, changed: np.ndarray) -> np.ndarray:
    """(N, R, C) occupancy values after the closed loop corrected the map: `planned` (from
    `occupancy_values`) on cells the corrections never touched; on the `changed` cells (R, C)
    bool, the capability set on their class now in `classes` (R, C): 0 where it admits the robot,
    100 known and not admitted, -1 unknown. Grounding verdicts of a corrected cell are not in
    plan.json (the mission judges replanned routes, not cells), so class admission decides there."""
    out = planned.copy()
    classes = np.asarray(classes, dtype=np.int64)
    for i, robot in enumerate(doc["robots"]):
        admitted = np.isin(classes, robot["capabilities"]) & (classes >= 0)
        now = np.where(admitted, FREE, np.where(classes >= 0, NOT_ADMITTED, UNKNOWN))
        out[i][changed] = now[changed]
    return out


def pgm_bytes(values: np.ndarray) -> bytes:
    """A binary PGM (P5, maxval 255) of one robot's occupancy values (R, C), semcov row order:
    the first PGM row is semcov row 0 (north, the map's top), as map_server expects."""
    pixels = np.full(values.shape, PGM_UNKNOWN, dtype=np.uint8)
    pixels[values == FREE] = PGM_FREE
    pixels[values == NOT_ADMITTED] = PGM_OCCUPIED
    n_rows, n_cols = values.shape
    return f"P5\n{n_cols} {n_rows}\n255\n".encode("ascii") + pixels.tobytes()


def nav2_yaml(image: str, cell_m: float) -> str:
    """The map_server YAML of a PGM named `image` (same folder) with `cell_m`-metre pixels whose
    lower-left corner is the map origin."""
    return (f"image: {image}\nmode: trinary\nresolution: {float(cell_m)!r}\norigin: [0.0, 0.0, 0.0]\n"
            f"negate: 0\noccupied_thresh: {OCCUPIED_THRESH}\nfree_thresh: {FREE_THRESH}\n")


@dataclass(frozen=True)
class OccupancyCounts:
    """Cells of one robot's occupancy grid: free for it (0), known but not admitted (100), unknown (-1)."""

    free: int
    not_admitted: int
    unknown: int


def write_nav2(run_dir: Path, out_dir: Path | None = None) -> tuple[Path, dict[str, OccupancyCounts]]:
    """Write `<R>.yaml` + `<R>.pgm` per robot of the run in `run_dir` into `out_dir` (default
    RUN_DIR/nav2); returns (folder, per ROS name the count of free, not admitted and unknown
    cells). All files are written beside their targets first and renamed into place only when
    every one was written (nothing half-written on error)."""
    from semcov.export.runfiles import load_run, ros_name

    run_dir = Path(run_dir)
    doc, _ = load_run(run_dir)
    out_dir = Path(out_dir) if out_dir is not None else run_dir / "nav2"
    names = [ros_name(r["name"]) for r in doc["robots"]]
    if len(set(names)) != len(names):
        raise SemcovError(f"export: robot names {[r['name'] for r in doc['robots']]} collide as ROS names {names}")
    cell_m = float(doc["grid"]["cell_size_m"])
    if not np.isfinite(cell_m) or cell_m <= 0:
        raise SemcovError(f"export: plan.json grid.cell_size_m must be a positive number of metres, got {cell_m!r}")
    values = occupancy_values(doc)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise SemcovError(f"export: cannot create {out_dir} ({e.strerror})") from None
    staged: list[tuple[Path, Path]] = []
    summary: dict[str, OccupancyCounts] = {}
    try:
        for name, v in zip(names, values):
            for target, data in ((out_dir / f"{name}.pgm", pgm_bytes(v)), (out_dir / f"{name}.yaml", nav2_yaml(f"{name}.pgm", cell_m).encode())):
                fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", dir=out_dir)
                with os.fdopen(fd, "wb") as f:
                    f.write(data)
                staged.append((Path(tmp_name), target))
            summary[name] = OccupancyCounts(int((v == FREE).sum()), int((v == NOT_ADMITTED).sum()), int((v == UNKNOWN).sum()))
    except OSError as e:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise SemcovError(f"export: cannot write into {out_dir} ({e.strerror})") from None
    for tmp, target in staged:
        os.replace(tmp, target)
    return out_dir, summary
