"""Downtown scene layout: a dense city centre seen from above, for the renderer's style families.

`downtown_layout` draws, at a random grid rotation of 0-90 degrees:

- a street grid of blocks 40-120 m across; avenues 15-25 m wide with dashed lane lines, some with
  a planted median of street trees (open land, class 6 off the pavement), and narrow streets
  8-12 m wide with a dashed centre line; pavements (sidewalks) 2-5 m wide around each block;
- blocks cut into parcels of 15-60 m, most filled by large flat-roofed buildings rotated with the
  grid (some with a courtyard of open land, rarely a rooftop pool), some surface parking lots
  (paved, with stall lines and vehicles in rows at the lot's angle), now and then a small yard;
- at most one plaza (paved, perhaps a fountain pool, trees along its edges) or park (open land
  with clumps of trees and paved paths) per scene;
- damage: a few blocks collapsed (buildings mostly totally destroyed) with rubble spilling onto
  the pavement and street (class 7), the other buildings mostly undamaged;
- parked cars along the kerbs and cars in the lanes, a few street trees on some pavements;
- in some scenes flooded streets (water on street and open-land pixels of low ground), and light
  haze.

Lengths are drawn in metres and converted with the ground sampling distance (metres per pixel);
the drawing uses OpenCV polygons and numpy, no per-pixel Python loops. Geometry draws come from
generators that do not depend on the resolution, so the same seed gives the same city in metres
at any gsd.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from semcov.perception.layouts import (
    B_MAJOR,
    B_MEDIUM,
    B_NONE,
    B_TOTAL,
    BLOCKED,
    CLEAR,
    POOL,
    TREE,
    VEHICLE,
    Layout,
    _canvas,
    _check,
    _finish,
    _flood,
    _haze,
)

_SHIFT = 4  # sub-pixel bits of the OpenCV polygon coordinates
_ONE = 1 << _SHIFT


def _streets(rng: np.random.Generator, half_m: float) -> list[dict]:
    """Street centre lines of one direction across [-half_m, half_m] (grid frame, metres): each
    a dict of `at` (centre offset), `width`, `avenue`, `median` (width of the planted median, 0 none),
    separated by blocks 40-120 m across."""
    out: list[dict] = []
    at = -half_m - float(rng.uniform(0, 60))
    while at < half_m + 60:
        avenue = rng.random() < 0.3
        width = float(rng.uniform(15, 25)) if avenue else float(rng.uniform(8, 12))
        median = float(rng.uniform(2, 4)) if avenue and rng.random() < 0.5 else 0.0
        if out:  # the block before this street is 40-120 m across
            at += out[-1]["width"] / 2 + float(rng.uniform(40, 120)) + width / 2
        out.append({"at": at, "width": width, "avenue": avenue, "median": median})
    return out


def _split(rng: np.random.Generator, length: float) -> list[tuple[float, float]]:
    """Cut [0, length] metres into 1+ pieces of about 15-60 m; returns (start, end) pairs."""
    lo, hi = max(1, math.ceil(length / 60)), max(1, math.floor(length / 15))
    n = int(rng.integers(lo, max(lo, hi) + 1))
    sizes = np.full(n, length / n) * rng.uniform(0.75, 1.25, n)
    edges = np.concatenate([[0.0], np.cumsum(sizes / sizes.sum() * length)])
    return list(zip(edges[:-1], edges[1:]))


class _Frame:
    """The rotated grid frame: (u, v) metres about the image centre, u along `theta`."""

    def __init__(self, h: int, w: int, px: float, theta: float):
        self.h, self.w, self.px, self.c, self.s = h, w, px, math.cos(theta), math.sin(theta)
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        x0, y0 = (xx - w / 2) / px, (yy - h / 2) / px
        self.u = x0 * self.c + y0 * self.s
        self.v = -x0 * self.s + y0 * self.c

    def to_image(self, uv: np.ndarray) -> np.ndarray:
        """(..., 2) u, v metres to x, y pixels."""
        u, v = uv[..., 0], uv[..., 1]
        x = self.w / 2 + (u * self.c - v * self.s) * self.px
        y = self.h / 2 + (u * self.s + v * self.c) * self.px
        return np.stack([x, y], axis=-1)

    def rect(self, u0: float, v0: float, u1: float, v1: float) -> np.ndarray:
        """An axis-aligned rectangle of the grid frame as an OpenCV polygon (sub-pixel int32)."""
        uv = np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]])
        return np.round(self.to_image(uv) * _ONE).astype(np.int32).reshape(-1, 1, 2)

    def box(self, cu: float, cv: float, along_u: float, along_v: float) -> np.ndarray:
        return self.rect(cu - along_u / 2, cv - along_v / 2, cu + along_u / 2, cv + along_v / 2)

    def visible(self, u0: float, v0: float, u1: float, v1: float) -> bool:
        xy = self.to_image(np.array([[u0, v0], [u1, v0], [u1, v1], [u0, v1]]))
        return bool(xy[:, 0].max() >= 0 and xy[:, 0].min() < self.w and xy[:, 1].max() >= 0 and xy[:, 1].min() < self.h)

    def fill(self, polys: list, value: int = 1) -> np.ndarray:
        layer = np.zeros((self.h, self.w), np.uint8)
        if polys:
            cv2.fillPoly(layer, polys, value, lineType=cv2.LINE_8, shift=_SHIFT)
        return layer

    def discs(self, centres: list, radii: list) -> np.ndarray:
        layer = np.zeros((self.h, self.w), np.uint8)
        if centres:
            xy = self.to_image(np.array(centres, float))
            for (x, y), r in zip(xy, radii):
                cv2.circle(layer, (int(round(x * _ONE)), int(round(y * _ONE))), max(_ONE, int(r * self.px * _ONE)), 1, -1, shift=_SHIFT)
        return layer.astype(bool)


def _street_bands(f: _Frame, streets: list[dict], coord: np.ndarray, along: np.ndarray, marking: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(street, median) bool masks of one direction's streets (`coord` the across coordinate of the
    pixels, metres); lane lines drawn into `marking` (dashes 3 m on, 3 m off, 0.3 m or at least a pixel wide)."""
    street = np.zeros(coord.shape, bool)
    median = np.zeros(coord.shape, bool)
    dash = np.mod(along, 6.0) < 3.0
    line = max(0.15, 0.5 / f.px)
    for s in streets:
        d = coord - s["at"]
        band = np.abs(d) < s["width"] / 2
        if not band.any():
            continue
        street |= band
        if s["median"] > 0:
            median |= np.abs(d) < s["median"] / 2
        if s["avenue"]:  # lanes 3.5 m wide out from the centre (or the median)
            inner = s["median"] / 2 if s["median"] > 0 else 0.0
            offsets = np.arange(inner + 3.5, s["width"] / 2 - 2.0, 3.5)
            for o in offsets:
                marking[(np.abs(np.abs(d) - o) < line) & dash & band] = 1
            if s["median"] == 0:
                marking[(np.abs(d) < line)] = 1  # a solid centre line
        else:
            marking[(np.abs(d) < line) & dash & band] = 1
    return street, median


