"""Planners against proven optima: min-makespan coverage in moves on small seeded instances (issue 27).

Instance k of seed s (`small_instance`): a generator seeded [s, k] draws the grid size (rows and
columns each 5-7), then every cell's class independently (clear road 6 with probability 0.55,
blocked road 7 0.07, tree 8 0.13: the ground profile's own; water 0 0.08 and buildings 1-4 0.12:
the UAV's own; unknown 0.05), then 2 or 3 robots: a quadruped (profile "ground"), a UAV (profile
"uav") and, for 3, one more of a kind drawn at random, each started on a uniformly drawn cell its
own profile admits. 1 m cells.

Each planner plans the instance; its makespan is the most moves of its walks, and its walks are
checked to visit every cell some robot reaches (`semcov.bench.exact.check_walks`). The exact solver
(`semcov.bench.exact.solve_min_makespan`, CP-SAT) searches down from the least planner makespan,
which it re-derives itself, and proves the optimum; an instance whose proof hit the time limit is
counted as unproven and left out of every ratio. With `--closed` the solver proves the closed-tour
optimum too, against each planner's walk closed by a shortest return to its start through the
robot's admitted cells (the planners plan open walks: this measures what closing them costs, not
a tours mode). With `--seconds` it proves the least mission time in seconds under the balanced
planner's cost model too (`semcov.bench.exact.solve_min_time`: speeds and turn costs of
`semcov.planning.balanced.cost.step_cost`), against each planner's mission time. With `--splits` it
walks balanced_steps' split of the cells optimally (`split_optimum`), which separates what its
split loses from what its walk ordering loses.

    python -m semcov.bench optimality [--instances 200] [--seed 0] [--workers 2] [--closed] [--seconds] [--splits] [--out DIR]

`--planners balanced_steps+tours` (or `balanced+tours`) plans with the tours mode (every walk back
to its start): with `--closed` its tours are scored against the proven closed-tour optimum.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.team import Robot

DEFAULT_PLANNERS = ("proposed", "balanced_steps", "balanced")
TOURS = "+tours"  # a --planners suffix for the balanced planners: plan with tours=True (closed walks)
CLASS_DRAW = ((6, 0.55), (7, 0.07), (8, 0.13), (0, 0.08), (1, 0.03), (2, 0.03), (3, 0.03), (4, 0.03), (-1, 0.05))
"""(class id, probability) of each cell's class in `small_instance`."""
SIDES = (5, 7)  # least and largest rows / columns, inclusive


def small_instance(index: int, seed: int = 0) -> tuple[SemanticGrid, list[Robot]]:
    """Instance `index` of the sweep seeded `seed` (module docstring): the grid and the team."""
    from semcov.core.taxonomy import DEFAULT_PROFILES

    rng = np.random.default_rng([int(seed), int(index)])
    rows, cols = (int(v) for v in rng.integers(SIDES[0], SIDES[1] + 1, size=2))
    ids = np.array([c for c, _ in CLASS_DRAW], dtype=np.int16)
    probs = np.array([p for _, p in CLASS_DRAW])
    classes = ids[rng.choice(len(ids), size=(rows, cols), p=probs / probs.sum())]
    grid = SemanticGrid(classes, cell_size_m=1.0)
    n_robots = int(rng.integers(2, 4))
    kinds = ["ground", "uav"] + [str(rng.choice(["ground", "uav"])) for _ in range(n_robots - 2)]
    team = []
    for i, kind in enumerate(kinds):
        caps = DEFAULT_PROFILES[kind]
        cells = np.argwhere(grid.admitted(caps))
        if len(cells) == 0:  # not with these probabilities on 25+ cells, but never silently
            cells = np.argwhere(grid.known)
            grid.classes[tuple(cells[0])] = 6
            cells = np.argwhere(grid.admitted(caps))
        r, c = cells[rng.integers(len(cells))]
        team.append(Robot(f"{kind}{i}", "quadruped" if kind == "ground" else "uav", (int(r), int(c)), caps))
    return grid, team


def closed_makespan(admitted: np.ndarray, paths: list[np.ndarray]) -> int:
    """Most moves over robots of the walk plus a shortest return from its end to its start through
    the robot's admitted cells (`admitted` (N, R, C) bool)."""
    from semcov.core.gridsearch import bfs_distance

    worst = 0
    for i, path in enumerate(paths):
        p = np.asarray(path, dtype=np.int64).reshape(-1, 2)
        back = int(bfs_distance(np.ascontiguousarray(admitted[i]), int(p[0, 0]), int(p[0, 1]))[p[-1, 0], p[-1, 1]])
        worst = max(worst, len(p) - 1 + back)
    return worst


