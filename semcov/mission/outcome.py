"""What a closed-loop mission achieved, judged against the true world: the headline figures
(`mission_figures`: coverage of the plan, of the truly reachable cells, conflicts, corrections,
replans, bytes per sharing policy, per robot) and how it ended (`mission_ending`: "complete",
"incomplete" or "out of time", with one reason per cause).

Coverage counts a cell once some robot stood on it while the truth admitted that robot; "truly
reachable" cells are those the final truth admits some robot and that it can reach, through cells
the truth (and motion grounding) admits it, from its start cell or from where it ended.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from semcov.core.grid import SemanticGrid
from semcov.core.gridsearch import bfs_distance
from semcov.core.plans import Plan
from semcov.core.team import Robot
from semcov.mission.robot import MissionRobot
from semcov.mission.scouting import ScoutBoard
from semcov.mission.truth import Truth
from semcov.sharing import wire
from semcov.sharing.policies import PolicyMeter
from semcov.sharing.sync import MapServer
from semcov.sharing.transport import WireRecord, bytes_by_kind

SERVER = "server"


@dataclass
class MissionTally:
    """What the loop counts while it runs: conflict cells (flat; a correction that took a planned
    cell out of its owner's set), corrections (t s, robot, cells in the delta), observations with
    an update per robot, the bytes the paper's delta model would have sent, and cells corrected to
    a class that was not their truth at the time (misreadings)."""

    conflicts: set[int]
    corrections: list[tuple[float, int, int]]
    updates_per_robot: np.ndarray
    delta_model_bytes: int = 0
    false_cells: int = 0


@dataclass(frozen=True)
class MissionOutcome:
    """The pieces `mission_figures` judges: the perceived `grid`, the `team`, its `plan`, the
    `truth`, the robots' final state, the server, the wire log, the sharing meter, the tally, the
    grid's cell count and whether replanned routes were checked against the dynamics."""

    grid: SemanticGrid
    team: Sequence[Robot]
    plan: Plan
    truth: Truth
    robots: list[MissionRobot]
    server: MapServer
    log: list[WireRecord]
    meter: PolicyMeter
    tally: MissionTally
    n_cells: int
    dynamics_on: bool


def covered_any(robots: list[MissionRobot]) -> np.ndarray:
    """(R, C) bool: cells some robot covered (stood on while the truth admitted it)."""
    out = np.zeros_like(robots[0].covered)
    for mr in robots:
        out |= mr.covered
    return out


def reachable_truth(truth_map: np.ndarray, team: Sequence[Robot], lut: np.ndarray, dyn_ok: np.ndarray | None = None,
                    positions: Sequence[tuple[int, int]] = ()) -> np.ndarray:
    """(R, C) truly admitted cells of `truth_map` some robot can reach from its start, or from
    its cell in `positions` ((row, col) per robot: where it ended), through cells the truth (and
    motion grounding, `dyn_ok`) admits it."""
    reach = np.zeros(truth_map.shape, dtype=bool)
    for i, robot in enumerate(team):
        allowed = lut[i][truth_map + 1] & (True if dyn_ok is None else dyn_ok[i])
        for origin in {tuple(robot.start), *([tuple(positions[i])] if len(positions) else [])}:
            ok = np.ascontiguousarray(allowed.copy())
            ok[origin] = True
            reach |= (bfs_distance(ok, *origin) >= 0) & allowed
    return reach & (truth_map >= 0)


def mission_ending(final_truth: np.ndarray, final_map: np.ndarray, team: Sequence[Robot], robots: list[MissionRobot],
                   settled: bool, t: float, max_time: float) -> dict[str, Any]:
    """How a mission ended, judged against the true world `final_truth` (R, C) and the server's
    `final_map` (R, C): status "complete" (settled, every truly reachable cell covered, nobody
    stranded), "out of time" (stopped at `max_time` s before it settled) or "incomplete", with one
    reason per cause and the uncovered truly reachable cells by cause: never confirmed enterable
    (the entry rule kept them out), mapped off-limits or unknown on the final map, cut off (mapped
    enterable, but no robot can reach them from where it stands), other."""
    lut = robots[0].lut
    dyn_ok = robots[0].dyn_ok
    uncovered = reachable_truth(final_truth, team, lut, dyn_ok, [mr.pos for mr in robots]) & ~covered_any(robots)
    flat = np.flatnonzero(uncovered.reshape(-1))
    deferred = set().union(*(mr.deferred | mr.unconfirmed for mr in robots))
    unconfirmed = np.array([c in deferred for c in flat.tolist()], dtype=bool)
    reach_map, reach_safe = _reach_on_final_map(final_map, robots)
    admits = lut[:, final_map.reshape(-1) + 1]  # (N, R*C) the final map admits robot i
    if dyn_ok is not None:
        admits &= dyn_ok.reshape(len(robots), -1)
    off_map = ~admits[:, flat].any(axis=0) & ~unconfirmed
    cut_off = ~reach_map[:, flat].any(axis=0) & ~off_map & ~unconfirmed
    behind = ~reach_safe[:, flat].any(axis=0) & ~cut_off & ~off_map & ~unconfirmed
    other = ~unconfirmed & ~off_map & ~cut_off & ~behind
    stranded = [mr.robot.name for mr in robots if not lut[mr.index, final_truth[mr.pos] + 1]]
    reasons = []
    if not settled:
        reasons.append(f"out of time: stopped at {t:.1f} s (budget {max_time:.1f} s) before every robot was done")
    reasons += [f"{name} stranded on a cell it may not occupy" for name in stranded]
    for n, why in ((unconfirmed.sum(), "never confirmed enterable by the entry rule"),
                   (behind.sum(), "reachable only through cells never confirmed enterable"),
                   (off_map.sum(), "mapped off-limits or unknown on the final shared map"),
                   (cut_off.sum(), "cut off: mapped enterable, but no robot can reach them from where it stands"),
                   (other.sum(), "left uncovered although a robot could reach them")):
        if n:
            reasons.append(f"{int(n)} truly reachable cells {why}")
    status = "out of time" if not settled else ("complete" if not reasons else "incomplete")
    return {"status": status, "reasons": reasons, "uncovered_reachable_cells": int(flat.size),
            "unconfirmed_cells": int(unconfirmed.sum()), "behind_unconfirmed_cells": int(behind.sum()),
            "off_map_cells": int(off_map.sum()),
            "cut_off_cells": int(cut_off.sum()), "other_uncovered_cells": int(other.sum()), "stranded": stranded}


def _reach_on_final_map(final_map: np.ndarray, robots: list[MissionRobot]) -> tuple[np.ndarray, np.ndarray]:
    """(N, R*C) bool twice: the cells of `final_map` each robot can reach from where it stands
    through cells the map (and grounding) admits it, and the same avoiding the cells it deferred or
    gave up (the entry rule's)."""
    lut, dyn_ok = robots[0].lut, robots[0].dyn_ok
    admits = lut[:, final_map.reshape(-1) + 1]
    if dyn_ok is not None:
        admits &= dyn_ok.reshape(len(robots), -1)
    reach_map, reach_safe = np.zeros_like(admits), np.zeros_like(admits)
    for i, mr in enumerate(robots):
        for reach, avoid in ((reach_map, set()), (reach_safe, mr.deferred | mr.unconfirmed)):
            ok = admits[i].copy()
            ok[list(avoid)] = False
            ok = np.ascontiguousarray(ok.reshape(final_map.shape))
            ok[mr.pos] = True
            reach[i] = (bfs_distance(ok, *mr.pos) >= 0).reshape(-1) & admits[i]
    return reach_map, reach_safe


def scouting_figures(board: ScoutBoard) -> dict[str, Any]:
    """Served scouting requests: counts, lead times (s) of ahead requests and the waiting (s) that
    waiting requests ended."""
    lead = [s.lead_s for s in board.served if s.lead_s is not None]
    waited = [s.waited_s for s in board.served if s.waited_s is not None]
    return {"served_ahead": len(lead), "served_waiting": len(waited), "dropped_waiting": board.dropped,
            "lead_s_median": float(np.median(lead)) if lead else None, "lead_s_min": float(min(lead)) if lead else None,
            "waiting_ended_s_total": float(sum(waited))}


def mission_figures(o: MissionOutcome, t: float, converged: bool) -> dict[str, Any]:
    """JSON-ready figures of a mission that stopped at `t` s (`converged`: it settled): coverage,
    conflicts, corrections, replans, violations, sharing bytes and per-robot counts."""
    robots, known = o.robots, o.grid.known
    assigned = o.plan.allocation.any(axis=0) & known
    n_assigned = int(assigned.sum())
    final_truth = o.truth.final()
    conflict_cells = np.array(sorted(o.tally.conflicts), dtype=np.int64)
    corrected = all(
        o.server.map.reshape(-1)[c] == final_truth.reshape(-1)[c] or o.truth.classes.reshape(-1)[c] == o.server.map.reshape(-1)[c]
        for c in conflict_cells
    )
    corrections = o.tally.corrections
    head = {
        "duration_s": t,
        "converged": converged,
        "maps_equal_server": all(np.array_equal(mr.endpoint.local, o.server.map) for mr in robots),
        "cells_assigned_first_pass_pct": 100.0 * n_assigned / max(1, int(known.sum())),
        "conflicts": int(conflict_cells.size),
        "conflicts_pct_of_assigned": 100.0 * conflict_cells.size / max(1, n_assigned),
        "conflicts_corrected": bool(corrected),
        "corrections": len(corrections),
        "cells_corrected": int(sum(c for _, _, c in corrections)),
        "server_accepted": o.server.stats.accepted,
        "server_duplicates": o.server.stats.duplicates,
        "server_snapshots": o.server.stats.snapshots,
        "accepted_log_len": len(o.server.log),
    }
    return {**head, **_replan_figures(robots), **_coverage_figures(o, assigned, final_truth), **_wire_figures(o),
            "robots": _robot_figures(robots, o.tally.updates_per_robot)}


def _replan_figures(robots: list[MissionRobot]) -> dict[str, Any]:
    """Replans by kind and their planning time (ms)."""
    replans = [rp for mr in robots for rp in mr.replans]
    rp_ms = np.array([1e3 * rp.seconds for rp in replans]) if replans else np.zeros(0)
    return {
        "replans": len(replans),
        "replans_splice": sum(rp.kind == "splice" for rp in replans),
        "replans_regional": sum(rp.kind == "regional" for rp in replans),
        "replans_dynamics": sum(rp.kind == "dynamics" for rp in replans),
        "replan_ms_median": float(np.median(rp_ms)) if rp_ms.size else 0.0,
        "replan_ms_max": float(rp_ms.max()) if rp_ms.size else 0.0,
        "replan_ms_total": float(rp_ms.sum()),
    }


def _coverage_figures(o: MissionOutcome, assigned: np.ndarray, final_truth: np.ndarray) -> dict[str, Any]:
    """Violations, dynamics rejections and coverage (%) of the plan's cells and of the truly
    reachable ones."""
    robots, known = o.robots, o.grid.known
    known_true = final_truth >= 0
    covered = covered_any(robots)
    reach = reachable_truth(final_truth, o.team, robots[0].lut, robots[0].dyn_ok, [mr.pos for mr in robots])
    promised = 100.0 * int(assigned.sum()) / max(1, int(known.sum()))
    lost = assigned & ~reach  # assigned cells the truth made unreachable for every robot
    # measured over the cells the perceived map knows (the plan's denominator)
    achieved = 100.0 * int((covered & known_true & known).sum()) / max(1, int(known.sum()))
    reach_cov = 100.0 * int((covered & reach & known).sum()) / max(1, int((reach & known).sum()))
    # and over every truly reachable cell, those the perceived map left unknown included (a
    # labelled truth knows cells the segmentation did not)
    reach_cov_all = 100.0 * int((covered & reach).sum()) / max(1, int(reach.sum()))
    floor = promised - 100.0 * int(lost.sum()) / max(1, int(known.sum()))
    return {
        "violations": int(sum(mr.violations for mr in robots)),
        "dynamics_checked": o.dynamics_on,
        "dynamics_rejections": int(sum(mr.dynamics_rejections for mr in robots)),
        "coverage_promised_pct": promised,
        "truth_unreachable_assigned_cells": int(lost.sum()),
        "coverage_floor_pct": floor,
        "coverage_achieved_pct": achieved,
        "coverage_of_reachable_truth_pct": reach_cov,
        "coverage_of_all_reachable_truth_pct": reach_cov_all,
        "coverage_target_met": bool(achieved + 1e-9 >= floor),
    }


def _wire_figures(o: MissionOutcome) -> dict[str, Any]:
    """Observations and bytes per sharing policy (the paper's models and what went on the wire)."""
    meter, log = o.meter, o.log
    uplink_delta = sum(r.nbytes for r in log if r.dst == SERVER and r.kind in wire.DELTA_TYPES)
    return {
        "observations": meter.observations,
        "observations_with_update": meter.updates,
        "bytes_per_policy": {
            "raw_image_streaming": int(meter.totals["raw_image_streaming"]),
            "periodic_full_map": meter.observations * o.n_cells,
            "event_triggered_full_map": int(meter.paper_full_map),
            "event_triggered_delta_model": int(o.tally.delta_model_bytes),
            "periodic_full_map_encoded": int(meter.totals["periodic_full_map"]),
            "event_triggered_full_map_encoded": int(meter.totals["event_triggered_full_map"]),
            "event_triggered_delta_encoded": int(meter.totals["event_triggered_delta"]),
            "delta_uplink_on_wire": int(uplink_delta),
            "all_protocol_messages_on_wire": int(sum(r.nbytes for r in log)),
        },
        "bytes_on_wire_by_type": bytes_by_kind(log),
        "messages_on_wire": len(log),
        "messages_lost": int(sum(r.copies == 0 for r in log)),
    }


def _robot_figures(robots: list[MissionRobot], updates: np.ndarray) -> list[dict[str, Any]]:
    """Per robot: corrections, updates, retransmissions, resyncs, replans, cells covered, targets
    it could not reach."""
    return [
        {
            "name": mr.robot.name,
            "corrections": mr.endpoint.stats.corrections,
            "observations_with_update": int(updates[mr.index]),
            "retransmissions": mr.endpoint.stats.retransmissions,
            "resyncs": mr.endpoint.stats.resyncs,
            "replans": len(mr.replans),
            "cells_covered": int(mr.covered.sum()),
            "unreachable_targets": len(mr.unreachable),
        }
        for mr in robots
    ]