@dataclass
class _Plan:
    """What the block and street passes of `downtown_layout` place, as polygons and points of the
    grid frame (metres), before anything is painted."""

    bld_polys: dict[tuple[int, bool], list] = field(default_factory=dict)  # (class, turned) -> polygons
    court_polys: list = field(default_factory=list)
    pool_polys: list = field(default_factory=list)
    lot_polys: list = field(default_factory=list)
    yard_polys: list = field(default_factory=list)
    stall_lines: list = field(default_factory=list)
    collapsed_polys: list = field(default_factory=list)
    cars: list = field(default_factory=list)  # (u, v, along_u, along_v)
    tree_c: list = field(default_factory=list)
    tree_r: list = field(default_factory=list)


def downtown_layout(height: int, width: int, *, seed: int, gsd_m: float = 0.25) -> Layout:
    """A dense city centre (module docstring): a rotated street grid of avenues and narrow streets,
    blocks of large flat-roofed buildings, parking lots, a plaza or park, collapsed blocks with
    rubble on the street, cars, street trees, flooded streets in some scenes, light haze.

    Args:
        height, width: image size in pixels (at least 16 each).
        seed: random seed; the same seed gives the same city in metres at any `gsd_m`.
        gsd_m: ground sampling distance in metres per pixel (> 0); all lengths above are metres.
    Returns:
        `layouts.Layout` (mask, paved-road hint, lane markings, building angles; no fields).
    """
    _check(height, width, gsd_m)
    rng = np.random.default_rng([seed, 0xD0C7])
    car_rng, tree_rng, flood_rng = (np.random.default_rng([seed, 0xD0C7, k]) for k in (1, 2, 3))
    h, w, px = height, width, 1.0 / gsd_m
    theta = float(rng.uniform(0, math.pi / 2))
    f = _Frame(h, w, px, theta)
    mask, road, marking, angle = _canvas(h, w)
    half_m = math.hypot(h, w) / 2 / px + 5
    u_streets, v_streets = _streets(rng, half_m), _streets(rng, half_m)  # at fixed u (running along v), at fixed v

    # streets and medians
    su, mu = _street_bands(f, u_streets, f.u, f.v, marking)
    sv, mv = _street_bands(f, v_streets, f.v, f.u, marking)
    street = su | sv
    crossing = su & sv
    marking[crossing] = 0
    median = (mu | mv) & ~crossing
    road[street & ~median] = 1

    plan = _Plan()
    _place_blocks(rng, car_rng, f, u_streets, v_streets, plan)
    _street_life(car_rng, tree_rng, u_streets, v_streets, half_m, plan)
    lot = _paint_plan(f, plan, theta, mask, road, marking, angle, street)
    # rubble from collapsed blocks onto pavement and street
    if plan.collapsed_polys:
        from semcov.perception.render import smooth_noise

        ruin = f.fill(plan.collapsed_polys)
        dist = cv2.distanceTransform((1 - ruin).astype(np.uint8), cv2.DIST_L2, 3) / px
        reach = float(rng.uniform(3, 9)) * (1 + 0.6 * smooth_noise(flood_rng, h, w, 3 * px))
        mask[(dist < reach) & (mask == CLEAR)] = BLOCKED
    # trees (crowns may overhang the street), then vehicles on free paved ground
    mask[f.discs(plan.tree_c, plan.tree_r) & (mask == CLEAR)] = TREE
    polys = [f.box(*c) for c in plan.cars]
    vehicles = f.fill(polys).astype(bool) & (mask == CLEAR) & road.astype(bool)
    mask[vehicles] = VEHICLE
    # flooded streets (water on street and open ground of low areas), light haze
    if flood_rng.random() < 0.35:
        _flood(flood_rng, mask, h, w, px, float(flood_rng.uniform(0.03, 0.15)), np.isin(mask, (CLEAR, BLOCKED)) & (street | lot))
    _haze(flood_rng, mask, h, w, px, float(flood_rng.uniform(0.0, 0.02)))
    return _finish(mask, road.astype(bool), marking, angle)


