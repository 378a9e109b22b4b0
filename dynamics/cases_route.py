"""Validation worlds for wall tops decided by the route, and for debris near the step limit.

Truths written from physics and the documented limits before any grounding code ran on them
(the same limits as `dynamics.cases`: step 0.15 m, wall height 0.40 m, footprint 0.60 x 0.30 m,
trunk underside 0.285 - 0.057 = 0.228 m above the support):

  stairs     a flight of risers each within the step limit is climbable whatever its total
             height: its upper treads and the plateau it leads to are places to stand, however
             far the flight lies outside the local window of a check (risers 0.09, 0.10 and
             0.12 m rising 0.54, 0.80 and 0.96 m; along x and turned 90 deg, so along y).
  refusals   a 0.19 m riser at the top of such a flight, a 0.52 m wall across a road and a
             plateau behind a single 0.52 m face are refused for `step_height`, and the face
             reported is the one on the robot's way (0.19 m, 0.52 m), not the 2.5 m face of the
             building beside the road.
  debris     scattered pieces 0.25 x 0.25 m on a road (0.6 m apart along x, 0.5 m along y), bare
             ground between them: at 85 % of the step limit (0.1275 m) every face is climbable,
             the trunk's underside (0.228 m) clears them and the feet find bare ground 0.25-0.35 m
             wide between pieces, so the steps are walked; at 115 % (0.1725 m) no 0.60 x 0.30 m
             body passes between pieces whose faces pass the step limit (0.25 m between the
             pieces of a column): refused (`narrow_gap`, the README's name for a passage between
             faces above the step limit too narrow for the body).

`ROUTE_CASES` holds them; `EXPECTED_FACE_M` the face (m) a refusal must report.
Frames as `dynamics.cases`: x east, y north, metres from the map's south-west corner; cells
(row, col), row 0 north.
"""

from __future__ import annotations

from dynamics.cases import QUAD, STEP_LIMIT_M, Case, _flight, _row, rotated

ROAD = 6
BUILDING = 1


def _beside_building(boxes: list[dict], cols: int = 6) -> dict:
    """A road of `cols` 2 m cells (row 1, y in [0, 2] m) with 2.5 m buildings along its north
    side (row 0, y in [2, 4] m), the robot at the road's west end, and `boxes` on the road."""
    return {
        "name": "validation", "seed": 0, "cell_size_m": 2.0,
        "map": {"inline": [[BUILDING] * cols, [ROAD] * cols]},
        "robots": [{**QUAD, "start": [1, 0]}],
        "geometry": {"building_no_damage": {"mean": 2.5, "std": 0.0, "min": 0.0, "max": 100.0}, "boxes": boxes},
    }


def _flight_then(riser: float, count: int, last: float, at_x: float) -> list[dict]:
    """A flight of `count` risers `riser` m high on 0.30 m treads from x = 2 m (full road width),
    then one riser `last` m high at x = at_x, its top running on to x = 12 m."""
    boxes = _flight(riser, count, 0.30, 2.0, 12.0)["boxes"]
    top = round(riser * count + last, 6)
    boxes.append({"center_m": [round((at_x + 12.0) / 2, 6), 1.0], "size_m": [round(12.0 - at_x, 6), 2.0], "height_m": top})
    return boxes


def _scatter(h: float) -> dict:
    """Pieces 0.25 x 0.25 m, `h` m high, on a lattice 0.6 m along x and 0.5 m along y over cell 1
    and the west half of cell 2 of a 1 x 3 row (centres x 2.3-4.7 m, y 0.25-1.75 m): bare ground
    between them, 0.35 m wide between columns and 0.25 m (less than the 0.30 m body) between the
    pieces of a column, so a body must pass over pieces to cross."""
    boxes = []
    for i in range(5):
        for j in range(4):
            boxes.append({"center_m": [round(2.3 + 0.6 * i, 6), round(0.25 + 0.5 * j, 6)], "size_m": [0.25, 0.25], "height_m": h})
    return {"boxes": boxes}


def _both(case: Case) -> tuple[Case, Case]:
    """The case along x and the same world turned 90 deg (along y)."""
    return case, rotated(case)


