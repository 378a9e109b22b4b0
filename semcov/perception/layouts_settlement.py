"""Settlement scene layout: a dense informal settlement / village on bare ground.

`settlement_layout` draws, at pixel resolution with lengths in metres converted by the ground
sampling distance:

- very many small buildings (3-8 m on a side, irregular sizes) packed in rows with 1-4 m gaps,
  each row following one of a few local directions (districts) and each building's orientation
  jittered a little; some open lots are left unbuilt;
- one paved main road (6-9 m, road hint, perhaps a dashed centre line) with a few vehicles on it,
  and a few winding unpaved lanes (3-6 m, class 6 with no road hint) between the buildings;
- bare ground (class 6) everywhere else, sparse single trees and small clumps;
- heavy damage in parts: smooth clusters where buildings are mostly totally destroyed or majorly
  damaged, with rubble (class 7) spilled around the ruins and debris across the lanes;
- occasional water: a drainage channel, a pond or flooded low ground; light haze (unlabelled).

It returns a `layouts.Layout` (no `fields`: the bare ground gets the renderer's default land look).
Everything is seeded; the only Python loops run over buildings, rows and curves, not pixels.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from semcov.perception.layouts import B_MAJOR, B_MEDIUM, B_NONE, B_TOTAL, BLOCKED, CLEAR, TREE, WATER, Layout  # classes, the result
from semcov.perception.layouts import _box, _canvas, _check, _curve, _draw_road, _finish, _flood, _haze, _scatter, _vehicles_on


def _fits(occupied: np.ndarray, poly: np.ndarray, ring: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Where `poly` lies, as ((y0, x0), bool patch), if it and a ring around it (dilated by the
    structuring element `ring`) are clear of `occupied` and inside the image; else None. Works on
    the polygon's bounding window."""
    h, w = occupied.shape
    margin = ring.shape[0] // 2
    x0, y0 = poly[:, 0, 0].min() - margin, poly[:, 0, 1].min() - margin
    x1, y1 = poly[:, 0, 0].max() + margin + 1, poly[:, 0, 1].max() + margin + 1
    if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
        return None
    patch = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(patch, [poly - np.array([x0, y0], np.int32)], 1)
    if occupied[y0:y1, x0:x1][cv2.dilate(patch, ring).astype(bool)].any():
        return None
    return np.array([y0, x0]), patch.astype(bool)


