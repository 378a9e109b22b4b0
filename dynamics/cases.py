"""Validation worlds whose truth is known from physics and the documented limits (issue 10, item 5).

Each `Case` is a tiny world document (the schema of worlds/*.yaml, `semcov.config.world`), the question to
judge and the true verdict, written from the physics before any grounding code ran:

    what  ("cell", (r, c))       can the robot stand / hover at the cell's waypoint?
          ("edge", a, b)         the geometric / analytic check of the step a -> b
          ("transition", a, b)   the full check of the step a -> b (OMPL segment, then Drake)
    ok    True: the robot can do it (accept); False: it cannot, for `reason` (refuse)

Three sets:

  BASIC_CASES      the original 18 cases of `dynamics.validation` (far from the thresholds);
  LIMIT_CASES      for every limit a world just inside (85-90 % of the limit) and one just outside
                   (110-120 %), each in two orientations (a 1 x 3 row of 2 m cells along x, and
                   the same world turned 90 deg counter-clockwise into a 3 x 1 column) and at two
                   height-field spacings (`geometry.resolution_m` 0.1 and 0.05). LIMIT_GROUPS maps
                   each base world to its four variants; MEASURES gives the physical value and the
                   limit each base world sits at (SI units);
  COMPOSITE_CASES  terraces, short banks, a kerb beside the start, debris near the step limit,
                   overhangs, tree canopies, a mat that turns a high step into a flight, UAV
                   segments across a wall.

The physics and limits the truths come from (defaults of dynamics/limits.py and the model
dynamics/models/quadruped.urdf):

  quadruped  footprint 0.60 x 0.30 m; step limit min(world max_step_height_m 0.15, the model's
             own 0.15 m: its quasi-static checks allow 0.18 m, its crawl walks 0.15 m) m, where a
             step is the height difference between adjacent support surfaces (vertical faces: box
             edges, risers; base elevation included), not a height above the base ground, so a
             flight of risers below the step limit is climbable whatever its total height; slope limit 25 deg as the steepest local gradient under the feet;
             a passage between obstacles taller than the step limit must be at least the body
             width 0.30 m wide; the trunk top stands 0.342 m above the support (stand height
             0.285 m + half the 0.114 m trunk box), and anything hanging lower blocks (`overhead`).
  uav        an altitude of (highest geometry within radius 0.3 + clearance 2 m horizontally) +
             clearance 2 m is needed wherever the UAV is; more than the ceiling (max_altitude_m,
             default the 20 m flight altitude) is refused for `ceiling`. A segment of horizontal
             length d climbing dz must be flown in 3 d / 2 + |dz| / 4 seconds (UAVMotion: the
             coverage schedule); a climb that cannot fit it with all four rotors at full thrust
             (bang-bang kinematics, a_up = 4 T_max / m - g, climb rate capped at 4 m/s) is refused
             for `thrust`.

Helpers `rotated`, `at_spacing`, `scaled_obstacles` transform a case (the tests use them).
Frames: x east, y north, metres from the map's south-west corner; cells (row, col), row 0 north.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

G = 9.81
UAV_MASS_KG = 0.775  # UAVMotion default (Drake's QuadrotorPlant)
TRUNK_TOP_M = 0.2848 + 0.114 / 2  # stand height of the model (QuadrupedModel.stand_height) + half the trunk box
STEP_LIMIT_M = 0.15  # min(world max_step_height_m 0.15, the model's own 0.15)
MODEL_STEP_LIMIT_M = 0.15  # the model's step: min(quasi-static 0.18, walked by the crawl 0.15; models/quadruped.walked.json)
WALL_HEIGHT_M = 0.40
BODY_WIDTH_M = 0.30
SLOPE_LIMIT_DEG = 25.0
UAV_REACH_M = 0.3 + 2.0  # radius_m + clearance_m: how far horizontally geometry counts
UAV_CLEARANCE_M = 2.0


@dataclass(frozen=True)
class Case:
    """One validation case: world document, what to judge (a cell, an edge or a transition a -> b;
    cells (row, col)) and the truth: ok (accept) or refused for `reason`. `walk`: whether the
    validation suite walks an accepted quadruped transition whole in Drake; False only where the
    feet walk flat, open ground, so the walk would test nothing the flat-ground walk tests of
    tests/test_dynamics_walk.py do not (an overhang is not in the walk's terrain either)."""

    name: str
    doc: dict
    what: tuple  # ("cell", (r, c)) | ("edge", a, b) | ("transition", a, b)
    ok: bool
    reason: str = ""
    walk: bool = True


# ---- building blocks ------------------------------------------------------------------------------
QUAD = {"name": "dog", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}
UAV = {"name": "hawk", "platform": "uav", "start": [0, 0], "capabilities": "uav"}
LOW = {"flight_altitude_m": 12.0, "max_altitude_m": 20.0}  # low coverage altitude, climbs allowed up to 20 m


def _row(classes: list[int], robot: dict, geometry: dict | None = None, cell_size_m: float = 2.0) -> dict:
    return {
        "name": "validation", "seed": 0, "cell_size_m": cell_size_m,
        "map": {"inline": [classes]},
        "robots": [robot],
        "geometry": geometry or {},
    }


def _step(h: float) -> dict:
    # a raised slab over cells 1 and 2 of a 1 x 3 row (x in [2, 6] m, y in [0, 2] m)
    return {"boxes": [{"center_m": [4.0, 1.0], "size_m": [4.0, 2.0], "height_m": h}]}


def _gap(width: float) -> dict:
    # two 1 m walls across cell 1 (x in [2.5, 3.5] m) leaving a passage `width` wide at y = 1 m
    half = (2.0 - width) / 2
    return {"boxes": [
        {"center_m": [3.0, half / 2], "size_m": [1.0, half], "height_m": 1.0},
        {"center_m": [3.0, 2.0 - half / 2], "size_m": [1.0, half], "height_m": 1.0},
    ]}


def _building(h: float) -> dict:
    return {"building_no_damage": {"mean": h, "std": 0.0, "min": 0.0, "max": 100.0}}


def _flight(riser: float, count: int, tread: float = 0.30, x0: float = 2.0, x_end: float = 6.0) -> dict:
    # a flight of `count` risers `riser` high, the first at x0, treads `tread` deep, the top
    # tread running on to x_end (full width y in [0, 2] m); box k is the k-th riser and all above
    boxes = []
    for k in range(count):
        lo = x0 + k * tread
        boxes.append({"center_m": [round((lo + x_end) / 2, 6), 1.0], "size_m": [round(x_end - lo, 6), 2.0],
                      "height_m": round(riser * (k + 1), 6)})
    return {"boxes": boxes}


def _overhang(bottom: float, center=(3.0, 1.0), size=(1.0, 2.0), top: float = 1.5) -> dict:
    # a slab hanging over the ground: underside `bottom` m, top `top` m above the base ground
    return {"boxes": [{"center_m": list(center), "size_m": list(size), "height_m": top, "bottom_m": bottom}]}


def _mast(face_x: float, h: float = 25.0) -> dict:
    # a 0.2 x 0.2 m mast `h` m tall whose west face is at x = face_x, on the row's axis y = 1 m
    return {"boxes": [{"center_m": [round(face_x + 0.1, 6), 1.0], "size_m": [0.2, 0.2], "height_m": h}]}


def _wall_across(h: float) -> dict:
    # a 0.2 m thick wall `h` m tall across the whole map on the boundary of two 6 m cells (x = 6 m)
    return {"boxes": [{"center_m": [6.0, 3.0], "size_m": [0.2, 6.0], "height_m": h}]}


def _debris(main: float) -> dict:
    # a 1 x 1 m piece `main` m high on cell 1's centre (x in [2.5, 3.5], y in [0.5, 1.5]):
    # every pose within the 0.35 m goal tolerance of the centre stands on it or straddles its edge;
    # smaller, lower pieces lie 0.75 m or more away from it (no support next to its faces)
    return {"boxes": [
        {"center_m": [3.0, 1.0], "size_m": [1.0, 1.0], "height_m": main},
        {"center_m": [4.5, 0.4], "size_m": [0.4, 0.3], "height_m": round(0.6 * main, 4)},
        {"center_m": [5.2, 1.5], "size_m": [0.3, 0.4], "height_m": round(0.8 * main, 4)},
        {"center_m": [5.6, 0.5], "size_m": [0.2, 0.2], "height_m": round(0.5 * main, 4)},
        {"center_m": [0.3, 1.8], "size_m": [0.2, 0.2], "height_m": round(0.7 * main, 4)},
    ]}


# ---- UAV climb kinematics (independent of dynamics/uav.py) ----------------------------------------
def uav_climb_accel(max_thrust_per_rotor_n: float, mass_kg: float = UAV_MASS_KG) -> float:
    """Largest upward acceleration (m/s^2) of a quadrotor with all four rotors at full thrust."""
    return 4 * max_thrust_per_rotor_n / mass_kg - G


def time_to_gain(dz: float, a_up: float, v_cap: float) -> float:
    """Least time (s) to climb dz metres from a hover (not stopping): full acceleration a_up until
    the climb-rate cap v_cap, then the cap. A lower bound for any climb of dz."""
    if dz <= 0:
        return 0.0
    if dz <= v_cap**2 / (2 * a_up):
        return math.sqrt(2 * dz / a_up)
    return v_cap / a_up + (dz - v_cap**2 / (2 * a_up)) / v_cap


def time_rest_to_rest(dist: float, a_on: float, a_off: float, v_cap: float) -> float:
    """Time (s) of a bang-bang move over `dist` metres from rest to rest: accelerate at a_on,
    cruise at the cap v_cap if reached, brake at a_off."""
    if dist <= 0:
        return 0.0
    v_peak = math.sqrt(2 * dist / (1 / a_on + 1 / a_off))
    if v_peak <= v_cap:
        return v_peak / a_on + v_peak / a_off
    return v_cap / a_on + v_cap / a_off + (dist - v_cap**2 / (2 * a_on) - v_cap**2 / (2 * a_off)) / v_cap


def schedule_budget_s(horizontal_m: float, climb_m: float) -> float:
    """UAVMotion's coverage schedule with the defaults: segment_time_factor 3 x d / cruise 2 m/s
    + |dz| / max climb rate 4 m/s."""
    return 3.0 * horizontal_m / 2.0 + abs(climb_m) / 4.0


# The thrust pair: row [6, 6, 1], a 16 m building in cell 2, the UAV covering at 12 m (ceiling 20 m),
# thrust_margin 0. Cell 0's waypoint is 3 m from the building (> 2.3 m): 12 m. Cell 1's waypoint is
# 1 m from it: 16 + 2 = 18 m, and so is every station of the segment beyond x = 4 - 2.3 = 1.7 m,
# 0.7 m past the start. Budget: 3 * 2 / 2 + 6 / 4 = 4.5 s.
THRUST_DZ_M = 6.0
THRUST_BUDGET_S = schedule_budget_s(2.0, THRUST_DZ_M)
THRUST_IN_N = 3.0  # per-rotor thrust of the inside case
THRUST_OUT_N = 1.985  # per-rotor thrust of the outside case (hover takes 1.901 N)


def thrust_inside_time_s(t_max: float = THRUST_IN_N, headroom: float = 0.15) -> float:
    """A trajectory that exists (an upper bound on the least time) and leaves `headroom` of the
    rotors' full thrust free at both ends for the closed loop: climb the 6 m first, from hover to
    hover, accelerating at (1 - headroom) of full thrust and braking at `headroom` of it, the climb
    rate capped at 4 m/s; then fly the 2 m level from rest to rest at the 20 deg tilt limit
    (3.57 m/s^2, needing 1.06 x hover thrust), capped at the 2 m/s cruise speed."""
    full = 4 * t_max / UAV_MASS_KG  # m/s^2 of all four rotors at full thrust
    climb = time_rest_to_rest(THRUST_DZ_M, (1 - headroom) * full - G, G - headroom * full, 4.0)
    tilt = G * math.tan(math.radians(20))
    assert (1 - headroom) * full >= G / math.cos(math.radians(20))  # the level leg's thrust fits too
    return climb + time_rest_to_rest(2.0, tilt, tilt, 2.0)


def thrust_outside_time_s(t_max: float = THRUST_OUT_N) -> float:
    """A lower bound on the least time: even gaining the 6 m from hover at full thrust, not
    stopping and not moving on, takes this long."""
    return time_to_gain(THRUST_DZ_M, uav_climb_accel(t_max), 4.0)


# ---- transformations ------------------------------------------------------------------------------
def _shape(doc: dict) -> tuple[int, int]:
    inline = doc["map"]["inline"]
    return len(inline), len(inline[0])


def rotate_cell(rc, shape: tuple[int, int]) -> tuple[int, int]:
    """Cell (r, c) of an R x C grid after the world turns 90 deg counter-clockwise (east becomes
    north): (C - 1 - c, r) of the C x R grid."""
    return (shape[1] - 1 - int(rc[1]), int(rc[0]))


def rotate_doc(doc: dict) -> dict:
    """The world document turned 90 deg counter-clockwise about the vertical: a point (x, y)
    moves to (H - y, x) (H the map's north-south extent), boxes turn with it, the class map and
    elevation_m turn as np.rot90, robot starts move with their cells. Only inline maps."""
    if "inline" not in doc.get("map", {}):
        raise ValueError("rotate_doc: only worlds with an inline map can be rotated")
    out = copy.deepcopy(doc)
    shape = _shape(doc)
    h = shape[0] * float(doc["cell_size_m"])
    out["map"]["inline"] = np.rot90(np.asarray(doc["map"]["inline"])).tolist()
    for robot in out["robots"]:
        robot["start"] = list(rotate_cell(robot["start"], shape))
    geo = out.get("geometry") or {}
    if geo.get("elevation_m") is not None:
        geo["elevation_m"] = np.rot90(np.asarray(geo["elevation_m"], dtype=float)).tolist()
    for box in geo.get("boxes", []):
        x, y = box["center_m"]
        box["center_m"] = [round(h - y, 9), x]
        box["size_m"] = [box["size_m"][1], box["size_m"][0]]
    return out


def rotated(case: Case, suffix: str = " [turned 90 deg]") -> Case:
    """The case in the world turned 90 deg counter-clockwise (cells of `what` moved with it)."""
    shape = _shape(case.doc)
    kind, *cells = case.what
    what = (kind, *(rotate_cell(rc, shape) for rc in cells))
    return replace(case, name=case.name + suffix, doc=rotate_doc(case.doc), what=what)


def at_spacing(case: Case, resolution_m: float, suffix: str | None = None) -> Case:
    """The case with the height-field spacing `geometry.resolution_m` set."""
    doc = copy.deepcopy(case.doc)
    doc["geometry"] = {**(doc.get("geometry") or {}), "resolution_m": resolution_m}
    return replace(case, name=case.name + (f" [{resolution_m:g} m]" if suffix is None else suffix), doc=doc)


def scaled_obstacles(case: Case, factor: float, suffix: str | None = None) -> Case:
    """The case with every box's top (height_m) and every building class height multiplied by
    `factor` (undersides `bottom_m` and the base elevation unchanged). With factor >= 1 every
    vertical face and every height the UAV must clear grows, so a refusal stays a refusal."""
    doc = copy.deepcopy(case.doc)
    geo = doc.get("geometry") or {}
    for box in geo.get("boxes", []):
        box["height_m"] = round(box["height_m"] * factor, 6)
    for key in ("building_no_damage", "building_medium_damage", "building_major_damage", "building_total_destruction"):
        if key in geo:
            geo[key] = {**geo[key], "mean": round(geo[key]["mean"] * factor, 6)}
    return replace(case, name=case.name + (f" [obstacles x{factor:g}]" if suffix is None else suffix), doc=doc)


def variants(case: Case, geometric_what: tuple | None = None) -> tuple[Case, ...]:
    """The four variants of a limit case: row and turned column, spacing 0.1 and 0.05 m. The first
    (row, 0.1 m) keeps `case.what`; the other three judge `geometric_what` when given (a cheaper
    geometric question with the same truth, e.g. the edge of a transition)."""
    geo = case if geometric_what is None else replace(case, what=geometric_what)
    return (
        at_spacing(case, 0.1, " [row, 0.1 m]"),
        at_spacing(geo, 0.05, " [row, 0.05 m]"),
        rotated(at_spacing(geo, 0.1, " [column, 0.1 m]"), ""),
        rotated(at_spacing(geo, 0.05, " [column, 0.05 m]"), ""),
    )


# ---- the original cases (unchanged but for the reason "clearance", now "ceiling") -----------------
BASIC_CASES: tuple[Case, ...] = (
    Case("step 0.08 m climbed", _row([6, 6, 6], QUAD, _step(0.08)), ("transition", (0, 0), (0, 1)), True),
    Case("step 0.12 m climbed", _row([6, 6, 6], QUAD, _step(0.12)), ("transition", (0, 0), (0, 1)), True),
    Case("step 0.22 m refused", _row([6, 6, 6], QUAD, _step(0.22)), ("edge", (0, 0), (0, 1)), False, "step_height"),
    Case("step 0.30 m refused", _row([6, 6, 6], QUAD, _step(0.30)), ("edge", (0, 0), (0, 1)), False, "step_height"),
    Case("step 0.17 m refused by the world limit 0.15 m", _row([6, 6, 6], QUAD, _step(0.17)), ("edge", (0, 0), (0, 1)), False, "step_height"),
    Case("gap 0.25 m refused", _row([6, 6, 6], QUAD, _gap(0.25)), ("cell", (0, 1)), False, "narrow_gap"),
    Case("gap 0.80 m passed", _row([6, 6, 6], QUAD, _gap(0.80)), ("transition", (0, 0), (0, 1)), True, walk=False),
    Case("slope 45 deg refused", _row([6, 6, 6], QUAD, {"elevation_m": [[0.0, 0.0, 2.0]]}), ("edge", (0, 1), (0, 2)), False, "slope"),
    Case("slope 8.5 deg walked", _row([6, 6, 6], QUAD, {"elevation_m": [[0.0, 0.3, 0.6]]}), ("transition", (0, 1), (0, 2)), True),
    Case("building 25 m above the UAV's 20 m altitude blocks its cell", _row([6, 1, 6], UAV, _building(25.0)), ("cell", (0, 1)), False, "ceiling"),
    Case("building 19 m, within the 2 m clearance of the 20 m altitude, blocks its cell", _row([6, 1, 6], UAV, _building(19.0)), ("cell", (0, 1)), False, "ceiling"),
    Case("building 16 m below the 20 m altitude is overflown", _row([6, 1, 6], UAV, _building(16.0)), ("transition", (0, 0), (0, 1)), True),
    Case("building 6 m below the flight altitude", _row([6, 1, 6], UAV, _building(6.0)), ("transition", (0, 0), (0, 1)), True),
    Case("building 25 m overflown where the world allows a 30 m ceiling",
         _row([6, 1, 6], {**UAV, "motion": {"max_altitude_m": 30.0}}, _building(25.0)), ("cell", (0, 1)), True),
    Case("nominal level segment", _row([6, 6, 6], UAV), ("transition", (0, 0), (0, 1)), True),
    Case("step 0.22 m refused by the model's own limit (world allows 0.30 m)",
         _row([6, 6, 6], {**QUAD, "motion": {"max_step_height_m": 0.30}}, _step(0.22)), ("edge", (0, 0), (0, 1)), False, "step_height"),
    # climbing 4 m in the 4 s budget with a_up = 3.6 m/s^2 takes 1.76 s hover to hover + 1.56 s
    # level, so a trajectory within the rotors' thrust exists (this case once asserted a refusal:
    # that described one planned trajectory, not the physics)
    Case("climb over a 14 m building on 2.6 N rotors is flown within their thrust",
         _row([6, 6, 1], {**UAV, "motion": {"max_thrust_per_rotor_n": 2.6, "thrust_margin": 0.0, **LOW}}, _building(14.0)),
         ("transition", (0, 0), (0, 1)), True),
    Case("aggressive climb over a 16 m building on weak rotors",
         _row([6, 6, 1], {**UAV, "motion": {"max_thrust_per_rotor_n": 2.0, "thrust_margin": 0.0, **LOW}}, _building(16.0)),
         ("edge", (0, 0), (0, 1)), False, "thrust"),
)


# ---- limits: just inside and just outside ---------------------------------------------------------
E, T01 = ("edge", (0, 0), (0, 1)), ("transition", (0, 0), (0, 1))
E12, T12 = ("edge", (0, 1), (0, 2)), ("transition", (0, 1), (0, 2))
C1 = ("cell", (0, 1))
_SLOPE_IN = round(2.0 * math.tan(math.radians(22.0)), 4)  # rise over the 2 m between cell centres 1 and 2
_SLOPE_OUT = round(2.0 * math.tan(math.radians(28.0)), 4)
_CEIL30 = {**UAV, "motion": {"max_altitude_m": 30.0}}


def _THRUST(t: float) -> dict[str, Any]:  # noqa: N802 - named like the other case constants
    """The UAV of the cases with rotors of `t` N each and no thrust margin, flying low."""
    motion: dict[str, Any] = {"max_thrust_per_rotor_n": t, "thrust_margin": 0.0, **LOW}
    return {**UAV, "motion": motion}



_STEP30 = {**QUAD, "motion": {"max_step_height_m": 0.30}}

# (limit, base case, geometric question for the other variants, (value, limit) in SI units)
_LIMITS: tuple[tuple[str, Case, tuple | None, tuple[float, float]], ...] = (
    # step limit 0.15 m (the world's): a single vertical face
    ("step", Case("step 0.13 m (87 % of the 0.15 m step limit) climbed", _row([6, 6, 6], QUAD, _step(0.13)), T01, True),
     E, (0.13, STEP_LIMIT_M)),  # one face lower than the step limit: climbable
    ("step", Case("step 0.17 m (113 % of the 0.15 m step limit) refused", _row([6, 6, 6], QUAD, _step(0.17)), E, False, "step_height"),
     None, (0.17, STEP_LIMIT_M)),  # one face higher than the step limit, no way round it: refused
    # the model's own step limit 0.15 m (the world allows 0.30 m): the crawl's contact walk climbs
    # 0.15 m from every start offset and fails on joint torque at 0.16-0.17 m (measured by
    # `python -m semcov.bench walkable-step`, below the 0.18 m its quasi-static checks allow)
    ("model step", Case("step 0.13 m (87 % of the model's 0.15 m) climbed where the world allows 0.30 m",
                        _row([6, 6, 6], _STEP30, _step(0.13)), T01, True),
     E, (0.13, MODEL_STEP_LIMIT_M)),  # below min(0.30, 0.15): climbable
    ("model step", Case("step 0.17 m (113 % of the model's 0.15 m) refused where the world allows 0.30 m",
                        _row([6, 6, 6], _STEP30, _step(0.17)), E, False, "step_height"),
     None, (0.17, MODEL_STEP_LIMIT_M)),  # above min(0.30, 0.15): the legs cannot climb it
    # wall height 0.40 m: not a verdict boundary (heights count from the neighbouring support)
    ("wall", Case("single face 0.36 m (90 % of the 0.40 m wall height) refused as a step", _row([6, 6, 6], QUAD, _step(0.36)), E, False, "step_height"),
     None, (0.36, WALL_HEIGHT_M)),  # one face 0.36 m > step limit: refused, below or above the wall height alike
    ("wall", Case("single face 0.46 m (115 % of the 0.40 m wall height) refused as a step", _row([6, 6, 6], QUAD, _step(0.46)), E, False, "step_height"),
     None, (0.46, WALL_HEIGHT_M)),  # one face 0.46 m > step limit: refused
    ("wall", Case("flight of 0.09 m risers topping at 0.36 m (90 % of the wall height) climbed", _row([6, 6, 6], QUAD, _flight(0.09, 4)), E, True),
     None, (0.36, WALL_HEIGHT_M)),  # every face 0.09 m: climbable whatever the total
    ("wall", Case("flight of 0.09 m risers topping at 0.45 m (112 % of the wall height) climbed", _row([6, 6, 6], QUAD, _flight(0.09, 5)), T01, True),
     E, (0.45, WALL_HEIGHT_M)),  # every face 0.09 m: climbable though its top passes the wall height
    # body width 0.30 m: a passage between 1 m walls (value: body width, limit: opening)
    ("gap", Case("gap 0.34 m (body 88 % of it) passed", _row([6, 6, 6], QUAD, _gap(0.34)), T01, True),
     E, (BODY_WIDTH_M, 0.34)),  # 0.30 m body in a 0.34 m opening: 2 cm each side
    ("gap", Case("gap 0.26 m (body 115 % of it) refused", _row([6, 6, 6], QUAD, _gap(0.26)), C1, False, "narrow_gap"),
     None, (BODY_WIDTH_M, 0.26)),  # 0.30 m body cannot enter a 0.26 m opening; the centre lies inside it
    # slope limit 25 deg: elevation rising between the centres of cells 1 and 2
    ("slope", Case("slope 22 deg (88 % of 25 deg) walked", _row([6, 6, 6], QUAD, {"elevation_m": [[0.0, 0.0, _SLOPE_IN]]}), T12, True),
     E12, (22.0, SLOPE_LIMIT_DEG)),  # steepest gradient 22 deg < 25 deg, no vertical face
    ("slope", Case("slope 28 deg (112 % of 25 deg) refused", _row([6, 6, 6], QUAD, {"elevation_m": [[0.0, 0.0, _SLOPE_OUT]]}), E12, False, "slope"),
     None, (28.0, SLOPE_LIMIT_DEG)),  # 28 deg over the whole 2 m between the waypoints: refused
    # overhead: trunk top 0.342 m under an overhang across cell 1 (value: trunk top, limit: underside)
    ("overhead", Case("overhang underside 0.39 m (trunk top 88 % of it) passed under", _row([6, 6, 6], QUAD, _overhang(0.39)), T01, True,
                      walk=False),
     E, (TRUNK_TOP_M, 0.39)),  # 0.342 m trunk top clears the 0.39 m underside by 5 cm
    ("overhead", Case("overhang underside 0.30 m (trunk top 114 % of it) refused", _row([6, 6, 6], QUAD, _overhang(0.30)), C1, False, "overhead"),
     None, (TRUNK_TOP_M, 0.30)),  # every pose near cell 1's centre has its trunk under the 0.30 m underside
    # UAV fixed-altitude coverage: ceiling = flight altitude 20 m
    ("uav altitude", Case("building 15.5 m needs 17.5 m (88 % of the 20 m ceiling): overflown", _row([6, 1, 6], UAV, _building(15.5)), T01, True),
     C1, (17.5, 20.0)),  # 15.5 + 2 = 17.5 m <= 20 m
    ("uav altitude", Case("building 21 m needs 23 m (115 % of the 20 m ceiling): refused", _row([6, 1, 6], UAV, _building(21.0)), C1, False, "ceiling"),
     None, (23.0, 20.0)),  # 21 + 2 = 23 m > 20 m
    # UAV allowed to climb to 30 m
    ("uav ceiling", Case("building 24.5 m needs 26.5 m (88 % of a 30 m ceiling): overflown", _row([6, 1, 6], _CEIL30, _building(24.5)), T01, True),
     C1, (26.5, 30.0)),  # 24.5 + 2 = 26.5 m <= 30 m
    ("uav ceiling", Case("building 32 m needs 34 m (113 % of a 30 m ceiling): refused", _row([6, 1, 6], _CEIL30, _building(32.0)), C1, False, "ceiling"),
     None, (34.0, 30.0)),  # 32 + 2 = 34 m > 30 m
    # UAV horizontal reach of the clearance: geometry within radius + clearance = 2.3 m counts
    ("uav reach", Case("25 m mast 2.0 m from the waypoint (87 % of the 2.3 m reach) blocks the cell", _row([6, 6, 6], UAV, _mast(5.0)), C1, False, "ceiling"),
     None, (2.0, UAV_REACH_M)),  # within 2.3 m: needs 27 m > 20 m
    ("uav reach", Case("25 m mast 2.7 m from the waypoint (117 % of the 2.3 m reach) is passed", _row([6, 6, 6], UAV, _mast(5.7)), T01, True),
     C1, (2.7, UAV_REACH_M)),  # beyond 2.3 m (and beyond 2.3 m + the 0.35 m goal tolerance): 20 m will do
    # UAV segment across a wall on the boundary of two clear 6 m cells (both waypoints 2.9 m from it)
    ("uav segment", Case("wall 15.5 m across the segment needs 17.5 m (88 % of 20 m): flown over", _row([6, 6], UAV, _wall_across(15.5), 6.0), T01, True),
     E, (17.5, 20.0)),  # the segment needs 17.5 m <= 20 m
    ("uav segment", Case("wall 21 m across the segment needs 23 m (115 % of 20 m): refused", _row([6, 6], UAV, _wall_across(21.0), 6.0), T01, False, "ceiling"),
     E, (23.0, 20.0)),  # no way round (full width), the segment needs 23 m > 20 m; the cells are fine
    # UAV thrust: climb 6 m (12 -> 18 m) within 4.5 s, the building's clearance starting 0.7 m out
    ("uav thrust", Case("climb 6 m in the 4.5 s budget on 3.0 N rotors (a trajectory with 15 % thrust to spare in 87 % of it) flown",
                        _row([6, 6, 1], _THRUST(THRUST_IN_N), _building(16.0)), T01, True),
     E, (thrust_inside_time_s(), THRUST_BUDGET_S)),  # a climb-then-fly trajectory within 15-85 % of full thrust takes 3.92 s of 4.5 s
    ("uav thrust", Case("climb 6 m in the 4.5 s budget on 1.985 N rotors (117 % of it just to gain the height) refused",
                        _row([6, 6, 1], _THRUST(THRUST_OUT_N), _building(16.0)), E, False, "thrust"),
     None, (thrust_outside_time_s(), THRUST_BUDGET_S)),  # even gaining 6 m at full thrust takes 5.25 s > 4.5 s
)

LIMIT_GROUPS: dict[str, tuple[Case, ...]] = {base.name: variants(base, geo) for _, base, geo, _ in _LIMITS}
LIMIT_OF: dict[str, str] = {base.name: limit for limit, base, _, _ in _LIMITS}
MEASURES: dict[str, tuple[float, float]] = {base.name: m for _, base, _, m in _LIMITS}
LIMIT_CASES: tuple[Case, ...] = tuple(c for group in LIMIT_GROUPS.values() for c in group)


# ---- composite worlds -----------------------------------------------------------------------------
_BANK = lambda rise: _row([6] * 6, QUAD, {"elevation_m": [[0.0, 0.0, 0.0, rise, rise, rise]]}, 0.5)  # noqa: E731
_MAT = lambda h: {"boxes": [  # noqa: E731
    {"center_m": [2.2, 1.0], "size_m": [0.4, 2.0], "height_m": h},  # a 0.4 m deep mat before the slab
    {"center_m": [4.2, 1.0], "size_m": [3.6, 2.0], "height_m": 0.22},  # a 0.22 m slab from x = 2.4 m
]}
_KERB = {"boxes": [{"center_m": [1.0, 1.225], "size_m": [1.6, 0.15], "height_m": 0.12}]}  # y in [1.15, 1.30]

COMPOSITE_CASES: tuple[Case, ...] = (
    # five 0.10 m risers on 0.30 m treads, top 0.50 m above the 0.40 m wall height: every face is a 0.10 m step
    Case("terraces of 0.10 m risers up to 0.50 m climbed", _row([6, 6, 6], QUAD, _flight(0.10, 5)), T01, True),
    # from the middle of the flight onto its top tread: faces of 0.10 m only
    Case("terraces: onto the top tread at 0.50 m", _row([6, 6, 6], QUAD, _flight(0.10, 5)), E12, True),
    # 0.30 m over 0.5 m (31 deg) between cell centres 2 and 3: steeper than 25 deg, though no face and twice the step limit
    Case("short bank of 31 deg (0.30 m over 0.5 m) refused", _BANK(0.30), ("edge", (0, 2), (0, 3)), False, "slope"),
    # 0.20 m over 0.5 m (21.8 deg): within 25 deg, no vertical face, though its rise exceeds the step limit
    Case("short bank of 22 deg (0.20 m over 0.5 m) walked", _BANK(0.20), ("transition", (0, 2), (0, 3)), True),
    Case("short bank of 22 deg (0.20 m over 0.5 m), edge", _BANK(0.20), ("edge", (0, 2), (0, 3)), True),
    # a 0.12 x 0.15 m kerb touching the nominal footprint's left side: 0.12 m < step limit, and a pose 0.15 m off is clear
    Case("kerb beside the start pose: the start cell stands", _row([6, 6, 6], QUAD, _KERB), ("cell", (0, 0)), True),
    Case("kerb beside the start pose: the step east is walked", _row([6, 6, 6], QUAD, _KERB), T01, True),
    # the piece on cell 1's centre is 0.135 m (0.9 x the step limit): stepped onto from bare ground
    Case("debris at 0.9 x the step limit climbed", _row([6, 6, 6], QUAD, _debris(0.135)), T01, True),
    # the piece on cell 1's centre is 0.1725 m (1.15 x): the waypoint is on it and no support lies beside its faces
    Case("debris at 1.15 x the step limit refused", _row([6, 6, 6], QUAD, _debris(0.1725)), E, False, "step_height"),
    # an overhang 0.30 m underside over y in [1.4, 2.0] of cell 1: the body (y in [0.85, 1.15]) passes 0.25 m beside it
    Case("overhang beside the path passed", _row([6, 6, 6], QUAD, _overhang(0.30, (3.0, 1.7), (1.0, 0.6), 1.2)), T01, True, walk=False),
    # the same overhang lowered to a 0.20 m underside and widened over the whole of cell 1: no pose fits under it
    Case("overhang 0.20 m over the whole cell refused", _row([6, 6, 6], QUAD, _overhang(0.20, (3.0, 1.0), (2.0, 2.0), 1.2)), C1, False, "overhead"),
    # tree canopy base 0.40 m over the whole tree cell: the 0.342 m trunk top clears it; the 0.3 m trunk leaves room
    Case("tree canopy base 0.40 m passed under", _row([6, 8, 6], QUAD, {"tree": {"canopy_base_m": 0.40}}), E, True),
    # tree canopy base 0.29 m: lower than the 0.342 m trunk top everywhere in the cell
    Case("tree canopy base 0.29 m refused", _row([6, 8, 6], QUAD, {"tree": {"canopy_base_m": 0.29}}), C1, False, "overhead"),
    # a 0.02 m mat before a 0.22 m slab: faces 0.02 and 0.20 m, the second above the step limit
    Case("thin mat before a 0.22 m slab refused", _row([6, 6, 6], QUAD, _MAT(0.02)), E, False, "step_height"),
    # the mat raised to 0.11 m: faces 0.11 and 0.11 m, a two-riser flight (raising an obstacle made it climbable)
    Case("mat raised to 0.11 m before a 0.22 m slab climbed", _row([6, 6, 6], QUAD, _MAT(0.11)), E, True),
    # ceiling 30 m, building 29 m needs 31 m (103 %): refused
    Case("building 29 m needs 31 m under a 30 m ceiling: refused", _row([6, 1, 6], _CEIL30, _building(29.0)), C1, False, "ceiling"),
    # the cells either side of a 25 m wall are clear at 20 m, the segment across it needs 27 m
    Case("cells beside a 25 m wall are hovered at 20 m", _row([6, 6], UAV, _wall_across(25.0), 6.0), ("cell", (0, 0)), True),
)

ALL_CASES: tuple[Case, ...] = BASIC_CASES + LIMIT_CASES + COMPOSITE_CASES
