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

import time
from typing import Any

from dynamics.cases import ALL_CASES, Case
from dynamics.feasibility import GroundingCache, Verdict, grounders_for
from dynamics.limits import geometry_spec
from dynamics.scene3d import build_scene
from semcov.world import world_from_dict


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


def run_suite(cases: tuple[Case, ...] = ALL_CASES, cache: GroundingCache | None = None, simulate: bool = True) -> dict[str, Any]:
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