def _place_blocks(rng: np.random.Generator, car_rng: np.random.Generator, f: _Frame, u_streets: list[dict],
                  v_streets: list[dict], plan: _Plan) -> None:
    """Blocks between the streets: a pavement margin, then parcels of buildings, parking lots and
    yards (`_place_parcels`); one plaza or park (`_place_special`) in about 60 % of scenes."""
    collapse_p = float(rng.uniform(0.05, 0.3)) if rng.random() < 0.7 else 0.0
    damage_p = rng.dirichlet((6.0, 1.0, 1.0, 0.5))  # intact buildings dominate
    special_done = rng.random() > 0.6  # a plaza or park in about 60% of scenes
    blocks = []
    for a, b in zip(u_streets[:-1], u_streets[1:]):
        for c, d in zip(v_streets[:-1], v_streets[1:]):
            blocks.append((a["at"] + a["width"] / 2, c["at"] + c["width"] / 2, b["at"] - b["width"] / 2, d["at"] - d["width"] / 2))
    for u0, v0, u1, v1 in blocks:
        walk = float(rng.uniform(2, 5))
        u0, v0, u1, v1 = u0 + walk, v0 + walk, u1 - walk, v1 - walk
        kind_draw, collapsed = rng.random(), rng.random() < collapse_p
        if not f.visible(u0, v0, u1, v1):
            continue
        if not special_done and kind_draw < 0.25:
            special_done = True
            _place_special(rng, f, (u0, v0, u1, v1), plan)
            continue
        _place_parcels(rng, car_rng, f, (u0, v0, u1, v1), collapsed, damage_p, plan)


