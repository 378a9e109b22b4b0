"""Grounding verdicts near every limit against truths written from physics (dynamics.cases;
issue 10, item 5), and properties: a verdict does not change with the height-field spacing or a
90 deg turn of the world, and raising obstacles never turns a refusal into an acceptance.

The truths live in dynamics/cases.py with a one-line physical reason each; nothing here is
derived from the code under test. Fixed seeds, no wall-clock assertions."""

from __future__ import annotations

import copy
import itertools
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from dynamics import cases as K
from dynamics.cases import Case, at_spacing, rotated, scaled_obstacles
from dynamics.cache import GroundingCache
from dynamics.validation import judge

CACHE = GroundingCache()  # shares the Drake models between cases (verdicts are keyed by geometry)
_MEMO: dict[str, object] = {}


def verdict(case: Case):
    """judge(case), memoised on the world document and the question (so each is judged once)."""
    key = json.dumps([case.doc, case.what], sort_keys=True, default=list)
    if key not in _MEMO:
        _MEMO[key] = judge(case, CACHE)
    return _MEMO[key]


def outcome(v) -> tuple[str, str]:
    """(status, reason) with the reason kept for refusals and undecided verdicts only."""
    return v.status, ("" if v.status == "accept" else v.reason)


def truth(case: Case) -> tuple[str, str]:
    return ("accept", "") if case.ok else ("refuse", case.reason)


def _describe(v) -> str:
    return f"{v.status} {v.reason or ''} value={v.value} limit={v.limit}: {v.detail}"


# ---- the cases themselves: where they sit relative to the limits (physics only, no grounding) -----
def test_case_names_are_unique():
    names = [c.name for c in K.ALL_CASES]
    assert len(names) == len(set(names)), [n for n in names if names.count(n) > 1]


@pytest.mark.parametrize("name", list(K.MEASURES), ids=list(K.MEASURES))
def test_limit_case_sits_just_inside_or_just_outside(name):
    value, limit = K.MEASURES[name]
    ratio = value / limit
    assert 0.85 <= ratio <= 0.90 or 1.10 <= ratio <= 1.20, f"{name}: {value:g} is {ratio:.1%} of {limit:g}"


def test_every_limit_has_a_case_on_each_side():
    sides: dict[str, set] = {}
    for name, (value, limit) in K.MEASURES.items():
        sides.setdefault(K.LIMIT_OF[name], set()).add(value < limit)
    assert all(s == {True, False} for s in sides.values()), sides
    assert {"step", "wall", "gap", "slope", "overhead", "uav altitude", "uav ceiling", "uav thrust"} <= set(sides)


def test_every_limit_group_has_two_orientations_and_two_spacings():
    for name, group in K.LIMIT_GROUPS.items():
        shapes = {(len(c.doc["map"]["inline"]), len(c.doc["map"]["inline"][0])) for c in group}
        spacings = {c.doc["geometry"]["resolution_m"] for c in group}
        assert len(group) == 4 and len(shapes) == 2 and spacings == {0.1, 0.05}, name
        assert len({c.ok for c in group}) == 1 and len({c.reason for c in group}) == 1, name


def test_every_limit_has_an_accepted_transition_judged_in_full():
    limits = {K.LIMIT_OF[name] for name, group in K.LIMIT_GROUPS.items()
              if group[0].ok and group[0].what[0] == "transition"}
    with_accepts = {K.LIMIT_OF[name] for name, group in K.LIMIT_GROUPS.items() if group[0].ok}
    assert limits == with_accepts


def test_trunk_top_follows_the_model():
    # the trunk box of the URDF is 0.114 m tall; the model stands its trunk 0.285 m above the support
    root = ET.parse(Path(K.__file__).parent / "models" / "quadruped.urdf").getroot()
    trunk = next(link for link in root.iter("link") if link.get("name") == "trunk")
    size = [float(s) for s in trunk.find("collision/geometry/box").get("size").split()]
    assert K.TRUNK_TOP_M == pytest.approx(0.2848 + size[2] / 2, abs=1e-6)


def test_thrust_pair_kinematics():
    # inside: a climb-then-fly trajectory with thrust to spare exists within 90 % of the schedule; outside: the climb
    # alone, at full thrust and never stopping, overruns it by more than 10 %
    assert K.thrust_inside_time_s() <= 0.90 * K.THRUST_BUDGET_S
    assert K.thrust_outside_time_s() >= 1.10 * K.THRUST_BUDGET_S
    assert 4 * K.THRUST_OUT_N > K.UAV_MASS_KG * K.G  # the weak rotors still hover
    # bang-bang formulas against closed forms
    assert K.time_to_gain(2.0, 1.0, 10.0) == pytest.approx(2.0)
    assert K.time_rest_to_rest(1.0, 1.0, 1.0, 10.0) == pytest.approx(2.0)
    assert K.time_rest_to_rest(10.0, 2.0, 2.0, 2.0) == pytest.approx(1.0 + 1.0 + (10.0 - 2.0) / 2.0)


def test_rotation_moves_cells_boxes_and_starts_together():
    case = K.LIMIT_GROUPS[next(iter(K.LIMIT_GROUPS))][0]
    turned = rotated(case, "")
    assert turned.doc["map"]["inline"] == [[6], [6], [6]]
    assert turned.what == ("transition", (2, 0), (1, 0))  # east along the row is north up the column
    assert turned.doc["robots"][0]["start"] == [2, 0]
    assert turned.doc["geometry"]["boxes"][0]["center_m"] == [1.0, 4.0]
    assert turned.doc["geometry"]["boxes"][0]["size_m"] == [2.0, 4.0]
    four = rotated(rotated(rotated(turned, ""), ""), "")
    assert four.doc == case.doc and four.what == case.what


