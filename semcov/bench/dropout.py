"""Dropout: a robot lost at half time, against a plan made from scratch for the survivors then.

Seeded 20 x 20 configurations of the Table II scene generator (`semcov.bench.configs.BENCH_SCENE`)
with four robots (two quadrupeds, two UAVs; starts drawn as in `semcov.bench.deconfliction`),
planned as `python -m semcov.run WORLD --no-dynamics` plans them, a truth equal to the map (so
only the loss changes the mission). Per configuration:

1. the mission without a loss: its end T0 (the last move of any robot, s);
2. the same mission with the robot of the longest planned path lost (silent for good) at
   t_l = T0 / 2 (`operations.dropout`, heartbeat 1 s, timeout 3 s): its end T_loss;
3. a plan from scratch at t_l, from the executed timeline of run 2 alone: the cells nobody had
   stood on by t_l that a survivor can reach through cells its capability set admits (the truth),
   split among the survivors by geodesic distance from where each stood at t_l and ordered by the
   greedy coverage walk (`semcov.planning.proposed.coverage.coverage_path`): it ends at
   T_scratch = t_l + (longest walk) / speed.

Reported: T_loss / T_scratch (target at most 1.25), the cells survivors could reach left
uncovered (target 0; counted from run 2's replayed timeline and a BFS written here), cells no
survivor can take, and the mission's status.

    python -m semcov.bench dropout [--configs 12] [--seed 0] [--at 0.5] [--timeout-s 3] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

from semcov.core.errors import SemcovError

TEAM = (("quadruped", "ground"),) * 2 + (("uav", "uav"),) * 2


def _doc(index: int, seed: int) -> dict[str, Any] | None:
    """World document of configuration `index`: the deconfliction bench's draw with this team, truth = map."""
    from semcov.bench import deconfliction

    doc = deconfliction.world_doc(index, seed, misread=None, team=TEAM)
    if doc is not None:
        doc["truth"] = {}
        doc["name"] = f"dropout-{seed}-{index}"
    return doc


def _executed(world, plan) -> tuple[dict[str, Any], dict[str, list[tuple[float, tuple[int, int]]]]]:
    """(plan.json of the closed loop, per robot its (arrival time s, cell) list from the replayed timeline)."""
    from semcov.export.timeline import executed_moves
    from semcov.mission.report import closed_loop_section
    from semcov.pipeline.api import evaluate
    from semcov.run.report import plan_document

    pdoc = plan_document(world, plan, evaluate(world, plan), extra=closed_loop_section(world, plan, None, figures=False, dynamics=False))
    out = {}
    for r in pdoc["robots"]:
        cells = [(0.0, (int(r["start"][0]), int(r["start"][1])))]
        for mv in executed_moves(pdoc)[r["name"]].moves:
            cells.append((mv.t_s + mv.duration_s, (int(mv.b[0]), int(mv.b[1]))))
        out[r["name"]] = cells
    return pdoc, out


