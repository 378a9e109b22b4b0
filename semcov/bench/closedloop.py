"""Closed-loop trials (the counterpart of the paper's ten simulator trials): seeded 20x20 scenes,
one quadruped and one UAV, a truth perturbed by hidden content (threshold 0.35), 1 % misread cells
and one road blocked mid-mission. Per trial and on average: share of cells assigned in the first
pass, conflicts as a share of assigned cells, corrections, replans, bytes per policy, coverage.

Then the local-replanning speed case: one robot of 8 on a 200x200 scene gets a one-cell correction
on its route (a cell turning to rubble); timed is everything the robot does about it (ownership
update with one BFS per robot, then the route splice), median over --repeats [target < 50 ms].
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from semcov.bench.core import random_team
from semcov.mission.loop import MissionConfig, run_mission
from semcov.mission.truth import build_truth
from semcov.planning.registry import plan_capability_aware
from semcov.maps.scenes import generate_grid
from semcov.config.mission import TruthSpec


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=21, help="timed repeats of the 200x200 replan case")
    parser.add_argument("--out", type=Path, default=Path("out/bench"))


def replan_timing(size: int = 200, n_robots: int = 8, repeats: int = 21, seed: int = 0) -> list[float]:
    """Seconds of `MissionRobot.integrate` after a one-cell correction on robot 0's route, per repeat."""
    import time

    from semcov.core.team import capability_lut
    from semcov.mission.robot import MissionRobot
    from semcov.sharing.sync import Codec, RobotEndpoint

    grid, _ = generate_grid(size, size, seed=seed, pixels_per_cell=2)
    team = random_team(grid, n_robots, seed)
    plan = plan_capability_aware(grid, team)
    lut = capability_lut(team, 10)
    starts = np.array([r.start for r in team])
    owner0 = plan.assignment().reshape(-1).astype(np.int64)
    codec = Codec(grid.shape)
    path = np.asarray(plan.paths[0])
    samples = []
    for k in range(repeats + 1):
        ep = RobotEndpoint(0, grid.classes, codec)
        mr = MissionRobot(0, team[0], ep, path[1:].copy(), owner0.copy(), lut, (int(team[0].start[0]), int(team[0].start[1])),
                          np.zeros(grid.shape, bool), np.zeros(grid.shape, bool))
        cell = path[len(path) // 3 + k]
        flat = np.array([cell[0] * size + cell[1]])
        ep.correct(flat, np.array([4]), 0.0)  # rubble: not admitted for the ground robot
        t0 = time.perf_counter()
        rp = mr.integrate(flat, owner0, starts, 0.0, "observation")
        dt = time.perf_counter() - t0
        assert rp is not None and not any((c == cell).all() for c in mr.route)
        if k:  # the first call loads compiled kernels
            samples.append(dt)
    return samples


def trial(seed: int, size: int) -> dict:
    """One closed-loop trial on scene `seed`; returns the mission summary plus the trial's seed."""
    grid, _ = generate_grid(size, size, seed=seed)
    team = random_team(grid, 2, seed)
    plan = plan_capability_aware(grid, team)
    rng = np.random.default_rng(seed)
    r = int(rng.integers(size))
    spec = TruthSpec.model_validate({
        "hidden": {"threshold": 0.35},
        "misclassified": {"share": 0.01, "seed": seed},
        "events": [{"t": float(rng.uniform(20, 60)), "region": [r, 0, r, size - 1], "class": 7, "label": "road blocked"}],
    })
    truth = build_truth(spec, grid, [x.capabilities for x in team], seed)
    result = run_mission(grid, team, plan, truth, MissionConfig())
    return {"seed": seed, **result.summary()}


def main(args: argparse.Namespace) -> int:
    rows = [trial(args.seed + k, args.size) for k in range(args.trials)]
    keys = [("cells_assigned_first_pass_pct", "assigned %"), ("conflicts_pct_of_assigned", "conflicts %"),
            ("corrections", "corr."), ("replans", "replans"), ("coverage_achieved_pct", "coverage %"),
            ("coverage_floor_pct", "floor %")]
    print(f"{'seed':>5}" + "".join(f"{h:>13}" for _, h in keys) + f"{'delta B':>9}{'ev.full B':>11}{'converged':>11}")
    for r in rows:
        b = r["bytes_per_policy"]
        print(f"{r['seed']:>5}" + "".join(f"{r[k]:>13.1f}" for k, _ in keys)
              + f"{b['delta_uplink_on_wire']:>9}{b['event_triggered_full_map']:>11}{str(r['converged'] and r['conflicts_corrected']):>11}")
    print(f"{'mean':>5}" + "".join(f"{np.mean([r[k] for r in rows]):>13.1f}" for k, _ in keys)
          + f"{np.mean([r['bytes_per_policy']['delta_uplink_on_wire'] for r in rows]):>9.0f}"
          + f"{np.mean([r['bytes_per_policy']['event_triggered_full_map'] for r in rows]):>11.0f}")
    print("paper (Isaac Sim, 10 trials): ~85 % assigned in the first pass, conflicts in < 10 % of assigned cells, all corrected")
    samples = replan_timing(repeats=args.repeats, seed=args.seed)
    med = float(np.median(samples))
    print(f"local replan after a one-cell correction, 200x200, 8 robots: median {1e3 * med:.2f} ms "
          f"(min {1e3 * min(samples):.2f}, max {1e3 * max(samples):.2f}, {len(samples)} runs) target < 50 ms: {'yes' if med < 0.05 else 'NO'}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "closedloop.json").write_text(json.dumps({"trials": rows, "replan_200x200_s": samples}, indent=1, default=float))
    return 0