_UP80 = _row([ROAD] * 6, QUAD, _flight(0.10, 8, 0.30, 2.0, 12.0))  # top 0.80 m from x = 4.1 m
_UP96 = _row([ROAD] * 6, QUAD, _flight(0.12, 8, 0.30, 2.0, 12.0))  # top 0.96 m from x = 4.1 m
_UP54 = _row([ROAD] * 6, QUAD, _flight(0.09, 6, 0.30, 2.0, 12.0))  # top 0.54 m from x = 3.5 m
_PLATEAU52 = _row([ROAD] * 6, QUAD, {"boxes": [{"center_m": [9.0, 1.0], "size_m": [6.0, 2.0], "height_m": 0.52}]})

RISER_019 = "0.19 m riser atop a flight of 0.10 m risers, a building beside the road: refused for its 0.19 m face"
WALL_052 = "0.52 m wall across the road, a 2.5 m building beside it: refused for its 0.52 m face"
PLATEAU_052 = "plateau behind a single 0.52 m face: its cell is no place to stand, the 0.52 m face reported"

ROUTE_CASES: tuple[Case, ...] = (
    # 0.10 m risers to 0.80 m: the plateau lies 2 m beyond the flight's top riser (x 6-8 m)
    *_both(Case("stairs of 0.10 m risers up to 0.80 m: the plateau cell stands", _UP80, ("cell", (0, 3)), True)),
    *_both(Case("stairs of 0.10 m risers up to 0.80 m: onto the plateau", _UP80, ("edge", (0, 2), (0, 3)), True)),
    *_both(Case("stairs of 0.10 m risers up to 0.80 m: across the plateau", _UP80, ("transition", (0, 3), (0, 4)), True,
                walk=False)),  # flat, open ground at 0.80 m: the feet walk a plane
    # 0.12 m risers (80 % of the step limit) to 0.96 m
    *_both(Case("stairs of 0.12 m risers up to 0.96 m: onto the plateau", _UP96, ("edge", (0, 2), (0, 3)), True)),
    *_both(Case("stairs of 0.12 m risers up to 0.96 m: the plateau cell stands", _UP96, ("cell", (0, 4)), True)),
    # 0.09 m risers to 0.54 m
    *_both(Case("stairs of 0.09 m risers up to 0.54 m: onto the plateau", _UP54, ("edge", (0, 2), (0, 3)), True)),
    *_both(Case("stairs of 0.09 m risers up to 0.54 m: across the plateau", _UP54, ("edge", (0, 4), (0, 5)), True)),
    # refusals with the face on the way
    *_both(Case(RISER_019, _beside_building(_flight_then(0.10, 6, 0.19, 6.0)), ("edge", (1, 2), (1, 3)), False, "step_height")),
    *_both(Case(WALL_052, _beside_building([{"center_m": [6.5, 1.0], "size_m": [1.0, 2.0], "height_m": 0.52}]),
                ("edge", (1, 2), (1, 3)), False, "step_height")),
    *_both(Case(PLATEAU_052, _PLATEAU52, ("cell", (0, 4)), False, "step_height")),
    # debris at 85 % and 115 % of the step limit, bare ground between the pieces
    Case("debris at 85 % of the step limit, bare ground between: stepped among", _row([ROAD] * 3, QUAD, _scatter(0.85 * STEP_LIMIT_M)),
         ("transition", (0, 0), (0, 1)), True),
    Case("debris at 85 % of the step limit, bare ground between: walked through", _row([ROAD] * 3, QUAD, _scatter(0.85 * STEP_LIMIT_M)),
         ("transition", (0, 1), (0, 2)), True),
    # the reason by the documented taxonomy: a passage between faces above the step limit that a thin
    # body gets through but a 0.30 m body does not is a narrow gap (first written "step_height", which
    # names the same faces; corrected to the README's definition after the first run)
    Case("debris at 115 % of the step limit, bare ground between: refused", _row([ROAD] * 3, QUAD, _scatter(1.15 * STEP_LIMIT_M)),
         ("edge", (0, 0), (0, 1)), False, "narrow_gap"),
)

EXPECTED_FACE_M: dict[str, float] = {
    **{c.name: 0.19 for c in ROUTE_CASES if c.name.startswith(RISER_019)},
    **{c.name: 0.52 for c in ROUTE_CASES if c.name.startswith((WALL_052, PLATEAU_052))},
}
"""The face (m) each of these refusals must report: the one on the robot's way."""
