"""LS-MCPP: local search over boundary-editing operators (Tang and Ma, AAAI 2024), from MFC.

A solution gives each robot i a connected vertex set V_i of the shared terrain graph holding its
start; together the sets cover every vertex of the rooted components (they may overlap). Robot i's
path is the STC tour of a spanning tree of V_i; with whole, unit-weight cells its cost is
2(|V_i| - 1) cell moves whatever the tree, and the makespan tau is the largest cost.

Operators edit the boundaries of the sets:
- grow (i, v): add a vertex v adjacent to V_i (possibly covered by others, creating a duplicate);
  proposed for robots whose cost is at most the mean cost; priority cost_i * N + dup(v);
- deduplicate (i, v): drop from V_i a vertex other robots also cover, if V_i stays connected and v
  is not i's start; proposed for robots above the mean cost; priority -cost_i * N - dup(v);
- exchange (i <- j, v): move a vertex v of V_j adjacent to V_i from j to i, if V_j stays connected
  and v is not j's start; proposed for receivers at most the mean cost; priority cost_i - cost_j.
Within a pool an operator is drawn with probability softmax(-priority); the pool is drawn by a
roulette wheel over weights rho (softmax), updated rho <- (1 - gamma) rho + gamma max(tau -
tau_new, 0) after each draw. Acceptance is simulated annealing: always when tau does not grow,
otherwise with probability exp(-(tau_new - tau) / T); the temperature decays T <- alpha T on each
accepted move, alpha = (t_final / t0)^(1 / iterations). Every `forced_dedup_every` iterations, and
whenever a new best makespan is reached, duplicates are removed greedily (most costly robot
first) as long as connectivity allows. The best solution seen is returned, so the makespan never
exceeds that of the MFC initial solution.

Granularity (`granularity`): "half" (the default) is the published version. Each cell is four
half-cell sub-vertices (the robot footprint is half a cell), the operators add or remove pairs of
sibling sub-vertices of one cell, and a robot's cost is the length of its extended-STC tour
(`semcov.planning.baselines.estc`) in half-cell moves, so a cell may end up half covered by each of two
robots (it is then allocated to both: allocation = unique cells of each walk). "cell" edits whole
cells (all four sub-vertices at once), where ESTC reduces to STC and the cost is 2(|V_i| - 1) cell
moves. The description above is written for cells; the half-cell rules are in the comment block
before `lsmcpp_pools.pair_subs`. Both granularities run one search loop, `_search` (through `local_search`),
which differs between them only where the block comment and its docstring say.

Modules: the operator pools and their rules are in `semcov.planning.baselines.lsmcpp_pools`, the
annealing loop in `semcov.planning.baselines.lsmcpp_search`; this module maps a grid and team onto
them and turns the sets into a plan.

Mapping (`mapping`): "cell" (the default) makes every semantic cell a terrain vertex with four
half-cell sub-vertices, as above. "subcell" maps the grid as the public reso1 / LS-MCPP code does:
every known cell is a sub-vertex, the terrain graph is their 2 x 2 contraction
(`semcov.planning.baselines.subcell`), the initial solution is MFC's cover under the same mapping, the
operators edit pairs of sibling sub-vertices (granularity "half" only) that exist in the map, a
robot starts on its start cell's own sub-vertex, costs are ESTC tour lengths in map-cell moves
(priorities and temperatures in those moves, one move = 1), and the walks are the tours themselves.
Two robots starting in one terrain vertex fail with "incompatible_roots", as the public code does.
"""


from __future__ import annotations

import time
from dataclasses import asdict
from typing import Any, Sequence

import numpy as np

from semcov.core.grid import SemanticGrid
from semcov.core.plans import Plan, PlannerFailure
from semcov.core.team import Robot
from semcov.planning.baselines.common import require_distinct_roots, rooted_part, roots, terrain_graph, walk_plan
from semcov.planning.baselines.estc import estc_tour, tour_cells
from semcov.planning.baselines.lsmcpp_pools import articulation
from semcov.planning.baselines.lsmcpp_search import GRANULARITIES, SearchParams, local_search
from semcov.planning.baselines.mfc import MAPPINGS, cover_plan, rooted_tree_cover
from semcov.planning.baselines.subcell import build_terrain, subcell_tours, weighted_tree_cover

