"""Wall tops decided by the route (issue 26 items 1-2): flights of stairs and the plateaus they lead
to are places to stand however far the flight lies outside a check's window; refusals report the
face on the robot's way; debris near the step limit. Truths: dynamics/cases_route.py (written from
physics before the code ran)."""

import numpy as np
import pytest

from dynamics.cache import GroundingCache
from dynamics.cases_route import EXPECTED_FACE_M, ROUTE_CASES
from dynamics.grounders import grounders_for
from dynamics.scene3d import build_scene
from dynamics.terrain import RouteMap
from dynamics.validation import judge, simulate_accepted
from semcov.maps.sources import world_from_dict

CACHE = GroundingCache()


# Known false rejects (issue 26 item 2, open): the kinematic check puts each foot under its hip
# at every sampled pose, and a shank over a 0.1275 m piece refuses the pose (`leg_collision`)
# though bare ground lies 0.25-0.35 m wide between the pieces. Strict: the test fails once they pass.
KNOWN_FALSE_REJECTS = {c.name for c in ROUTE_CASES if c.name.startswith("debris at 85 %")}


def _marked(case):
    if case.name in KNOWN_FALSE_REJECTS:
        return pytest.param(case, marks=pytest.mark.xfail(strict=True, reason="leg_collision on debris at 85 % (item 2 open)"))
    return case


@pytest.mark.parametrize("case", [_marked(c) for c in ROUTE_CASES], ids=[c.name for c in ROUTE_CASES])
def test_route_case_verdict_matches_its_physical_truth(case):
    v = judge(case, CACHE)
    if case.ok:
        assert v.status == "accept", f"{case.name}: {v.status} {v.reason}: {v.detail}"
        run = simulate_accepted(case, v, CACHE)
        if run is not None:  # an accepted step over uneven ground: walked in Drake within tolerance
            assert run["ok"], run
    else:
        assert v.status == "refuse" and v.reason == case.reason, f"{case.name}: {v.status} {v.reason}: {v.detail}"
        if case.name in EXPECTED_FACE_M:  # the face on the robot's way, not the building beside the road
            assert v.value == pytest.approx(EXPECTED_FACE_M[case.name], abs=0.006), v.detail


def test_the_plateau_cases_lie_beyond_what_one_window_sees():
    """The plateau cell's own window holds no ground below the wall height: a check confined to
    it could not tell stairs from a wall (why the route must be searched over the terrain)."""
    case = next(c for c in ROUTE_CASES if c.name.startswith("stairs of 0.10 m risers up to 0.80 m: the plateau cell"))
    world = world_from_dict(case.doc)
    scene = build_scene(world.grid, world.geometry, seed=world.seed, taxonomy=world.taxonomy)
    g = grounders_for(world.team, scene, GroundingCache())[0]
    patch = g._patch((0, 3), (0, 3))
    assert ((patch.ground - patch.base) > 0.40).all()
    assert patch.grounded is not None and patch.grounded.all()


def _stairs(riser: float, count: int, tread: int, length: int = 200) -> np.ndarray:
    """(8, length) heights: `count` risers `riser` m high every `tread` samples, then flat."""
    x = np.arange(length)
    return np.tile(np.minimum(x // tread, count) * riser, (8, 1)).astype(float)


def test_route_map_follows_a_flight_beyond_its_first_window():
    o = _stairs(0.10, 10, 5)  # 1.0 m of 0.10 m risers, a plateau 150 samples long
    route = RouteMap(o, step_m=0.15, wall_m=0.40, margin=2)  # windows must grow many times
    got = route.grounded((0, 8, 180, 200))
    assert got.all()


def test_route_map_refuses_a_plateau_behind_one_face_above_the_step():
    o = np.zeros((8, 100))
    o[:, 50:] = 0.52
    route = RouteMap(o, step_m=0.15, wall_m=0.40, margin=3)
    assert not route.grounded((0, 8, 60, 100)).any()
    o[:, 50:] = 0.14  # a face within the step limit, the plateau above a 0.10 m wall height: reached
    assert RouteMap(o, step_m=0.15, wall_m=0.10, margin=3).grounded((0, 8, 60, 100)).all()


def test_route_map_just_inside_and_just_outside_the_step_limit():
    for riser, reached in ((0.149, True), (0.151, False)):
        o = _stairs(riser, 6, 4, 60)  # tops 0.894 / 0.906 m, far above the 0.40 m wall height
        assert RouteMap(o, 0.15, 0.40, margin=2).grounded((0, 8, 40, 60)).all() == reached, riser


@pytest.mark.slow
@pytest.mark.drake
def test_debris_the_crawl_cannot_walk_is_not_accepted():
    """At 85 % of the step limit the scattered-debris field is fallen on by the crawl's Drake
    walk (measured; README), so the grounding must not accept the step: check and walk agree."""
    from dynamics.validation import walk_over_debris

    walk, verdict = walk_over_debris(0.85)
    assert not walk.ok and walk.reason == "fall" and walk.distance_m < 1.9, (walk.reason, walk.detail)
    assert not verdict.ok and verdict.reason == "leg_collision", (verdict.status, verdict.reason, verdict.detail)
