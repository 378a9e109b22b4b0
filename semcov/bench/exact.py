"""Exact min-makespan multi-robot coverage on small grids (benchmarks and tests only, never planning).

The problem: robots r = 0..N-1 start on cells s_r of an R x C grid; robot r may occupy only its
admitted cells A_r (an (N, R, C) bool mask, e.g. `semcov.core.team.admitted_masks`), and moves to a
4-adjacent cell per step. The cells to cover are U, every cell some robot reaches from its start
through its own admitted cells (the set the capability-aware planners cover). A plan is one walk
per robot from its start (a walk may revisit cells, robots may share cells); it is feasible when the
walks together visit every cell of U. The makespan is the largest number of moves of a walk; with
`closed=True` every walk must end on its start (a closed tour) and the makespan counts the moves
back too. `solve_min_makespan` finds the least makespan and proves it.

Method: a decision model per horizon T, solved with OR-Tools CP-SAT: booleans x[r, t, v] (robot r
on cell v after t moves) for t = 0..T and v in r's reach, exactly one per (r, t), each position at
t + 1 adjacent to the one at t, every cell of U occupied by some admitted robot at some t. Every
robot moves at each of the T steps (no waiting): a walk of k <= T moves extends to exactly T moves
by stepping back and forth at its end (for a closed tour T is even, and the extension returns), so
"makespan <= T" and "walks of exactly T moves" are the same question, and exact-T walks fix each
cell's parity at each t (the grid is bipartite). A robot whose start has no admitted neighbour
stays put. Redundant constraints: x[r, t, v] = 0 where v is further than t moves from s_r (closed:
further than min(t, T - t)); a robot visits at most floor(T/2) + 1 cells of its start's colour and
ceil(T/2) of the other.

Search: from an upper bound downwards (a planner's makespan, whose feasibility the solver checks
itself, or upwards from the lower bound without one) until T is proven infeasible and T + 1
feasible, or T + 1 is the lower bound. The optimum is reported only when both are proven; a solve
that ends without a proof (time limit) leaves the instance `unproven` with the bounds it has. The
walks of the best solution are returned and checked by `check_walks`.

Lower bound (`lower_bound_moves`): every cell of U needs a robot that reaches it, so T >= max over
U of the least distance from an admitting robot's start (closed: twice that); a walk of T moves
visits at most T + 1 cells (closed: max(T, 1)), so N (T + 1) >= |U|.

In seconds (`solve_min_time`): the mission time under the balanced planner's cost model (moves at
each robot's speed, turn costs between consecutive moves), minimised by one CP-SAT model whose
horizons come from a known achievable time; see its docstring for the rounding of step costs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.gridsearch import bfs_distance

STATUSES = ("optimal", "unproven")


@dataclass
class ExactResult:
    """The outcome of `solve_min_makespan`.

    Attributes:
        status: "optimal" (the makespan is proven least: T feasible and T - 1 proven infeasible or
            below the lower bound) or "unproven" (a solve hit its limit: only the bounds hold).
        makespan: the proven optimum in moves (status "optimal"), else None.
        lower: the largest makespan proven infeasible plus one (moves).
        upper: the least makespan with walks found by the solver (moves), None if none was found.
        paths: per robot an (L, 2) int64 walk of `upper` moves (rows, cols), None without one.
        solves: (T, CP-SAT status name, wall seconds) per decision solve, in order.
        wall_s: total wall time in seconds.
    """

    status: str
    makespan: int | None
    lower: int
    upper: int | None
    paths: list[np.ndarray] | None
    solves: list[tuple[int, str, float]] = field(default_factory=list)
    wall_s: float = 0.0


def _check_inputs(admitted: np.ndarray, starts: Sequence[tuple[int, int]]) -> np.ndarray:
    admitted = np.asarray(admitted)
    if admitted.ndim != 3 or admitted.dtype != bool or 0 in admitted.shape:
        raise SemcovError(f"exact: admitted must be a non-empty (N, R, C) bool array, got shape {admitted.shape} dtype {admitted.dtype}")
    if len(starts) != admitted.shape[0]:
        raise SemcovError(f"exact: starts has {len(starts)} cells for {admitted.shape[0]} robots; expected one per robot")
    for i, (r, c) in enumerate(starts):
        if not (0 <= r < admitted.shape[1] and 0 <= c < admitted.shape[2]) or not admitted[i, r, c]:
            raise SemcovError(f"exact: starts[{i}] {[int(r), int(c)]} is off the grid or not admitted to robot {i}")
    return admitted


def reach_distances(admitted: np.ndarray, starts: Sequence[tuple[int, int]]) -> np.ndarray:
    """(N, R, C) int32 grid-step distance of each cell from robot i's start through its admitted
    cells, -1 where it cannot reach."""
    admitted = _check_inputs(admitted, starts)
    return np.stack([bfs_distance(np.ascontiguousarray(admitted[i]), int(r), int(c)) for i, (r, c) in enumerate(starts)])


def _targets(dist: np.ndarray, targets: np.ndarray | None) -> np.ndarray:
    """The cells to visit: `targets` ((R, C) bool) or, without it, every cell some robot reaches;
    SemcovError for a target no robot reaches."""
    reach: np.ndarray = np.asarray((dist >= 0).any(axis=0))
    if targets is None:
        return reach
    targets = np.asarray(targets)
    if targets.shape != reach.shape or targets.dtype != bool:
        raise SemcovError(f"exact: targets must be an {reach.shape} bool array, got shape {targets.shape} dtype {targets.dtype}")
    if (targets & ~reach).any():
        raise SemcovError(f"exact: target cell {np.argwhere(targets & ~reach)[0].tolist()} is reached by no robot")
    return targets


def lower_bound_moves(admitted: np.ndarray, starts: Sequence[tuple[int, int]], closed: bool = False,
                      targets: np.ndarray | None = None) -> int:
    """The lower bound of the module docstring on the makespan in moves (open walks or closed
    tours); `targets` as for `solve_min_makespan`."""
    dist = reach_distances(admitted, starts)
    reach = dist >= 0
    targets = _targets(dist, targets)
    if not targets.any():
        return 0
    far = np.where(reach, dist, np.iinfo(np.int32).max).min(axis=0)
    reach_bound = int(far[targets].max())
    # the walks visit every target and every start: at most T + 1 (closed: max(T, 1)) cells each
    n = len(starts)
    u = int(targets.sum()) + len({tuple(s) for s in starts} - {tuple(int(v) for v in rc) for rc in np.argwhere(targets)})
    if closed:
        reach_bound *= 2
        count_bound = 0 if u <= n else math.ceil(u / n)
        return max(reach_bound, count_bound + (count_bound % 2))  # closed tours on a bipartite grid: even
    return max(reach_bound, math.ceil(u / n) - 1)


def check_walks(admitted: np.ndarray, starts: Sequence[tuple[int, int]], paths: Sequence[np.ndarray], closed: bool = False,
                targets: np.ndarray | None = None) -> int:
    """Validate walks against the problem and return their makespan in moves.

    Each walk must start on its robot's start (and end there if `closed`), step between 4-adjacent
    cells, occupy only its robot's admitted cells, and the walks together must visit every target
    (default: every cell some robot reaches). Raises SemcovError naming the robot and step otherwise."""
    dist = reach_distances(admitted, starts)
    targets = _targets(dist, targets)
    seen = np.zeros_like(targets)
    worst = 0
    for i, path in enumerate(paths):
        p = np.asarray(path, dtype=np.int64).reshape(-1, 2)
        if len(p) == 0 or tuple(p[0]) != tuple(starts[i]):
            raise SemcovError(f"walk {i}: expected to start at {list(starts[i])}")
        if closed and tuple(p[-1]) != tuple(starts[i]):
            raise SemcovError(f"walk {i}: a closed tour must end at its start {list(starts[i])}, ends at {p[-1].tolist()}")
        steps = np.abs(np.diff(p, axis=0)).sum(axis=1)
        if (steps != 1).any():
            k = int(np.argmax(steps != 1))
            raise SemcovError(f"walk {i}: step {k} from {p[k].tolist()} to {p[k + 1].tolist()} is not a 4-adjacent move")
        inside = (p[:, 0] >= 0) & (p[:, 0] < targets.shape[0]) & (p[:, 1] >= 0) & (p[:, 1] < targets.shape[1])
        if not inside.all() or not admitted[i, p[:, 0], p[:, 1]].all():
            k = int(np.argmax(~inside)) if not inside.all() else int(np.argmax(~admitted[i, p[:, 0], p[:, 1]]))
            raise SemcovError(f"walk {i}: cell {p[k].tolist()} (position {k}) is not admitted to robot {i}")
        seen[p[:, 0], p[:, 1]] = True
        worst = max(worst, len(p) - 1)
    missed = np.argwhere(targets & ~seen)
    if len(missed):
        raise SemcovError(f"walks: {len(missed)} reachable cells are not visited, first {missed[0].tolist()}")
    return worst


def _decide(dist: np.ndarray, admitted: np.ndarray, starts: Sequence[tuple[int, int]], targets: np.ndarray, horizon: int,
            closed: bool, time_limit_s: float, seed: int) -> tuple[str, list[np.ndarray] | None]:
    """One CP-SAT decision solve: walks of exactly `horizon` moves visiting every target cell?
    Returns (status name, walks or None)."""
    from ortools.sat.python import cp_model

    n, n_rows, n_cols = admitted.shape
    reach = dist >= 0
    model = cp_model.CpModel()
    pos: list[list[dict[tuple[int, int], Any]]] = []  # per robot, per t: cell -> var
    cover: dict[tuple[int, int], list] = {}
    for i, (sr, sc) in enumerate(starts):
        cells = [tuple(int(v) for v in rc) for rc in np.argwhere(reach[i])]
        mobile = any(reach[i, sr + dr, sc + dc] for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                     if 0 <= sr + dr < n_rows and 0 <= sc + dc < n_cols)
        layers: list[dict[tuple[int, int], Any]] = []
        for t in range(horizon + 1):
            layer: dict[tuple[int, int], Any] = {}
            for (r, c) in cells:
                d = int(dist[i, r, c])
                if not mobile:
                    ok = (r, c) == (sr, sc)
                else:
                    left = horizon - t if closed else horizon
                    ok = d <= t and d <= left and (d - t) % 2 == 0
                if ok:
                    layer[(r, c)] = model.new_bool_var(f"x{i}_{t}_{r}_{c}")
            if not layer:
                return "INFEASIBLE", None  # e.g. a closed tour of odd length
            model.add_exactly_one(layer.values())
            layers.append(layer)
        if mobile:
            for t in range(horizon):
                here, there = layers[t], layers[t + 1]
                for (r, c), var in there.items():
                    prev = [here[q] for q in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)) if q in here]
                    if not prev:
                        model.add(var == 0)
                    else:
                        model.add_bool_or(prev).only_enforce_if(var)
                for (r, c), var in here.items():
                    nxt = [there[q] for q in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)) if q in there]
                    if not nxt:
                        model.add(var == 0)
                    else:
                        model.add_bool_or(nxt).only_enforce_if(var)
        # visited[i, v]: robot i is on v at some t; at most floor(T/2)+1 / ceil(T/2) cells per colour
        visited = {}
        for (r, c) in cells:
            occ = [layers[t][(r, c)] for t in range(horizon + 1) if (r, c) in layers[t]]
            if occ:
                y = model.new_bool_var(f"y{i}_{r}_{c}")
                model.add_bool_or(occ).only_enforce_if(y)
                for o in occ:
                    model.add_implication(o, y)
                visited[(r, c)] = y
                cover.setdefault((r, c), []).append(y)
        if mobile:
            same = [y for (r, c), y in visited.items() if (r + c - sr - sc) % 2 == 0]
            other = [y for (r, c), y in visited.items() if (r + c - sr - sc) % 2 == 1]
            # open: positions t = 0, 2, .. on the start's colour, 1, 3, .. on the other; closed: the
            # last position is the start again
            model.add(sum(same) <= (horizon // 2 if closed and horizon > 0 else horizon // 2 + 1))
            model.add(sum(other) <= (horizon // 2 if closed else (horizon + 1) // 2))
        pos.append(layers)
    for rc in map(tuple, np.argwhere(targets)):
        key = (int(rc[0]), int(rc[1]))
        if key not in cover:
            return "INFEASIBLE", None  # no robot can be there within the horizon
        model.add_bool_or(cover[key])
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = int(seed)
    solver.parameters.max_time_in_seconds = float(time_limit_s)
    code = solver.solve(model)
    name = solver.status_name(code)
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return name, None
    walks = []
    for layers in pos:
        walk = [next(rc for rc, var in layer.items() if solver.value(var)) for layer in layers]
        if len(walk) > 1 and walk[1] == walk[0]:  # a robot that cannot move stays on its start
            walk = walk[:1]
        walks.append(np.array(walk, dtype=np.int64).reshape(-1, 2))
    return "FEASIBLE", walks


def solve_min_makespan(admitted: np.ndarray, starts: Sequence[tuple[int, int]], *, closed: bool = False,
                       targets: np.ndarray | None = None, upper_bound: int | None = None, time_limit_s: float = 20.0,
                       seed: int = 0) -> ExactResult:
    """The least makespan in moves of open walks (or closed tours) from `starts` that together
    visit every cell some robot reaches (or every cell of `targets`), with CP-SAT's proof (module
    docstring).

    Args:
        admitted: (N, R, C) bool cells each robot may occupy.
        starts: per robot its start cell (row, col), admitted to it.
        closed: every walk returns to its start.
        targets: optional (R, C) bool cells to visit, each reached by some robot (e.g. one robot's
            region of a plan); default every reached cell.
        upper_bound: a makespan known to be achievable (e.g. a planner's, moves) to search down
            from; the solver re-derives it (a value it finds infeasible is not trusted). None:
            search up from the lower bound.
        time_limit_s: wall-clock limit of each decision solve, seconds; a solve that reaches it
            leaves the instance "unproven".
        seed: CP-SAT's random seed (one search worker, so the search is deterministic).
    """
    t0 = time.perf_counter()
    admitted = _check_inputs(admitted, starts)
    dist = reach_distances(admitted, starts)
    goal = _targets(dist, targets)
    lo = lower_bound_moves(admitted, starts, closed, goal)
    if upper_bound is not None and upper_bound < 0:
        raise SemcovError(f"exact: upper_bound must be a non-negative number of moves, got {upper_bound}")
    hi: int | None = None
    best: list[np.ndarray] | None = None
    solves: list[tuple[int, str, float]] = []
    horizon = max(lo, int(upper_bound)) if upper_bound is not None else lo
    while True:
        if hi is not None and hi <= lo:
            status = "optimal"
            break
        if closed and horizon % 2:
            horizon += 1 if hi is None else -1
            continue
        s0 = time.perf_counter()
        name, walks = _decide(dist, admitted, starts, goal, horizon, closed, time_limit_s, seed)
        solves.append((horizon, name, time.perf_counter() - s0))
        if walks is not None:
            check_walks(admitted, starts, walks, closed, goal)
            hi, best = horizon, walks
            horizon -= 2 if closed else 1
        elif name == "INFEASIBLE":
            lo = max(lo, horizon + 1)
            if closed:
                lo += lo % 2
            if hi is None:
                horizon = lo
        else:
            status = "unproven"
            break
    return ExactResult(status, hi if status == "optimal" else None, lo, hi, best, solves, time.perf_counter() - t0)


@dataclass
class ExactTimeResult:
    """The outcome of `solve_min_time`.

    Attributes:
        status: "optimal" (CP-SAT proved the least mission time for the step costs rounded to
            `resolution_s`) or "unproven" (the limit was reached; only the bounds hold).
        seconds: mission time of the returned walks under the exact step costs (the longest
            robot's; an upper bound on the optimum), None without walks. With status "optimal" the
            true optimum lies within `tolerance_s` below it.
        lower_s: CP-SAT's bound on the rounded mission time less the rounding (seconds); a lower
            bound on the optimum where status is "optimal".
        tolerance_s: the most the rounding of step costs can shift a walk's time (seconds).
        paths: per robot an (L, 2) int64 walk, None without one.
        wall_s: wall time in seconds.
    """

    status: str
    seconds: float | None
    lower_s: float
    tolerance_s: float
    paths: list[np.ndarray] | None
    wall_s: float = 0.0


_DIRS = ((-1, 0), (1, 0), (0, -1), (0, 1))  # north, south, west, east


def _timed_walk_model(model: Any, i: int, dist: np.ndarray, horizon: int, units: tuple[int, int, int],
                      makespan: Any) -> list[dict[tuple[int, int], Any]]:
    """Robot i's part of `solve_min_time`'s CP-SAT model: its positions over `horizon` steps (one
    Bool per step and cell it may be on, from `dist`, its (R, C) grid-step distances, -1 unreached),
    its "done" state, its moves, headings and turns, and its time in `units` (move, 90 degree turn,
    reversal, each in resolution units) bounded by `makespan`. Returns its position layers."""
    cells = [tuple(int(v) for v in rc) for rc in np.argwhere(dist >= 0)]
    layers: list[dict[tuple[int, int], Any]] = []
    for t in range(horizon + 1):
        layer: dict[tuple[int, int], Any] = {}
        for (r, c) in cells:
            d = int(dist[r, c])
            if d <= t and (d - t) % 2 == 0:
                layer[(r, c)] = model.new_bool_var(f"x{i}_{t}_{r}_{c}")
        layers.append(layer)
    done = [model.new_constant(0)] + [model.new_bool_var(f"done{i}_{t}") for t in range(1, horizon + 1)]
    for t in range(horizon + 1):
        model.add_exactly_one([*layers[t].values(), done[t]])
        if t:
            model.add_implication(done[t - 1], done[t])
    heading: list[list[Any]] = []
    for t in range(horizon):
        moves: dict[tuple[int, int], list] = {}
        per_dir: list[list] = [[] for _ in _DIRS]
        outgoing: dict[tuple[int, int], list] = {}
        for (r, c), here in layers[t].items():
            for k, (dr, dc) in enumerate(_DIRS):
                there = layers[t + 1].get((r + dr, c + dc))
                if there is None:
                    continue
                e = model.new_bool_var(f"e{i}_{t}_{r}_{c}_{k}")
                model.add_implication(e, here)
                model.add_implication(e, there)
                moves.setdefault((r + dr, c + dc), []).append(e)
                outgoing.setdefault((r, c), []).append(e)
                per_dir[k].append(e)
        for rc, var in layers[t + 1].items():
            model.add_bool_or(moves.get(rc, [])).only_enforce_if(var)
        for rc, var in layers[t].items():
            model.add_bool_or([*outgoing.get(rc, []), done[t + 1]]).only_enforce_if(var)
        model.add(sum(sum(es) for es in per_dir) + done[t + 1] == 1)
        hd = []
        for k in range(len(_DIRS)):
            h = model.new_bool_var(f"h{i}_{t}_{k}")
            model.add(sum(per_dir[k]) == h)
            hd.append(h)
        heading.append(hd)
    turn90, turn180 = [], []
    for t in range(horizon - 1):
        a90, a180 = model.new_bool_var(f"t90_{i}_{t}"), model.new_bool_var(f"t180_{i}_{t}")
        for k, (dr, dc) in enumerate(_DIRS):
            for k2, (dr2, dc2) in enumerate(_DIRS):
                dot = dr * dr2 + dc * dc2
                if dot == 0:
                    model.add_bool_or([heading[t][k].Not(), heading[t + 1][k2].Not(), a90])
                elif dot < 0:
                    model.add_bool_or([heading[t][k].Not(), heading[t + 1][k2].Not(), a180])
        turn90.append(a90)
        turn180.append(a180)
    move_u, t90_u, t180_u = units
    model.add(move_u * sum(1 - done[t] for t in range(1, horizon + 1)) + t90_u * sum(turn90) + t180_u * sum(turn180) <= makespan)
    return layers


def solve_min_time(admitted: np.ndarray, starts: Sequence[tuple[int, int]], costs: Sequence[Any], *, upper_bound_s: float,
                   time_limit_s: float = 60.0, seed: int = 0, resolution_s: float = 1e-4) -> ExactTimeResult:
    """The least mission time in seconds of open walks from `starts` that together visit every
    cell some robot reaches, under the balanced planner's cost model: robot i's walk takes
    costs[i].move_s per move, plus costs[i].turn90_s per change of heading by 90 degrees and
    costs[i].turn180_s per reversal between consecutive moves (`semcov.planning.balanced.cost.StepCost`,
    `walk_time_s`); the mission time is the longest robot's.

    Model: as `solve_min_makespan`'s, with robot i's horizon the most moves that fit in
    `upper_bound_s` (floor(upper_bound_s / move_s)), a "done" state a robot enters once and keeps
    (it stops; its later steps cost nothing), one move variable per step and heading, turn
    indicators between consecutive moves, and the makespan in units of `resolution_s` minimised.
    Step costs are rounded to `resolution_s`, so a walk of L moves may differ by up to
    L * resolution_s / 2 per cost term from its exact time: `tolerance_s` reports the bound.

    Args:
        admitted, starts: as for `solve_min_makespan`.
        costs: per robot an object with move_s, turn90_s, turn180_s (seconds).
        upper_bound_s: a mission time known to be achievable (e.g. a planner's), seconds; it
            bounds the horizons. Where the best walks found take longer (the value was not
            achievable), the result is "unproven".
        time_limit_s: wall-clock limit of the solve, seconds.
        seed: CP-SAT's random seed (one search worker).
        resolution_s: the unit step costs are rounded to, seconds.
    """
    from ortools.sat.python import cp_model

    t0 = time.perf_counter()
    admitted = _check_inputs(admitted, starts)
    if len(costs) != admitted.shape[0]:
        raise SemcovError(f"exact: costs has {len(costs)} entries for {admitted.shape[0]} robots; expected one per robot")
    if not upper_bound_s > 0 or not resolution_s > 0:
        raise SemcovError(f"exact: upper_bound_s and resolution_s must be positive seconds, got {upper_bound_s}, {resolution_s}")
    dist = reach_distances(admitted, starts)
    reach = dist >= 0
    targets = reach.any(axis=0)
    n, n_rows, n_cols = admitted.shape
    units = [(int(round(c.move_s / resolution_s)), int(round(c.turn90_s / resolution_s)), int(round(c.turn180_s / resolution_s)))
             for c in costs]
    model = cp_model.CpModel()
    big = 2 * int(math.ceil(upper_bound_s / resolution_s)) + 10**6
    makespan = model.new_int_var(0, big, "makespan")
    cover: dict[tuple[int, int], list] = {}
    layers_of: list[list[dict[tuple[int, int], Any]]] = []
    max_moves = []
    for i in range(n):
        horizon = int(math.floor(upper_bound_s / costs[i].move_s + 1e-9)) if costs[i].move_s > 0 else 0
        max_moves.append(horizon)
        layers = _timed_walk_model(model, i, dist[i], horizon, units[i], makespan)
        for t in range(horizon + 1):
            for rc, var in layers[t].items():
                cover.setdefault(rc, []).append(var)
        layers_of.append(layers)
    infeasible = False
    for rc in map(tuple, np.argwhere(targets)):
        key = (int(rc[0]), int(rc[1]))
        if key not in cover:
            infeasible = True
            break
        model.add_bool_or(cover[key])
    # per walk of L moves: L move and at most L - 1 turn terms, each rounded by at most half a unit,
    # so a walk's rounded time is within L * resolution_s of its exact time; twice that separates the
    # returned walks' exact time from the true optimum's
    tolerance = 2 * resolution_s * max(max_moves, default=0)
    if infeasible:
        return ExactTimeResult("unproven", None, 0.0, tolerance, None, time.perf_counter() - t0)
    model.minimize(makespan)
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = int(seed)
    solver.parameters.max_time_in_seconds = float(time_limit_s)
    code = solver.solve(model)
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return ExactTimeResult("unproven", None, 0.0, tolerance, None, time.perf_counter() - t0)
    from semcov.planning.balanced.cost import walk_time_s

    walks = []
    for layers in layers_of:
        walk = []
        for layer in layers:
            here = [rc for rc, var in layer.items() if solver.value(var)]
            if not here:
                break
            walk.append(here[0])
        walks.append(np.array(walk, dtype=np.int64).reshape(-1, 2))
    check_walks(admitted, starts, walks)
    seconds = max(walk_time_s(w, c) for w, c in zip(walks, costs))
    lower = max(0.0, solver.best_objective_bound * resolution_s - tolerance / 2)
    # the horizons admit every walk of at most upper_bound_s: a proof holds only if the optimum
    # found is within it (a better plan outside the horizons would take longer than upper_bound_s)
    status = "optimal" if code == cp_model.OPTIMAL and seconds <= upper_bound_s + 1e-9 else "unproven"
    return ExactTimeResult(status, seconds, lower, tolerance, walks, time.perf_counter() - t0)