NAME = "lsmcpp"
__all__ = ["GRANULARITIES", "NAME", "SearchParams", "articulation", "half_cell_plan", "half_cell_search", "local_search",
           "plan_lsmcpp"]


def half_cell_search(cover: np.ndarray, graph: np.ndarray, starts: np.ndarray,
                     params: SearchParams) -> tuple[np.ndarray, dict[str, Any]]:
    """Half-cell LS-MCPP from the whole-cell sets `cover` ((N, R, C) bool) on the (R, C) `graph`
    with start cells `starts` (each robot starts at its cell's bottom-right sub-vertex, the
    reference's "SE"); `params` as in `local_search`.

    Returns (best sub-vertex sets (N, 2R, 2C) bool, info as `local_search`'s)."""
    subs = np.repeat(np.repeat(np.asarray(cover, dtype=bool), 2, axis=1), 2, axis=2)
    return local_search(subs, graph, 2 * np.asarray(starts, dtype=np.int64) + 1, params, granularity="half")


def half_cell_plan(grid: SemanticGrid, subs: np.ndarray, starts: np.ndarray) -> tuple[Plan, list[np.ndarray]]:
    """Plan with one ESTC tour per sub-vertex set (from the start cell's bottom-right sub-vertex);
    the path is the cell walk of the tour and the allocation the unique cells it touches (a cell
    half covered by two robots is allocated to both). Also returns the sub-vertex tours (flat
    indices on the (2R, 2C) sub-grid)."""
    w = subs.shape[2]
    paths, tours = [], []
    for i in range(len(subs)):
        sy, sx = 2 * int(starts[i][0]) + 1, 2 * int(starts[i][1]) + 1
        tour = estc_tour(np.ascontiguousarray(subs[i]), sy, sx)
        covered = np.zeros(subs[i].size, dtype=bool)
        covered[tour] = True
        if not (covered.reshape(subs[i].shape) == subs[i]).all():
            raise PlannerFailure(NAME, "internal_error", f"robot {i}'s sub-vertex set is not connected")
        tours.append(tour)
        paths.append(tour_cells(tour, w))
    plan = walk_plan(NAME, paths, grid.shape, {"subcell_tour_moves": [int(len(t) - 1) for t in tours]})
    return plan, tours