def settlement_layout(height: int, width: int, *, seed: int, gsd_m: float = 0.25) -> Layout:
    """A dense informal settlement on bare ground (module docstring).

    Args:
        height, width: image size in pixels (at least 16 each).
        seed: random seed; the same seed and size give the same layout.
        gsd_m: ground sampling distance in metres per pixel (> 0); all lengths are drawn in
            metres and converted with 1 / gsd_m pixels per metre.
    Returns:
        `Layout` with the label mask, the paved main road, its markings and each building
        pixel's footprint direction (radians, image frame); `fields` is None.
    """
    _check(height, width, gsd_m)
    rng = np.random.default_rng([seed, 0x5E77])
    h, w, px = height, width, 1.0 / gsd_m
    from semcov.perception.render import smooth_noise

    mask, road, marking, angle = _canvas(h, w)
    span_m = math.hypot(h, w) / px
    # the paved main road, perhaps with a dashed centre line
    main = _curve(rng, h, w, px, span_m * 1.3, wiggle=float(rng.uniform(0.05, 0.3)))
    main_w = float(rng.uniform(6, 9)) * px
    _draw_road(road, marking if rng.random() < 0.5 else np.zeros_like(marking), main, main_w, px)
    # winding unpaved lanes, about one per 60 m of scene diagonal
    lane = np.zeros((h, w), np.uint8)
    lanes = []
    for _ in range(1 + int(rng.integers(0, 1 + int(span_m / 60)))):
        pts = _curve(rng, h, w, px, span_m * float(rng.uniform(0.6, 1.2)), wiggle=float(rng.uniform(0.4, 1.0)))
        cv2.polylines(lane, [np.round(pts).astype(np.int32).reshape(-1, 1, 2)], False, 1,
                      thickness=max(2, int(round(rng.uniform(3, 6) * px))))
        lanes.append(pts)
    # occasional water: a drainage channel, a pond
    water = np.zeros((h, w), np.uint8)
    if rng.random() < 0.35:
        ditch = _curve(rng, h, w, px, span_m * 1.3, wiggle=float(rng.uniform(0.1, 0.4)))
        cv2.polylines(water, [np.round(ditch).astype(np.int32).reshape(-1, 1, 2)], False, 1,
                      thickness=max(1, int(round(rng.uniform(1.5, 3.5) * px))))
    if rng.random() < 0.3:
        cv2.ellipse(water, (int(rng.uniform(0, w)), int(rng.uniform(0, h))),
                    (int(rng.uniform(4, 12) * px), int(rng.uniform(3, 8) * px)), float(rng.uniform(0, 180)), 0, 360, 1, -1)
    water_b = water.astype(bool)
    mask[water_b] = WATER
    road_b, lane_b = road.astype(bool), lane.astype(bool)
    mask[road_b | lane_b] = CLEAR  # roads and lanes cross the channel on culverts
    # where buildings may not go: the road with a 1.5-3 m verge, lanes and water with 0.5-1.5 m
    verge = max(1, int(round(rng.uniform(1.5, 3) * px)))
    edge = max(1, int(round(rng.uniform(0.5, 1.5) * px)))
    k3 = np.ones((3, 3), np.uint8)
    occupied = cv2.dilate(road, k3, iterations=verge) | cv2.dilate(lane | water, k3, iterations=edge)
    occupied |= (smooth_noise(rng, h, w, 15 * px) > rng.uniform(1.0, 1.6)).astype(np.uint8)  # open lots
    damage = _districts(rng, mask, angle, occupied, px)
    # rubble spilled around the ruins, debris across the lanes in the damaged parts
    ruins = np.isin(mask, (B_MAJOR, B_TOTAL)).astype(np.uint8)
    spill = cv2.dilate(ruins, k3, iterations=max(1, int(round(1.5 * px)))).astype(bool)
    spill &= smooth_noise(rng, h, w, 1.5 * px) > 0.3
    mask[spill & (mask == CLEAR) & ~road_b] = BLOCKED
    blobs = np.zeros((h, w), np.uint8)
    for pts in lanes:
        hit = np.flatnonzero(damage[np.clip(pts[:, 1].astype(int), 0, h - 1), np.clip(pts[:, 0].astype(int), 0, w - 1)] > 0.3)
        for k in rng.choice(hit, size=min(len(hit), int(rng.integers(1, 5))), replace=False) if len(hit) else ():
            cv2.ellipse(blobs, (int(pts[k, 0]), int(pts[k, 1])), (int(rng.uniform(2, 5) * px), int(rng.uniform(1.5, 3) * px)),
                        float(rng.uniform(0, 180)), 0, 360, 1, -1)
    mask[blobs.astype(bool) & (mask == CLEAR) & ~road_b] = BLOCKED
    # sparse trees on open ground off the road and lanes
    free = (mask == CLEAR) & ~cv2.dilate(road | lane, k3, iterations=edge).astype(bool)
    area_100m2 = h * w / (10 * px) ** 2
    _scatter(rng, mask, free, TREE, int(rng.uniform(0.05, 0.25) * area_100m2) + 1, (1.5, 3.0), px, clump=1)
    _scatter(rng, mask, free, TREE, int(rng.uniform(0.0, 0.08) * area_100m2), (1.5, 3.0), px, clump=int(rng.integers(2, 5)))
    # vehicles on the main road, flooded low ground, haze
    _vehicles_on(rng, mask, road_b & (mask == CLEAR), main, main_w, px, int(rng.integers(1, 6)))
    flood = float(rng.uniform(0.02, 0.08)) if rng.random() < 0.3 else 0.0
    _flood(rng, mask, h, w, px, flood, np.isin(mask, (CLEAR, BLOCKED)) & ~road_b, near=water_b if water_b.any() else None)
    _haze(rng, mask, h, w, px, float(rng.uniform(0.0, 0.02)))
    return _finish(mask, road_b, marking, angle)


