"""The one place that composes the stages: read the world -> segment -> plan -> ground ->
re-decompose until stable.

`load_world(path)` reads a world and resolves its map source, segmenting an aerial image
(`semcov.perception.source`); `plan_world(world)` is what `python -m semcov.run`, the Zenoh agents,
the notebooks and the benchmarks call, so one world gives one plan everywhere. Motion grounding
(`dynamics.feasibility.GroundingSession`) judges; this module re-decomposes: cells a robot cannot dynamically reach become inadmissible for
it and the planner runs again, a path step over a refused or undecided edge is replaced by the
shortest detour over usable steps, until no new step is refused. The session is returned with the
plan, so that the closed-loop mission judges its replans with the same scene, cache and grounders.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dynamics.feasibility import Grounding, GroundingSession
from dynamics.cache import GroundingCache, default_cache_path
from dynamics.reach import bfs_cells
from semcov.pipeline.grounding import grounding_session
from semcov.pipeline.perception import confine_admitted, with_planning_admitted
from semcov.core.errors import SemcovError
from semcov.core.plans import Plan
from semcov.planning.registry import PLANNERS, get_planner, make_plan
from semcov.config.world import World, WorldDocument, build_team, build_world, parse_world, read_world
from semcov.maps.sources import load_map


def load_world(path: str | Path, seed: int | None = None) -> World:
    """Read, validate and build the world in `path` (YAML), segmenting its aerial image if its map
    is one (`map.image`); `seed` overrides the world's seed. SemcovError names the file and field."""
    return resolve_world(read_world(path, seed))


def world_from_dict(doc: dict[str, Any], base_dir: Path = Path("."), source: Path | None = None) -> World:
    """`load_world` for a world document already parsed (relative paths relative to `base_dir`)."""
    return resolve_world(parse_world(doc, base_dir, source))


def resolve_world(wd: WorldDocument) -> World:
    """The World of a validated document: its map read, or segmented for `map.image`
    (`semcov.perception.source.load_image_map`, through the segmentation cache; robots' start
    cells it leaves unknown, or gives a class the robot may not occupy, resolved from what the
    robots may occupy, `semcov.core.team.resolve_start_cells`)."""
    image = wd.spec.map.image
    if image is None:
        return build_world(wd, *load_map(wd))
    from semcov.perception.source import load_image_map
    from semcov.pipeline.perception import image_map_spec

    try:
        starts = [(r.name, r.start, r.capabilities) for r in build_team(wd)]
        grid, mask, perception = load_image_map(image_map_spec(image), wd.base_dir, wd.taxonomy.num_classes, wd.spec.cell_size_m,
                                                starts=starts, limits=wd.limits)
    except SemcovError as e:
        raise SemcovError(f"{wd.label}: {e}") from None
    return build_world(wd, grid, mask, perception)


def plan_coverage(world: World, planner: str | None = None, seed: int | None = None, **params) -> Plan:
    """Plan coverage for the world's team on its grid with the named planner (default: the
    world's planner, with the world's parameters updated by `params`); no motion grounding."""
    name = planner or world.planner
    merged = with_planning_admitted(world, name, {**(world.planner_params if name == world.planner else {}), **params})
    return make_plan(world.grid, world.team, name, seed=world.seed if seed is None else seed, **merged)


@dataclass
class PlannedWorld:
    """A world's plan and its grounding.

    Attributes:
        plan: the final plan (re-decomposed after grounding where grounding ran).
        grounding: the verdicts of the final plan, or None when grounding did not run.
        session: the grounding session (scene, cache, grounders) for later stages, or None.
        note: why grounding did not run ("" when it did).
    """

    plan: Plan
    grounding: Grounding | None
    session: GroundingSession | None
    note: str = ""


def takes_grounding_feedback(planner: str) -> bool:
    """Whether the named planner accepts an `admitted=` override (needed to re-decompose)."""
    return get_planner(planner).capability_aware