def _reach(allowed: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Geodesic steps (4-neighbour BFS, written here) from `start` through `allowed`; -1 unreachable."""
    dist = np.full(allowed.shape, -1, dtype=np.int64)
    dist[start] = 0
    frontier = [start]
    while frontier:
        nxt = []
        for r, c in frontier:
            for rr, cc in ((r - 1, c), (r + 1, c), (r, c - 1), (r, c + 1)):
                if 0 <= rr < allowed.shape[0] and 0 <= cc < allowed.shape[1] and allowed[rr, cc] and dist[rr, cc] < 0:
                    dist[rr, cc] = dist[r, c] + 1
                    nxt.append((rr, cc))
        frontier = nxt
    return dist


def scratch_end(world, tracks: dict[str, list], survivors: list[int], t_l: float, speed: float) -> tuple[float, np.ndarray]:
    """(T_scratch s, (R, C) cells a survivor can reach from where it stood at `t_l`): module docstring, step 3."""
    from semcov.planning.proposed.coverage import coverage_path

    classes = world.grid.classes
    visited = np.zeros(classes.shape, dtype=bool)
    at = {}
    for name, cells in tracks.items():
        done = [c for t, c in cells if t <= t_l + 1e-9]
        for r, c in done:
            visited[r, c] = True
        at[name] = done[-1]
    dists, allowed = [], []
    for i in survivors:
        robot = world.team[i]
        ok = np.isin(classes, sorted(robot.capabilities))
        ok[at[robot.name]] = True
        dists.append(np.where(ok, _reach(ok, at[robot.name]), -1))
        allowed.append(ok)
    d = np.stack(dists)
    reach: np.ndarray = np.asarray((d >= 0).any(axis=0))
    big = np.iinfo(np.int64).max
    owner = np.argmin(np.where(d < 0, big, d), axis=0)
    longest = 0
    for k, i in enumerate(survivors):
        region = reach & ~visited & (owner == k)
        if region.any():
            path, _ = coverage_path(allowed[k], region, at[world.team[i].name])
            longest = max(longest, len(path) - 1)
    return t_l + longest / speed, reach


def run_config(doc: dict[str, Any], at: float = 0.5, timeout_s: float = 3.0) -> dict[str, Any]:
    """Runs 1-3 of the module docstring for one configuration, the robot lost at `at` times the
    no-loss end with liveliness timeout `timeout_s` (heartbeat 1 s); its row."""
    from semcov.pipeline import plan_world, world_from_dict

    world = world_from_dict(doc)
    plan = plan_world(world, dynamics=False).plan
    _, base = _executed(world, plan)
    t0 = max(cells[-1][0] for cells in base.values())
    lost = int(np.argmax([len(p) for p in plan.paths]))
    t_l = round(at * t0, 1)
    doc = {**doc, "operations": {"dropout": {"timeout_s": timeout_s, "lost": [{"robot": world.team[lost].name, "t": t_l}]}}}
    world = world_from_dict(doc)
    pdoc, tracks = _executed(world, plan)
    m = pdoc["mission"]
    t_loss = max(cells[-1][0] for cells in tracks.values())
    survivors = [i for i in range(len(world.team)) if i != lost]
    t_scratch, reach = scratch_end(world, tracks, survivors, t_l, world.sharing.speed_cells_per_s)
    covered = np.zeros(reach.shape, dtype=bool)
    for cells in tracks.values():
        for _, (r, c) in cells:
            covered[r, c] = True
    declared = m["dropout"]["declared"]
    return {"name": doc["name"], "lost": world.team[lost].name, "t_lost_s": t_l, "end_no_loss_s": t0, "end_loss_s": t_loss,
            "end_scratch_s": t_scratch, "ratio": t_loss / t_scratch if t_scratch > 0 else float("nan"),
            "cells_handed_over": declared[0]["cells_handed_over"] if declared else 0,
            "survivor_reachable_uncovered": int((reach & ~covered).sum()),
            "cells_no_survivor_can_take": len(m["dropout"]["uncovered_cells"]), "status": m["end"]["status"]}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `python -m semcov.bench dropout` (module docstring)."""
    p.add_argument("--configs", type=int, default=12, help="configurations (default 12)")
    p.add_argument("--seed", type=int, default=0, help="sweep seed (default 0)")
    p.add_argument("--at", type=float, default=0.5, help="when the robot is lost, as a share of the no-loss end (default 0.5)")
    p.add_argument("--timeout-s", type=float, default=3.0, help="liveliness timeout, s (default 3; heartbeat 1 s)")
    p.add_argument("--out", type=Path, default=Path("out/dropout"), help="output directory")


def main(args: argparse.Namespace) -> int:
    if args.configs < 1:
        raise SemcovError(f"--configs: expected a positive integer, got {args.configs}")
    if not 0.0 < args.at < 1.0:
        raise SemcovError(f"--at: expected a share 0 < at < 1 of the no-loss end, got {args.at}")
    if not args.timeout_s > 1.0:
        raise SemcovError(f"--timeout-s: expected more than the 1 s heartbeat, got {args.timeout_s}")
    t0 = time.perf_counter()
    rows = []
    for k in range(args.configs):
        doc = _doc(k, args.seed)
        if doc is not None:
            rows.append(run_config(doc, args.at, args.timeout_s))
    ratios = np.array([r["ratio"] for r in rows])
    summary = {"configs": len(rows), "ratio_mean": float(ratios.mean()), "ratio_max": float(ratios.max()),
               "within_1_25": int((ratios <= 1.25 + 1e-9).sum()),
               "survivor_reachable_uncovered": sum(r["survivor_reachable_uncovered"] for r in rows),
               "cells_no_survivor_can_take": sum(r["cells_no_survivor_can_take"] for r in rows),
               "complete": sum(r["status"] == "complete" for r in rows), "wall_s": time.perf_counter() - t0,
               "seed": args.seed, "at": args.at, "timeout_s": args.timeout_s, "machine": platform.platform()}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))
    print(json.dumps(summary, indent=1))
    return 0 if summary["survivor_reachable_uncovered"] == 0 and summary["within_1_25"] == len(rows) else 1