def _districts(rng: np.random.Generator, mask: np.ndarray, angle: np.ndarray, occupied: np.ndarray, px: float) -> np.ndarray:
    """Huts in rows, district by district (a few local directions, each pixel in the district of
    the nearest of a few seed points), where `occupied` leaves room; damage heavier in clusters.
    Paints `mask`, `angle` and `occupied` in place; returns the (H, W) damage field (heavy where high)."""
    from semcov.perception.render import smooth_noise

    h, w = mask.shape
    # districts: a few local directions, nearest of a few seed points
    n_dist = int(rng.integers(2, 5))
    centres = rng.uniform(0, 1, (n_dist, 2)) * np.array([w, h])
    thetas = rng.uniform(0, math.pi, n_dist)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    dist2 = np.stack([(xx - cx) ** 2 + (yy - cy) ** 2 for cx, cy in centres])
    district = np.argmin(dist2, axis=0)
    damage = smooth_noise(rng, h, w, 20 * px) + float(rng.uniform(-0.6, 0.4))  # heavy where high
    m = max(1, int(round(0.8 * px)))  # buildings keep about 1 m apart (gaps drawn 1-4 m, outlines round)
    ring = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * m + 1, 2 * m + 1))
    half = math.hypot(h, w) / 2
    centre = np.array([w / 2, h / 2])

    def gap() -> float:  # 1-4 m, mostly narrow
        return float(min(4.0, 1.0 + rng.exponential(0.5))) * px

    for d in range(n_dist):
        a0 = float(thetas[d])
        along, across = np.array([math.cos(a0), math.sin(a0)]), np.array([-math.sin(a0), math.cos(a0)])
        v = -half + float(rng.uniform(0, 4)) * px
        while v < half:  # rows across the district's direction
            depth_row = float(rng.uniform(3.5, 8)) * px
            u = -half + float(rng.uniform(0, 4)) * px
            while u < half:
                length = float(rng.uniform(3, 8)) * px
                depth = float(rng.uniform(0.8, 1.0)) * depth_row
                c = centre + along * (u + length / 2) + across * (v + depth_row / 2 + rng.uniform(-0.5, 0.5) * (depth_row - depth))
                u += length + gap()
                ci, cj = int(c[1]), int(c[0])
                if not (0 <= ci < h and 0 <= cj < w) or district[ci, cj] != d or occupied[ci, cj]:
                    continue
                ba = a0 + float(rng.normal(0, 0.06))
                spot = _fits(occupied, _box(c, length, depth, ba), ring)
                if spot is None:  # one more try, a smaller hut
                    spot = _fits(occupied, _box(c, max(3 * px, 0.7 * length), max(3 * px, 0.7 * depth), ba), ring)
                if spot is None:
                    continue
                (y0, x0), patch = spot
                win = (slice(y0, y0 + patch.shape[0]), slice(x0, x0 + patch.shape[1]))
                heavy = rng.random()
                if damage[ci, cj] > 0.5:  # in a cluster of heavy damage: 10 / 15 / 30 / 45 %
                    cls = B_NONE if heavy < 0.1 else B_MEDIUM if heavy < 0.25 else B_MAJOR if heavy < 0.55 else B_TOTAL
                else:
                    cls = B_NONE if heavy < 0.55 else B_MEDIUM if heavy < 0.8 else B_MAJOR if heavy < 0.92 else B_TOTAL
                mask[win][patch] = cls
                angle[win][patch] = ba
                occupied[win][patch] = 1
            v += depth_row + gap()
    return damage