def repair_paths(session: GroundingSession, plan: Plan, admitted: np.ndarray) -> None:
    """Replace, in place, every step of `plan.paths` the session does not let its robot take by the
    shortest detour over admitted cells and usable steps (kept as it is when there is none)."""
    for i, g in enumerate(session.grounders):
        if g is None:
            continue
        path: list[tuple[int, int]] = [(int(r), int(c)) for r, c in np.asarray(plan.paths[i]).reshape(-1, 2)]
        repaired = path[:1]
        for u, v in zip(path[:-1], path[1:]):
            if session.usable(i, u, v):
                repaired.append(v)
                continue
            ok = admitted[i].copy()
            ok[u] = True

            def step_ok(a: tuple[int, int], b: tuple[int, int], i: int = i) -> bool:
                return session.usable(i, a, b)

            detour = bfs_cells(ok, step_ok, u, v)
            repaired.extend(detour[1:] if detour else [v])
        plan.paths[i] = np.array(repaired, dtype=np.int64).reshape(-1, 2)


def ground_plan(world, plan: Plan, session: GroundingSession, max_rounds: int = 6) -> Grounding:
    """Ground `plan` and re-decompose until no step is newly refused (at most `max_rounds` plans).

    Each round: the cells each robot can dynamically reach (`session.admitted()`) replace the
    class-admitted ones and the world's planner runs again if they changed; steps over unusable
    edges are detoured; every step is judged in full (OMPL + Drake). A refused or undecided step
    makes its edge unusable for the next round."""
    t0 = time.perf_counter()
    if max_rounds < 1:
        raise SemcovError(f"grounding: expected at least 1 planning round, got max_rounds={max_rounds}")
    admitted: np.ndarray | None = None
    transitions: list[list] = []
    rounds = 0
    while rounds < max_rounds:
        rounds += 1
        new = confine_admitted(world, session.admitted())
        if admitted is None or (new != admitted).any():
            if admitted is not None or (new != session.base).any():
                plan = plan_coverage(world, planner=plan.planner, admitted=new)
            admitted = new
        repair_paths(session, plan, admitted)
        transitions, changed = session.judge_paths(plan.paths)
        if not changed:
            break
    assert admitted is not None  # the loop ran at least once
    return session.report(plan, transitions, rounds, admitted, {"total_s": time.perf_counter() - t0})


def plan_world(world, planner: str | None = None, *, dynamics: bool = True, cache: GroundingCache | None = None,
               max_rounds: int = 6) -> PlannedWorld:
    """Plan the world's coverage and ground it in the robots' dynamics (see the module docstring).

    Args:
        world: a loaded world (`load_world`).
        planner: planner name (default: the world's).
        dynamics: False skips motion grounding.
        cache: verdict cache; None reads and writes `dynamics.cache.default_cache_path()`,
            so rerunning an unchanged world is nearly free.
        max_rounds: most re-decompositions.
    """
    plan = plan_coverage(world, planner=planner)
    if not dynamics:
        return PlannedWorld(plan, None, None, "motion grounding switched off")
    if not takes_grounding_feedback(plan.planner):
        takers = [name for name, p in PLANNERS.items() if p.capability_aware]
        return PlannedWorld(plan, None, None, f"planner {plan.planner!r} takes no grounding feedback (only {takers} do)")
    path = default_cache_path() if cache is None else None
    if cache is None:
        cache = GroundingCache.load(path) if path is not None else GroundingCache()
    misses = cache.misses
    session = grounding_session(world, cache)
    grounding = ground_plan(world, plan, session, max_rounds)
    if path is not None and cache.misses > misses:
        try:
            cache.save(path)
        except OSError:
            pass  # an unwritable cache directory costs speed, not correctness
    grounding.stats["cache_file"] = str(path) if path is not None else None
    return PlannedWorld(grounding.plan, grounding, session)