def split_optimum(admitted: np.ndarray, starts: list[tuple[int, int]], paths: list[np.ndarray], time_limit_s: float,
                  seed: int = 0) -> int | None:
    """Makespan (moves) of a plan's split walked optimally: per robot, the proven least open walk
    from its start over its admitted cells that visits every cell of its own walk; None if a proof
    hit the time limit. The plan's makespan minus this is what its walk ordering loses; this minus
    the team optimum is what its split of the cells loses."""
    from semcov.bench.exact import solve_min_makespan

    worst = 0
    for i, path in enumerate(paths):
        p = np.asarray(path, dtype=np.int64).reshape(-1, 2)
        region = np.zeros(admitted.shape[1:], dtype=bool)
        region[p[:, 0], p[:, 1]] = True
        res = solve_min_makespan(admitted[i : i + 1], [starts[i]], targets=region, upper_bound=len(p) - 1,
                                 time_limit_s=time_limit_s, seed=seed)
        if res.makespan is None:
            return None
        worst = max(worst, res.makespan)
    return worst


def run_instance(index: int, seed: int, planners: tuple[str, ...], time_limit_s: float, closed: bool, splits: bool = False,
                 seconds_limit_s: float | None = None) -> dict:
    """Plan instance `index` with every planner, then prove its optimum; one JSON-able record.
    With `splits`, also balanced_steps' split walked optimally (`split_optimum`) where its plan
    is above the optimum ("split_moves"; its makespan where it is optimal). With
    `seconds_limit_s`, also the least mission time in seconds under the balanced cost model
    (`semcov.bench.exact.solve_min_time`, that wall limit)."""
    from semcov.bench.exact import check_walks, solve_min_makespan, solve_min_time
    from semcov.planning.registry import make_plan
    from semcov.planning.balanced.cost import mission_time_s, team_step_costs
    from semcov.core.team import admitted_masks

    grid, team = small_instance(index, seed)
    admitted = admitted_masks(grid, team)
    starts = [r.start for r in team]
    walks = {}
    rec: dict = {"index": index, "shape": list(grid.shape), "robots": [r.name for r in team],
                 "starts": [list(s) for s in starts], "classes": grid.classes.tolist(), "planners": {}}
    for name in planners:
        base, tours = (name[: -len(TOURS)], True) if name.endswith(TOURS) else (name, False)
        plan = make_plan(grid, team, base, seed=seed, **({"tours": True} if tours else {}))
        walks[name] = plan.paths
        try:
            moves = check_walks(admitted, starts, plan.paths)
            valid, why = True, ""
        except SemcovError as e:
            moves, valid, why = max(len(p) - 1 for p in plan.paths), False, str(e)
        rec["planners"][name] = {"moves": moves, "valid": valid, "why": why, "planning_s": plan.runtime_s,
                                 "closed_moves": closed_makespan(admitted, plan.paths),
                                 "seconds": mission_time_s(grid, team, plan)}
    for mode in ("open", "closed") if closed else ("open",):
        key = "moves" if mode == "open" else "closed_moves"
        ub = min((p[key] for p in rec["planners"].values() if p["valid"]), default=None)
        res = solve_min_makespan(admitted, starts, closed=mode == "closed", upper_bound=ub, time_limit_s=time_limit_s, seed=seed)
        rec[mode] = {"status": res.status, "optimum": res.makespan, "lower": res.lower, "upper": res.upper,
                     "solver_s": res.wall_s, "solves": [list(s) for s in res.solves]}
    if seconds_limit_s is not None:
        ub_s = min((p["seconds"] for p in rec["planners"].values() if p["valid"]), default=None)
        if ub_s is None or ub_s <= 0:
            rec["seconds"] = {"status": "unproven", "optimum": None, "lower_s": 0.0, "tolerance_s": 0.0, "solver_s": 0.0}
        else:
            tres = solve_min_time(admitted, starts, team_step_costs(grid, team), upper_bound_s=ub_s,
                                  time_limit_s=seconds_limit_s, seed=seed)
            rec["seconds"] = {"status": tres.status, "optimum": tres.seconds if tres.status == "optimal" else None,
                              "upper_s": tres.seconds, "lower_s": tres.lower_s, "tolerance_s": tres.tolerance_s,
                              "solver_s": tres.wall_s}
    if splits and "balanced_steps" in planners and rec["open"]["status"] == "optimal":
        bs = rec["planners"]["balanced_steps"]
        bs["split_moves"] = bs["moves"] if bs["moves"] == rec["open"]["optimum"] else \
            split_optimum(admitted, starts, walks["balanced_steps"], time_limit_s, seed)
    return rec


