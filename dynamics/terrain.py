"""Local terrain patches around one grid transition, and the quadruped's configuration space on them.

A patch is a world-aligned window of the scene's height fields around two 4-adjacent cells A -> B,
re-indexed x-major (`ground[ix, iy]`, x east, y north) in a local frame whose origin is the
south-west corner of the A u B box; the window is padded so that a footprint whose centre stays
inside A u B sees the real geometry around it. Heights are relative to the base elevation at A's
centre, so equal local geometry anywhere on the map gives an equal `key`.

Where the world's boxes reach into the window, the patch is redrawn at a finer spacing (at most
`FINE_RES_M`) from the exact box primitives, so that widths and clearances do not depend on the
height-field spacing the world chose.

The quadruped's footprint C-space (`quadruped_cspace`) holds, per heading bin and centre sample,
whether a `length x width` rectangle there touches no hazard sample (`SupportMaps`):
  step      a vertical face of the support surface higher than the step limit (its upper sample),
            wherever the surfaces are: risers each within the limit are climbable at any height;
  slope     a sample where the base ground is steeper than the slope limit (the steepest local
            gradient, not a mean over the footprint);
  overhead  a sample where anything hangs lower above the ground than the trunk's top;
  wall top  a sample higher than the wall height above the base ground that no chain of faces
            within the step limit joins, inside the patch, to ground below the wall height (the
            top of a wall or a building: a pose there is not a place the robot can stand).
"Touches" is exact for the samples' squares (a separating-axis test of the rotated rectangle
against each square), so a 0.30 m body passes a 0.30 m opening whatever the spacing.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from dynamics.scene3d import Scene3D, _class_ground, _class_overhead, _overhead
from semcov.core.frames import centre_m

YAW_BINS = 8
"""Heading bins of the quadruped C-space over [0, pi) (the footprint is symmetric under a half turn)."""

FINE_RES_M = 0.02
"""Largest sample spacing of a patch that exact boxes reach into (metres)."""

DIRECTIONS = {(0, 1): "east", (0, -1): "west", (-1, 0): "north", (1, 0): "south", (0, 0): "here"}
HEADING = {"east": 0.0, "west": math.pi, "north": math.pi / 2, "south": -math.pi / 2, "here": 0.0}


@dataclass(frozen=True)
class LocalPatch:
    """Height fields around a transition (see module docstring).

    Attributes:
        ground, base, top: (nx, ny) float32 heights in metres, relative to `z0`.
        overhead: (nx, ny) float32 height of the lowest hanging underside, relative to `z0`
            (+inf where nothing hangs).
        res: sample spacing (m).
        pad: padding samples on every side of the A u B box.
        a_xy, b_xy: local (x, y) of the centres of A and B, metres.
        box: (nx_in, ny_in) samples of the A u B box itself.
        origin_m: world (x, y) of the local origin; z0: world height subtracted from the fields.
        direction: "east", "west", "north" or "south" (A -> B).
        grounded: (nx, ny) bool, or None: samples above the wall height that a chain of climbable
            faces joins, over the whole terrain (`RouteMap`), to ground below it; they seed the
            patch's wall-top search (`support_maps`), so a flight rising out of the patch's sight
            is no wall. None: no such sample.
    """

    ground: np.ndarray
    base: np.ndarray
    top: np.ndarray
    res: float
    pad: int
    a_xy: tuple[float, float]
    b_xy: tuple[float, float]
    box: tuple[int, int]
    origin_m: tuple[float, float]
    z0: float
    direction: str
    overhead: np.ndarray | None = None
    grounded: np.ndarray | None = None

    def key(self, quantum_m: float = 0.01, fields: tuple[str, ...] = ("ground", "base")) -> str:
        """Hash of the patch geometry quantised to `quantum_m` (plus direction and shape)."""
        h = hashlib.sha1(f"{self.direction}|{self.res}|{self.pad}|{self.box}".encode())
        for name in fields:
            arr = getattr(self, name)
            if arr is None:
                continue
            q = np.round(np.minimum(arr, 1e4) / quantum_m).astype(np.int32)
            h.update(name.encode())
            h.update(q.tobytes())
        return h.hexdigest()

    def to_world(self, xy: np.ndarray) -> np.ndarray:
        """Local (..., 2) metres -> world (x east, y north) metres."""
        return np.asarray(xy, dtype=float) + np.asarray(self.origin_m)

    def height_at(self, field: str, x: npt.ArrayLike, y: npt.ArrayLike) -> np.ndarray:
        """Nearest-sample heights of `field` at local (x, y), metres (edges are extended)."""
        arr = getattr(self, field)
        ix = np.floor(np.asarray(x) / self.res).astype(np.int64) + self.pad
        iy = np.floor(np.asarray(y) / self.res).astype(np.int64) + self.pad
        ix = np.minimum(np.maximum(ix, 0), arr.shape[0] - 1)
        iy = np.minimum(np.maximum(iy, 0), arr.shape[1] - 1)
        return arr[ix, iy]


def extract_patch(scene: Scene3D, a: tuple[int, int], b: tuple[int, int], pad_m: float,
                  fine_res_m: float | None = None) -> LocalPatch:
    """The padded patch around 4-adjacent cells a -> b (row, col), or around one cell when a == b;
    outside the map the edge samples are replicated. With `fine_res_m`, a window that one of the
    scene's boxes reaches into is resampled to the largest spacing res / k <= fine_res_m (base
    bilinear, class geometry by nearest sample) and the boxes are drawn there exactly (samples
    whose centre lies inside a box; a box thinner than a sample takes the sample at its centre)."""
    dr, dc = b[0] - a[0], b[1] - a[1]
    if (dr, dc) not in DIRECTIONS:
        raise ValueError(f"cells {a} and {b} are not 4-adjacent")
    n, res = scene.per_cell, scene.res_m
    pad = int(math.ceil(pad_m / res))
    r0, c0 = min(a[0], b[0]), min(a[1], b[1])
    r1, c1 = max(a[0], b[0]) + 1, max(a[1], b[1]) + 1
    h, w = scene.ground.shape
    row_lo, row_hi, col_lo, col_hi = r0 * n - pad, r1 * n + pad, c0 * n - pad, c1 * n + pad
    # base elevation at A's centre sample
    ar, ac = a[0] * n + n // 2, a[1] * n + n // 2
    z0 = float(scene.base[ar, ac])
    origin = ((c0 * n) * res, (h - r1 * n) * res)
    nx_in, ny_in = (c1 - c0) * n, (r1 - r0) * n

    def take(f: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(window_of(f, (row_lo, row_hi, col_lo, col_hi)) - np.float32(z0), dtype=np.float32)

    def centre(cell: tuple[int, int]) -> tuple[float, float]:
        return centre_m(cell[0] - r0, cell[1] - c0, r1 - r0, n * res)  # in the window, origin at its corner

    a_xy, b_xy = centre(a), centre(b)
    lo = (origin[0] - pad * res, origin[1] - pad * res)
    hi = (origin[0] + (nx_in + pad) * res, origin[1] + (ny_in + pad) * res)
    boxes = [bx for bx in scene.boxes if bx[0] < hi[0] and bx[1] > lo[0] and bx[2] < hi[1] and bx[3] > lo[1]]
    k = 1 if fine_res_m is None or not boxes else max(1, int(math.ceil(res / fine_res_m - 1e-9)))
    if k == 1:
        fields = [take(scene.ground), take(scene.base), take(scene.top), take(_overhead(scene))]
    else:
        base = take(scene.base)
        u = (np.arange(base.shape[0] * k) + 0.5) / k - 0.5
        v = (np.arange(base.shape[1] * k) + 0.5) / k - 0.5
        uu, vv = np.meshgrid(u, v, indexing="ij")
        base_f = ndimage.map_coordinates(base.astype(np.float64), [uu, vv], order=1, mode="nearest")
        up = lambda f: np.repeat(np.repeat(f, k, axis=0), k, axis=1).astype(np.float64)  # noqa: E731
        ground = base_f + up(take(_class_ground(scene)) - base)
        overhead = base_f + up(take(_class_overhead(scene)) - base)
        top = base_f + up(take(scene.top) - base)
        r = res / k
        # sample centres, held inside the map as the coarse window replicates its edge samples
        xs = np.clip(lo[0] + (np.arange(ground.shape[0]) + 0.5) * r, r / 2, w * res - r / 2)
        ys = np.clip(lo[1] + (np.arange(ground.shape[1]) + 0.5) * r, r / 2, h * res - r / 2)
        for x0, x1, y0, y1, bottom, height in boxes:
            win = np.ix_(_centres_in(xs, x0, x1, r), _centres_in(ys, y0, y1, r))
            if bottom > 0:
                overhead[win] = np.minimum(overhead[win], base_f[win] + bottom)
            else:
                ground[win] = np.maximum(ground[win], base_f[win] + height)
            top[win] = np.maximum(top[win], base_f[win] + height)
        fields = [np.ascontiguousarray(f, dtype=np.float32) for f in (ground, base_f, top, overhead)]
        res, pad, nx_in, ny_in = r, pad * k, nx_in * k, ny_in * k
    ground, base, top, overhead = fields
    return LocalPatch(ground, base, top, res, pad, a_xy, b_xy, (nx_in, ny_in), origin, z0, DIRECTIONS[(dr, dc)], overhead)


def patch_window(scene: Scene3D, a: tuple[int, int], b: tuple[int, int], pad_m: float) -> tuple[int, int, int, int]:
    """(row_lo, row_hi, col_lo, col_hi): the scene samples (rows down, columns east; may reach
    beyond the map) of `extract_patch`'s window around cells a, b padded by `pad_m` metres."""
    n, res = scene.per_cell, scene.res_m
    pad = int(math.ceil(pad_m / res))
    r0, c0 = min(a[0], b[0]), min(a[1], b[1])
    r1, c1 = max(a[0], b[0]) + 1, max(a[1], b[1]) + 1
    return r0 * n - pad, r1 * n + pad, c0 * n - pad, c1 * n + pad