# ---- verdicts against the truth ---------------------------------------------------------------------
@pytest.mark.parametrize("case", K.ALL_CASES, ids=[c.name for c in K.ALL_CASES])
def test_verdict_matches_the_truth(case):
    v = verdict(case)
    assert outcome(v) == truth(case), f"{case.name} [{case.what[0]}]: truth {truth(case)}, got {_describe(v)}"
    if v.status == "refuse":
        assert v.detail, "a refusal says why in numbers"


# ---- property: spacing and orientation --------------------------------------------------------------
@pytest.mark.parametrize("name", list(K.LIMIT_GROUPS), ids=list(K.LIMIT_GROUPS))
def test_limit_verdict_is_the_same_at_both_spacings_and_orientations(name):
    got = {c.name: outcome(verdict(c)) for c in K.LIMIT_GROUPS[name]}
    assert len(set(got.values())) == 1, got


H_QUAD = (0.06, 0.12, 0.25, 0.6, 1.2)  # box tops, m: no face equals the 0.15 m step limit
H_UAV = (5.0, 12.0, 16.0, 25.0)  # needs 7 / 14 / 18 / 27 m against a 20 m ceiling


@st.composite
def box_worlds(draw, separated: bool = False):
    """A 1 x 3 row of 2 m clear cells with 1-3 boxes whose edges lie on a 0.2 m lattice (so both
    height-field spacings hold them exactly), for a quadruped or a UAV; with `separated` the
    boxes are at least 0.4 m apart (no box is support next to another's face)."""
    platform = draw(st.sampled_from(["quadruped", "uav"]))
    boxes = []
    for _ in range(draw(st.integers(1, 3))):
        i0 = draw(st.integers(0, 28))
        i1 = draw(st.integers(i0 + 1, min(i0 + 10, 30)))
        j0 = draw(st.integers(0, 9))
        j1 = draw(st.integers(j0 + 1, 10))
        h = draw(st.sampled_from(H_QUAD if platform == "quadruped" else H_UAV))
        boxes.append((0.2 * i0, 0.2 * i1, 0.2 * j0, 0.2 * j1, h))
    if separated:
        for a, b in itertools.combinations(boxes, 2):
            dx = max(a[0] - b[1], b[0] - a[1], 0.0)
            dy = max(a[2] - b[3], b[2] - a[3], 0.0)
            assume(math.hypot(dx, dy) >= 0.4 - 1e-9)
    robot = K.QUAD if platform == "quadruped" else K.UAV
    geometry = {"boxes": [{"center_m": [round((x0 + x1) / 2, 6), round((y0 + y1) / 2, 6)],
                           "size_m": [round(x1 - x0, 6), round(y1 - y0, 6)], "height_m": h}
                          for x0, x1, y0, y1, h in boxes]}
    what = draw(st.sampled_from([("edge", (0, 0), (0, 1)), ("cell", (0, 1))]))
    return Case("random boxes", K._row([6, 6, 6], robot, geometry), what, True)


_PROPERTY = settings(max_examples=6, deadline=None, derandomize=True, database=None,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@_PROPERTY
@given(box_worlds())
def test_random_box_world_verdict_ignores_spacing_and_rotation(case):
    base = at_spacing(case, 0.1)
    got = [outcome(verdict(c)) for c in (base, at_spacing(case, 0.05), rotated(base), rotated(at_spacing(case, 0.05)))]
    assert len(set(got)) == 1, (case.doc["geometry"], case.what, got)


# ---- property: raising obstacles ---------------------------------------------------------------------
@_PROPERTY
@given(box_worlds(separated=True), st.data())
def test_raising_a_box_never_turns_a_refusal_into_an_acceptance(case, data):
    # boxes kept apart: raising one only makes its faces taller and what the UAV must clear higher
    case = at_spacing(case, 0.1)
    before = verdict(case)
    k = data.draw(st.integers(0, len(case.doc["geometry"]["boxes"]) - 1))
    factor = data.draw(st.sampled_from([1.5, 3.0]))
    doc = copy.deepcopy(case.doc)
    doc["geometry"]["boxes"][k]["height_m"] = round(doc["geometry"]["boxes"][k]["height_m"] * factor, 6)
    after = verdict(Case("raised", doc, case.what, True))
    assert not (before.status == "refuse" and after.status == "accept"), (case.doc["geometry"], k, factor, _describe(before), _describe(after))


def _has_obstacles(case: Case) -> bool:
    geo = case.doc.get("geometry") or {}
    return bool(geo.get("boxes")) or any(k.startswith("building") for k in geo)


_REFUSED = [c for c in (*(g[0] for g in K.LIMIT_GROUPS.values()), *K.COMPOSITE_CASES) if not c.ok and _has_obstacles(c)]


@pytest.mark.parametrize("case", _REFUSED, ids=[c.name for c in _REFUSED])
def test_raising_every_obstacle_keeps_a_refusal(case):
    # every box top and building height x1.25 (undersides unchanged): every face and every height
    # to clear grows, so what was refused stays refused (the reason may change)
    raised = scaled_obstacles(case, 1.25)
    assert verdict(raised).status != "accept", _describe(verdict(raised))