def summarise(records: list[dict], planners: tuple[str, ...], mode: str = "open") -> dict:
    """Per planner over the proven instances: mean, 90th percentile (numpy's linear interpolation)
    and maximum of planner makespan / optimum, and how many are optimal; instances with optimum 0
    count as ratio 1 when the planner also needs 0 moves. In mode "seconds" a ratio within 1e-6 of
    1 or below (the optimum is proven for step costs rounded to 0.1 ms) counts as optimal."""
    key = {"open": "moves", "closed": "closed_moves", "seconds": "seconds"}[mode]
    proven = [r for r in records if r[mode]["status"] == "optimal"]
    out: dict = {"instances": len(records), "proven": len(proven), "planners": {},
                 "solver_s_median": float(np.median([r[mode]["solver_s"] for r in records])) if records else 0.0,
                 "solver_s_max": max((r[mode]["solver_s"] for r in records), default=0.0)}
    for name in planners:
        rows = [r for r in proven if r["planners"][name]["valid"]]
        ratios = np.array([r["planners"][name][key] / r[mode]["optimum"] if r[mode]["optimum"] else
                           (1.0 if r["planners"][name][key] == 0 else np.inf) for r in rows])
        out["planners"][name] = {
            "scored": len(rows), "invalid": sum(not r["planners"][name]["valid"] for r in proven),
            "mean": float(ratios.mean()) if len(rows) else float("nan"),
            "p90": float(np.percentile(ratios, 90)) if len(rows) else float("nan"),
            "max": float(ratios.max()) if len(rows) else float("nan"),
            "optimal": int((ratios <= 1.0 + 1e-6).sum()),
        }
    return out