def _place_special(rng: np.random.Generator, f: _Frame, block: tuple[float, float, float, float], plan: _Plan) -> None:
    """A plaza (paved, a fountain, trees along the edges) or a park (open land, tree clumps, two
    paved paths across) filling `block` (u0, v0, u1, v1 metres)."""
    u0, v0, u1, v1 = block
    cu, cv = (u0 + u1) / 2, (v0 + v1) / 2
    if rng.random() < 0.5:  # plaza: paved, fountain, trees along the edges
        plan.lot_polys.append(f.rect(u0, v0, u1, v1))
        if rng.random() < 0.6:
            plan.pool_polys.append(f.box(cu, cv, *rng.uniform(5, 12, 2)))
        step = float(rng.uniform(7, 11))
        for uu in np.arange(u0 + 3, u1 - 2, step):
            plan.tree_c += [(uu, v0 + 3), (uu, v1 - 3)]
            plan.tree_r += [float(rng.uniform(2, 3.5)), float(rng.uniform(2, 3.5))]
    else:  # park: open land, tree clumps, two paved paths across
        pw = float(rng.uniform(2, 4))
        plan.yard_polys.append(f.rect(u0, v0, u1, v1))
        plan.lot_polys += [f.rect(u0, cv - pw / 2, u1, cv + pw / 2), f.rect(cu - pw / 2, v0, cu + pw / 2, v1)]
        for _ in range(int(rng.integers(6, 16))):
            tc = rng.uniform([u0, v0], [u1, v1])
            for _ in range(int(rng.integers(1, 5))):
                plan.tree_c.append(tuple(tc + rng.normal(0, 3, 2)))
                plan.tree_r.append(float(rng.uniform(2, 4.5)))
        if rng.random() < 0.4:
            plan.pool_polys.append(f.box(*rng.uniform([u0 + 10, v0 + 10], [max(u0 + 10, u1 - 10), max(v0 + 10, v1 - 10)]),
                                         *rng.uniform(6, 15, 2)))


def _place_parcels(rng: np.random.Generator, car_rng: np.random.Generator, f: _Frame,
                   block: tuple[float, float, float, float], collapsed: bool, damage_p: np.ndarray, plan: _Plan) -> None:
    """Cut `block` (u0, v0, u1, v1 metres) into parcels: surface parking lots (stalls, parked cars),
    small yards, or buildings (of a collapsed block: destroyed; else damage drawn from `damage_p`),
    some with a courtyard or a rooftop pool."""
    u0, v0, u1, v1 = block
    for pu0, pu1 in _split(rng, u1 - u0):
        for pv0, pv1 in _split(rng, v1 - v0):
            gap = float(rng.uniform(0.5, 2.0))
            a0, a1, b0, b1 = u0 + pu0 + gap / 2, u0 + pu1 - gap / 2, v0 + pv0 + gap / 2, v0 + pv1 - gap / 2
            use = rng.random()
            lu, lv = a1 - a0, b1 - b0
            if use < 0.1 and not collapsed and min(lu, lv) > 14:  # surface parking lot
                _parking_lot(rng, car_rng, f, (a0, b0, a1, b1), plan)
                continue
            if use < 0.15:  # a small yard of open land
                plan.yard_polys.append(f.rect(a0, b0, a1, b1))
                continue
            cls = int(rng.choice((B_TOTAL, B_MAJOR), p=(0.8, 0.2))) if collapsed else int(rng.choice((B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL), p=damage_p))
            poly = f.rect(a0, b0, a1, b1)
            plan.bld_polys.setdefault((cls, lv > lu), []).append(poly)
            if collapsed:
                plan.collapsed_polys.append(poly)
            elif min(lu, lv) > 30 and rng.random() < 0.35:  # a courtyard
                t = float(rng.uniform(0.25, 0.35))
                plan.court_polys.append(f.rect(a0 + t * lu, b0 + t * lv, a1 - t * lu, b1 - t * lv))
            elif min(lu, lv) > 20 and rng.random() < 0.04:  # a rooftop pool
                plan.pool_polys.append(f.box((a0 + a1) / 2, (b0 + b1) / 2, *rng.uniform(3, 8, 2)))