def window_of(field: np.ndarray, win: tuple[int, int, int, int]) -> np.ndarray:
    """The scene field (H, W; rows down) over the window `win` of `patch_window`, samples beyond
    the map replicated from its edge, re-indexed x-major with y growing north (a patch's layout)."""
    row_lo, row_hi, col_lo, col_hi = win
    h, w = field.shape
    edge = ((max(0, -row_lo), max(0, row_hi - h)), (max(0, -col_lo), max(0, col_hi - w)))
    out = field[max(row_lo, 0) : min(row_hi, h), max(col_lo, 0) : min(col_hi, w)]
    if edge != ((0, 0), (0, 0)):
        out = np.pad(out, edge, mode="edge")
    return out[::-1, :].T


def _centres_in(centres: np.ndarray, lo: float, hi: float, res: float) -> np.ndarray:
    """Samples whose centre lies in [lo, hi) (metres); the sample holding the interval's middle
    when it is thinner than a sample."""
    m = (centres >= lo - 1e-9) & (centres < hi - 1e-9)
    if not m.any():
        mid = 0.5 * (lo + hi)
        i = int(np.argmin(np.abs(centres - mid)))
        if abs(centres[i] - mid) <= res / 2 + 1e-9:
            m[i] = True
    return m


@dataclass(frozen=True)
class FootprintLimits:
    """What a body pose must satisfy: a `length_m x width_m` rectangle (metres, x forward) touches
    no face higher than `step_m`, no base ground steeper than `slope_deg`, and nothing hangs
    lower than `body_top_m` above the ground under it."""

    length_m: float
    width_m: float
    step_m: float
    slope_deg: float
    body_top_m: float

    @classmethod
    def of(cls, motion, step_m: float, body_top_m: float) -> "FootprintLimits":
        """The footprint limits of a `QuadrupedMotion` with the step limit and trunk top in force (m)."""
        return cls(motion.body_length_m, motion.body_width_m, step_m, motion.max_slope_deg, body_top_m)

    def relaxed(self, **kw) -> "FootprintLimits":
        """A copy with some limits replaced."""
        return FootprintLimits(**{**self.__dict__, **kw})


