"""Constructed worlds whose dynamic truth is known, for the validation tests and the benchmark.

Each case is a tiny world (a row of 2 m cells) with explicit geometry, one robot, the cell or
transition to judge, and the true verdict: reachable or not, and the reason. `judge` grounds it
with the same code `python -m semcov.run` uses; `run_suite` counts false accepts (refused by truth,
accepted by the check) and false rejects (the reverse), and executes every accepted trajectory in
Drake (`simulate_accepted`): a quadruped walks its whole trajectory with the crawl gait of
`dynamics.walk` on a contact model of the terrain, a UAV re-flies its recorded positions
closed-loop (`dynamics.execute`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from dynamics.feasibility import GroundingCache, Verdict, grounders_for
from dynamics.limits import geometry_spec
from dynamics.scene3d import build_scene
from semcov.world import world_from_dict


@dataclass(frozen=True)
class Case:
    """One validation case: world document, what to judge (a cell, or a transition a -> b) and
    the truth (ok, reason)."""

    name: str
    doc: dict
    what: tuple  # ("cell", (r, c)) | ("edge", a, b) | ("transition", a, b)
    ok: bool
    reason: str = ""


def _row(classes: list[int], robot: dict, geometry: dict | None = None) -> dict:
    return {
        "name": "validation", "seed": 0, "cell_size_m": 2.0,
        "map": {"inline": [classes]},
        "robots": [robot],
        "geometry": geometry or {},
    }


QUAD = {"name": "dog", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}
UAV = {"name": "hawk", "platform": "uav", "start": [0, 0], "capabilities": "uav"}
LOW = {"flight_altitude_m": 12.0, "max_altitude_m": 20.0}  # low coverage altitude, climbs allowed up to 20 m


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


CASES: tuple[Case, ...] = (
    Case("step 0.08 m climbed", _row([6, 6, 6], QUAD, _step(0.08)), ("transition", (0, 0), (0, 1)), True),
    Case("step 0.12 m climbed", _row([6, 6, 6], QUAD, _step(0.12)), ("transition", (0, 0), (0, 1)), True),
    Case("step 0.22 m refused", _row([6, 6, 6], QUAD, _step(0.22)), ("edge", (0, 0), (0, 1)), False, "step_height"),
    Case("step 0.30 m refused", _row([6, 6, 6], QUAD, _step(0.30)), ("edge", (0, 0), (0, 1)), False, "step_height"),
    Case("step 0.17 m refused by the world limit 0.15 m", _row([6, 6, 6], QUAD, _step(0.17)), ("edge", (0, 0), (0, 1)), False, "step_height"),
    Case("gap 0.25 m refused", _row([6, 6, 6], QUAD, _gap(0.25)), ("cell", (0, 1)), False, "narrow_gap"),
    Case("gap 0.80 m passed", _row([6, 6, 6], QUAD, _gap(0.80)), ("transition", (0, 0), (0, 1)), True),
    Case("slope 45 deg refused", _row([6, 6, 6], QUAD, {"elevation_m": [[0.0, 0.0, 2.0]]}), ("edge", (0, 1), (0, 2)), False, "slope"),
    Case("slope 8.5 deg walked", _row([6, 6, 6], QUAD, {"elevation_m": [[0.0, 0.3, 0.6]]}), ("transition", (0, 1), (0, 2)), True),
    Case("building 25 m above the UAV's 20 m altitude blocks its cell", _row([6, 1, 6], UAV, _building(25.0)), ("cell", (0, 1)), False, "ceiling"),
    Case("building 19 m, within the 2 m clearance of the 20 m altitude, blocks its cell", _row([6, 1, 6], UAV, _building(19.0)), ("cell", (0, 1)), False, "ceiling"),
    Case("building 16 m below the 20 m altitude is overflown", _row([6, 1, 6], UAV, _building(16.0)), ("transition", (0, 0), (0, 1)), True),
    Case("building 6 m below the flight altitude", _row([6, 1, 6], UAV, _building(6.0)), ("transition", (0, 0), (0, 1)), True),
    Case("building 25 m overflown where the world allows a 30 m ceiling",
         _row([6, 1, 6], {**UAV, "motion": {"max_altitude_m": 30.0}}, _building(25.0)), ("cell", (0, 1)), True),
    Case("nominal level segment", _row([6, 6, 6], UAV), ("transition", (0, 0), (0, 1)), True),
    Case("step 0.22 m refused by the model-derived limit (world allows 0.30 m)",
         _row([6, 6, 6], {**QUAD, "motion": {"max_step_height_m": 0.30}}, _step(0.22)), ("edge", (0, 0), (0, 1)), False, "step_height"),
    Case("climb over a 14 m building planned at full thrust saturates the rotors in flight",
         _row([6, 6, 1], {**UAV, "motion": {"max_thrust_per_rotor_n": 2.6, "thrust_margin": 0.0, **LOW}}, _building(14.0)),
         ("transition", (0, 0), (0, 1)), False, "thrust"),
    Case("aggressive climb over a 16 m building on weak rotors",
         _row([6, 6, 1], {**UAV, "motion": {"max_thrust_per_rotor_n": 2.0, "thrust_margin": 0.0, **LOW}}, _building(16.0)),
         ("edge", (0, 0), (0, 1)), False, "thrust"),
)


def judge(case: Case, cache: GroundingCache | None = None) -> Verdict:
    """The verdict the grounding code gives the case's cell or transition."""
    world = world_from_dict(case.doc)
    scene = build_scene(world.grid, geometry_spec(world.geometry), seed=world.seed, taxonomy=world.taxonomy)
    g = grounders_for(world.team, scene, cache or GroundingCache())[0]
    kind, *args = case.what
    return getattr(g, kind)(*[tuple(a) for a in args])


