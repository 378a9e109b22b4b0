"""The validation suite: constructed worlds whose dynamic truth is known (`dynamics.cases`), judged.

`judge` grounds a case with the same code `python -m semcov.run` uses; `run_suite` counts false
accepts (refused by truth, accepted by the check), false rejects (the reverse), wrong reasons and
undecided verdicts, and executes every accepted trajectory in Drake (`simulate_accepted`): a
quadruped walks its whole trajectory with the crawl gait of `dynamics.walk` on a contact model of
the terrain, a UAV re-flies its recorded positions closed-loop (`dynamics.execute`). A walk that
leaves the tolerance on an accepted step is a false accept of the suite. `suite_table` writes the
rows as a markdown table.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from dynamics.cases import ALL_CASES, Case
from dynamics.cases_route import ROUTE_CASES
from dynamics.cache import GroundingCache
from dynamics.verdicts import Verdict
from dynamics.grounders import grounders_for
from dynamics.scene3d import build_scene
from semcov.maps.sources import world_from_dict


SUITE_CASES: tuple[Case, ...] = ALL_CASES + ROUTE_CASES
"""The validation suite: `dynamics.cases` and the route and debris cases of `dynamics.cases_route`."""


def judge(case: Case, cache: GroundingCache | None = None) -> Verdict:
    """The verdict the grounding code gives the case's cell or transition."""
    world = world_from_dict(case.doc)
    scene = build_scene(world.grid, world.geometry, seed=world.seed, taxonomy=world.taxonomy)
    g = grounders_for(world.team, scene, cache or GroundingCache())[0]
    kind, *args = case.what
    return getattr(g, kind)(*[tuple(a) for a in args])


def simulate_accepted(case: Case, verdict: Verdict, cache: GroundingCache | None = None) -> dict | None:
    """Execute an accepted transition's trajectory in Drake (`dynamics.execute.execute_transition`):
    a quadruped walks the whole OMPL trajectory with the crawl gait on a contact model of the
    local terrain; a UAV re-flies its recorded positions closed-loop. Returns the execution row
    (ok within tolerance, reason, errors), or None for cases that judge no transition, were not
    accepted, or are quadruped steps on flat open ground (`Case.walk` False). Results are
    memoised on `cache`, so the tests and the suite execute each once."""
    from dynamics.execute import execute_transition

    if not verdict.ok or verdict.trajectory is None or case.what[0] != "transition":
        return None
    if not case.walk and case.doc["robots"][0]["platform"] == "quadruped":
        return None
    cache = cache or GroundingCache()
    memo = cache.__dict__.setdefault("executions", {})
    key = (case.name, verdict.trajectory["xyz"].tobytes())
    if key not in memo:
        world = world_from_dict(case.doc)
        scene = build_scene(world.grid, world.geometry, seed=world.seed, taxonomy=world.taxonomy)
        g = grounders_for(world.team, scene, cache)[0]
        a, b = case.what[1], case.what[2]
        memo[key] = execute_transition(g, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), verdict)
    return memo[key]


def run_suite(cases: tuple[Case, ...] = SUITE_CASES, cache: GroundingCache | None = None, simulate: bool = True) -> dict[str, Any]:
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


def suite_table(report: dict[str, Any]) -> str:
    """The rows of a `run_suite` report as a markdown table: case, truth, status, verdict, measured
    value against its limit, and for executed steps whether the Drake execution stayed within
    tolerance."""

    def num(x) -> str:
        return "" if x is None else f"{x:.3g}"

    lines = ["| case | truth | status | verdict | measured | limit | executed in Drake |", "|---|---|---|---|---:|---:|---|"]
    for r in report["rows"]:
        run = r["execution"]
        ran = "" if run is None else ("within tolerance" if run["ok"] else f"FAILED: {run['reason']}")
        lines.append(f"| {r['case']} | {r['truth']} | {r['status']} | {r['verdict']} | {num(r['value'])} | {num(r['limit'])} | {ran} |")
    return "\n".join(lines)


def walk_onto_step(height_m: float, model=None, offset_m: tuple[float, float] = (0.0, 0.0)) -> Any:
    """Walk the default quadruped (or `model`, a QuadrupedModel) straight along a row of 2 m cells
    from the first cell's centre to the second's (both shifted by `offset_m`, metres east and
    north), onto a slab `height_m` metres high whose edge crosses the path at x = 2 m, in the
    crawl's Drake contact simulation (`dynamics.walk`). No grounding check runs first: this
    measures the walk itself. Returns the WalkResult."""
    from semcov.config.motion import QuadrupedMotion
    from dynamics.quadruped import QuadrupedModel
    from dynamics.terrain import FINE_RES_M, extract_patch
    from dynamics.walk import WalkConfig, simulate_walk

    model = model or QuadrupedModel(QuadrupedMotion())
    world = world_from_dict({"name": "step", "seed": 0, "cell_size_m": 2.0, "map": {"inline": [[6, 6, 6]]},
                             "robots": [{"name": "dog", "platform": "quadruped", "start": [0, 0], "capabilities": "ground"}],
                             "geometry": {"boxes": [{"center_m": [4.0, 1.0], "size_m": [4.0, 2.0], "height_m": float(height_m)}]}})
    scene = build_scene(world.grid, world.geometry, seed=0, taxonomy=world.taxonomy)
    # the patch the grounding judges this step on (redrawn at FINE_RES_M around the box), and the
    # straight walk it tries first: from the C-space sample nearest A's centre
    pad = 0.5 * math.hypot(model.motion.body_length_m, model.motion.body_width_m) + scene.res_m
    patch = extract_patch(scene, (0, 0), (0, 1), pad, FINE_RES_M)
    x0 = (math.floor(patch.a_xy[0] / patch.res) + 0.5) * patch.res + offset_m[0]
    y0 = (math.floor(patch.a_xy[1] / patch.res) + 0.5) * patch.res + offset_m[1]
    x = np.linspace(x0, x0 + (patch.b_xy[0] - patch.a_xy[0]), 101)
    path = np.column_stack([x, np.full_like(x, y0), np.zeros_like(x)])
    return simulate_walk(model, path, lambda px, py: patch.height_at("ground", px, py), WalkConfig(terrain_res=float(patch.res)))