@dataclass(frozen=True)
class SupportMaps:
    """Per-sample hazard values of a patch, (nx, ny) x-major like the patch's fields.

    Attributes:
        face: height (m) of the highest vertical face whose upper edge is this sample (0 if none):
            the rise of this sample's support over its lowest 4-neighbour.
        slope_deg: steepest gradient of the base ground at the sample (degrees).
        clearance: free height (m) between the ground and the lowest hanging underside (+inf if
            nothing hangs over the sample).
        wall_top: samples on top of a wall (see the module docstring) for the step `step_m`.
        height: the support's height above the base ground (m), from which wall tops are found
            again for another step limit (`wall_tops_at`); seeds: samples joined to low ground
            outside the patch (`LocalPatch.grounded`), or None; wall_m: the wall height (m).
    """

    face: np.ndarray
    slope_deg: np.ndarray
    clearance: np.ndarray
    wall_top: np.ndarray
    height: np.ndarray | None = None
    seeds: np.ndarray | None = None
    step_m: float = 0.0
    wall_m: float = math.inf

    def wall_tops_at(self, step_m: float) -> np.ndarray:
        """(nx, ny) bool: the wall tops for a robot stepping `step_m` metres (this map's own for
        its step; else searched again in the patch, from low ground and the seeds)."""
        if self.height is None or abs(step_m - self.step_m) < 1e-9:
            return self.wall_top
        return _wall_tops(self.height, step_m, self.wall_m, self.seeds)


