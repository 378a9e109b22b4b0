"""Scene layouts drawn as vector shapes, for the renderer's style families beyond the street grid.

`semcov.scenes.generate_mask` lays a scene out on a lattice (straight road grid, axis-aligned lots).
The layouts here are drawn at pixel resolution with OpenCV instead, with lengths in metres converted
by the ground sampling distance (GSD, metres per pixel):

- `organic_layout`: curved roads with branches, houses rotated to follow the road (some L-shaped),
  pools in the yards, trees, parked and driving vehicles, debris across roads, patches of flood
  water, lane markings;
- `riverside_layout`: a meandering river of varying width with flood spill onto its banks, ponds,
  one or two roads (bridges over the river), scattered rotated buildings, tree belts.

Both return a `Layout`: the label mask plus drawing hints for `render.render_aerial` (which class-6
pixels are paved road, where lane markings are painted, each building's orientation). The hints
change the look only; the mask alone is the truth. Everything is seeded; no per-pixel Python loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from semcov.errors import SemcovError

WATER, B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL, VEHICLE, CLEAR, BLOCKED, TREE, POOL = range(10)


@dataclass(frozen=True)
class Layout:
    """A drawn scene: `mask` (H, W) int16 class ids (-1 unlabelled); `road` (H, W) bool, class-6
    pixels that are pavement; `marking` (H, W) bool, painted lane markings on the road; `angle`
    (H, W) float32, each building pixel's footprint long-axis direction in radians (image frame:
    x right, y down), 0 elsewhere."""

    mask: np.ndarray
    road: np.ndarray
    marking: np.ndarray
    angle: np.ndarray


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