def simulate_accepted(case: Case, verdict: Verdict, cache: GroundingCache | None = None) -> dict | None:
    """Execute an accepted transition's trajectory in Drake (`dynamics.execute.execute_transition`):
    a quadruped walks the whole OMPL trajectory with the crawl gait on a contact model of the
    local terrain; a UAV re-flies its recorded positions closed-loop. Returns the execution row
    (ok within tolerance, reason, errors), or None for cases that judge no transition or were
    not accepted. Results are memoised on `cache`, so the tests and the suite execute each once."""
    from dynamics.execute import execute_transition

    if not verdict.ok or verdict.trajectory is None or case.what[0] != "transition":
        return None
    cache = cache or GroundingCache()
    memo = cache.__dict__.setdefault("executions", {})
    key = (case.name, verdict.trajectory["xyz"].tobytes())
    if key not in memo:
        world = world_from_dict(case.doc)
        scene = build_scene(world.grid, geometry_spec(world.geometry), seed=world.seed, taxonomy=world.taxonomy)
        g = grounders_for(world.team, scene, cache)[0]
        memo[key] = execute_transition(g, *(tuple(x) for x in case.what[1:]), verdict)
    return memo[key]


def run_suite(cases: tuple[Case, ...] = CASES, cache: GroundingCache | None = None, simulate: bool = True) -> dict[str, Any]:
    """Judge every case; counts of false accepts / false rejects / wrong reasons, how many
    accepted trajectories were executed in Drake (`executed`) and how many of those left the
    tolerance (`execution_failures`), and per case rows. An undecided verdict is neither an
    accept nor a refusal: counted apart (`undecided`) and never as passing."""
    cache = cache or GroundingCache()
    rows, fa, fr, wrong, undecided, executed, failures = [], 0, 0, 0, 0, 0, 0
    for case in cases:
        t0 = time.perf_counter()
        v = judge(case, cache)
        dt = time.perf_counter() - t0
        if v.ok and not case.ok:
            fa += 1
        if v.infeasible and case.ok:
            fr += 1
        undecided += v.undecided
        if not case.ok and v.infeasible and v.reason != case.reason:
            wrong += 1
        run = simulate_accepted(case, v, cache) if simulate else None
        if run is not None:
            executed += 1
            failures += not run["ok"]
        rows.append({"case": case.name, "truth": "ok" if case.ok else case.reason, "verdict": "ok" if v.ok else v.reason,
                     "status": v.status, "value": v.value, "limit": v.limit, "detail": v.detail, "seconds": dt, "check": v.check, "execution": run})
    return {"cases": len(cases), "false_accepts": fa, "false_rejects": fr, "wrong_reasons": wrong, "undecided": undecided,
            "executed": executed, "execution_failures": failures, "rows": rows}