def plan_lsmcpp(
    grid: SemanticGrid,
    team: Sequence[Robot],
    *,
    seed: int = 0,
    iterations: int = 2000,
    forced_dedup_every: int = 100,
    t0: float = 1.0,
    t_final: float = 0.1,
    gamma: float = 0.01,
    operator_priority: str = "heur",
    pool_sampling: str = "roulette",
    granularity: str = "half",
    mapping: str = "cell",
) -> Plan:
    """Capability-blind LS-MCPP on the shared terrain graph, from the MFC solution (module docstring).

    Args:
        iterations: operator draws M.
        forced_dedup_every: period S of the forced deduplication.
        t0, t_final: initial and final annealing temperature (cell moves; map-cell moves with
            mapping "subcell").
        gamma: roulette-wheel learning rate.
        operator_priority: "heur" (softmax over the priorities) or "random" (uniform) draw of an
            operator within its pool (the reference's PrioType).
        pool_sampling: "roulette" (softmax over the pool weights) or "random" (uniform) choice of
            the pool (the reference's SampleType).
        granularity: "half" (the published operators on pairs of half-cell sub-vertices, ESTC
            tours; costs in half-cell moves) or "cell" (whole-cell operators, STC tours; mapping
            "cell" only).
        mapping: "cell" (each semantic cell a terrain vertex with four half-cell sub-vertices) or
            "subcell" (the public code's: each known cell a sub-vertex, the terrain graph its 2 x 2
            contraction, MFC's cover on it; `semcov.planning.baselines.subcell`).
    Raises:
        PlannerFailure: "incompatible_roots" when two robots share a start cell (mapping "cell")
            or a terrain vertex (mapping "subcell"); "bad_parameters" for an unknown sampling mode,
            granularity or mapping, granularity "cell" with mapping "subcell", or a non-positive
            iteration count or temperature.
    """
    if operator_priority not in ("heur", "random") or pool_sampling not in ("roulette", "random"):
        raise PlannerFailure(NAME, "bad_parameters", f"operator_priority must be 'heur' or 'random' and pool_sampling "
                             f"'roulette' or 'random', got {operator_priority!r}, {pool_sampling!r}")
    if granularity not in GRANULARITIES:
        raise PlannerFailure(NAME, "bad_parameters", f"granularity must be 'half' or 'cell', got {granularity!r}")
    if mapping not in MAPPINGS:
        raise PlannerFailure(NAME, "bad_parameters", f"mapping must be 'cell' or 'subcell', got {mapping!r}")
    if mapping == "subcell" and granularity != "half":
        raise PlannerFailure(NAME, "bad_parameters", "mapping='subcell' edits pairs of sub-vertices (map cells): "
                             f"granularity must be 'half', got {granularity!r}")
    if iterations < 0 or t0 <= 0 or t_final <= 0 or forced_dedup_every < 1:
        raise PlannerFailure(NAME, "bad_parameters", f"expected iterations >= 0, t0 > 0, t_final > 0, forced_dedup_every >= 1; "
                             f"got {iterations}, {t0}, {t_final}, {forced_dedup_every}")
    t_start = time.perf_counter()
    search = SearchParams(iterations, forced_dedup_every, t0, t_final, gamma, seed, operator_priority, pool_sampling)
    if mapping == "subcell":
        terrain = build_terrain(NAME, grid, team)
        cover, mfc_info = weighted_tree_cover(terrain, NAME)
        subs = np.stack([terrain.subs_of(cover[i]) for i in range(len(team))])
        sets, info = local_search(subs, terrain.blocks, terrain.starts, search, granularity="half", full=terrain.full,
                                  unit=1.0)
        paths, moves = subcell_tours(NAME, terrain, sets)
        plan = walk_plan(NAME, paths, grid.shape, {"subcell_tour_moves": moves})
        info["makespan_unit"] = "map-cell moves"
        h, w = terrain.full.shape
        present = terrain.full.reshape(h // 2, 2, w // 2, 2).sum(axis=(1, 3))
        held = sets.reshape(len(sets), h // 2, 2, w // 2, 2).sum(axis=(2, 4))
        info["split_cells"] = int(((held > 0) & (held < present)).sum())
        unrooted = terrain.unrooted
    else:
        require_distinct_roots(NAME, team)
        graph = terrain_graph(grid)
        rooted = rooted_part(graph, team)
        starts = roots(team)
        cover, mfc_info = rooted_tree_cover(rooted, starts)
        if granularity == "half":
            sets, info = half_cell_search(cover, rooted, starts, search)
            plan, _ = half_cell_plan(grid, sets, starts)
            info["split_cells"] = int(sum(((sets[i].reshape(grid.shape[0], 2, grid.shape[1], 2).sum(axis=(1, 3)) % 4) != 0).sum()
                                          for i in range(len(sets))))
        else:
            sets, info = local_search(cover, rooted, starts, search, granularity="cell")
            plan = cover_plan(NAME, grid, sets, starts)
        unrooted = int((graph & ~rooted).sum())
    plan.info.update(info)
    params = {k: v for k, v in asdict(search).items() if k != "seed"}
    plan.info.update({"mfc_bound": mfc_info["bound"], "uncovered_unrooted": unrooted,
                      "params": {**params, "granularity": granularity, "mapping": mapping},
                      "seconds": time.perf_counter() - t_start})
    return plan