STEP_OFFSETS_M = ((0.0, 0.0), (-0.02, -0.02), (-0.06, -0.01), (-0.10, -0.01))
"""Start offsets (m, east and north) of the walks onto a step: where the feet land relative to the
edge decides, near the limit, whether the crawl makes it (0.16 m is walked from (0, 0) and not
from (-0.02, -0.02)), so a step counts as walked only from every one of them."""


def measure_walked_step_limit(lo_m: float = 0.10, hi_m: float = 0.20, res_m: float = 0.01, progress=None,
                              offsets: tuple = STEP_OFFSETS_M) -> dict[str, Any]:
    """The highest step on the grid lo_m, lo_m + res_m, ..., hi_m that `walk_onto_step` walks within
    tolerance from every start offset in `offsets`, by bisection (walking is assumed to get no
    easier as the step rises); `progress` is called with each (height, offset, WalkResult).
    Returns {"walked_step_limit_m", "resolution_m", "walks": [(height, offset, ok, reason, torque
    ratio)]}; the limit is None when even lo_m fails."""
    from semcov.config.motion import QuadrupedMotion
    from dynamics.quadruped import QuadrupedModel

    model = QuadrupedModel(QuadrupedMotion())
    grid = np.round(np.arange(lo_m, hi_m + res_m / 2, res_m), 4)
    walks = []

    def ok(i: int) -> bool:
        for off in offsets:
            r = walk_onto_step(float(grid[i]), model, off)
            walks.append((float(grid[i]), tuple(off), bool(r.ok), r.reason, float(r.max_torque_ratio)))
            if progress:
                progress(float(grid[i]), off, r)
            if not r.ok:
                return False
        return True

    if not ok(0):
        return {"walked_step_limit_m": None, "resolution_m": res_m, "walks": walks}
    a, b = 0, len(grid)  # grid[a] walks; grid[b] (if inside) does not
    if ok(len(grid) - 1):
        a = len(grid) - 1
    else:
        b = len(grid) - 1
        while b - a > 1:
            mid = (a + b) // 2
            a, b = (mid, b) if ok(mid) else (a, mid)
    return {"walked_step_limit_m": float(grid[a]), "resolution_m": res_m, "walks": sorted(walks)}


def walk_over_debris(fraction: float, model: Any = None) -> tuple[Any, Any]:
    """Walk the default quadruped (or `model`) straight from cell 0's centre to cell 1's across the
    scattered debris of `dynamics.cases_route._scatter` with pieces `fraction` x the 0.15 m step
    limit high (0.25 m pieces, 0.6 m apart along x, 0.5 m along y, bare ground between), in the
    crawl's Drake contact simulation; no grounding check runs first. Returns (WalkResult, the
    grounder's transition Verdict of the same step)."""
    from dynamics.cases_route import QUAD, ROAD, _scatter
    from dynamics.cases import STEP_LIMIT_M, _row
    from dynamics.quadruped import QuadrupedModel
    from dynamics.terrain import FINE_RES_M, extract_patch
    from dynamics.walk import WalkConfig, simulate_walk
    from semcov.config.motion import QuadrupedMotion

    model = model or QuadrupedModel(QuadrupedMotion())
    world = world_from_dict(_row([ROAD] * 3, QUAD, _scatter(fraction * STEP_LIMIT_M)))
    scene = build_scene(world.grid, world.geometry, seed=0, taxonomy=world.taxonomy)
    pad = 0.5 * math.hypot(model.motion.body_length_m, model.motion.body_width_m) + scene.res_m
    patch = extract_patch(scene, (0, 0), (0, 1), pad, FINE_RES_M)
    x = np.linspace(patch.a_xy[0], patch.b_xy[0], 101)
    path = np.column_stack([x, np.full_like(x, patch.a_xy[1]), np.zeros_like(x)])
    walk = simulate_walk(model, path, lambda px, py: patch.height_at("ground", px, py), WalkConfig(terrain_res=float(patch.res)))
    grounder = grounders_for(world.team, scene, GroundingCache())[0]
    assert grounder is not None  # the case's robot is a quadruped
    return walk, grounder.transition((0, 0), (0, 1))

