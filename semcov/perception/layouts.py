"""Scene layouts drawn as vector shapes, for the renderer's style families beyond the street grid.

`semcov.maps.scenes.generate_mask` lays a scene out on a lattice (straight road grid, axis-aligned lots).
The layouts here are drawn at pixel resolution with OpenCV instead, with lengths in metres converted
by the ground sampling distance (GSD, metres per pixel):

- `organic_layout`: curved roads with branches, houses rotated to follow the road (some L-shaped),
  pools in the yards, trees, parked and driving vehicles, debris across roads, patches of flood
  water, lane markings;
- `riverside_layout`: a meandering river of varying width with flood spill onto its banks, ponds,
  one or two roads (bridges over the river), scattered rotated buildings, tree belts;
- `rural_layout`: farmland: agricultural parcels at a common orientation, dirt tracks and perhaps
  a paved road along parcel edges, farmsteads (barns and houses around a yard), hedgerows, woods,
  orchards, ponds, a ditch and flooded low ground.

All return a `Layout`: the label mask plus drawing hints for `render.render_aerial` (which class-6
pixels are paved road, where lane markings are painted, each building's orientation, which parcel
each field pixel belongs to). The hints
change the look only; the mask alone is the truth. Everything is seeded; no per-pixel Python loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from semcov.core.errors import SemcovError

if TYPE_CHECKING:
    from semcov.perception.render import LayoutHints

WATER, B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL, VEHICLE, CLEAR, BLOCKED, TREE, POOL = range(10)


@dataclass(frozen=True)
class Layout:
    """A drawn scene: `mask` (H, W) int16 class ids (-1 unlabelled); `road` (H, W) bool, class-6
    pixels that are pavement; `marking` (H, W) bool, painted lane markings on the road; `angle`
    (H, W) float32, each building pixel's footprint long-axis direction in radians (image frame:
    x right, y down), 0 elsewhere; `fields` (H, W) int16 or None, the agricultural parcel id of
    each class-6 field pixel (1, 2, ...; 0 not a field), for the renderer's crop textures."""

    mask: np.ndarray
    road: np.ndarray
    marking: np.ndarray
    angle: np.ndarray
    fields: np.ndarray | None = None

    def hints(self) -> "LayoutHints":
        """The layers `render.render_aerial` paints this layout by (`render.LayoutHints`)."""
        from semcov.perception.render import LayoutHints

        return LayoutHints(road_mask=self.road, marking=self.marking, building_angle=self.angle, fields=self.fields)


def _check(height: int, width: int, gsd_m: float) -> None:
    if height < 16 or width < 16:
        raise SemcovError(f"layout: image size must be at least 16x16 pixels, got {height}x{width}")
    if not gsd_m > 0:
        raise SemcovError(f"layout: gsd_m must be positive (metres per pixel), got {gsd_m}")


def _curve(rng: np.random.Generator, h: int, w: int, px: float, length_m: float, wiggle: float) -> np.ndarray:
    """(N, 2) float x, y points of a smooth random curve entering from a random border point, with
    heading changes of about `wiggle` radians per 10 m; points every metre."""
    side = int(rng.integers(4))
    t = float(rng.uniform(0.15, 0.85))
    start = [(t * w, 0.0), (w - 1.0, t * h), (t * w, h - 1.0), (0.0, t * h)][side]
    heading = [math.pi / 2, math.pi, -math.pi / 2, 0.0][side] + float(rng.uniform(-0.6, 0.6))
    n = max(2, int(length_m))
    turn = np.cumsum(rng.normal(0, wiggle / math.sqrt(10.0), n))
    turn = cv2.GaussianBlur(turn.reshape(1, -1).astype(np.float64), (0, 0), sigmaX=6).ravel()
    heading_k = heading + turn
    step = px  # one metre in pixels
    pts = np.cumsum(np.stack([np.cos(heading_k), np.sin(heading_k)], axis=1) * step, axis=0) + np.array(start)
    return np.vstack([np.array(start)[None], pts])


def _draw_road(road: np.ndarray, marking: np.ndarray, pts: np.ndarray, width_px: float, px: float) -> None:
    """Draw a road of `width_px` along `pts` into `road`, with a dashed centre line into `marking`."""
    poly = np.round(pts).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(road, [poly], False, 1, thickness=max(2, int(round(width_px))), lineType=cv2.LINE_8)
    dash = 3  # points are one metre apart: 3 m dashes, 3 m gaps
    line = max(1, int(round(0.15 * px)))
    for k in range(0, len(poly) - dash, 2 * dash):
        cv2.polylines(marking, [poly[k : k + dash]], False, 1, thickness=line)


