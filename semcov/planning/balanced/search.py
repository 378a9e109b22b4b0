"""The balanced planner's partition search: offsets, boundary editing and walk sharing (`plan_balanced`, `plan_balanced_steps`).

The method is described in `semcov.planning.balanced`: start from the proposed partition, raise
robots' offsets, hand border cells between regions, share cells another walk passes, and never
return a plan slower than the proposed one. Deterministic: bounded by cells walked, not the clock.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, fields, replace
from typing import Callable, Sequence

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.plans import Plan
from semcov.core.team import Robot, admitted_masks
from semcov.planning.balanced.cost import OBJECTIVES, StepCost, reach_masks, team_step_costs, walk_time_s
from semcov.planning.balanced.bound import lower_bound
from semcov.planning.balanced.seeds import SEED_RESTARTS, centroidal_seeds
from semcov.planning.balanced.orderings import (
    DIST_ROWS_MAX_ENTRIES, PROPOSED_ORDERING, SCORED, SCORED_ORDERINGS, WALK_ORDERINGS, _DistRows, _best_ordering,
    best_walk, close_path, ordered_walk,
)


class _Scorer:
    """Best walk times over SCORED_ORDERINGS for candidate regions, cached per (robot, region)."""

    def __init__(self, admitted: np.ndarray, team: Sequence[Robot], costs: Sequence[StepCost], budget: list[int],
                 closed: bool = False):
        self.admitted = [np.ascontiguousarray(a, dtype=bool) for a in admitted]
        self.team = team
        self.costs = costs
        self.cache: dict[tuple[int, bytes], float] = {}
        self.walks = 0
        self.budget = budget  # [grid cells still to walk over]; shared with `_Walks`
        self.closed = closed  # walks return to their start (tours)

    def time(self, i: int, region: np.ndarray) -> float:
        key = (i, np.packbits(region).tobytes())
        hit = self.cache.get(key)
        if hit is None:
            _, hit = _best_ordering(self.admitted[i], region & self.admitted[i], self.team[i].start, self.costs[i],
                                    SCORED_ORDERINGS, self.closed)
            self.cache[key] = hit
            self.walks += SCORED
            self.budget[0] -= SCORED * region.size
        return hit

    def times(self, owner: np.ndarray) -> np.ndarray:
        return np.array([self.time(i, owner == i) for i in range(len(self.team))])


def _objective(times: np.ndarray) -> tuple[float, ...]:
    return tuple(np.round(np.sort(times)[::-1], 9))


def _offset_owner(dist: np.ndarray, reach: np.ndarray, offsets: np.ndarray, fixed_owner: np.ndarray) -> np.ndarray:
    """(R, C) int16 owner: fixed cells keep theirs, shared cells go to argmin d_i + b_i (ties: lowest i)."""
    key = np.where(reach, dist + offsets[:, None, None], np.inf)
    owner = np.argmin(key, axis=0).astype(np.int16)
    owner[~reach.any(axis=0)] = -1
    return np.where(fixed_owner >= 0, fixed_owner, owner).astype(np.int16)


@dataclass(frozen=True)
class SearchLimits:
    """Search effort of `plan_balanced` (the world file's `planner.params` of the balanced planners).

    Attributes:
        max_rounds: offset-search rounds at most (step 3), and rounds of step 6 at most.
        breakpoints_per_round: offsets tried per round for the longest robot (step 3).
        max_edits: accepted boundary transfers at most (step 4, and per round of step 6).
        walk_budget_cells: steps 3, 4 and 6 stop trying partitions once the walks they scored add
            up to this many grid cells (a deterministic budget; it binds from about 200 x 200 cells
            up, below that the other limits end the search first).
    """

    max_rounds: int = 60
    breakpoints_per_round: int = 12
    max_edits: int = 200
    walk_budget_cells: int = 20_000_000


@dataclass(frozen=True)
class _Problem:
    """What the partition search works on (plain values, fixed for one plan).

    Attributes:
        dist: (N, R, C) int32 grid-step distances of each robot from its start through its
            admitted cells (-1 unreachable).
        reach: (N, R, C) bool, dist >= 0.
        fixed_owner: (R, C) int16: the robot a cell is fixed to (reached by one robot only, or a
            start cell), -1 for the others.
        shared: (R, C) bool: reached by several robots and not fixed (what the search hands out).
        costs: each robot's `StepCost` (seconds, or moves with objective="steps").
    """

    dist: np.ndarray
    reach: np.ndarray
    fixed_owner: np.ndarray
    shared: np.ndarray
    costs: Sequence[StepCost]


def _problem(team: Sequence[Robot], admitted: np.ndarray, costs: Sequence[StepCost]) -> _Problem:
    """Step 1: each robot's reach, the fixed cells and the shared ones."""
    n = len(team)
    dist, reach = reach_masks(team, admitted)
    count = reach.sum(axis=0)
    fixed_owner = np.full(admitted.shape[1:], -1, dtype=np.int16)
    single = count == 1
    fixed_owner[single] = np.argmax(reach, axis=0)[single]
    for i in reversed(range(n)):  # a start cell is its own robot's (the first listed, if shared)
        if reach[i][team[i].start]:  # (not where `admitted` excludes it)
            fixed_owner[team[i].start] = i
    return _Problem(dist, reach, fixed_owner, (count > 1) & (fixed_owner < 0), costs)


def _boundary_edit(owner: np.ndarray, times: np.ndarray, problem: _Problem, time_of: Callable[[int, np.ndarray], float],
                   max_edits: int, budget: list[int], chain: bool = False) -> tuple[np.ndarray, np.ndarray, int]:
    """Step 4: hand shared cells of the longest robot m on the border of a shorter robot j's
    region to j, the cells most distant from m relative to j first, in chunks sized by the time
    gap and halved until max(new t_m, new t_j) < t_m; with `chain`, where the longest robot can
    hand nothing on, the next longest ones try in turn (the longest time stays, the next ones
    fall, so cells can pass along a chain of neighbours towards a robot the longest one does not
    border). Returns (owner, times, accepted edits)."""
    n = len(times)
    edits = 0
    while edits < max_edits and n > 1 and budget[0] > 0:
        moved = None
        for m in np.argsort(-times, kind="stable"):  # the longest first (ties: the lowest index, as argmax)
            moved = _hand_over(owner, times, problem, time_of, int(m))
            if moved is not None or budget[0] <= 0 or not chain:
                break
        if moved is None:
            break
        owner, times = moved
        edits += 1
    return owner, times, edits


def _hand_over(owner: np.ndarray, times: np.ndarray, problem: _Problem, time_of: Callable[[int, np.ndarray], float],
               m: int) -> tuple[np.ndarray, np.ndarray] | None:
    """One transfer of `_boundary_edit` from robot m to the shortest robot that takes one, or None."""
    shared, reach, dist, costs = problem.shared, problem.reach, problem.dist, problem.costs
    mine = shared & (owner == m)
    for j in np.argsort(times):
        j = int(j)
        if j == m or times[j] >= times[m]:
            continue
        oj = owner == j
        nb = np.zeros_like(mine)
        nb[1:] |= oj[:-1]
        nb[:-1] |= oj[1:]
        nb[:, 1:] |= oj[:, :-1]
        nb[:, :-1] |= oj[:, 1:]
        cells = np.argwhere(mine & reach[j] & nb)
        if len(cells) == 0:
            continue
        dm, dj = dist[m][cells[:, 0], cells[:, 1]], dist[j][cells[:, 0], cells[:, 1]]
        cells = cells[np.lexsort((-dm, dj - dm))]
        gap = (times[m] - times[j]) / (costs[m].move_s + costs[j].move_s)
        k = int(min(len(cells), max(1, math.floor(gap))))
        while k >= 1:
            o = owner.copy()
            o[cells[:k, 0], cells[:k, 1]] = j
            tm, tj = time_of(m, o == m), time_of(j, o == j)
            if max(tm, tj) < times[m] - 1e-9:
                times = times.copy()
                times[m], times[j] = tm, tj
                return o, times
            k //= 2
    return None


def _offset_search(problem: _Problem, scorer: _Scorer, limits: SearchLimits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps 2-3: from the proposed partition (zero offsets), raise the longest robot's offset to
    each of its next breakpoints while that lowers the objective. Returns (offsets, owner, times)."""
    dist, reach, fixed_owner, shared = problem.dist, problem.reach, problem.fixed_owner, problem.shared
    n = len(dist)
    offsets = np.zeros(n)
    owner = _offset_owner(dist, reach, offsets, fixed_owner)
    times = scorer.times(owner)
    best = _objective(times)
    distf = dist.astype(float)
    for _ in range(limits.max_rounds if shared.any() and n > 1 else 0):
        if scorer.budget[0] <= 0:
            break
        m = int(np.argmax(times))
        mine = shared & (owner == m)
        if not mine.any():
            break
        # margin of each of m's shared cells to its next-best reaching robot
        other = np.where(reach, distf + offsets[:, None, None], np.inf)
        other[m] = np.inf
        margin = other.min(axis=0) - (distf[m] + offsets[m])
        levels = np.unique(margin[mine & np.isfinite(margin)])
        if len(levels) == 0:
            break
        per = limits.breakpoints_per_round
        picks = levels[:per] if len(levels) <= per else levels[np.unique(np.linspace(0, len(levels) - 1, per).round().astype(int))]
        cand = None
        for lv in picks:
            trial = offsets.copy()
            trial[m] += lv + 0.5  # past the breakpoint, off any tie
            o = _offset_owner(dist, reach, trial, fixed_owner)
            t = scorer.times(o)
            obj = _objective(t)
            if obj < best and (cand is None or obj < cand[0]):
                cand = (obj, trial, o, t)
        if cand is None:
            break
        best, offsets, owner, times = cand
    return offsets, owner, times


class _Walks:
    """The robots' current walks and times; `trial` scores a region with SCORED_ORDERINGS and
    remembers the walk, `commit` adopts the remembered walks of a new partition."""

    def __init__(self, admitted: np.ndarray, team: Sequence[Robot], costs: Sequence[StepCost], owner: np.ndarray,
                 budget: list[int], dist: Sequence[_DistRows | None] | None = None, closed: bool = False):
        self.admitted, self.team, self.costs, self.budget = admitted, team, costs, budget
        self.dist: Sequence[_DistRows | None] = dist if dist is not None else [None] * len(team)  # per robot, or None
        self.closed = closed  # walks return to their start (tours)
        found = [best_walk(admitted[i], owner == i, r.start, costs[i], WALK_ORDERINGS, tour=True, dist=self.dist[i],
                           closed=closed)
                 for i, r in enumerate(team)]
        self.paths = [p for p, _ in found]
        self.times = np.array([t for _, t in found])
        self.owner = owner.copy()
        self.tried: dict[tuple[int, bytes], tuple[tuple, float]] = {}

    def trial(self, i: int, region: np.ndarray) -> float:
        key = (i, np.packbits(region).tobytes())
        if key not in self.tried:  # the best ordering only; `commit` walks it for the regions it adopts
            self.tried[key] = _best_ordering(self.admitted[i], region & self.admitted[i], self.team[i].start,
                                             self.costs[i], SCORED_ORDERINGS, self.closed)
            self.budget[0] -= SCORED * region.size
        return self.tried[key][1]

    def commit(self, owner: np.ndarray, times: np.ndarray) -> None:
        for i in range(len(self.team)):
            region = owner == i
            # a region the edits changed, or gave back as it was with a time of theirs (scored by
            # `trial`, which may differ from this walk's: with tours in seconds it leaves out the
            # turns on the way back)
            if (region != (self.owner == i)).any() or not math.isclose(times[i], self.times[i], rel_tol=1e-9, abs_tol=1e-9):
                ordering, t = self.tried[(i, np.packbits(region).tobytes())]
                self.paths[i] = ordered_walk(self.admitted[i], region, self.team[i].start, ordering)
                if self.closed:
                    self.paths[i] = close_path(self.admitted[i], self.paths[i], self.team[i].start)
                self.times[i] = t
        assert np.allclose(self.times, times)
        self.owner = owner.copy()
        self.tried.clear()

    def share(self, owner: np.ndarray, shared: np.ndarray) -> int:
        """Step 6: a shared cell of robot m that another robot's walk already passes goes to the
        fastest such robot (whose walk stays as it is), if m's walk over the rest is faster.
        Edits `owner` in place; returns the number of robots whose time fell."""
        gained = 0
        for m in np.argsort(-self.times):
            m = int(m)
            passed = np.full(owner.shape, -1, dtype=np.int16)
            for j in np.argsort(-self.times):  # written slowest first: the fastest passer wins
                if int(j) != m:
                    passed[self.paths[j][:, 0], self.paths[j][:, 1]] = j
            give = (owner == m) & (passed >= 0) & shared
            if not give.any():
                continue
            path, t = best_walk(self.admitted[m], (owner == m) & ~give, self.team[m].start, self.costs[m],
                                WALK_ORDERINGS, tour=True, dist=self.dist[m], closed=self.closed)
            if t < self.times[m] - 1e-9:
                owner[give] = passed[give]
                self.paths[m], self.times[m] = path, t
                gained += 1
        self.owner = owner.copy()
        return gained


def _search_limits(planner: str, limits: dict[str, int]) -> SearchLimits:
    """`SearchLimits` from keyword arguments; SemcovError naming an unknown one."""
    known = [f.name for f in fields(SearchLimits)]
    unknown = sorted(k for k in limits if k not in known)
    if unknown:
        raise SemcovError(f"{planner} planner: unknown parameter(s) {unknown}; expected some of {known}")
    return SearchLimits(**limits)


def _dist_rows(shape: tuple[int, ...], n: int) -> list[_DistRows] | None:
    """One `_DistRows` per robot (two frames of n x n int32 rows) while they fit DIST_ROWS_MAX_ENTRIES."""
    cells = int(np.prod(shape))
    return [_DistRows(cells) for _ in range(n)] if 2 * n * cells * cells <= DIST_ROWS_MAX_ENTRIES else None


def _share_and_edit(walks: _Walks, owner: np.ndarray, problem: _Problem, limits: SearchLimits,
                    chain: bool = False) -> tuple[np.ndarray, int, int]:
    """Step 6: walk sharing, then boundary editing on the walks (`_boundary_edit`'s `chain`),
    until neither helps. Returns (owner, robots whose time fell by sharing, accepted boundary edits)."""
    shares = edits = 0
    for _ in range(limits.max_rounds if len(walks.team) > 1 and problem.shared.any() else 0):
        gained = walks.share(owner, problem.shared)
        shares += gained
        owner, new_times, more = _boundary_edit(owner, walks.times.copy(), problem, walks.trial, limits.max_edits,
                                                walks.budget, chain)
        edits += more
        walks.commit(owner, new_times)
        if (not gained and not more) or walks.budget[0] <= 0:
            break
    return owner, shares, edits


def _proposed_times(walks: _Walks, proposed_owner: np.ndarray) -> np.ndarray:
    """Each robot's time walking the proposed partition in the proposed ordering."""
    return np.array([
        _best_ordering(walks.admitted[i], (proposed_owner == i) & walks.admitted[i], r.start, walks.costs[i],
                       (PROPOSED_ORDERING,), walks.closed)[1]
        for i, r in enumerate(walks.team)])


def _objective_info(grid: SemanticGrid, team: Sequence[Robot], admitted: np.ndarray, objective: str, walks: _Walks,
                    proposed_times: np.ndarray) -> dict:
    """The objective's part of `Plan.info` (see `plan_balanced`'s Returns)."""
    paths, final = walks.paths, walks.times
    if walks.closed:  # the tours' own times (the search scores a way back without its turns)
        final = np.array([walk_time_s(p, c) for p, c in zip(paths, walks.costs)])
    if objective == "steps":
        seconds = team_step_costs(grid, team)
        times_s = [walk_time_s(p, c) for p, c in zip(paths, seconds)]
        return {"objective": objective, "robot_moves": [int(t) for t in final], "makespan_moves": int(max(final, default=0)),
                "robot_times_s": times_s, "mission_time_s": float(max(times_s, default=0.0)),
                "proposed_partition_makespan_moves": int(proposed_times.max()),
                "lower_bound": lower_bound(grid, team, admitted, seconds)}
    return {"objective": objective, "robot_times_s": [float(t) for t in final],
            "mission_time_s": float(max(final, default=0.0)),
            "proposed_partition_mission_time_s": float(proposed_times.max()),
            "lower_bound": lower_bound(grid, team, admitted, walks.costs)}


def plan_balanced(
    grid: SemanticGrid,
    team: Sequence[Robot],
    *,
    seed: int = 0,
    admitted: np.ndarray | None = None,
    step_costs: Sequence[StepCost] | None = None,
    objective: str = "time",
    tours: bool = False,
    **limits: int,
) -> Plan:
    """Capability-aware coverage plan minimising mission time (see the module docstring).

    Args:
        grid: the semantic map (its cell_size_m, metres, scales the move times).
        team: robots; their `motion` limits give the speeds and turn costs.
        seed: unused (the method is deterministic); accepted for a uniform planner signature.
        admitted: optional (N, R, C) bool override of the cells each robot may occupy (as for the
            proposed planner; motion grounding passes the dynamically reachable cells).
        step_costs: optional per-robot `StepCost` (seconds) replacing the motion-limit model (only
            with objective="time").
        objective: "time" (default) minimises the mission time in seconds under the cost model;
            "steps" minimises the makespan in moves (every move costs 1, turns 0, for every robot,
            whatever its speed), i.e. the same search with `StepCost(1.0)` for each robot.
        tours: every walk returns to its robot's start (closed tours: a UAV back at its launch
            point, a team back at its staging area); the search scores each region's walk with
            its way back (in seconds: its moves, the turns on the way back left out of the
            search; the times reported are the tours' own).
        **limits: the search effort, fields of `SearchLimits` (max_rounds, breakpoints_per_round,
            max_edits, walk_budget_cells; their defaults where left out).
    Returns:
        Plan "balanced"; info holds the objective, the robot times (s), the mission time (s), the
        lower bound (`lower_bound`, with `step_costs` where given), the proposed plan's value of the
        objective (the proposed partition in the proposed ordering: "proposed_partition_mission_time_s"
        in seconds, or with objective="steps" "proposed_partition_makespan_moves"), whether the search
        fell back to the proposed partition, and the walks scored. With objective="steps" it also
        holds "robot_moves" and "makespan_moves"; its robot and mission times are those of the same
        walks under the motion-limit cost model.
    Raises:
        SemcovError: an unknown `objective` or search limit, or `step_costs` with objective="steps"
            (there every move costs 1 and turns nothing, so step costs cannot apply).
    """
    del seed
    search = _search_limits("balanced", limits)
    if objective not in OBJECTIVES:
        raise SemcovError(f"balanced planner: objective {objective!r} unknown; expected one of {list(OBJECTIVES)}")
    if objective == "steps" and step_costs is not None:
        raise SemcovError("balanced planner: step_costs cannot apply with objective='steps' (every move costs 1 and "
                          "turns nothing there); drop step_costs, or use objective='time'")
    return _plan(grid, team, admitted, step_costs, objective, search, bool(tours))


def _plan(grid: SemanticGrid, team: Sequence[Robot], admitted: np.ndarray | None, step_costs: Sequence[StepCost] | None,
          objective: str, search: SearchLimits, tours: bool = False) -> Plan:
    """`plan_balanced` on checked arguments: steps 1-6 of the module docstring, then the plan."""
    t0 = time.perf_counter()
    n = len(team)
    admitted = np.asarray(admitted_masks(grid, team) if admitted is None else admitted, dtype=bool)
    if objective == "steps":
        costs = [StepCost(1.0)] * n
    else:
        costs = list(team_step_costs(grid, team) if step_costs is None else step_costs)
    problem = _problem(team, admitted, costs)
    budget = [int(search.walk_budget_cells)]
    scorer = _Scorer(admitted, team, costs, budget, tours)
    offsets, owner, times = _offset_search(problem, scorer, search)
    proposed_owner = _offset_owner(problem.dist, problem.reach, np.zeros(n), problem.fixed_owner)
    owner, times, edits = _boundary_edit(owner, times, problem, scorer.time, search.max_edits, budget)
    # step 5: ordering, the fastest of WALK_ORDERINGS (and the run-by-run and 2-opt walks) per robot
    dist_rows = _dist_rows(grid.shape, n)
    walks = _Walks(admitted, team, costs, owner, budget, dist_rows, tours)
    owner, shares, more = _share_and_edit(walks, owner, problem, search)
    edits += more
    # step 4b: the start-based partition with chained edits and seeded partitions (steps 2-4 from
    # seeds spread over the reach, chained edits); the best one that scores below the start-based
    # partition is walked (steps 5-6) too, and the faster of the two final plans is kept, so no
    # plan ends above the start-based one
    seeded, best, found = False, _objective(times), None
    for first in range(-1, min(n, SEED_RESTARTS)) if n > 1 and problem.shared.any() else ():
        if budget[0] <= 0:
            break
        if first < 0:  # the start-based partition again, with chained edits
            grown = problem
        else:
            _, seed_dist = centroidal_seeds(admitted, problem.reach, problem.fixed_owner, [r.start for r in team], first)
            grown = replace(problem, dist=seed_dist)
        s_offsets, s_owner, s_times = _offset_search(grown, scorer, search)
        s_owner, s_times, s_edits = _boundary_edit(s_owner, s_times, grown, scorer.time, search.max_edits, budget, True)
        if _objective(s_times) < best:
            best, found = _objective(s_times), (grown, s_offsets, s_owner, s_edits)
    if found is not None and budget[0] > 0:
        grown, s_offsets, s_owner, s_edits = found
        s_walks = _Walks(admitted, team, costs, s_owner, budget, dist_rows, tours)
        s_owner, s_shares, s_more = _share_and_edit(s_walks, s_owner, grown, search, True)
        if _objective(s_walks.times) < _objective(walks.times):
            seeded, walks, owner, offsets = True, s_walks, s_owner, s_offsets
            shares, edits = s_shares, edits + s_edits + s_more
    # the proposed plan (its partition, its ordering): never end above it; the partition search
    # scores with SCORED_ORDERINGS, which do not hold the proposed ordering, so check, and where the
    # search ended above it, keep the proposed partition with its own fastest walks instead
    proposed_times = _proposed_times(walks, proposed_owner)
    fell_back = bool(n and walks.times.max() > proposed_times.max() + 1e-9)
    if fell_back:
        owner = proposed_owner
        walks = _Walks(admitted, team, costs, owner, budget, dist_rows, tours)
    allocation = owner[None, :, :] == np.arange(n)[:, None, None]
    info = {
        **_objective_info(grid, team, admitted, objective, walks, proposed_times),
        "offsets": [float(b) for b in offsets],
        "boundary_edits": edits,
        "walk_shares": shares,
        "walks_scored": scorer.walks,
        "seeded_partition": seeded,
        "tours": tours,
        "fell_back_to_proposed_partition": fell_back,
        "step_costs": [asdict(c) for c in costs],
    }
    return Plan("balanced", allocation, walks.paths, time.perf_counter() - t0, info)


def plan_balanced_steps(
    grid: SemanticGrid,
    team: Sequence[Robot],
    *,
    seed: int = 0,
    admitted: np.ndarray | None = None,
    objective: str | None = None,
    step_costs: Sequence[StepCost] | None = None,
    tours: bool = False,
    **limits: int,
) -> Plan:
    """The `balanced_steps` planner: `plan_balanced` with objective="steps", i.e. the same guarantees
    and search minimising the makespan in moves (every move of every robot costs 1, turns 0) instead
    of the mission time in seconds. The other arguments are `plan_balanced`'s. Plan
    "balanced_steps", so that motion grounding's re-decomposition (which re-runs the plan's planner
    by name with `admitted=`) stays in steps.

    Raises:
        SemcovError: `objective` or `step_costs` given (the objective is fixed to moves here, where
            step costs cannot apply; the `balanced` planner takes both), or an unknown search limit.
    """
    given = [k for k, v in (("objective", objective), ("step_costs", step_costs)) if v is not None]
    if given:
        raise SemcovError(f"balanced_steps planner: {' and '.join(given)} cannot apply (it minimises the makespan in "
                          "moves, every move costing 1 and turns nothing); use the 'balanced' planner for those")
    del seed
    plan = _plan(grid, team, admitted, None, "steps", _search_limits("balanced_steps", limits), bool(tours))
    plan.planner = "balanced_steps"
    return plan


def _signature_with_limits(fn: Callable[..., Plan]) -> None:
    """Show `SearchLimits`' fields as `fn`'s keyword-only parameters (with their defaults) in
    `inspect.signature`, in place of the **limits that takes them, so that the parameters a world
    file may set are named in the planner's signature (as `semcov.planning.registry` declares them)."""
    import inspect

    sig = inspect.signature(fn)
    params = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
    params += [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default, annotation="int")
               for f in fields(SearchLimits)]
    fn.__signature__ = sig.replace(parameters=params)  # type: ignore[attr-defined]


_signature_with_limits(plan_balanced)
_signature_with_limits(plan_balanced_steps)
