"""Synthetic top-down aerial imagery with exact pixel labels.

`render_aerial(mask, seed=, gsd_m=)` paints an RGB image for any label mask of the default taxonomy
(ids 0..9, anything else unlabelled): asphalt roads and grass / sand / bare-soil land for class 6,
debris-strewn roads, muddy flood water vs. bright pools with a coping rim, tree crowns, roofs with a
ridge, blue tarps and holes for the damage levels, rubble for destroyed buildings, coloured vehicles,
cast shadows, haze over unlabelled patches, illumination / colour jitter and sensor noise. Texture
sizes are given in metres and converted with the ground sampling distance (GSD, metres per pixel),
so one scene renders consistently at any resolution. `materials="real"` swaps the tile-map look
for realistic roof and road materials (`layouts` supplies the layouts that go with it). The label
of every pixel is the mask's label: shadows and noise change the appearance, never the class.

`render_scene(height, width, seed=, gsd_m=)` draws a scene with `semcov.maps.scenes.generate_mask` at a
layout scale of `cell_m` metres per scene cell and renders it. Two style options widen the look
beyond the training renders (issue 14): `water_style="clean"` paints water blue-green and bright
with glints instead of muddy olive, and `warp_m > 0` bends the whole layout with a smooth
displacement field (roads curve, footprints become irregular; labels warp with the image). Everything is seeded and vectorised
(numpy / OpenCV); no per-pixel Python loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from semcov.core.errors import SemcovError
from semcov.maps.scenes import SceneParams, generate_mask

WATER, B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL, VEHICLE, CLEAR, BLOCKED, TREE, POOL = range(10)
BUILDINGS = (B_NONE, B_MEDIUM, B_MAJOR, B_TOTAL)

ROOF_COLORS = np.array(
    [(150, 150, 150), (120, 70, 55), (175, 150, 120), (85, 85, 90), (110, 125, 140), (190, 185, 175), (140, 95, 70)],
    dtype=np.float32,
)
CAR_COLORS = np.array(
    [(235, 235, 235), (25, 25, 30), (170, 30, 30), (175, 178, 182), (30, 60, 140), (90, 90, 95), (200, 180, 60)],
    dtype=np.float32,
)
DEBRIS_COLORS = np.array(
    [(150, 140, 125), (110, 80, 55), (210, 205, 195), (70, 60, 50), (165, 120, 80), (125, 125, 120)], dtype=np.float32
)


def smooth_noise(rng: np.random.Generator, h: int, w: int, sigma_px: float) -> np.ndarray:
    """(h, w) float32 Gaussian-correlated noise with correlation length `sigma_px` pixels, unit std."""
    sigma_px = max(float(sigma_px), 0.3)
    k = max(1, int(sigma_px / 3))
    small = rng.standard_normal((h // k + 3, w // k + 3)).astype(np.float32)
    small = cv2.GaussianBlur(small, (0, 0), sigmaX=sigma_px / k)
    field = cv2.resize(small, (w + 3 * k, h + 3 * k), interpolation=cv2.INTER_LINEAR)[k : k + h, k : k + w]
    return (field - field.mean()) / (field.std() + 1e-6)


def _components(binary: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """4-connected components: (count incl. background 0, labels, stats, centroids)."""
    n, labels, stats, cents = cv2.connectedComponentsWithStats(binary.astype(np.uint8), connectivity=4)
    return n, labels, stats, cents


def _mix(base: np.ndarray, color: np.ndarray, where: np.ndarray, alpha: float | np.ndarray = 1.0) -> None:
    """In place: base[where] = (1 - alpha) * base + alpha * color (color: (3,) or (N, 3) for the N selected)."""
    a = np.asarray(alpha)[..., None] if isinstance(alpha, np.ndarray) and alpha.ndim > 0 else alpha
    base[where] = (1 - a) * base[where] + a * color


@dataclass(frozen=True)
class AerialStyle:
    """How `render_aerial` paints (not what): the looks its options choose.

    shadows: cast building / tree / vehicle shadows away from a random sun azimuth.
    sensor_noise: add illumination jitter, slight blur and Gaussian sensor noise.
    water_style: "muddy" (olive flood water, the default and the training style) or "clean"
        (blue-green, brighter, with sun glints).
    materials: "tile" (flat pastel roofs and uniform asphalt: the grid family's look) or "real"
        (per-roof materials: clay tiles, shingles, corrugated or painted metal, flat gravel roofs
        with rooftop units; darker, varied asphalt with kerbs; broader lawn and soil colours),
        drawn from a generator of their own so "tile" renders stay as they were.
    """

    shadows: bool = True
    sensor_noise: bool = True
    water_style: str = "muddy"
    materials: str = "tile"


@dataclass(frozen=True)
class LayoutHints:
    """Per-pixel layers of a drawn layout that `render_aerial` paints by (each optional, (H, W) in
    the mask's pixel frame; `layouts.Layout.hints()` gives a layout's).

    road_mask: bool, where class-6 pixels are paved road rather than land (default: detected as
        full-length bands free of buildings / trees, which only works for straight grids).
    marking: bool, lane markings painted (white or yellow) on class-6 road pixels.
    building_angle: float radians, each building pixel's footprint direction
        (`layouts.Layout.angle`); roof ridges and material stripes follow it (default 0).
    fields: integer agricultural parcel ids (`layouts.Layout.fields`; 0 not a field). Class-6
        pixels off the road that lie in a parcel get that parcel's crop look: green crop rows,
        yellow stubble, brown ploughed furrows, pale bare soil or meadow, with rows 0.5-1.5 m apart
        along the parcel's long axis and low-frequency variation over tens of metres; drawn from a
        generator of their own, so renders without `fields` stay as they were.
    """

    road_mask: np.ndarray | None = None
    marking: np.ndarray | None = None
    building_angle: np.ndarray | None = None
    fields: np.ndarray | None = None


@dataclass
class _Canvas:
    """The state the painting stages of `render_aerial` share, in the order they draw from `rng`."""

    rng: np.random.Generator
    m: np.ndarray  # (H, W) int16 labels
    px: float  # pixels per metre
    img: np.ndarray  # (H, W, 3) float32, painted in place
    fine: np.ndarray  # (H, W, 1) fine texture noise
    grain: np.ndarray  # (H, W, 1) per-pixel grain
    seed: int
    road_like: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    road: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3), np.float32))
    land: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3), np.float32))
    mat: np.random.Generator | None = None  # the "real" materials' own generator

    @property
    def hw(self) -> tuple[int, int]:
        return self.m.shape[0], self.m.shape[1]

    def noise(self, sigma_m: float) -> np.ndarray:
        """`smooth_noise` of the canvas's size at a correlation length of `sigma_m` metres."""
        h, w = self.hw
        return smooth_noise(self.rng, h, w, sigma_m * self.px)


def render_aerial(
    mask: np.ndarray,
    *,
    seed: int,
    gsd_m: float = 0.25,
    style: AerialStyle = AerialStyle(),
    hints: LayoutHints = LayoutHints(),
) -> np.ndarray:
    """Render a top-down RGB image of a label mask.

    Args:
        mask: (H, W) integer labels of the default taxonomy; values outside 0..9 are unlabelled
            and drawn as haze / smoke (an occlusion).
        seed: random seed for colours, textures, sun direction and noise.
        gsd_m: ground sampling distance in metres per pixel (> 0).
        style: shadows, sensor noise, water style and materials (`AerialStyle`).
        hints: a drawn layout's road, lane-marking, building-direction and field layers
            (`LayoutHints`; default none: roads detected as straight bands).
    Returns:
        (H, W, 3) uint8 RGB image.

    The painting runs in stages (ground, debris, water and pools, trees, buildings, vehicles,
    haze, shadows, camera), each drawing from one seeded generator in this order, so a seed gives
    the same image bit for bit.
    """
    if style.materials not in ("tile", "real"):
        raise SemcovError(f"render.materials: expected 'tile' or 'real', got {style.materials!r}")
    if style.water_style not in ("muddy", "clean"):
        raise SemcovError(f"render.water_style: expected 'muddy' or 'clean', got {style.water_style!r}")
    mask = np.asarray(mask)
    if mask.ndim != 2 or mask.size == 0 or not np.issubdtype(mask.dtype, np.integer):
        raise SemcovError(f"render: expected a non-empty 2-D integer label mask, got shape {mask.shape} dtype {mask.dtype}")
    if not gsd_m > 0:
        raise SemcovError(f"render: gsd_m must be positive (metres per pixel), got {gsd_m}")
    rng = np.random.default_rng(seed)
    h, w = mask.shape
    px = 1.0 / gsd_m  # pixels per metre
    img = np.zeros((h, w, 3), dtype=np.float32)
    fine = smooth_noise(rng, h, w, 0.15 * px)[..., None]
    grain = rng.standard_normal((h, w, 1)).astype(np.float32)
    c = _Canvas(rng=rng, m=mask.astype(np.int16), px=px, img=img, fine=fine, grain=grain, seed=seed)
    _paint_ground(c, style, hints)
    _paint_blocked(c)
    _paint_water(c, style.water_style)
    _paint_trees(c)
    _paint_buildings(c, style, hints)
    _paint_vehicles(c)
    _paint_haze(c)
    if style.shadows:
        _cast_shadows(c)
    if style.sensor_noise:
        c.img = _camera(c)
    return np.clip(c.img, 0, 255).astype(np.uint8)


def _paint_ground(c: _Canvas, style: AerialStyle, hints: LayoutHints) -> None:
    """Class 6: roads (full-length bands free of buildings / trees, or `hints.road_mask`) vs.
    grass, sand and soil; crop parcels and lane markings from the hints."""
    rng, m, px, fine, grain = c.rng, c.m, c.px, c.fine, c.grain
    h, w = c.hw
    solid = np.isin(m, (*BUILDINGS, TREE, POOL))
    if hints.road_mask is not None:
        road_like = np.asarray(hints.road_mask, bool)
        if road_like.shape != m.shape:
            raise SemcovError(f"render.road_mask: shape {road_like.shape} differs from the mask's {m.shape}")
    else:
        road_like = ~np.asarray(solid.any(axis=1))[:, None] | ~np.asarray(solid.any(axis=0))[None, :]
    road_like = road_like & np.isin(m, (CLEAR, BLOCKED, VEHICLE, WATER))
    land_field = smooth_noise(rng, h, w, 6.0 * px)
    grass = np.array((95, 135, 65), np.float32) + rng.uniform(-15, 15, 3)
    sand = np.array((200, 185, 150), np.float32) + rng.uniform(-15, 15, 3)
    soil = np.array((145, 120, 90), np.float32) + rng.uniform(-15, 15, 3)
    t = np.clip(land_field * 0.8 + rng.uniform(-0.6, 0.6), -1, 1)[..., None]
    land = np.where(t < 0, grass * (-t) + soil * (1 + t), soil * (1 - t) + sand * t)
    land = land * (1 + 0.08 * smooth_noise(rng, h, w, 0.6 * px)[..., None]) + 10 * fine
    asphalt = np.float32(rng.uniform(95, 135)) * np.array((1.0, 1.0, 1.02), np.float32)
    road = asphalt + 6 * fine + 4 * grain + 6 * smooth_noise(rng, h, w, 2.0 * px)[..., None]
    clear = m == CLEAR
    if style.materials == "real":
        c.mat = np.random.default_rng([c.seed, 0x4EA1])
        road, land = _real_ground(c.mat, h, w, px, road_like, fine, grain)
    c.img[clear] = np.where(road_like[clear][:, None], road[clear], land[clear])
    if hints.fields is not None:
        parcel = np.asarray(hints.fields)
        if parcel.shape != m.shape or not np.issubdtype(parcel.dtype, np.integer):
            raise SemcovError(f"render.fields: expected integer parcel ids of the mask's shape {m.shape}, got "
                              f"{parcel.shape} {parcel.dtype}")
        crop = clear & ~road_like & (parcel > 0)
        if crop.any():
            c.img[crop] = _crops(np.random.default_rng([c.seed, 0xC409]), parcel, crop, px, fine, grain)
    if hints.marking is not None:
        paint = np.asarray(hints.marking, bool) & clear & road_like
        yellow = np.random.default_rng([c.seed, 0x3A4C]).random() < 0.4
        tone = np.array((225, 190, 60) if yellow else (235, 235, 228), np.float32)
        _mix(c.img, tone, paint, 0.85)
    c.road_like, c.road, c.land = road_like, road, land


def _paint_blocked(c: _Canvas) -> None:
    """Class 7: roads blocked by debris (chunky mix of wood, concrete, mud over asphalt / soil)."""
    blocked = c.m == BLOCKED
    if blocked.any():
        idx = (c.noise(0.25) * 1.6 + 3).astype(int) % len(DEBRIS_COLORS)
        debris = DEBRIS_COLORS[idx] * (1 + 0.15 * c.noise(0.1)[..., None]) + 8 * c.grain
        cover = np.clip(0.75 + 0.35 * c.noise(0.4), 0, 1)[..., None]
        base = np.where(c.road_like[..., None], c.road, c.land)
        c.img[blocked] = (cover * debris + (1 - cover) * base)[blocked]


def _paint_water(c: _Canvas, water_style: str) -> None:
    """Class 0: flood water (muddy, smooth; or clean with glints) and class 9: pools (bright, with a coping rim)."""
    rng, px, grain = c.rng, c.px, c.grain
    water = c.m == WATER
    if water.any():
        muddy = np.array((105, 95, 70), np.float32) + rng.uniform(-18, 18, 3)
        ripple = 4 * c.noise(0.5) + 8 * c.noise(5)
        if water_style == "clean":
            tone = np.array((45, 115, 135), np.float32) + rng.uniform(-20, 20, 3)
            depth = np.minimum(cv2.distanceTransform(water.astype(np.uint8), cv2.DIST_L2, 3) / (4.0 * px), 1.0)[..., None]
            body = tone * (1.15 - 0.3 * depth) + ripple[..., None]
            glint = np.clip(c.noise(0.3) - 2.0, 0, None)[..., None] * 60
            c.img[water] = (body + glint + 2 * grain)[water]
        else:
            c.img[water] = (muddy + ripple[..., None] + 2 * grain)[water]
    pool = c.m == POOL
    if pool.any():
        blue = np.array((55, 170, 215), np.float32) + rng.uniform(-20, 20, 3)
        inner = cv2.distanceTransform(pool.astype(np.uint8), cv2.DIST_L2, 3) > 0.35 * px
        c.img[pool] = np.array((205, 205, 198), np.float32) + 4 * grain[pool]
        c.img[inner] = (blue + 6 * c.noise(0.4)[..., None] + 2 * grain)[inner]


def _paint_trees(c: _Canvas) -> None:
    """Class 8: tree crowns, darker at the rim, leafy texture."""
    tree = c.m == TREE
    if tree.any():
        leaf = np.array((55, 100, 40), np.float32) + c.rng.uniform(-12, 12, 3)
        depth = np.minimum(cv2.distanceTransform(tree.astype(np.uint8), cv2.DIST_L2, 3) / (1.2 * c.px), 1.0)[..., None]
        crowns = leaf * (0.7 + 0.35 * depth) * (1 + 0.18 * c.noise(0.3)[..., None])
        c.img[tree] = (crowns + 5 * c.grain)[tree]


def _paint_buildings(c: _Canvas, style: AerialStyle, hints: LayoutHints) -> None:
    """Classes 1..4: buildings, one roof colour and ridge per footprint, damage drawn on top."""
    rng, m, px, fine, grain, img = c.rng, c.m, c.px, c.fine, c.grain, c.img
    h, w = c.hw
    building = np.isin(m, BUILDINGS)
    if not building.any():
        return
    key = np.where(building, m, 0).astype(np.int32)
    # split footprints where damage level changes so each level gets its own roof
    n2, labels2, stats2, cents2 = _components_by_value(key, building)
    roof_rgb = ROOF_COLORS[rng.integers(0, len(ROOF_COLORS), n2)] + rng.uniform(-18, 18, (n2, 3)).astype(np.float32)
    wide = stats2[:, cv2.CC_STAT_WIDTH] >= stats2[:, cv2.CC_STAT_HEIGHT]
    yy, xx = np.mgrid[0:h, 0:w]
    side = np.where(wide[labels2], yy < cents2[labels2, 1], xx < cents2[labels2, 0])
    light = rng.uniform(1.05, 1.15)
    shade = np.where(side, light, 2.0 - light)[..., None]
    roof = roof_rgb[labels2] * shade * (1 + 0.05 * fine) + 3 * grain
    edge = cv2.distanceTransform(building.astype(np.uint8), cv2.DIST_L2, 3) < 0.25 * px
    roof = np.where(edge[..., None], roof * 0.8, roof)
    img[building] = roof[building]
    if style.materials == "real":
        assert c.mat is not None  # made by _paint_ground
        ang = np.zeros((h, w), np.float32) if hints.building_angle is None else np.asarray(hints.building_angle, np.float32)
        img[building] = _real_roofs(c.mat, labels2, n2, cents2, ang, px, fine, grain)[building]
    debris_idx = (c.noise(0.2) * 1.8 + 3).astype(int) % len(DEBRIS_COLORS)
    rubble = DEBRIS_COLORS[debris_idx] * (1 + 0.25 * c.noise(0.08)[..., None]) + 12 * grain
    patches = c.noise(0.8)
    medium = m == B_MEDIUM
    if medium.any():  # blue tarps and missing shingles over an intact roof
        tarp = medium & (patches > 1.0)
        img[tarp] = (np.array((45, 95, 185), np.float32) + rng.uniform(-15, 15, 3) + 5 * grain[tarp])
        spots = medium & (c.noise(0.2) > 1.5)
        _mix(img, np.array((60, 50, 45), np.float32), spots, 0.7)
    major = m == B_MAJOR
    if major.any():  # half the roof gone: dark holes and exposed debris
        holes = major & (patches > -0.1)
        img[holes] = (0.55 * rubble)[holes]
        dark = major & (c.noise(0.3) > 0.9)
        _mix(img, np.array((30, 25, 22), np.float32), dark, 0.8)
    total = m == B_TOTAL
    if total.any():  # rubble pile
        img[total] = (rubble * (1.0 + 0.1 * c.noise(1.0)[..., None]))[total]


def _paint_vehicles(c: _Canvas) -> None:
    """Class 5: vehicles, one colour each, dark windscreen band across the middle."""
    vehicle = c.m == VEHICLE
    if not vehicle.any():
        return
    n, labels, stats, cents = _components(vehicle)
    body = CAR_COLORS[c.rng.integers(0, len(CAR_COLORS), n)] + c.rng.uniform(-10, 10, (n, 3)).astype(np.float32)
    c.img[vehicle] = body[labels[vehicle]] + 3 * c.grain[vehicle]
    yy, xx = np.nonzero(vehicle)
    lab = labels[yy, xx]
    wide = stats[lab, cv2.CC_STAT_WIDTH] >= stats[lab, cv2.CC_STAT_HEIGHT]
    rel = np.where(wide, np.abs(xx - cents[lab, 0]) / np.maximum(stats[lab, cv2.CC_STAT_WIDTH], 1),
                   np.abs(yy - cents[lab, 1]) / np.maximum(stats[lab, cv2.CC_STAT_HEIGHT], 1))
    glass = (rel > 0.12) & (rel < 0.26)
    c.img[yy[glass], xx[glass]] = np.array((35, 40, 50), np.float32)


def _paint_haze(c: _Canvas) -> None:
    """Unlabelled pixels: haze / smoke occluding the ground."""
    other = ~np.isin(c.m, np.arange(10))
    if other.any():
        haze = np.array((210, 210, 205), np.float32) + c.rng.uniform(-20, 10)
        c.img[other] = (haze + 10 * c.noise(1.5)[..., None] + 2 * c.grain)[other]


def _cast_shadows(c: _Canvas) -> None:
    """Cast shadows of buildings, trees and vehicles onto lower neighbouring surfaces, away from a
    random sun azimuth."""
    rng, m, px = c.rng, c.m, c.px
    h, w = c.hw
    other = ~np.isin(m, np.arange(10))
    tree = m == TREE
    azimuth = rng.uniform(0, 2 * math.pi)
    for cls_set, length_m, dark in (((*BUILDINGS,), rng.uniform(1.5, 3.5), 0.55), ((TREE,), rng.uniform(1.0, 2.0), 0.6),
                                     ((VEHICLE,), 0.5, 0.6)):
        caster = np.isin(m, cls_set).astype(np.uint8)
        if not caster.any():
            continue
        dx, dy = length_m * px * math.cos(azimuth), length_m * px * math.sin(azimuth)
        shifted = caster.copy()
        for f in (0.33, 0.66, 1.0):
            shift = np.array([[1, 0, f * dx], [0, 1, f * dy]], np.float32)
            shifted |= cv2.warpAffine(caster, shift, (w, h), flags=cv2.INTER_NEAREST)
        receivers = ~np.isin(m, (*BUILDINGS,)) if cls_set != (VEHICLE,) else np.isin(m, (CLEAR, BLOCKED, WATER))
        if cls_set == (TREE,):
            receivers &= ~tree
        in_shadow = (shifted > 0) & (caster == 0) & receivers & ~other
        c.img[in_shadow] *= dark


def _camera(c: _Canvas) -> np.ndarray:
    """Illumination, colour temperature, blur and sensor noise: the new (H, W, 3) float image."""
    rng = c.rng
    gain = rng.uniform(0.85, 1.15) * rng.uniform(0.94, 1.06, 3).astype(np.float32)
    img = c.img * gain + rng.uniform(-12, 12)
    sigma = rng.uniform(0.3, 0.9)
    img = cv2.GaussianBlur(img, (0, 0), sigmaX=sigma)
    img += rng.normal(0, rng.uniform(1.5, 5.0), img.shape).astype(np.float32)
    return img


ROOF_MATERIALS = ("clay_tile", "grey_shingle", "dark_shingle", "corrugated_metal", "flat_gravel", "painted_metal")


def _real_ground(rng: np.random.Generator, h: int, w: int, px: float, road_like: np.ndarray, fine: np.ndarray,
                 grain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(road, land) (H, W, 3) float images of the "real" materials: asphalt of a random age (dark
    and fresh to pale and patched) with concrete kerbs along the road edge; lawns, dry grass and soil."""
    asphalt = np.float32(rng.uniform(55, 125)) * rng.uniform(0.97, 1.03, 3).astype(np.float32)
    patch = smooth_noise(rng, h, w, 1.5 * px)[..., None]
    road = asphalt * (1 + 0.06 * patch) + 7 * fine + 6 * grain
    cracks = (np.abs(smooth_noise(rng, h, w, 0.4 * px)) < 0.04)[..., None]
    road = np.where(cracks, road * 0.7, road)
    kerb_m = float(rng.uniform(0.0, 1.5))
    if kerb_m > 0.2:
        edge = cv2.distanceTransform(road_like.astype(np.uint8), cv2.DIST_L2, 3) < kerb_m * px
        concrete = np.array((185, 182, 172), np.float32) + rng.uniform(-15, 15, 3).astype(np.float32)
        road = np.where(edge[..., None], concrete + 5 * fine + 4 * grain, road)
    lawn = np.array((rng.uniform(55, 110), rng.uniform(105, 150), rng.uniform(35, 70)), np.float32)
    dry = np.array((rng.uniform(140, 185), rng.uniform(135, 170), rng.uniform(80, 115)), np.float32)
    soil = np.array((rng.uniform(110, 160), rng.uniform(90, 130), rng.uniform(60, 95)), np.float32)
    a = np.clip(0.5 + 0.6 * smooth_noise(rng, h, w, 8.0 * px) + rng.uniform(-0.4, 0.4), 0, 1)[..., None]
    b = np.clip(0.5 + 0.6 * smooth_noise(rng, h, w, 3.0 * px) + rng.uniform(-0.6, 0.2), 0, 1)[..., None]
    land = (a * lawn + (1 - a) * dry) * (1 - 0.5 * b) + 0.5 * b * soil
    land = land * (1 + 0.12 * smooth_noise(rng, h, w, 0.4 * px)[..., None]) + 9 * fine + 4 * grain
    return road, land


CROPS = ("green_rows", "stubble", "ploughed", "bare_soil", "meadow")


def _crops(rng: np.random.Generator, parcel: np.ndarray, crop: np.ndarray, px: float, fine: np.ndarray,
           grain: np.ndarray) -> np.ndarray:
    """(N, 3) float colours of the N `crop` pixels: one crop (`CROPS`) per parcel id of `parcel`,
    rows along the parcel's long axis (from its pixel moments) spaced 0.5-1.5 m, a second base tone
    varying over about 15 m, sub-pixel rows fading out as a camera would average them."""
    h, w = parcel.shape
    lab = np.where(crop, parcel, 0).astype(np.int64)
    n = int(lab.max()) + 1
    yy, xx = np.nonzero(crop)
    p = lab[yy, xx]
    cnt = np.maximum(np.bincount(p, minlength=n), 1).astype(np.float64)
    mx, my = np.bincount(p, xx, n) / cnt, np.bincount(p, yy, n) / cnt
    dx, dy = xx - mx[p], yy - my[p]
    sxx, syy, sxy = (np.bincount(p, dx * dx, n) / cnt, np.bincount(p, dy * dy, n) / cnt, np.bincount(p, dx * dy, n) / cnt)
    axis = 0.5 * np.arctan2(2 * sxy, sxx - syy) + np.where(rng.random(n) < 0.25, np.pi / 2, 0.0) + rng.normal(0, 0.03, n)
    kind = rng.choice(len(CROPS), n, p=(0.3, 0.22, 0.22, 0.1, 0.16))
    base = np.array([(80, 125, 55), (205, 185, 120), (125, 95, 65), (190, 170, 135), (105, 140, 70)], np.float32)
    trough = np.array([(120, 100, 70), (170, 150, 95), (80, 60, 42), (170, 150, 118), (90, 120, 60)], np.float32)
    depth = np.array([0.7, 0.5, 0.8, 0.3, 0.0], np.float32)
    jitter = rng.uniform(0.88, 1.12, (n, 1)).astype(np.float32) * rng.uniform(0.94, 1.06, (n, 3)).astype(np.float32)
    top, low = base[kind] * jitter, trough[kind] * jitter
    period = rng.uniform(0.5, 1.5, n) * px  # pixels between rows
    fade = np.clip((period - 2.0) / 2.0, 0.0, 1.0)  # rows finer than the pixels blur into the base tone
    across = -dx * np.sin(axis[p]) + dy * np.cos(axis[p])
    rows = 0.5 + 0.5 * np.sin(2 * np.pi * across / period[p] + rng.uniform(0, 2 * np.pi, n)[p])
    t = (depth[kind] * fade)[p] * rows
    colour = top[p] * (1 - t[:, None]) + low[p] * t[:, None]
    patchy = smooth_noise(rng, h, w, 15.0 * px)[yy, xx]
    colour *= (1 + 0.08 * patchy + 0.05 * smooth_noise(rng, h, w, 2.0 * px)[yy, xx])[:, None]
    return colour + 6 * fine[yy, xx] + 4 * grain[yy, xx]


def _real_roofs(rng: np.random.Generator, labels: np.ndarray, n: int, cents: np.ndarray, angle: np.ndarray, px: float,
                fine: np.ndarray, grain: np.ndarray) -> np.ndarray:
    """(H, W, 3) float roof image of the "real" materials: one material per footprint component
    (`labels`, `n` components with centroids `cents`), ridges and stripes along `angle`."""
    h, w = labels.shape
    base = np.array([(165, 85, 60), (115, 115, 118), (62, 60, 64), (188, 192, 196), (172, 168, 158), (75, 110, 85)], np.float32)
    kind = rng.integers(0, len(ROOF_MATERIALS), n)
    colour = base[kind] * rng.uniform(0.85, 1.15, (n, 1)).astype(np.float32) + rng.uniform(-12, 12, (n, 3)).astype(np.float32)
    painted = kind == 5
    colour[painted] = np.array([(75, 110, 85), (140, 50, 45), (60, 80, 125)], np.float32)[rng.integers(0, 3, int(painted.sum()))]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    ca, sa = np.cos(angle), np.sin(angle)
    v = -(xx - cents[labels, 0]) * sa + (yy - cents[labels, 1]) * ca  # across the ridge, pixels
    k = kind[labels]
    period = np.where(k == 0, 0.33, np.where(k == 3, 0.18, np.where(k == 5, 0.45, 1.0))) * px
    stripes = np.where(np.isin(k, (0, 3, 5)), 0.12 * np.sin(2 * np.pi * v / np.maximum(period, 1.0)), 0.0)
    grainy = np.where(np.isin(k, (1, 2, 4)), 0.10 * smooth_noise(rng, h, w, 0.08 * px), 0.0)
    flat = k == 4
    light = float(rng.uniform(1.08, 1.2))
    shade = np.where(flat, 1.0, np.where(v < 0, light, 2.0 - light))
    roof = colour[labels] * (shade * (1 + stripes + grainy))[..., None] + 4 * fine + 3 * grain
    units = flat & (smooth_noise(rng, h, w, 0.5 * px) > 2.0)  # rooftop units on flat roofs
    roof[units] = roof[units] * 0.6 + 40
    return roof


def _components_by_value(key: np.ndarray, where: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """4-connected components of equal-valued regions of `key` inside `where` (background 0)."""
    # shift values apart so regions of different value never touch in the combined image
    labels = np.zeros(key.shape, np.int32)
    stats_all, cents_all, offset = [np.zeros((1, 5), np.int32)], [np.zeros((1, 2))], 1
    for value in np.unique(key[where]):
        n, lab, stats, cents = _components(where & (key == value))
        labels[lab > 0] = lab[lab > 0] + offset - 1
        stats_all.append(stats[1:])
        cents_all.append(cents[1:])
        offset += n - 1
    return offset, labels, np.concatenate(stats_all), np.concatenate(cents_all)


def render_scene(
    height: int,
    width: int,
    *,
    seed: int,
    gsd_m: float = 0.25,
    cell_m: float = 4.0,
    params: SceneParams = SceneParams(),
    water_style: str = "muddy",
    warp_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw a seeded scene and render it.

    Args:
        height, width: image size in pixels.
        seed: seed of the scene layout and of the rendering.
        gsd_m: ground sampling distance, metres per pixel.
        cell_m: metres per scene-generator cell; the scene's lengths (road width, building lot
            pitch, vehicle size) are given in these cells, so 4 m makes a car about 2 m x 4 m.
        params: scene content densities (`semcov.maps.scenes.SceneParams`).
        water_style: "muddy" or "clean" water (`render_aerial`).
        warp_m: amplitude in metres of a smooth displacement field (correlation length 25 m) that
            bends the layout before rendering; 0 keeps the straight grid. 4-8 m gives curved roads.
    Returns:
        (image (H, W, 3) uint8 RGB, mask (H, W) int16 labels, -1 unlabelled).
    """
    if height < 8 or width < 8:
        raise SemcovError(f"render: image size must be at least 8x8 pixels, got {height}x{width}")
    ppc = max(1, int(round(cell_m / gsd_m)))
    rows, cols = max(2, math.ceil(height / ppc)), max(2, math.ceil(width / ppc))
    mask = generate_mask(rows, cols, seed=seed, pixels_per_cell=ppc, params=params)[:height, :width]
    if mask.shape != (height, width):
        mask = cv2.resize(mask, (width, height), interpolation=cv2.INTER_NEAREST)
    road = None
    if warp_m > 0:
        solid = np.isin(mask, (*BUILDINGS, TREE, POOL))
        road = (~np.asarray(solid.any(axis=1))[:, None] | ~np.asarray(solid.any(axis=0))[None, :]).astype(np.uint8)
        rng = np.random.default_rng([seed, 0xC0B])
        px = 1.0 / gsd_m
        dx = smooth_noise(rng, height, width, 25.0 * px) * (warp_m * px)
        dy = smooth_noise(rng, height, width, 25.0 * px) * (warp_m * px)
        yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
        mx, my = (xx + dx).astype(np.float32), (yy + dy).astype(np.float32)
        mask = cv2.remap(mask.astype(np.int16), mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT_101)
        road = cv2.remap(road, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REFLECT_101) > 0
    return render_aerial(mask, seed=seed + 7919, gsd_m=gsd_m, style=AerialStyle(water_style=water_style),
                         hints=LayoutHints(road_mask=road)), mask