def _box(center, length_px: float, depth_px: float, angle: float) -> np.ndarray:
    """(4, 1, 2) int32 corners of a rectangle centred at `center`, long side along `angle` (radians)."""
    corners = cv2.boxPoints(((float(center[0]), float(center[1])), (float(length_px), float(depth_px)), math.degrees(angle)))
    return np.round(corners).astype(np.int32).reshape(-1, 1, 2)


def _place(mask: np.ndarray, free: np.ndarray, poly: np.ndarray, value: int) -> np.ndarray | None:
    """Fill `poly` with `value` if every pixel it covers is `free`; returns the filled pixels or None."""
    shape = np.zeros(mask.shape, np.uint8)
    cv2.fillPoly(shape, [poly], 1)
    inside = shape.astype(bool)
    if not inside.any() or not free[inside].all():
        return None
    mask[inside] = value
    return inside


def _damage(rng: np.random.Generator) -> int:
    return int(rng.choice((B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL), p=rng.dirichlet((2.0, 1.5, 1.5, 1.5))))


def _buildings_along(rng, mask, angle_map, free, pts, road_w_px, px, density: float) -> list[np.ndarray]:
    """Houses on both sides of a road, rotated to its tangent; returns their pixel masks."""
    placed = []
    spacing = int(rng.uniform(12, 22))  # metres between lots (points are 1 m apart)
    for k in range(spacing // 2, len(pts) - 1, spacing):
        d = pts[min(k + 1, len(pts) - 1)] - pts[max(k - 1, 0)]
        a = math.atan2(d[1], d[0])
        normal = np.array([-math.sin(a), math.cos(a)])
        for sign in (-1, 1):
            if rng.random() > density:
                continue
            length, depth = rng.uniform(8, 17) * px, rng.uniform(7, 13) * px
            setback = rng.uniform(2.5, 8) * px
            c = pts[k] + sign * normal * (road_w_px / 2 + setback + depth / 2)
            cls = _damage(rng)
            inside = _place(mask, free, _box(c, length, depth, a), cls)
            if inside is None:
                continue
            if rng.random() < 0.3:  # an L-shaped wing on the far side
                wing = c + sign * normal * (depth / 2 + rng.uniform(2, 4) * px) + np.array([math.cos(a), math.sin(a)]) * length * 0.25
                poly = _box(wing, length * 0.45, rng.uniform(4, 7) * px, a)
                extra = np.zeros(mask.shape, np.uint8)
                cv2.fillPoly(extra, [poly], 1)
                extra_b = extra.astype(bool) & free
                mask[extra_b] = cls
                inside = inside | extra_b
            angle_map[inside] = a
            free &= ~cv2.dilate(inside.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=max(1, int(1.5 * px))).astype(bool)
            placed.append(inside)
            if rng.random() < 0.25:  # a pool behind the house
                pc = c + sign * normal * (depth / 2 + rng.uniform(3, 6) * px)
                pool = _place(mask, free, _box(pc, rng.uniform(4, 8) * px, rng.uniform(2.5, 4) * px, a + rng.choice((0, math.pi / 2))), POOL)
                if pool is not None:
                    free &= ~pool
    return placed


def _scatter(rng, mask, free, value: int, count: int, r_m: tuple[float, float], px: float, clump: int = 1) -> None:
    """`count` clumps of `clump` discs of class `value` (radius r_m metres) on free pixels."""
    h, w = mask.shape
    layer = np.zeros(mask.shape, np.uint8)
    for _ in range(count):
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        for _ in range(clump):
            ox, oy = rng.normal(0, r_m[1] * px, 2)
            cv2.circle(layer, (int(cx + ox), int(cy + oy)), max(1, int(rng.uniform(*r_m) * px)), 1, -1)
    where = layer.astype(bool) & free
    mask[where] = value
    free &= ~where


def _vehicles_on(rng, mask, free_road, pts, road_w_px, px, count: int) -> None:
    """`count` vehicles (1.9 m x 4.5 m) in the lanes of a road, aligned with it."""
    for _ in range(count):
        k = int(rng.integers(1, max(2, len(pts) - 1)))
        d = pts[min(k + 1, len(pts) - 1)] - pts[k - 1]
        a = math.atan2(d[1], d[0])
        normal = np.array([-math.sin(a), math.cos(a)])
        c = pts[k] + normal * rng.choice((-1, 1)) * road_w_px * rng.uniform(0.15, 0.35)
        _place(mask, free_road, _box(c, 4.5 * px, 1.9 * px, a), VEHICLE)


def _flood(rng, mask, h, w, px, share: float, allowed: np.ndarray, near: np.ndarray | None = None) -> None:
    """Turn about `share` of the scene's `allowed` pixels into water: low ground of a smooth field,
    biased towards `near` (bool) when given."""
    if share <= 0:
        return
    from semcov.perception.render import smooth_noise

    field = smooth_noise(rng, h, w, 12.0 * px)
    if near is not None:
        dist = cv2.distanceTransform((~near).astype(np.uint8), cv2.DIST_L2, 3) / px
        field = field - dist / 8.0
    cut = np.quantile(field, 1 - share)
    water = (field > cut) & allowed
    mask[water] = WATER


def _haze(rng, mask, h, w, px, share: float) -> None:
    """Leave about `share` of the scene unlabelled (smoke / haze blobs)."""
    if share <= 0:
        return
    from semcov.perception.render import smooth_noise

    field = smooth_noise(rng, h, w, 6.0 * px)
    mask[field > np.quantile(field, 1 - share)] = -1


def _canvas(h: int, w: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Empty (mask of open land, road, marking, angle) layers of an h x w layout."""
    return (np.full((h, w), CLEAR, np.int16), np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8),
            np.zeros((h, w), np.float32))


def _roads(rng, road, marking, px: float, count: int, length_m: float, wiggle: tuple[float, float],
           width_m: tuple[float, float]) -> list[tuple[np.ndarray, float]]:
    """Draw `count` curved roads (`_curve`, widths drawn from `width_m` metres) into `road` and
    `marking`; returns their (points, width in pixels)."""
    h, w = road.shape
    curves = []
    for _ in range(count):
        pts = _curve(rng, h, w, px, length_m, wiggle=float(rng.uniform(*wiggle)))
        width_px = rng.uniform(*width_m) * px
        _draw_road(road, marking, pts, width_px, px)
        curves.append((pts, width_px))
    return curves


def _lone_houses(rng, mask, angle, free, px: float, count: int, length_m: tuple[float, float],
                 depth_m: tuple[float, float]) -> None:
    """Up to `count` buildings at random places and orientations on `free` pixels."""
    h, w = mask.shape
    for _ in range(count):
        c = rng.uniform(0, [w, h])
        a = float(rng.uniform(0, math.pi))
        inside = _place(mask, free, _box(c, rng.uniform(*length_m) * px, rng.uniform(*depth_m) * px, a), _damage(rng))
        if inside is not None:
            angle[inside] = a
            free &= ~inside


def _debris_on(rng, mask, pts: np.ndarray, px: float) -> None:
    """0-2 debris blobs (2-6 m x 1.5-4 m ellipses) across a road, on its open-land pixels."""
    for _ in range(int(rng.integers(0, 3))):
        k = int(rng.integers(0, len(pts)))
        blob = np.zeros(mask.shape, np.uint8)
        axes = (int(rng.uniform(2, 6) * px), int(rng.uniform(1.5, 4) * px))
        cv2.ellipse(blob, (int(pts[k, 0]), int(pts[k, 1])), axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
        mask[blob.astype(bool) & (mask == CLEAR)] = BLOCKED


def _finish(mask: np.ndarray, road: np.ndarray, marking: np.ndarray, angle: np.ndarray) -> Layout:
    """The Layout, with hints kept only where their class still holds after flooding and haze."""
    paved = road & (mask == CLEAR)
    angle[~np.isin(mask, (B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL))] = 0
    return Layout(mask, paved, marking.astype(bool) & paved, angle)


def organic_layout(height: int, width: int, *, seed: int, gsd_m: float = 0.25) -> Layout:
    """A suburb with curved roads and houses that follow them (module docstring). Sizes in pixels."""
    _check(height, width, gsd_m)
    rng = np.random.default_rng([seed, 0x0E6A])
    h, w, px = height, width, 1.0 / gsd_m
    mask, road, marking, angle = _canvas(h, w)
    curves = _roads(rng, road, marking, px, int(rng.integers(1, 4)), math.hypot(h, w) / px * 1.3, (0.1, 0.5), (5, 10))
    road_b = road.astype(bool)
    free = ~cv2.dilate(road, np.ones((3, 3), np.uint8), iterations=max(1, int(px))).astype(bool)
    density = float(rng.uniform(0.5, 0.95))
    for pts, width_px in curves:
        _buildings_along(rng, mask, angle, free, pts, width_px, px, density)
    _lone_houses(rng, mask, angle, free, px, int(rng.integers(0, 4)), (8, 16), (7, 12))  # away from the roads
    area_100m2 = h * w / (10 * px) ** 2
    _scatter(rng, mask, free, TREE, int(rng.uniform(0.5, 3.0) * area_100m2 / 4 + 1), (1.5, 4.0), px, clump=int(rng.integers(1, 6)))
    free_road = road_b & (mask == CLEAR)
    for pts, width_px in curves:
        _vehicles_on(rng, mask, free_road, pts, width_px, px, int(rng.integers(0, 5)))
        _debris_on(rng, mask, pts, px)
    _flood(rng, mask, h, w, px, float(rng.uniform(0.0, 0.2)) if rng.random() < 0.6 else 0.0, np.isin(mask, (CLEAR, BLOCKED)))
    _haze(rng, mask, h, w, px, float(rng.uniform(0.0, 0.03)))
    return _finish(mask, road_b, marking, angle)


def riverside_layout(height: int, width: int, *, seed: int, gsd_m: float = 0.25) -> Layout:
    """A river of varying width with flooded banks, roads and bridges, scattered buildings and tree
    belts (module docstring). Sizes in pixels."""
    _check(height, width, gsd_m)
    rng = np.random.default_rng([seed, 0x819E])
    h, w, px = height, width, 1.0 / gsd_m
    mask, road, marking, angle = _canvas(h, w)
    # the river: a meander across the scene at a random orientation, width 6-30 m
    theta = float(rng.uniform(0, math.pi))
    span = math.hypot(h, w)
    t = np.linspace(-span / 2, span / 2, int(span / max(px / 2, 1)) + 2)
    wavelength, amp = rng.uniform(40, 120) * px, rng.uniform(3, 25) * px
    offset = amp * np.sin(2 * math.pi * t / wavelength + rng.uniform(0, 2 * math.pi)) + rng.uniform(-0.25, 0.25) * min(h, w)
    cx = w / 2 + t * math.cos(theta) - offset * math.sin(theta)
    cy = h / 2 + t * math.sin(theta) + offset * math.cos(theta)
    half = (rng.uniform(3, 15) + rng.uniform(0, 5) * np.sin(t / (rng.uniform(20, 60) * px))) * px
    river = np.zeros((h, w), np.uint8)
    for x, y, r in zip(cx, cy, half):
        if -r <= x < w + r and -r <= y < h + r:
            cv2.circle(river, (int(x), int(y)), max(1, int(r)), 1, -1)
    river_b = river.astype(bool)
    mask[river_b] = WATER
    for _ in range(int(rng.integers(0, 3))):  # ponds
        pond = np.zeros((h, w), np.uint8)
        cv2.ellipse(pond, (int(rng.uniform(0, w)), int(rng.uniform(0, h))), (int(rng.uniform(4, 14) * px), int(rng.uniform(3, 9) * px)),
                    float(rng.uniform(0, 180)), 0, 360, 1, -1)
        mask[pond.astype(bool)] = WATER
    curves = _roads(rng, road, marking, px, int(rng.integers(1, 3)), span / px * 1.3, (0.05, 0.3), (4, 8))
    road_b = road.astype(bool)
    mask[road_b] = CLEAR  # roads cross the river on bridges
    free = ~cv2.dilate(road | (mask == WATER).astype(np.uint8), np.ones((3, 3), np.uint8), iterations=max(1, int(2 * px))).astype(bool)
    for pts, width_px in curves:
        _buildings_along(rng, mask, angle, free, pts, width_px, px, float(rng.uniform(0.2, 0.7)))
    _lone_houses(rng, mask, angle, free, px, int(rng.integers(0, 5)), (7, 20), (6, 14))
    # tree belts along the banks, and some elsewhere
    bank = cv2.dilate(river, np.ones((3, 3), np.uint8), iterations=max(1, int(rng.uniform(3, 10) * px))).astype(bool) & ~river_b
    area_100m2 = h * w / (10 * px) ** 2
    _scatter(rng, mask, free & bank, TREE, int(rng.uniform(1, 4) * area_100m2 / 3 + 1), (1.5, 4.5), px, clump=int(rng.integers(2, 7)))
    _scatter(rng, mask, free, TREE, int(rng.uniform(0, 2) * area_100m2 / 6), (1.5, 4.0), px, clump=3)
    free_road = road_b & (mask == CLEAR)
    for pts, width_px in curves:
        _vehicles_on(rng, mask, free_road, pts, width_px, px, int(rng.integers(0, 3)))
        _debris_on(rng, mask, pts, px)
    _flood(rng, mask, h, w, px, float(rng.uniform(0.03, 0.25)), np.isin(mask, (CLEAR, BLOCKED)), near=river_b)
    _haze(rng, mask, h, w, px, float(rng.uniform(0.0, 0.03)))
    return _finish(mask, road_b, marking, angle)


def _parcels(rng, h: int, w: int, px: float) -> dict:
    """Agricultural parcels tiling an h x w scene: columns 30-150 m wide across a random common
    orientation, each cut into rows 30-150 m long along a slightly sheared direction, the whole
    grid gently bent and jittered by a smooth displacement. Returns a dict of (H, W) arrays: `id`
    (int64 parcel id), `edge_m` (distance in metres to the nearest parcel edge), `hedge` (bool,
    within a hedgerow band of an edge chosen to carry one), `U`, `V` (float32 grid coordinates in
    pixels, U across the columns); the line `track` ((N, 2) x, y points a metre apart) along the
    column edge U = `start` through the scene; the column `edges` (U, pixels), the grid's `theta`
    (radians, image frame) and `half` (half the scene diagonal plus 10 m, pixels)."""
    theta = float(rng.uniform(0, math.pi))
    c, s = math.cos(theta), math.sin(theta)
    half = math.hypot(h, w) / 2 + 10 * px
    from semcov.perception.render import smooth_noise

    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    x0, y0 = xx - w / 2, yy - h / 2
    u, v = x0 * c + y0 * s, -x0 * s + y0 * c
    du = smooth_noise(rng, h, w, 40 * px) * np.float32(rng.uniform(1, 4) * px)
    dv = smooth_noise(rng, h, w, 40 * px) * np.float32(rng.uniform(1, 4) * px)
    amp, wave, phase = rng.uniform(0, 6) * px, rng.uniform(150, 400) * px, rng.uniform(0, 2 * math.pi)
    U = u + du + np.float32(amp) * np.sin(2 * np.pi * v / wave + phase).astype(np.float32)
    V = v + dv
    # column edges outward from one edge placed inside the scene (the main track follows it)
    start = float(rng.uniform(-0.3, 0.3)) * min(h, w)
    right, left = [start], [start]
    while right[-1] < half:
        right.append(right[-1] + rng.uniform(30, 150) * px)
    while left[-1] > -half:
        left.append(left[-1] - rng.uniform(30, 150) * px)
    edges = np.array(left[::-1] + right[1:])
    col = np.clip(np.searchsorted(edges, U), 1, len(edges) - 1)
    d_lo, d_hi = U - edges[col - 1], edges[col] - U
    p_hedge = float(rng.uniform(0.15, 0.6))
    col_hedge = rng.random(len(edges)) < p_hedge
    hedge_edge = np.where(d_lo < d_hi, col_hedge[col - 1], col_hedge[col])
    d_edge = np.minimum(d_lo, d_hi)
    ids = np.zeros((h, w), np.int64)
    shear = rng.uniform(-0.2, 0.2, len(edges))
    offset = 0
    for k in range(1, len(edges)):  # rows of each column (a handful of columns)
        row_edges = [-1.3 * half - rng.uniform(0, 150) * px]
        while row_edges[-1] < 1.3 * half:
            row_edges.append(row_edges[-1] + rng.uniform(30, 150) * px)
        re = np.array(row_edges)
        row_hedge = rng.random(len(re)) < p_hedge
        sel = col == k
        if not sel.any():
            offset += len(re)
            continue
        vc = V[sel] + shear[k] * U[sel]
        r = np.clip(np.searchsorted(re, vc), 1, len(re) - 1)
        lo, hi = vc - re[r - 1], re[r] - vc
        ids[sel] = offset + r
        near_row = np.minimum(lo, hi)
        row_h = np.where(lo < hi, row_hedge[r - 1], row_hedge[r])
        hedge_edge[sel] = np.where(near_row < d_edge[sel], row_h, hedge_edge[sel])
        d_edge[sel] = np.minimum(d_edge[sel], near_row)
        offset += len(re)
    hw = rng.uniform(1.0, 2.5) * px * (1 + 0.4 * smooth_noise(rng, h, w, 3 * px))
    gaps = smooth_noise(rng, h, w, 8 * px) < -1.0
    hedge = hedge_edge & (d_edge < hw) & ~gaps
    # the main track along the edge U = start: solve for u at every metre of v (one correction step)
    vs = np.arange(-half, half, px)
    ut = start - amp * np.sin(2 * np.pi * vs / wave + phase)
    xi = np.clip(np.round(ut * c - vs * s + w / 2), 0, w - 1).astype(int)
    yi = np.clip(np.round(ut * s + vs * c + h / 2), 0, h - 1).astype(int)
    ut = ut - du[yi, xi]
    track = np.stack([ut * c - vs * s + w / 2, ut * s + vs * c + h / 2], axis=1)
    return {"id": ids, "edge_m": d_edge / px, "hedge": hedge, "U": U, "V": V, "track": track, "theta": theta,
            "half": half, "edges": edges, "start": start}


def _line_across(theta: float, h: int, w: int, half: float, px: float, offset: float, along: bool) -> np.ndarray:
    """(N, 2) x, y points a metre apart of a straight line through the scene, in the parcel grid's
    frame rotated by `theta`: along the columns (U = offset) when `along`, else across (V = offset)."""
    c, s = math.cos(theta), math.sin(theta)
    t = np.arange(-half, half, px)
    u, v = (np.full_like(t, offset), t) if along else (t, np.full_like(t, offset))
    return np.stack([u * c - v * s + w / 2, u * s + v * c + h / 2], axis=1)


def _farmstead(rng, mask, angle, free, pts: np.ndarray, track_w_px: float, px: float, yard_out: np.ndarray) -> None:
    """A farmstead beside a track (`pts`): a yard (40-80 m x 30-60 m, marked in `yard_out`, its
    trees and water cleared) with a house (8-14 m x 7-11 m), 1-4 barns (15-40 m x 10-20 m), maybe a
    pool, and 0-3 vehicles (tractors 3.5-5 m x 2-2.6 m, cars 4.5 m x 1.9 m) on free yard ground."""
    h, w = mask.shape
    in_view = np.flatnonzero((pts[1:-1, 0] > 0.1 * w) & (pts[1:-1, 0] < 0.9 * w) & (pts[1:-1, 1] > 0.1 * h) & (pts[1:-1, 1] < 0.9 * h)) + 1
    f = rng.uniform(0, 1)
    if len(in_view) == 0:
        return
    k = int(in_view[min(int(f * len(in_view)), len(in_view) - 1)])
    d = pts[k + 1] - pts[k - 1]
    a = math.atan2(d[1], d[0])
    along, normal = np.array([math.cos(a), math.sin(a)]), np.array([-math.sin(a), math.cos(a)])
    yard_l, yard_d = rng.uniform(40, 80) * px, rng.uniform(30, 60) * px
    sign = rng.choice((-1.0, 1.0))
    centre = pts[k] + sign * normal * (track_w_px / 2 + yard_d / 2 + rng.uniform(2, 8) * px)
    yard = np.zeros((h, w), np.uint8)
    cv2.fillPoly(yard, [_box(centre, yard_l, yard_d, a)], 1)
    yard_b = yard.astype(bool) & free
    mask[yard_b & np.isin(mask, (WATER, TREE))] = CLEAR
    yard_out |= yard_b
    room = yard_b.copy()
    sizes = [("house", 8, 14, 7, 11)] + [("barn", 15, 40, 10, 20)] * int(rng.integers(1, 5))
    house = None
    for kind, l0, l1, d0, d1 in sizes:  # 10 candidate spots each, drawn up front (draws independent of fits)
        lengths, depths = rng.uniform(l0, l1, 10) * px, rng.uniform(d0, d1, 10) * px
        quarter = rng.random(10) < 0.4  # turned by 90 degrees to the yard
        turns = a + np.where(quarter, math.pi / 2, 0.0) + rng.normal(0, 0.03, 10)
        ext_a, ext_n = np.where(quarter, depths, lengths), np.where(quarter, lengths, depths)  # extents along / across
        spots = (centre + np.outer(rng.uniform(-0.5, 0.5, 10) * np.maximum(yard_l - ext_a, 0), along)
                 + np.outer(rng.uniform(-0.5, 0.5, 10) * np.maximum(yard_d - ext_n, 0), normal))
        cls = _damage(rng)
        for length, depth, ba, pos in zip(lengths, depths, turns, spots):
            ba = float(ba)
            inside = _place(mask, room, _box(pos, length, depth, ba), cls)
            if inside is None:
                continue
            angle[inside] = ba
            room &= ~cv2.dilate(inside.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=max(1, round(3 * px))).astype(bool)
            if kind == "house":
                house = (pos, depth, ba)
            break
    want_pool, gap, pool_l, pool_d = rng.random() < 0.12, rng.uniform(3, 6) * px, rng.uniform(4, 8) * px, rng.uniform(2.5, 4) * px
    if house is not None and want_pool:  # a rare pool behind the farmhouse
        pos, depth, ba = house
        off = np.array([-math.sin(ba), math.cos(ba)]) * (depth / 2 + gap)
        pool = _place(mask, room, _box(pos + off, pool_l, pool_d, ba), POOL)
        if pool is not None:
            room &= ~pool
    for _ in range(int(rng.integers(0, 4))):
        tractor = rng.random() < 0.5
        size = (rng.uniform(3.5, 5), rng.uniform(2, 2.6)) if tractor else (4.5, 1.9)
        pos = centre + along * rng.uniform(-0.45, 0.45) * yard_l + normal * rng.uniform(-0.45, 0.45) * yard_d
        car = _place(mask, room, _box(pos, size[0] * px, size[1] * px, a + rng.uniform(-0.5, 0.5)), VEHICLE)
        if car is not None:
            room &= ~car


def rural_layout(height: int, width: int, *, seed: int, gsd_m: float = 0.25) -> Layout:
    """Farmland (module docstring): parcels of crops tiling the scene, one or two dirt tracks and
    perhaps a paved road along parcel edges, farmsteads, hedgerows, woods, an orchard, ponds, a
    ditch and flooded fields; `Layout.fields` holds each field pixel's parcel id. Sizes in pixels."""
    _check(height, width, gsd_m)
    rng = np.random.default_rng([seed, 0xFA7A])
    # farmsteads, tracks and haze draw from generators of their own: the smooth noise fields draw
    # grids whose sizes depend on the resolution, and this keeps the same buildings at any gsd
    farm_rng, line_rng, haze_rng = (np.random.default_rng([seed, 0xFA7A, k]) for k in (1, 2, 3))
    h, w, px = height, width, 1.0 / gsd_m
    mask, road, marking, angle = _canvas(h, w)
    grid = _parcels(rng, h, w, px)
    ids, theta, half = grid["id"], grid["theta"], grid["half"]
    from semcov.perception.render import smooth_noise

    # water: a drainage ditch along another column edge, farm ponds
    water = np.zeros((h, w), np.uint8)
    edges = grid["edges"]
    inner = edges[(np.abs(edges) < 0.45 * min(h, w)) & (edges != grid["start"])]  # other column edges in view
    if rng.random() < 0.5 and len(inner) > 0:
        ditch = _line_across(theta, h, w, half, px, float(inner[int(rng.integers(len(inner)))]), along=True)
        cv2.polylines(water, [np.round(ditch).astype(np.int32).reshape(-1, 1, 2)], False, 1,
                      thickness=max(1, int(rng.uniform(1.5, 4) * px)))
    for _ in range(int(rng.choice((0, 0, 1, 1, 2)))):
        cv2.ellipse(water, (int(rng.uniform(0, w)), int(rng.uniform(0, h))), (int(rng.uniform(4, 15) * px), int(rng.uniform(3, 10) * px)),
                    float(rng.uniform(0, 180)), 0, 360, 1, -1)
    water_b = water.astype(bool)
    mask[water_b] = WATER
    # trees: hedgerows, a wood patch or two, perhaps an orchard (regular grid of small crowns)
    mask[grid["hedge"] & (mask == CLEAR)] = TREE
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    for _ in range(int(rng.choice((0, 0, 1, 1, 2)))):
        cx, cy, ra, rb, rot = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(10, 35) * px, rng.uniform(8, 20) * px, rng.uniform(0, math.pi)
        ex = ((xx - cx) * math.cos(rot) + (yy - cy) * math.sin(rot)) / ra
        ey = (-(xx - cx) * math.sin(rot) + (yy - cy) * math.cos(rot)) / rb
        wood = ex ** 2 + ey ** 2 + 0.35 * smooth_noise(rng, h, w, 6 * px) < 1
        mask[wood & (mask == CLEAR)] = TREE
    orchard = np.zeros((h, w), bool)
    want, pid = rng.random() < 0.25, ids[int(rng.integers(h)), int(rng.integers(w))]
    sp, r = rng.uniform(5, 8) * px, rng.uniform(1.0, 1.8) * px
    if want and (ids == pid).mean() < 0.4:  # one parcel, not most of the scene
        cu, cv_ = np.mod(grid["U"], sp) - sp / 2, np.mod(grid["V"], sp) - sp / 2
        orchard = (ids == pid) & (grid["edge_m"] > 2)
        mask[orchard & (cu ** 2 + cv_ ** 2 < r ** 2) & (mask == CLEAR)] = TREE
    # tracks and roads (over ditches on culverts, through hedge gaps)
    lines = [grid["track"]]
    cross = line_rng.random() < 0.6
    paved = line_rng.random() < 0.35
    cross_at = float(line_rng.uniform(-0.35, 0.35)) * min(h, w)
    if cross or paved:  # a track across the columns; the parcels it crosses become two
        lines.append(_line_across(theta, h, w, half, px, cross_at, along=False))
        v = -(xx - w / 2) * math.sin(theta) + (yy - h / 2) * math.cos(theta)
        ids = ids * 2 + (v > cross_at)
    track = np.zeros((h, w), np.uint8)
    widths = []
    for i, pts in enumerate(lines):
        if i == 0 and paved:
            width_px = line_rng.uniform(5, 7) * px
            _draw_road(road, marking if line_rng.random() < 0.6 else np.zeros_like(marking), pts, width_px, px)
        else:
            width_px = line_rng.uniform(2.5, 4.5) * px
            cv2.polylines(track, [np.round(pts).astype(np.int32).reshape(-1, 1, 2)], False, 1, thickness=max(2, int(round(width_px))))
        widths.append(width_px)
    road_b, track_b = road.astype(bool), track.astype(bool)
    mask[road_b | track_b] = CLEAR
    # farmsteads beside the main line, away from tracks and roads
    free = ~cv2.dilate(road | track, np.ones((3, 3), np.uint8), iterations=max(1, round(2 * px))).astype(bool)
    yard = np.zeros((h, w), bool)
    for _ in range(1 + int(farm_rng.random() < 0.4)):
        _farmstead(farm_rng, mask, angle, free, lines[0], widths[0], px, yard)
    # vehicles and debris on the tracks and road
    lanes = cv2.dilate(road | track, np.ones((3, 3), np.uint8), iterations=max(1, int(px))).astype(bool) & (mask == CLEAR)
    for pts, width_px in zip(lines, widths):
        _vehicles_on(rng, mask, lanes, pts, width_px, px, int(rng.integers(0, 3)))
        _debris_on(rng, mask, pts, px)
    # the fields: parcels of open land off tracks, yards and orchards, a margin at their edges
    field = (mask == CLEAR) & ~road_b & ~track_b & ~yard & ~orchard & (grid["edge_m"] > rng.uniform(0.5, 1.5))
    share = float(rng.uniform(0.02, 0.15)) if rng.random() < 0.45 else 0.0
    _flood(rng, mask, h, w, px, share, field, near=water_b if water_b.any() else None)
    _haze(haze_rng, mask, h, w, px, float(haze_rng.uniform(0.0, 0.02)))
    field &= mask == CLEAR
    fields = np.zeros((h, w), np.int16)
    _, inverse = np.unique(ids[field], return_inverse=True)
    fields[field] = inverse.ravel() + 1
    lay = _finish(mask, road_b, marking, angle)
    return Layout(lay.mask, lay.road, lay.marking, lay.angle, fields)