def support_maps(patch: LocalPatch, step_m: float, wall_m: float) -> SupportMaps:
    """The hazard values of a patch (see SupportMaps) for a robot stepping `step_m` with walls
    from `wall_m` (metres). Faces are measured on the obstacles above the base ground, so a smooth
    slope is a slope and not a stair of faces; slopes on the base. A sample above the wall height
    is a wall top unless a chain of climbable faces joins it to ground below the wall height, in
    the patch or, through the patch's `grounded` seeds, anywhere on the terrain."""
    o = (patch.ground - patch.base).astype(np.float64)
    face = np.zeros_like(o)
    face[1:, :] = np.maximum(face[1:, :], o[1:, :] - o[:-1, :])
    face[:-1, :] = np.maximum(face[:-1, :], o[:-1, :] - o[1:, :])
    face[:, 1:] = np.maximum(face[:, 1:], o[:, 1:] - o[:, :-1])
    face[:, :-1] = np.maximum(face[:, :-1], o[:, :-1] - o[:, 1:])
    gx, gy = np.gradient(patch.base.astype(np.float64), patch.res)
    slope = np.degrees(np.arctan(np.hypot(gx, gy)))
    over = patch.overhead if patch.overhead is not None else np.full_like(patch.ground, np.inf)
    clearance = over.astype(np.float64) - patch.ground.astype(np.float64)
    seeds = patch.grounded
    return SupportMaps(face, slope, clearance, _wall_tops(o, step_m, wall_m, seeds), o, seeds, step_m, wall_m)


