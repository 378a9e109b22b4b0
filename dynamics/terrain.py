"""Local terrain patches around one grid transition, and the quadruped's configuration space on them.

A patch is a world-aligned window of the scene's height fields around two 4-adjacent cells A -> B,
re-indexed x-major (`ground[ix, iy]`, x east, y north) in a local frame whose origin is the
south-west corner of the A u B box; the window is padded so that a footprint whose centre stays
inside A u B sees the real geometry around it. Heights are relative to the base elevation at A's
centre, so equal local geometry anywhere on the map gives an equal `key`.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from dynamics.limits import QuadrupedMotion
from dynamics.scene3d import Scene3D

YAW_BINS = 8
"""Heading bins of the quadruped C-space over [0, pi) (the footprint is symmetric under a half turn)."""

DIRECTIONS = {(0, 1): "east", (0, -1): "west", (-1, 0): "north", (1, 0): "south", (0, 0): "here"}
HEADING = {"east": 0.0, "west": math.pi, "north": math.pi / 2, "south": -math.pi / 2, "here": 0.0}


@dataclass(frozen=True)
class LocalPatch:
    """Height fields around a transition (see module docstring).

    Attributes:
        ground, base, top: (nx, ny) float32 heights in metres, relative to `z0`.
        res: sample spacing (m).
        pad: padding samples on every side of the A u B box.
        a_xy, b_xy: local (x, y) of the centres of A and B, metres.
        box: (nx_in, ny_in) samples of the A u B box itself.
        origin_m: world (x, y) of the local origin; z0: world height subtracted from the fields.
        direction: "east", "west", "north" or "south" (A -> B).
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

    def key(self, quantum_m: float = 0.01, fields: tuple[str, ...] = ("ground", "base")) -> str:
        """Hash of the patch geometry quantised to `quantum_m` (plus direction and shape)."""
        h = hashlib.sha1(f"{self.direction}|{self.res}|{self.pad}|{self.box}".encode())
        for name in fields:
            q = np.round(getattr(self, name) / quantum_m).astype(np.int32)
            h.update(name.encode())
            h.update(q.tobytes())
        return h.hexdigest()

    def to_world(self, xy: np.ndarray) -> np.ndarray:
        """Local (..., 2) metres -> world (x east, y north) metres."""
        return np.asarray(xy, dtype=float) + np.asarray(self.origin_m)

    def height_at(self, field: str, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Nearest-sample heights of `field` at local (x, y), metres (edges are extended)."""
        arr = getattr(self, field)
        ix = np.floor(np.asarray(x) / self.res).astype(np.int64) + self.pad
        iy = np.floor(np.asarray(y) / self.res).astype(np.int64) + self.pad
        ix = np.minimum(np.maximum(ix, 0), arr.shape[0] - 1)
        iy = np.minimum(np.maximum(iy, 0), arr.shape[1] - 1)
        return arr[ix, iy]


def extract_patch(scene: Scene3D, a: tuple[int, int], b: tuple[int, int], pad_m: float) -> LocalPatch:
    """The padded patch around 4-adjacent cells a -> b (row, col), or around one cell when a == b;
    outside the map the edge samples are replicated."""
    dr, dc = b[0] - a[0], b[1] - a[1]
    if (dr, dc) not in DIRECTIONS:
        raise ValueError(f"cells {a} and {b} are not 4-adjacent")
    n, res = scene.per_cell, scene.res_m
    pad = int(math.ceil(pad_m / res))
    r0, c0 = min(a[0], b[0]), min(a[1], b[1])
    r1, c1 = max(a[0], b[0]) + 1, max(a[1], b[1]) + 1
    h, w = scene.ground.shape
    rows = np.clip(np.arange(r0 * n - pad, r1 * n + pad), 0, h - 1)
    cols = np.clip(np.arange(c0 * n - pad, c1 * n + pad), 0, w - 1)
    # base elevation at A's centre sample
    ar, ac = a[0] * n + n // 2, a[1] * n + n // 2
    z0 = float(scene.base[ar, ac])

    def take(f: np.ndarray) -> np.ndarray:
        win = f[np.ix_(rows, cols)][::-1, :].T  # x-major, y growing north
        return np.ascontiguousarray(win - z0, dtype=np.float32)

    nx_in, ny_in = (c1 - c0) * n, (r1 - r0) * n
    origin = ((c0 * n) * res, (h - r1 * n) * res)

    def centre(cell: tuple[int, int]) -> tuple[float, float]:
        return ((cell[1] - c0 + 0.5) * n * res, (r1 - cell[0] - 0.5) * n * res)

    return LocalPatch(
        take(scene.ground), take(scene.base), take(scene.top), res, pad, centre(a), centre(b),
        (nx_in, ny_in), origin, z0, DIRECTIONS[(dr, dc)],
    )


def _footprint_kernel(length: float, width: float, yaw: float, res: float) -> np.ndarray:
    """Boolean (x-major) kernel of samples a length x width rectangle at heading `yaw` touches
    (grown by half a sample diagonal, so the raster never under-covers the body and keeps about
    a sample of clearance around it for the legs)."""
    grow = res * math.sqrt(0.5)
    half = 0.5 * math.hypot(length, width) + grow
    k = int(math.ceil(half / res))
    xs = np.arange(-k, k + 1) * res
    xx, yy = np.meshgrid(xs, xs, indexing="ij")
    c, s = math.cos(yaw), math.sin(yaw)
    u, v = c * xx + s * yy, -s * xx + c * yy
    return (np.abs(u) <= length / 2 + grow) & (np.abs(v) <= width / 2 + grow)


def quadruped_cspace(
    patch: LocalPatch, motion: QuadrupedMotion, step_limit_m: float, *, length: float | None = None,
    width: float | None = None, slope_limit_deg: float | None = None,
) -> np.ndarray:
    """(YAW_BINS, nx_in, ny_in) bool: body poses (heading bin, centre sample inside A u B) whose
    footprint fits the terrain: spread of the obstacle heights (ground above the base surface)
    under it <= step_limit_m, no obstacle under it taller than the wall height, and mean base
    slope under it <= the slope limit. `length`, `width`, `slope_limit_deg` override the robot's (to explain
    a refusal by relaxing one limit at a time)."""
    length = motion.body_length_m if length is None else length
    width = motion.body_width_m if width is None else width
    slope_lim = motion.max_slope_deg if slope_limit_deg is None else slope_limit_deg
    # obstacles are measured from the base surface, so a plain slope is a slope, not a step
    g = patch.ground.astype(np.float64) - patch.base.astype(np.float64)
    gy, gx = np.gradient(patch.base.astype(np.float64), patch.res)
    grad = np.hypot(gx, gy)
    p, (nx, ny) = patch.pad, patch.box
    out = np.zeros((YAW_BINS, nx, ny), dtype=bool)
    for k in range(YAW_BINS):
        kern = _footprint_kernel(length, width, k * math.pi / YAW_BINS, patch.res)
        hi = ndimage.maximum_filter(g, footprint=kern, mode="nearest")
        lo = ndimage.minimum_filter(g, footprint=kern, mode="nearest")
        ok = ((hi - lo) <= step_limit_m + 1e-6) & (hi <= motion.wall_height_m)  # never on top of a wall
        if slope_lim < 90:
            mean_grad = ndimage.correlate(grad, kern / kern.sum(), mode="nearest")
            ok &= np.degrees(np.arctan(mean_grad)) <= slope_lim + 1e-6
        out[k] = ok[p : p + nx, p : p + ny]
    return out


def yaw_bin(yaw: float) -> int:
    """C-space heading bin of a yaw angle (radians)."""
    return int(round((yaw % math.pi) / (math.pi / YAW_BINS))) % YAW_BINS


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