def split_lines(records: list[dict]) -> list[str]:
    """Where balanced_steps' excess over the proven optimum comes from (records of `--splits`)."""
    rows = [(r["open"]["optimum"], r["planners"]["balanced_steps"]["moves"], r["planners"]["balanced_steps"].get("split_moves"))
            for r in records if r["open"]["status"] == "optimal" and r["open"]["optimum"]]
    known = [(o, b, s) for o, b, s in rows if s is not None]
    missed = [(o, b, s) for o, b, s in known if b > o]
    ratio = np.array([s / o for o, _, s in known])
    return [f"balanced_steps' split walked optimally (--splits; {len(rows) - len(known)} split proofs unfinished): misses the optimum "
            f"on {len(missed)} of {len(known)}; excess {sum(b - o for o, b, _ in known)} moves, of which the split "
            f"{sum(s - o for o, _, s in known)} and the walk ordering {sum(b - s for _, b, s in known)}; on "
            f"{sum(s < b for _, b, s in missed)} instances the ordering loses moves, on {sum(s == b for _, b, s in missed)} only the split; "
            f"split walked optimally / optimum: mean {ratio.mean():.3f}, p90 {np.percentile(ratio, 90):.3f}, max {ratio.max():.3f}"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--instances", type=int, default=200, help="seeded instances (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="sweep seed (default 0)")
    parser.add_argument("--planners", default=",".join(DEFAULT_PLANNERS), help=f"comma-separated (default {','.join(DEFAULT_PLANNERS)})")
    parser.add_argument("--workers", type=int, default=2, help="processes (default 2); CP-SAT runs one search worker in each")
    parser.add_argument("--time-limit", type=float, default=20.0, help="seconds per CP-SAT decision solve (default 20)")
    parser.add_argument("--closed", action="store_true", help="also prove closed-tour optima (planner walks closed by a shortest return)")
    parser.add_argument("--splits", action="store_true",
                        help="also walk balanced_steps' split optimally on every instance it misses: how much of its excess "
                             "over the optimum is the split and how much the walk ordering")
    parser.add_argument("--seconds", action="store_true",
                        help="also prove the least mission time in seconds under the balanced cost model (slow: "
                             "~5-30 s per instance; try --instances 30)")
    parser.add_argument("--seconds-time-limit", type=float, default=120.0, help="wall seconds per seconds-mode solve (default 120)")
    parser.add_argument("--worst", type=int, default=5, help="list this many instances where balanced_steps is furthest above the optimum")
    parser.add_argument("--out", type=Path, default=None, help="also write optimality.json (every instance) here")


def _table(summary: dict, planners: tuple[str, ...], title: str) -> list[str]:
    lines = [f"{title}: {summary['proven']} of {summary['instances']} instances proven optimal by CP-SAT "
             f"(solver median {summary['solver_s_median']:.2f} s, max {summary['solver_s_max']:.2f} s per instance)",
             "| planner | mean ratio | p90 | max | optimal | scored | invalid plans |", "|---|---:|---:|---:|---:|---:|---:|"]
    for name in planners:
        s = summary["planners"][name]
        lines.append(f"| {name} | {s['mean']:.3f} | {s['p90']:.3f} | {s['max']:.3f} | {s['optimal']} | {s['scored']} | {s['invalid']} |")
    return lines


def _split_of(rec: dict, args: argparse.Namespace) -> int | None:
    """`split_optimum` of instance `rec`'s balanced_steps plan (re-planned: records keep no walks)."""
    from semcov.planning.registry import make_plan
    from semcov.core.team import admitted_masks

    grid, team = small_instance(rec["index"], args.seed)
    plan = make_plan(grid, team, "balanced_steps", seed=args.seed)
    return split_optimum(admitted_masks(grid, team), [r.start for r in team], plan.paths, float(args.time_limit), args.seed)


def main(args: argparse.Namespace) -> int:
    from semcov.planning.registry import planner_names

    planners = tuple(p.strip() for p in args.planners.split(",") if p.strip())
    unknown = sorted({p for p in planners if p.removesuffix(TOURS) not in planner_names()
                      or (p.endswith(TOURS) and p.removesuffix(TOURS) not in ("balanced", "balanced_steps"))})
    if unknown or not planners:
        raise SemcovError(f"--planners: unknown {unknown or 'none given'}; expected some of {planner_names()}")
    for flag, value, least in (("--instances", args.instances, 1), ("--workers", args.workers, 1)):
        if value < least:
            raise SemcovError(f"{flag}: expected at least {least}, got {value}")
    for flag, value in (("--time-limit", args.time_limit), ("--seconds-time-limit", args.seconds_time_limit)):
        if not value > 0:
            raise SemcovError(f"{flag}: expected a positive number of seconds, got {value}")
    t0 = time.perf_counter()
    seconds_limit = float(args.seconds_time_limit) if args.seconds else None
    jobs = [(k, args.seed, planners, float(args.time_limit), bool(args.closed), bool(args.splits), seconds_limit)
            for k in range(args.instances)]
    if args.workers == 1:
        records = [run_instance(*job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            records = list(pool.map(run_instance, *zip(*jobs)))
    wall = time.perf_counter() - t0
    machine = f"{platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end"
    print(f"optimality: {args.instances} instances (5-7 x 5-7, 2-3 robots, seed {args.seed}), {wall:.1f} s wall, "
          f"{args.workers} workers ({machine})")
    summaries = {"open": summarise(records, planners, "open")}
    print("\n".join(_table(summaries["open"], planners, "open walks, makespan in moves / proven optimum")))
    if args.closed:
        summaries["closed"] = summarise(records, planners, "closed")
        print("\n".join(_table(summaries["closed"], planners, "closed tours (walk + shortest return) / proven closed optimum")))
    if args.seconds:
        summaries["seconds"] = summarise(records, planners, "seconds")
        print("\n".join(_table(summaries["seconds"], planners, "mission time in seconds (balanced cost model) / proven optimum "
                                                                "(step costs rounded to 0.1 ms)")))
    if "balanced_steps" in planners and args.worst > 0:
        scored = [r for r in records if r["open"]["status"] == "optimal" and r["open"]["optimum"]]
        scored.sort(key=lambda r: (-r["planners"]["balanced_steps"]["moves"] / r["open"]["optimum"], r["index"]))
        print("balanced_steps furthest above the optimum (instance: size, robots, optimum, balanced_steps, its split walked "
              "optimally, proposed):")
        for r in scored[: args.worst]:
            split = r["planners"]["balanced_steps"]["split_moves"] if args.splits else _split_of(r, args)
            print(f"  #{r['index']}: {r['shape'][0]}x{r['shape'][1]}, {','.join(r['robots'])}, optimum {r['open']['optimum']}, "
                  f"balanced_steps {r['planners']['balanced_steps']['moves']}, split walked optimally "
                  f"{'unproven' if split is None else split}, proposed {r['planners'].get('proposed', {}).get('moves', '-')}")
    if args.splits and "balanced_steps" in planners:
        print("\n".join(split_lines(records)))
    for mode in summaries:
        unproven = [r["index"] for r in records if r[mode]["status"] != "optimal"]
        limit = f"{args.seconds_time_limit} s per solve" if mode == "seconds" else f"{args.time_limit} s per decision solve"
        if unproven:
            print(f"unproven ({mode}, time limit {limit}; left out of the ratios): instances {unproven}")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "optimality.json").write_text(json.dumps({"instances": args.instances, "seed": args.seed, "planners": planners,
                                                              "time_limit_s": args.time_limit, "machine": machine, "wall_s": wall,
                                                              "summary": summaries, "records": records}, indent=1))
    return 0