def _climb_components(o: np.ndarray, step_m: float) -> np.ndarray:
    """(same shape) int labels of the components of samples joined by 4-neighbour steps of at
    most step_m (o: heights above the base ground, metres)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    idx = np.arange(o.size).reshape(o.shape)
    pairs = []
    for a, b, da, db in ((idx[1:, :], idx[:-1, :], o[1:, :], o[:-1, :]), (idx[:, 1:], idx[:, :-1], o[:, 1:], o[:, :-1])):
        keep = np.abs(da - db) <= step_m + 1e-6
        pairs.append((a[keep], b[keep]))
    rows = np.concatenate([p[0] for p in pairs])
    cols = np.concatenate([p[1] for p in pairs])
    graph = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(o.size, o.size))
    _, label = connected_components(graph, directed=False)
    return label.reshape(o.shape)


def _wall_tops(o: np.ndarray, step_m: float, wall_m: float, seeds: np.ndarray | None = None) -> np.ndarray:
    """(nx, ny) bool: samples with o > wall_m not joined to any sample with o <= wall_m, nor to a
    `seeds` sample (joined to such ground elsewhere), by a chain of 4-neighbour steps of at most
    step_m (o: heights above the base ground, metres)."""
    high = o > wall_m + 1e-6
    if not high.any():
        return high
    label = _climb_components(o, step_m)
    grounded = np.zeros(label.max() + 1, dtype=bool)
    grounded[np.unique(label[~high])] = True
    if seeds is not None:
        grounded[np.unique(label[seeds])] = True
    return high & ~grounded[label]


class RouteMap:
    """Which samples of a whole scene stand above the wall height yet are reached from low ground
    (below the wall height) by a chain of climbable faces: risers of at most `step_m` between
    4-neighbour samples, searched over the terrain as far as the chain goes (a flight of stairs
    rising 1 m is reached; a plateau behind a 0.52 m face is not).

    Heights `o` are the support above the base ground (H, W; scene rows down), metres. The search
    runs on windows grown around the samples asked about until every component touching them is
    settled (it reaches low ground, or lies wholly inside the window), and remembers what it
    settled, so each component is searched once per scene."""

    def __init__(self, o: np.ndarray, step_m: float, wall_m: float, margin: int = 64):
        self.o = np.asarray(o, dtype=np.float64)
        self.step_m, self.wall_m, self.margin = float(step_m), float(wall_m), int(margin)
        self.high = self.o > self.wall_m + 1e-6
        self._state = np.where(self.high, -1, 1).astype(np.int8)  # 1 reached, 0 a wall top, -1 not settled yet

    def grounded(self, win: tuple[int, int, int, int]) -> np.ndarray:
        """(rows, cols) bool over the scene window `win` = (row_lo, row_hi, col_lo, col_hi) (may
        reach beyond the map: edge samples replicated, as `patch_window`): reached from low ground."""
        h, w = self.o.shape
        r0, r1 = max(win[0], 0), min(win[1], h)
        c0, c1 = max(win[2], 0), min(win[3], w)
        grow = self.margin
        while (self._state[r0:r1, c0:c1] < 0).any():
            self._settle(max(r0 - grow, 0), min(r1 + grow, h), max(c0 - grow, 0), min(c1 + grow, w))
            grow *= 2
        got = self._state == 1
        edge = ((max(0, -win[0]), max(0, win[1] - h)), (max(0, -win[2]), max(0, win[3] - w)))
        out = got[r0:r1, c0:c1]
        return np.pad(out, edge, mode="edge") if edge != ((0, 0), (0, 0)) else out

    def climb_needed(self, row: int, col: int) -> float:
        """The least step limit (m) at which the chain reaches scene sample (row, col): its own
        `step_m` if it is reached now, else the smallest face of the terrain that suffices
        (bisection over the faces of the scene; +inf if none does)."""
        win = (row, row + 1, col, col + 1)
        if bool(self.grounded(win).all()):
            return self.step_m
        faces = np.concatenate([np.abs(np.diff(self.o, axis=0)).ravel(), np.abs(np.diff(self.o, axis=1)).ravel()])
        faces = np.unique(np.round(faces[faces > self.step_m + 1e-6], 3))
        lo, hi = -1, len(faces)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if bool(RouteMap(self.o, float(faces[mid]), self.wall_m, self.margin).grounded(win).all()):
                hi = mid
            else:
                lo = mid
        return float(faces[hi]) if hi < len(faces) else math.inf

    def _settle(self, r0: int, r1: int, c0: int, c1: int) -> None:
        """Search the window rows r0:r1, cols c0:c1: components reaching low ground are reached;
        those that do not and touch no side of the window inside the map are wall tops."""
        h, w = self.o.shape
        o = self.o[r0:r1, c0:c1]
        label = _climb_components(o, self.step_m)
        n = int(label.max()) + 1
        reached = np.zeros(n, dtype=bool)
        reached[np.unique(label[~self.high[r0:r1, c0:c1] | (self._state[r0:r1, c0:c1] == 1)])] = True
        open_side = np.zeros(n, dtype=bool)  # touches a side of the window that is not the map's edge
        if r0 > 0:
            open_side[np.unique(label[0, :])] = True
        if r1 < h:
            open_side[np.unique(label[-1, :])] = True
        if c0 > 0:
            open_side[np.unique(label[:, 0])] = True
        if c1 < w:
            open_side[np.unique(label[:, -1])] = True
        state = self._state[r0:r1, c0:c1]
        settled = np.where(reached[label], 1, np.where(open_side[label], -1, 0)).astype(np.int8)
        unknown = state < 0
        state[unknown] = settled[unknown]


def footprint_kernel(length: float, width: float, yaw: float, res: float) -> np.ndarray:
    """Boolean (x-major) kernel: the sample offsets whose squares (side `res`) a `length x width`
    rectangle centred on a sample centre at heading `yaw` overlaps (open sets: touching is not
    overlapping), by the separating-axis test of rectangle and square."""
    c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
    half = 0.5 * math.hypot(length, width) + res
    k = int(math.ceil(half / res))
    xs = np.arange(-k, k + 1) * res
    xx, yy = np.meshgrid(xs, xs, indexing="ij")
    h, eps = res / 2, 1e-9
    cy, sy = math.cos(yaw), math.sin(yaw)
    u, v = cy * xx + sy * yy, -sy * xx + cy * yy
    return (
        (np.abs(xx) < h + length / 2 * c + width / 2 * s - eps)
        & (np.abs(yy) < h + length / 2 * s + width / 2 * c - eps)
        & (np.abs(u) < length / 2 + h * (c + s) - eps)
        & (np.abs(v) < width / 2 + h * (c + s) - eps)
    )


def hazards(maps: SupportMaps, lim: FootprintLimits) -> np.ndarray:
    """(nx, ny) bool: samples no footprint under these limits may touch (wall tops for the
    limits' step, so relaxing the step reaches a wall's top over the face on the way)."""
    return ((maps.face > lim.step_m + 1e-6) | (maps.slope_deg > lim.slope_deg + 1e-6) | (maps.clearance < lim.body_top_m - 1e-6)
            | maps.wall_tops_at(lim.step_m))


def quadruped_cspace(patch: LocalPatch, maps: SupportMaps, lim: FootprintLimits) -> np.ndarray:
    """(YAW_BINS, nx_in, ny_in) bool: body poses (heading bin k at yaw k pi / YAW_BINS, centre
    sample inside A u B) whose footprint touches no hazard sample (see the module docstring)."""
    bad = hazards(maps, lim)
    p, (nx, ny) = patch.pad, patch.box
    out = np.ones((YAW_BINS, nx, ny), dtype=bool)
    if not bad.any():
        return out
    from scipy.signal import fftconvolve  # here: scipy.signal costs ~1 s to import, and only grounding needs it

    src = bad.astype(np.float32)
    for k in range(YAW_BINS):
        kern = footprint_kernel(lim.length_m, lim.width_m, k * math.pi / YAW_BINS, patch.res).astype(np.float32)
        hit = fftconvolve(src, kern, mode="same") > 0.5
        out[k] = ~hit[p : p + nx, p : p + ny]
    return out


def disc_mask(patch: LocalPatch, xy: tuple[float, float], radius: float) -> np.ndarray:
    """(nx_in, ny_in) bool: centre samples within `radius` metres of local `xy`."""
    nx, ny = patch.box
    x = (np.arange(nx) + 0.5) * patch.res
    y = (np.arange(ny) + 0.5) * patch.res
    return (x[:, None] - xy[0]) ** 2 + (y[None, :] - xy[1]) ** 2 <= radius**2


def connected(valid: np.ndarray, start: np.ndarray, goal: np.ndarray) -> bool:
    """Whether some valid pose over the `start` disc connects to one over the `goal` disc, moving
    between 6-neighbouring voxels of (heading, x, y) with heading wrapping around."""
    if not (valid & start[None]).any() or not (valid & goal[None]).any():
        return False
    labels, count = ndimage.label(valid)
    if count == 0:
        return False
    # heading wrap: merge the labels of bin 0 and bin YAW_BINS-1 at the same sample
    a, b = labels[0], labels[-1]
    both = (a > 0) & (b > 0)
    parent = np.arange(count + 1)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for u, v in set(zip(a[both].tolist(), b[both].tolist())):
        ru, rv = find(u), find(v)
        if ru != rv:
            parent[ru] = rv
    roots = np.array([find(i) for i in range(count + 1)])
    s = set(roots[labels[:, start][labels[:, start] > 0]].tolist())
    g = set(roots[labels[:, goal][labels[:, goal] > 0]].tolist())
    return bool(s & g)


@dataclass(frozen=True)
class Blocker:
    """Why no footprint pose joins the start and goal discs: a REASONS key, the measured value
    (metres, or degrees for a slope), the limit it breaks, and the local (x, y) of the hazard
    nearest the way from A to B."""

    reason: str
    value: float
    limit: float
    place: tuple[float, float] | None


def explain_blocked(patch: LocalPatch, maps: SupportMaps, lim: FootprintLimits, start: np.ndarray, goal: np.ndarray) -> Blocker:
    """Relax one limit at a time, in the order slope, overhead, body width, step height; the
    first whose relaxation joins start and goal is the reason, and the measured value is the
    least relaxation that does (the slope to climb, the clearance there is, the passage width,
    the face to climb). A passage between faces above the step limit that a thin body gets
    through but the robot's does not is a narrow gap. Without any single cause the reason is the
    highest face on the way ("step_height")."""

    def joins(relaxed: FootprintLimits) -> bool:
        return connected(quadruped_cspace(patch, maps, relaxed), start, goal)

    def least(values: np.ndarray, make) -> float | None:
        """Smallest of the sorted `values` with joins(make(value)), by bisection (None if none)."""
        if len(values) == 0 or not joins(make(values[-1])):
            return None
        lo, hi = -1, len(values) - 1
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if joins(make(values[mid])):
                hi = mid
            else:
                lo = mid
        return float(values[hi])

    def place(mask: np.ndarray) -> tuple[float, float] | None:
        p, (nx, ny) = patch.pad, patch.box
        ix, iy = np.nonzero(mask[p : p + nx, p : p + ny])
        if len(ix) == 0:
            return None
        x, y = (ix + 0.5) * patch.res, (iy + 0.5) * patch.res
        mx, my = 0.5 * (patch.a_xy[0] + patch.b_xy[0]), 0.5 * (patch.a_xy[1] + patch.b_xy[1])
        i = int(np.argmin(np.hypot(x - mx, y - my)))
        return float(x[i]), float(y[i])

    slopes = np.unique(np.round(maps.slope_deg[maps.slope_deg > lim.slope_deg + 1e-6], 1))
    got = least(np.append(slopes, 90.0), lambda v: lim.relaxed(slope_deg=v))
    if got is not None:
        return Blocker("slope", min(got, float(maps.slope_deg.max())), lim.slope_deg, place(maps.slope_deg > lim.slope_deg + 1e-6))
    low = np.unique(np.round(maps.clearance[maps.clearance < lim.body_top_m - 1e-6], 3))[::-1]
    got = least(np.append(low, 0.0), lambda v: lim.relaxed(body_top_m=v))
    if got is not None:
        return Blocker("overhead", got, lim.body_top_m, place(maps.clearance < lim.body_top_m - 1e-6))
    thin = min(lim.width_m, patch.res) * 0.5
    if joins(lim.relaxed(width_m=thin)):
        widths = np.linspace(thin, lim.width_m, 65)[:-1][::-1]  # widest first
        got = least(widths, lambda v: lim.relaxed(width_m=v))
        return Blocker("narrow_gap", got if got is not None else thin, lim.width_m, place(maps.face > lim.step_m + 1e-6))
    faces = np.unique(np.round(maps.face[maps.face > lim.step_m + 1e-6], 3))
    got = least(np.append(faces, math.inf), lambda v: lim.relaxed(step_m=v))
    value = got if got is not None and math.isfinite(got) else float(maps.face.max())
    return Blocker("step_height", value, lim.step_m, place(maps.face > lim.step_m + 1e-6))
