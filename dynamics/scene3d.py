"""3D world geometry from a semantic grid: seeded height fields, a trimesh surface, GLB export.

Frames: x east, y north, z up, metres, origin at the grid's bottom-left corner (as
`SemanticGrid.cell_center_m`). A height field of spacing `res` holds n = cell_size / res samples per
cell edge; sample (i, j) (row i from the top, as the grid) has its centre at
x = (j + 0.5) res, y = (H - i - 0.5) res.

Four fields are built:
  base     ground elevation without obstacles (from `geometry.elevation_m`, else 0): slopes;
  ground   the surface a legged robot meets: base plus debris, rubble, buildings, vehicles, tree
           trunks and boxes standing on the ground (overhangs are left out), water and pools sunk
           by their depth;
  overhead the lowest underside of anything hanging above the ground (tree canopies, boxes with
           `bottom_m` > 0), +inf where nothing does: what a ground robot's trunk must pass under;
  top      the highest surface anything occupies (canopies and overhangs included): what a UAV
           must clear.
The world's boxes are also kept as exact primitives (`Scene3D.boxes`), with the ground their raster
leaves out (`class_ground`), so that the quadruped's footprint checks can redraw them at any
spacing. Unknown cells (-1) are flat ground: no robot is ever admitted to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from semcov.config.motion import GeometrySpec, HeightDist
from semcov.core.errors import SemcovError
from semcov.core.frames import centre_m
from semcov.core.grid import SemanticGrid
from semcov.core.taxonomy import DEFAULT_CLASSES, Taxonomy

# glTF is y-up: the root node of scene.glb rotates frame map (z up) by -90 degrees about x
MAP_TO_GLTF = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
GLTF_ROOT_NODE = "semcov_map_z_up"

# what each default class name is made of
_KIND = {
    "water": "water",
    "pool": "water",
    "building_no_damage": "building_no_damage",
    "building_medium_damage": "building_medium_damage",
    "building_major_damage": "building_major_damage",
    "building_total_destruction": "building_total_destruction",
    "vehicle": "vehicle",
    "blocked_road": "debris",
    "tree": "tree",
    "clear_road": "flat",
}


@dataclass(frozen=True)
class Scene3D:
    """Height fields of a world (see the module docstring for frames and meaning).

    Attributes:
        base, ground, top: (H, W) float32 heights in metres.
        labels: (H, W) int16 class id of the cell each sample lies in (-1 unknown).
        res_m: sample spacing in metres.
        per_cell: samples per cell edge (cell_size_m = per_cell * res_m).
        seed: the seed the random geometry was drawn with.
        overhead: (H, W) float32 world height (m) of the lowest hanging underside, +inf where none.
        boxes: the world's boxes, each (x0, x1, y0, y1, bottom, top): world metres, bottom and top
            above the base ground.
        class_ground, class_overhead: (H, W) float32 ground and overhead without the boxes (the
            class geometry alone).
    """

    base: np.ndarray
    ground: np.ndarray
    top: np.ndarray
    labels: np.ndarray
    res_m: float
    per_cell: int
    seed: int
    overhead: np.ndarray | None = None
    boxes: tuple = ()
    class_ground: np.ndarray | None = None
    class_overhead: np.ndarray | None = None

    @property
    def cell_size_m(self) -> float:
        """Cell edge in metres."""
        return self.per_cell * self.res_m

    @property
    def grid_shape(self) -> tuple[int, int]:
        """(rows, cols) of the semantic grid."""
        return self.ground.shape[0] // self.per_cell, self.ground.shape[1] // self.per_cell

    def sample_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) x and y (metres) of every sample centre."""
        h, w = self.ground.shape
        x, y = centre_m(np.arange(h), np.arange(w), h, self.res_m)
        return np.meshgrid(x, y)

    def cell_window(self, r: int, c: int, pad: int = 0) -> tuple[slice, slice]:
        """Sample slices of cell (r, c) grown by `pad` samples (clipped to the field)."""
        n = self.per_cell
        h, w = self.ground.shape
        return (slice(max(r * n - pad, 0), min((r + 1) * n + pad, h)), slice(max(c * n - pad, 0), min((c + 1) * n + pad, w)))

    def to_mesh(self, field: str = "top", stride: int = 1, taxonomy: Taxonomy | None = None):
        """A trimesh.Trimesh surface over the chosen field ('top', 'ground' or 'base'), one vertex
        per `stride` samples, coloured by class."""
        import trimesh

        z = {"top": self.top, "ground": self.ground, "base": self.base}[field][::stride, ::stride]
        lab = self.labels[::stride, ::stride]
        x, y = self.sample_xy()
        x, y = x[::stride, ::stride], y[::stride, ::stride]
        h, w = z.shape
        verts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
        idx = np.arange(h * w).reshape(h, w)
        a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
        # rows run south as i grows, so (a, c, b) is counter-clockwise seen from above
        faces = np.concatenate([np.column_stack([a, c, b]), np.column_stack([b, c, d])])
        colors = (taxonomy or Taxonomy()).colors()
        lut = np.full((max(colors) + 2, 4), 128, dtype=np.uint8)
        for cid, rgb in colors.items():
            lut[cid + 1, :3] = rgb
        lut[:, 3] = 255
        return trimesh.Trimesh(vertices=verts, faces=faces, vertex_colors=lut[lab.ravel() + 1], process=False)

    def export_glb(self, path: str | Path, field: str = "top", stride: int | None = None, taxonomy: Taxonomy | None = None) -> Path:
        """Write the surface mesh as binary glTF (GLB) for viewing; returns the path. `stride`
        None keeps at most ~300 vertices along the longer side.

        glTF is y-up (+y up, metres, right-handed): the mesh keeps its vertices in frame `map`
        (z up) and hangs under one root node, `GLTF_ROOT_NODE`, whose matrix `MAP_TO_GLTF` (a
        -90 degree rotation about x: map (x, y, z) -> glTF (x, z, -y)) turns it upright, so any
        glTF viewer shows the ground level with east along +x and north along -z. A reader that
        wants map coordinates takes the mesh's own vertices and leaves the root node's matrix
        out (`semcov.export.replay` does)."""
        import trimesh

        path = Path(path)
        if stride is None:
            stride = max(1, -(-max(self.ground.shape) // 300))
        scene = trimesh.Scene()
        scene.add_geometry(self.to_mesh(field, stride, taxonomy), geom_name="surface", node_name=GLTF_ROOT_NODE, transform=MAP_TO_GLTF)
        scene.export(path, file_type="glb")
        return path


def _draw(rng: np.random.Generator, dist: HeightDist, size=None) -> np.ndarray:
    """Heights from a normal(mean, std) clipped to [min, max]."""
    return np.clip(rng.normal(dist.mean, dist.std, size), dist.min, dist.max)


def build_scene(
    grid: SemanticGrid, geometry: GeometrySpec | None = None, seed: int = 0, taxonomy: Taxonomy | None = None
) -> Scene3D:
    """Turn a semantic grid into height fields (metres), reproducibly for a given seed.

    Args:
        grid: the semantic map; its cell_size_m sets the metric scale.
        geometry: per-class geometry parameters (defaults when None).
        seed: seed of the random heights and debris (geometry.seed overrides it).
        taxonomy: class table whose names select the geometry of each class id (default table
            when None); classes with other names are flat ground.
    """
    geo = geometry or GeometrySpec()
    seed = geo.seed if geo.seed is not None else seed
    rng = np.random.default_rng(seed)
    if geo.resolution_m is None:  # the spacing nearest 0.1 m that divides the cell
        n = max(2, int(round(grid.cell_size_m / 0.1)))
    else:
        n = int(round(grid.cell_size_m / geo.resolution_m))
    if n < 2 or (geo.resolution_m is not None and abs(n * geo.resolution_m - grid.cell_size_m) > 1e-6 * grid.cell_size_m):
        raise SemcovError(
            f"geometry.resolution_m: cell_size_m {grid.cell_size_m} must be a whole multiple (>= 2) of the "
            f"height-field spacing, got {geo.resolution_m}"
        )
    res = grid.cell_size_m / n
    rows, cols = grid.shape
    h, w = rows * n, cols * n
    classes = grid.classes
    labels = np.repeat(np.repeat(classes, n, axis=0), n, axis=1)
    base = _elevation(geo, rows, cols, n)
    ground = base.copy()
    top = base.copy()
    overhead = np.full_like(base, np.inf)
    names = {c.id: c.name for c in (taxonomy.classes if taxonomy else DEFAULT_CLASSES)}
    kind_of = {cid: _KIND.get(name, "flat") for cid, name in names.items()}

    for cid in sorted(kind_of):
        kind = kind_of[cid]
        cells = classes == cid
        if not cells.any() or kind == "flat":
            continue
        if kind == "water":
            m = labels == cid
            ground[m] = base[m] - geo.water_depth_m
        elif kind.startswith("building") or kind == "vehicle":
            comp, count = ndimage.label(cells)
            heights = _draw(rng, getattr(geo, kind), count + 1)
            hmap: np.ndarray = np.repeat(np.repeat(heights[comp], n, axis=0), n, axis=1).astype(np.float32)
            m = labels == cid
            if kind in ("building_major_damage", "building_total_destruction"):
                # irregular collapse: 0.5 m blocks keep 40-100 % of the structure's height
                blk = max(1, int(round(0.5 / res)))
                f = rng.uniform(0.4, 1.0, (h // blk + 1, w // blk + 1))
                hmap = hmap * np.repeat(np.repeat(f, blk, axis=0), blk, axis=1)[:h, :w]
            if kind == "vehicle":
                # a vehicle leaves a 0.2 m margin to the edge of its cells
                m = m & ndimage.binary_erosion(m, iterations=max(1, int(round(0.2 / res))), border_value=0)
            ground[m] = base[m] + hmap[m]
        elif kind == "debris":
            d = geo.debris
            for r, c in np.argwhere(cells):
                k = rng.poisson(d.pieces_per_cell)
                sizes = rng.uniform(d.size_m[0], d.size_m[1], (k, 2))
                centres = rng.uniform(0, grid.cell_size_m, (k, 2))
                heights = _draw(rng, d.height_m, k)
                for (sx, sy), (cx, cy), hh in zip(sizes, centres, heights):
                    j0, j1 = int((cx - sx / 2) / res), int(np.ceil((cx + sx / 2) / res))
                    i0, i1 = int((cy - sy / 2) / res), int(np.ceil((cy + sy / 2) / res))
                    i0, i1, j0, j1 = max(i0, 0), min(i1, n), max(j0, 0), min(j1, n)
                    win = (slice(r * n + i0, r * n + i1), slice(c * n + j0, c * n + j1))
                    ground[win] = np.maximum(ground[win], base[win] + hh)
        elif kind == "tree":
            t = geo.tree
            rad = t.trunk_radius_m / res
            ii, jj = np.mgrid[0:n, 0:n] + 0.5
            for r, c in np.argwhere(cells):
                canopy = float(_draw(rng, t.canopy_height_m))
                ci, cj = rng.uniform(0.25 * n, 0.75 * n, 2)
                trunk = (ii - ci) ** 2 + (jj - cj) ** 2 <= rad**2
                win = (slice(r * n, (r + 1) * n), slice(c * n, (c + 1) * n))
                g = ground[win]
                bottom = min(t.canopy_base_m, canopy)
                g[trunk] = base[win][trunk] + bottom
                top[win] = base[win] + canopy
                overhead[win] = np.where(trunk, np.inf, base[win] + bottom)

    class_ground, class_overhead = ground.copy(), overhead.copy()
    boxes = []
    xs, ys = centre_m(np.arange(h), np.arange(w), h, res)
    for k, box in enumerate(geo.boxes):
        jm, im = _overlaps(xs, res, box.center_m[0], box.size_m[0]), _overlaps(ys, res, box.center_m[1], box.size_m[1])
        if not jm.any() or not im.any():
            raise SemcovError(f"geometry.boxes[{k}]: box at {list(box.center_m)} m lies outside the {w * res} x {h * res} m map")
        box_win = np.ix_(im, jm)
        if box.bottom_m > 0:  # an overhang: something to pass under, and to fly over
            overhead[box_win] = np.minimum(overhead[box_win], base[box_win] + box.bottom_m)
            top[box_win] = np.maximum(top[box_win], base[box_win] + box.height_m)
        else:
            ground[box_win] = np.maximum(ground[box_win], base[box_win] + box.height_m)
        (cx, cy), (sx, sy) = box.center_m, box.size_m
        boxes.append((cx - sx / 2, cx + sx / 2, cy - sy / 2, cy + sy / 2, float(box.bottom_m), float(box.height_m)))
    top = np.maximum(top, ground)
    top = np.maximum(top, base)  # water surfaces
    f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
    return Scene3D(f32(base), f32(ground), f32(top), labels.astype(np.int16), res, n, int(seed), f32(overhead), tuple(boxes),
                   f32(class_ground), f32(class_overhead))


def _overlaps(centres: np.ndarray, res: float, centre: float, size: float) -> np.ndarray:
    """Samples (centres, spacing `res`, metres) whose extent overlaps the open interval
    (centre - size/2, centre + size/2) by more than a micrometre: a box thinner than a sample
    still claims the sample it lies in, and boxes that share an edge never both claim the
    samples beside it."""
    lo, hi = centre - size / 2, centre + size / 2
    return (centres + res / 2 > lo + 1e-6) & (centres - res / 2 < hi - 1e-6)


def _elevation(geo: GeometrySpec, rows: int, cols: int, n: int) -> np.ndarray:
    """(rows n, cols n) base elevation: bilinear between cell centres, constant beyond the edge."""
    if geo.elevation_m is None:
        return np.zeros((rows * n, cols * n), dtype=np.float64)
    e = np.asarray(geo.elevation_m, dtype=np.float64)
    if e.ndim != 2 or e.shape != (rows, cols):
        shape = e.shape if e.ndim == 2 else "ragged"
        raise SemcovError(f"geometry.elevation_m: expected {rows} rows of {cols} heights (the grid's shape), got {shape}")
    if not np.isfinite(e).all():
        raise SemcovError("geometry.elevation_m: heights must be finite numbers")
    u = np.clip((np.arange(rows * n) + 0.5) / n - 0.5, 0, rows - 1)
    v = np.clip((np.arange(cols * n) + 0.5) / n - 0.5, 0, cols - 1)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    return ndimage.map_coordinates(e, [uu, vv], order=1, mode="nearest")


def changed_cells(before: Scene3D, after: Scene3D) -> np.ndarray | None:
    """(R, C) bool: the cells any of whose samples differ between the two scenes in any height
    field or label; None when they differ in more than per-cell samples (grid shape, sample
    spacing or boxes), so that no cell can be called unchanged."""
    if (before.grid_shape, before.per_cell, before.res_m, before.boxes) != (after.grid_shape, after.per_cell, after.res_m, after.boxes):
        return None
    diff = np.zeros(before.ground.shape, dtype=bool)
    for get in (lambda s: s.base, lambda s: s.ground, lambda s: s.top, lambda s: s.labels, _overhead, _class_ground, _class_overhead):
        diff |= get(before) != get(after)
    rows, cols = before.grid_shape
    n = before.per_cell
    return np.asarray(diff.reshape(rows, n, cols, n).any(axis=(1, 3)))


def patch_scene(
    scene: Scene3D,
    classes: np.ndarray,
    cells,
    geometry: GeometrySpec | None = None,
    seed: int = 0,
    taxonomy: Taxonomy | None = None,
) -> Scene3D:
    """A copy of `scene` whose height fields in `cells` are redrawn for their class in `classes`.

    Each listed cell (r, c) gets the geometry `build_scene` gives its class, drawn from an RNG
    seeded by (seed, r, c) (geometry.seed overrides `seed`, as in `build_scene`): the cell is built
    in a 3 x 3 window whose other cells keep their class only where it equals the cell's (so
    buildings and vehicles join their neighbours of the same class; everything else is flat), and
    its fields, relative to the base elevation, are laid onto `scene`'s base. Boxes of `geometry`
    over the cell are kept. Samples outside the listed cells are unchanged. Same inputs, same scene.

    Args:
        scene: the scene to patch (from `build_scene` with the same geometry and cell size).
        classes: (R, C) class ids of the map the cells now hold (-1 unknown: flat ground).
        cells: iterable of (row, col) cells to regenerate.
        geometry, seed, taxonomy: as given to `build_scene`.
    """
    geo = geometry or GeometrySpec()
    base_seed = geo.seed if geo.seed is not None else seed
    classes = np.asarray(classes)
    rows, cols = scene.grid_shape
    if classes.shape != (rows, cols):
        raise SemcovError(f"patch_scene: classes are {classes.shape} cells, the scene {(rows, cols)}")
    n, res, size = scene.per_cell, scene.res_m, scene.cell_size_m
    fields = {"base": scene.base.copy(), "ground": scene.ground.copy(), "top": scene.top.copy(), "labels": scene.labels.copy(),
              "overhead": _overhead(scene).copy(), "class_ground": _class_ground(scene).copy(),
              "class_overhead": _class_overhead(scene).copy()}
    for r, c in (tuple(map(int, rc)) for rc in cells):
        if not (0 <= r < rows and 0 <= c < cols):
            raise SemcovError(f"patch_scene: cell {[r, c]} lies outside the {rows} x {cols} grid")
        cid = int(classes[r, c])
        r0, r1, c0, c1 = max(r - 1, 0), min(r + 2, rows), max(c - 1, 0), min(c + 2, cols)
        window = np.where(classes[r0:r1, c0:c1] == cid, cid, -1).astype(np.int16)
        x0, y0 = c0 * size, (rows - r1) * size  # the window's bottom-left corner on the map
        xs = x0 + (np.arange((c1 - c0) * n) + 0.5) * res
        ys = y0 + ((r1 - r0) * n - np.arange((r1 - r0) * n) - 0.5) * res
        boxes = [
            box.model_copy(update={"center_m": (box.center_m[0] - x0, box.center_m[1] - y0)})
            for box in geo.boxes
            if _overlaps(xs, res, box.center_m[0], box.size_m[0]).any() and _overlaps(ys, res, box.center_m[1], box.size_m[1]).any()
        ]
        cell_seed = int(np.random.SeedSequence([base_seed % 2**63, r, c]).generate_state(1)[0])
        local_geo = geo.model_copy(update={"seed": cell_seed, "elevation_m": None, "boxes": boxes})
        local = build_scene(SemanticGrid(window, size), local_geo, seed=cell_seed, taxonomy=taxonomy)
        if local.per_cell != n:
            raise SemcovError(f"patch_scene: geometry gives {local.per_cell} samples per cell, the scene has {n}")
        src = (slice((r - r0) * n, (r - r0 + 1) * n), slice((c - c0) * n, (c - c0 + 1) * n))
        dst = scene.cell_window(r, c)
        fields["ground"][dst] = fields["base"][dst] + (local.ground[src] - local.base[src])
        fields["top"][dst] = fields["base"][dst] + (local.top[src] - local.base[src])
        fields["overhead"][dst] = fields["base"][dst] + (_overhead(local)[src] - local.base[src])
        fields["class_ground"][dst] = fields["base"][dst] + (_class_ground(local)[src] - local.base[src])
        fields["class_overhead"][dst] = fields["base"][dst] + (_class_overhead(local)[src] - local.base[src])
        fields["labels"][dst] = cid
    return Scene3D(fields["base"], fields["ground"], fields["top"], fields["labels"], res, n, scene.seed,
                   fields["overhead"], scene.boxes, fields["class_ground"], fields["class_overhead"])


def _overhead(scene: Scene3D) -> np.ndarray:
    """The scene's overhead field (+inf everywhere for a scene built without one)."""
    return scene.overhead if scene.overhead is not None else np.full_like(scene.ground, np.inf)


def _class_ground(scene: Scene3D) -> np.ndarray:
    """The scene's ground without boxes (its ground when it has no boxes)."""
    return scene.class_ground if scene.class_ground is not None else scene.ground


def _class_overhead(scene: Scene3D) -> np.ndarray:
    """The scene's overhead without boxes (its overhead when it has no boxes)."""
    return scene.class_overhead if scene.class_overhead is not None else _overhead(scene)
