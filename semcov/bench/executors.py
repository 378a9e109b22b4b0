"""Run benchmark configurations on a local process pool or on Ray, with identical results.

A job is one configuration: `evaluate_config(index, seed, planners, params)` builds it, runs every
planner on it and scores every plan with `semcov.planning.metrics.evaluate`, so the record depends only on
its arguments (apart from the measured runtimes). A `WorldJob` is the same for a user's world file
(`table2 --worlds`): it carries the grid and team the driver loaded, so a worker needs no access to
the world's files. Executors only decide where jobs run; both yield records as they complete, in
any order.
"""

from __future__ import annotations

import multiprocessing as mp
from dataclasses import dataclass
from typing import Iterable, Iterator, Sequence

import numpy as np

from semcov.bench.configs import NoStartCell, make_config
from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import bfs_distance
from semcov.planning.metrics import evaluate
from semcov.core.plans import PlannerFailure
from semcov.planning.registry import make_plan
from semcov.planning.balanced.bound import lower_bound
from semcov.planning.balanced.cost import mission_time_s, team_step_costs
from semcov.core.team import Robot, admitted_masks


def strict_coverage_pct(grid, team, allocation: np.ndarray) -> float:
    """Known cells allocated to a robot whose set admits them and that the robot reaches from its
    start through admitted cells, over all known cells (percent)."""
    admitted = admitted_masks(grid, team)
    reach = np.stack([bfs_distance(np.ascontiguousarray(admitted[i]), *robot.start) >= 0 for i, robot in enumerate(team)])
    good = (allocation & admitted & reach & grid.known[None]).any(axis=0)
    known = int(grid.known.sum())
    return 100.0 * int(good.sum()) / known if known else 0.0


def _score_planners(grid, team, planners: Sequence[str], params: dict[str, dict], seed: int, record: dict) -> dict:
    """Fill `record` with the lower bound and one row per planner (every planner gets `seed`)."""
    costs = team_step_costs(grid, team)
    record["lower_bound"] = lower_bound(grid, team, costs=costs)
    for name in planners:
        row: dict = {"planner": name, "ok": False, "reason": None}
        try:
            plan = make_plan(grid, list(team), name, seed=int(seed), **params.get(name, {}))
        except PlannerFailure as e:
            row["reason"] = e.reason
            row["message"] = str(e)
            record["rows"].append(row)
            continue
        m = evaluate(grid, list(team), plan)
        row.update(
            ok=True,
            coverage_pct=m.coverage_pct,
            strict_coverage_pct=strict_coverage_pct(grid, team, plan.allocation),
            infeasible_allocation_pct=m.infeasible_allocation_pct,
            makespan=m.makespan,
            mission_time_s=mission_time_s(grid, team, plan, costs),
            path_lengths=list(m.path_lengths),
            allocation_pairs=m.allocation_pairs,
            infeasible_pairs=m.infeasible_pairs,
            runtime_s=plan.runtime_s,
        )
        record["rows"].append(row)
    return record


def evaluate_config(index: int, seed: int, planners: Sequence[str], params: dict[str, dict]) -> dict:
    """Run `planners` on configuration `index` of sweep `seed`; one JSON-ready record.

    Each planner gets `seed=index` (its own randomness, e.g. DARP's noise) and its keyword
    parameters from `params`. A PlannerFailure is recorded with its reason, not raised.
    """
    record: dict = {"config": int(index), "seed": int(seed), "rows": []}
    try:
        cfg = make_config(index, seed)
    except NoStartCell as e:
        record["skipped"] = str(e)
        return record
    record["scene_seed"] = cfg.scene_seed
    record["class_counts"] = np.bincount(cfg.grid.classes.ravel() + 1, minlength=11).tolist()  # unknown, 0..9
    record["starts"] = [list(r.start) for r in cfg.team]
    return _score_planners(cfg.grid, cfg.team, planners, params, int(index), record)


@dataclass(frozen=True)
class WorldJob:
    """One world of `table2 --worlds`: the loaded map and team, and how to plan them.

    Attributes:
        name: the world file's name (e.g. ``rooms.yaml``), the row label and resume key.
        sha256: hex digest identifying the world's content (see `semcov.bench.table2.world_digest`).
        grid: the world's semantic grid (`semcov.config.world.World.grid`).
        team: the world's robots, in world-file order.
        seed: the seed every planner gets (the world's `seed`, as `python -m semcov.run` uses it).
        planners: planner names, in table order.
        params: keyword parameters per planner name.
    """

    name: str
    sha256: str
    grid: SemanticGrid
    team: tuple[Robot, ...]
    seed: int
    planners: tuple[str, ...]
    params: dict


def evaluate_world(job: WorldJob) -> dict:
    """Run every planner of `job` on its world; one JSON-ready record keyed by (name, sha256).

    Rows are as in `evaluate_config`; `cells_per_class` counts cells by class id ("-1" unknown).
    """
    ids, counts = np.unique(job.grid.classes, return_counts=True)
    record: dict = {
        "world": job.name,
        "sha256": job.sha256,
        "seed": int(job.seed),
        "shape": list(job.grid.shape),
        "cell_size_m": float(job.grid.cell_size_m),
        "cells_per_class": {str(int(i)): int(n) for i, n in zip(ids, counts)},
        "starts": [list(r.start) for r in job.team],
        "robots": [r.name for r in job.team],
        "rows": [],
    }
    return _score_planners(job.grid, job.team, job.planners, job.params, job.seed, record)


def _job(args: tuple | WorldJob) -> dict:
    if isinstance(args, WorldJob):
        return evaluate_world(args)
    return evaluate_config(*args)


def run_local(jobs: Sequence[tuple], workers: int) -> Iterator[dict]:
    """Records of `jobs` ((index, seed, planners, params) tuples or `WorldJob`s) from a process pool
    of `workers` (in this process when `workers` <= 1)."""
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield _job(job)
        return
    # forkserver, not fork: a forked child of a process whose threads hold locks (Zenoh's runtime,
    # torch's pools) can wait on them forever; the fork server is a fresh single-threaded process
    ctx = mp.get_context("forkserver")
    with ctx.Pool(workers) as pool:
        yield from pool.imap_unordered(_job, jobs, chunksize=1)


def run_ray(jobs: Sequence[tuple], address: str | None = None, num_cpus: int | None = None) -> Iterator[dict]:
    """Records of `jobs` computed as Ray tasks: on a fresh local Ray instance (`num_cpus` CPUs)
    unless `address` names a running cluster. Ray is shut down afterwards if this call started it."""
    import ray

    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        remote = ray.remote(_job)
        pending = [remote.remote(job) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def run_jobs(jobs: Sequence[tuple], executor: str = "local", workers: int = 1, address: str | None = None) -> Iterable[dict]:
    """Dispatch to `run_local` or `run_ray` by name."""
    if executor == "local":
        return run_local(jobs, workers)
    if executor == "ray":
        return run_ray(jobs, address=address, num_cpus=workers if not address else None)
    raise ValueError(f"unknown executor {executor!r}")