def _parking_lot(rng: np.random.Generator, car_rng: np.random.Generator, f: _Frame,
                 parcel: tuple[float, float, float, float], plan: _Plan) -> None:
    """A surface parking lot on `parcel` (a0, b0, a1, b1 metres): double rows of 5.5 m stalls with
    6 m aisles, a share of them holding a car."""
    a0, b0, a1, b1 = parcel
    lu, lv = a1 - a0, b1 - b0
    plan.lot_polys.append(f.rect(a0, b0, a1, b1))
    fill = float(rng.uniform(0.3, 0.9))
    rows_along_u = lu >= lv
    la, lc = (lu, lv) if rows_along_u else (lv, lu)  # along the rows, across them
    for r0 in np.arange(1.0, lc - 5.0, 17.0):  # double rows of 5.5 m stalls, 6 m aisles
        for row in (r0, r0 + 5.5):  # back to back, then the aisle
            if row + 5.5 > lc - 1.0:
                continue
            for k in np.arange(1.5, la - 2.6, 2.6):
                du0, dv0, du1, dv1 = (k, row, k, row + 5.5) if rows_along_u else (row, k, row + 5.5, k)
                plan.stall_lines.append((a0 + du0, b0 + dv0, a0 + du1, b0 + dv1))
                if car_rng.random() < fill:
                    cu_, cv_ = k + 1.3, row + 2.75
                    if rows_along_u:
                        plan.cars.append((a0 + cu_, b0 + cv_, 1.9, 4.5))
                    else:
                        plan.cars.append((a0 + cv_, b0 + cu_, 4.5, 1.9))


def _street_life(car_rng: np.random.Generator, tree_rng: np.random.Generator, u_streets: list[dict], v_streets: list[dict],
                 half_m: float, plan: _Plan) -> None:
    """Parked cars along the kerbs, cars in the lanes, street trees on medians and pavements."""
    for streets, across_u in ((u_streets, True), (v_streets, False)):
        for s in streets:
            length = np.arange(-half_m, half_m, 6.0)
            occupied = car_rng.random((2, len(length))) < car_rng.uniform(0.1, 0.6)
            lanes = car_rng.random(len(length)) < car_rng.uniform(0.02, 0.15)
            lane_side = car_rng.choice((-1.0, 1.0), len(length))
            for side_i, side in enumerate((-1.0, 1.0)):
                off = s["at"] + side * (s["width"] / 2 - 1.3)
                for t in length[occupied[side_i]]:
                    plan.cars.append((off, t, 1.9, 4.5) if across_u else (t, off, 4.5, 1.9))
            for t, sd in zip(length[lanes], lane_side[lanes]):
                off = s["at"] + sd * (max(s["median"] / 2, 0) + (s["width"] / 2 - max(s["median"] / 2, 0)) * 0.55)
                plan.cars.append((off, t + 3, 1.9, 4.5) if across_u else (t + 3, off, 4.5, 1.9))
            if s["median"] > 0 or tree_rng.random() < 0.2:
                spacing = float(tree_rng.uniform(8, 12))
                offs = [0.0] if s["median"] > 0 else [-s["width"] / 2 - 1.5, s["width"] / 2 + 1.5]
                for o in offs:
                    for t in np.arange(-half_m, half_m, spacing).tolist():
                        plan.tree_c.append((s["at"] + o, t) if across_u else (t, s["at"] + o))
                        plan.tree_r.append(float(tree_rng.uniform(1.8, 3.2)))


def _paint_plan(f: _Frame, plan: _Plan, theta: float, mask: np.ndarray, road: np.ndarray, marking: np.ndarray,
                angle: np.ndarray, street: np.ndarray) -> np.ndarray:
    """Paint the plan into the layers (in place): lots and plazas paved, buildings, courtyards and
    yards open land, stall lines, block margins paved, pools. Returns the lots' bool mask."""
    lot = f.fill(plan.lot_polys).astype(bool)
    road[lot] = 1
    for (cls, turned), polys in plan.bld_polys.items():
        inside = f.fill(polys).astype(bool)
        mask[inside] = cls
        angle[inside] = theta + (math.pi / 2 if turned else 0.0)
    open_land = (f.fill(plan.court_polys) | f.fill(plan.yard_polys)).astype(bool)
    mask[open_land] = CLEAR
    for x0, y0, x1, y1 in plan.stall_lines:
        p = f.to_image(np.array([[x0, y0], [x1, y1]])) * _ONE
        cv2.line(marking, tuple(int(q) for q in np.round(p[0])), tuple(int(q) for q in np.round(p[1])), 1,
                 thickness=max(1, int(round(0.12 * f.px))), shift=_SHIFT)
    # walkway off streets and lots: pavement too (blocks' margins)
    building = np.isin(mask, (B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL))
    margin = ~street & ~building & ~open_land & ~lot
    road[margin] = 1
    mask[f.fill(plan.pool_polys).astype(bool)] = POOL
    return lot
