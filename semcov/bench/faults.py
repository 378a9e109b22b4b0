"""Faults sweep: map inconsistency over time and final coverage of the closed loop under loss
0-50 % and one-way delays up to seconds (plus jitter, reordering, duplication), on a world with a
truth (default worlds/default_truth.yaml). Faults stop at --until-s; the run checks that every
robot's map then converges to the server's. Writes faults.json and faults.png into --out.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from semcov.mission.loop import run_world_mission, world_path_check
from semcov.pipeline import plan_world
from semcov.sharing.faults import FaultPlan, LinkFaults
from semcov.pipeline import load_world


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--world", type=Path, default=Path("worlds/default_truth.yaml"))
    parser.add_argument("--loss", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    parser.add_argument("--delay", type=float, nargs="+", default=[0.0, 0.5, 2.0], help="one-way delays, s")
    parser.add_argument("--until-s", type=float, default=200.0, help="faults stop at this mission time")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("out/bench"))


def sweep(world, plan, losses, delays, until_s, seeds, session=None):
    """Run the closed loop for every (loss, delay, seed); returns one dict per run. `session`: the
    grounding session of `plan` (`semcov.pipeline.PlannedWorld.session`), judging every replan."""
    rows = []
    check = world_path_check(world, session)  # built once: its verdict memo carries over between runs
    for loss in losses:
        for delay in delays:
            for seed in range(seeds):
                faults = FaultPlan(
                    LinkFaults(loss=loss, delay_s=delay, jitter_s=0.5 * delay, reorder=0.1 if delay else 0.0,
                               reorder_s=max(0.2, delay), duplicate=0.05),
                    until_s=until_s, seed=seed,
                )
                t0 = time.perf_counter()
                r = run_world_mission(world, plan, faults=faults, path_check=check)
                s = r.summary()
                during = r.times < until_s
                rows.append({
                    "loss": loss, "delay_s": delay, "seed": seed,
                    "mean_inconsistency_cells": float(r.inconsistency[during].mean()) if during.any() else 0.0,
                    "max_inconsistency_cells": int(r.inconsistency.max()),
                    "converged": s["converged"], "maps_equal_server": s["maps_equal_server"],
                    "coverage_achieved_pct": s["coverage_achieved_pct"], "violations": s["violations"],
                    "corrections": s["corrections"], "server_accepted": s["server_accepted"],
                    "retransmissions": sum(x["retransmissions"] for x in s["robots"]),
                    "resyncs": sum(x["resyncs"] for x in s["robots"]), "snapshots": s["server_snapshots"],
                    "duration_s": s["duration_s"], "wall_s": time.perf_counter() - t0,
                    "times": r.times.tolist(), "inconsistency": r.inconsistency.sum(axis=1).tolist(),
                })
    return rows


def main(args: argparse.Namespace) -> int:
    world = load_world(args.world)
    planned = plan_world(world)
    rows = sweep(world, planned.plan, args.loss, args.delay, args.until_s, args.seeds, planned.session)
    print(f"world {world.name}: faults until {args.until_s:g} s, {args.seeds} seeds per cell")
    print(f"{'loss':>6}{'delay s':>9}{'mean incons.':>14}{'max':>6}{'coverage %':>12}{'retx':>6}{'resync':>8}{'converged':>11}{'viol.':>7}")
    for loss in args.loss:
        for delay in args.delay:
            g = [r for r in rows if r["loss"] == loss and r["delay_s"] == delay]
            print(f"{loss:>6.2f}{delay:>9.2f}{np.mean([r['mean_inconsistency_cells'] for r in g]):>14.2f}"
                  f"{max(r['max_inconsistency_cells'] for r in g):>6}{np.mean([r['coverage_achieved_pct'] for r in g]):>12.1f}"
                  f"{np.mean([r['retransmissions'] for r in g]):>6.0f}{np.mean([r['resyncs'] for r in g]):>8.1f}"
                  f"{str(all(r['converged'] and r['maps_equal_server'] for r in g)):>11}{sum(r['violations'] for r in g):>7}")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "faults.json").write_text(json.dumps({"world": str(args.world), "until_s": args.until_s, "runs": rows}))
    plot_sweep(rows, args.loss, args.delay, args.until_s, args.out / "faults.png")
    print(f"wrote {args.out}/faults.json, faults.png")
    return 0


def plot_sweep(rows, losses, delays, until_s, path: Path) -> None:
    """Left: team map inconsistency over time (seed 0, largest delay, every loss). Right: mean
    inconsistency while faults last and final coverage against loss, one line per delay."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for loss in losses:
        r = next(r for r in rows if r["loss"] == loss and r["delay_s"] == max(delays) and r["seed"] == 0)
        axes[0].step(r["times"], r["inconsistency"], where="post", label=f"loss {loss:.0%}")
    axes[0].axvline(until_s, color="0.5", ls=":")
    axes[0].set_xlabel("mission time (s)")
    axes[0].set_ylabel("cells differing from server (all robots)")
    axes[0].set_title(f"delay {max(delays):g} s; faults stop at {until_s:g} s")
    axes[0].legend(fontsize=7)
    for delay in delays:
        m = [np.mean([r["mean_inconsistency_cells"] for r in rows if r["loss"] == loss and r["delay_s"] == delay]) for loss in losses]
        c = [np.mean([r["coverage_achieved_pct"] for r in rows if r["loss"] == loss and r["delay_s"] == delay]) for loss in losses]
        axes[1].plot(losses, m, marker="o", label=f"delay {delay:g} s")
        axes[2].plot(losses, c, marker="o", label=f"delay {delay:g} s")
    axes[1].set_xlabel("loss probability")
    axes[1].set_ylabel("mean inconsistency (cells per robot)")
    axes[2].set_xlabel("loss probability")
    axes[2].set_ylabel("final coverage (%)")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
