"""The closed loop on a simulated clock: robots execute, observe the true world, send deltas to
the edge map server over a transport (default: the in-process bus), integrate relayed deltas and
replan locally.

One tick is one observation period 1/f. Per tick: truth events due fire; due messages are
delivered (server first reacts, robots integrate what the server relays); the server sends its
heartbeat when due; each robot retransmits what is due, observes the cells within
`sensor_radius` (Chebyshev) of its cell, sends one delta with every contradiction it sees, updates
its local map and replans if its route or region is affected; then robots whose move is due take
one step (a robot under the entry rule of `semcov.mission.safety` may hold instead). The mission
settles when every route is done, every event has fired and every robot's map equals the server's,
or stops at `max_time_s`. It is converged only if it settled with every truly reachable cell
covered and no robot stranded; otherwise its figures say why not (`end`: out of time, stranded,
cells never confirmed enterable, cut off, mapped off-limits).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Sequence

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.gridsearch import bfs_distance
from semcov.core.grid import SemanticGrid
from semcov.mission.replan import dynamics_path_check
from semcov.mission.replan import regional_route, splice_route
from semcov.mission.robot import Hold, MissionRobot, Replan, capability_lut, ownership
from semcov.mission.safety import EntryRule, TeamBelief
from semcov.mission.scouting import ScoutBoard
from semcov.mission.sensing import SensorModel
from semcov.mission.truth import Truth, world_truth
from semcov.core.plans import Plan
from semcov.sharing import wire
from semcov.sharing.faults import FaultPlan, LinkFaults
from semcov.sharing.policies import EventDeltaPolicy, EventFullMapPolicy, PeriodicFullMapPolicy, PolicyMeter, RawImagePolicy
from semcov.sharing.sync import Codec, EndpointConfig, MapServer, RobotEndpoint
from semcov.sharing.transport import InProcessBus, Transport, bytes_by_kind
from semcov.core.team import Robot

SERVER = "server"


@dataclass(frozen=True)
class MissionConfig:
    """Closed-loop settings (seconds, Hz, cells).

    max_time_s: the simulated time after which an unfinished mission stops, unconverged. Default:
    three times the longest planned route at `speed_cells_per_s`, plus the last truth event, the
    faults' `until_s` and 60 s; each replan extends it to three times the new route from then
    plus 60 s (a robot that learns of cells the map did not offer gets the time to cover them), but
    never past the time to walk three times over every cell of the grid plus the same margins, so a
    mission whose replans never settle (misreadings that keep changing the map) still ends, unconverged.
    """

    f_hz: float = 10.0
    speed_cells_per_s: float = 1.0
    sensor_radius: int = 1
    sensor_error: float = 0.0  # probability that one reading of a cell is wrong (semcov.mission.sensing)
    sensor_confirmations: int = 1  # agreeing viewpoints before a reading corrects the map
    sensor_seed: int = 0
    heartbeat_s: float = 1.0
    rto_s: float = 1.0
    gap_timeout_s: float = 0.5
    resync_interval_s: float = 2.0
    encoding: str = "delta"
    max_time_s: float | None = None
    record_every_s: float = 0.5
    use_dynamics: bool = True
    safety: EntryRule | None = None  # the entry rule (semcov.mission.safety; its confirmations are the sensor's); None: off
    scout: bool = False  # UAVs read ahead of the ground robots (semcov.mission.scouting); needs `safety`
    scout_horizon: int = 8  # route steps of a ground robot that scouting looks ahead

    @classmethod
    def from_world(cls, world, **overrides) -> "MissionConfig":
        """Settings from the world's `sharing` section."""
        s = world.sharing
        base = cls(
            f_hz=s.f_hz,
            speed_cells_per_s=s.speed_cells_per_s,
            sensor_radius=s.sensor_radius,
            sensor_error=s.sensor_error,
            sensor_confirmations=s.sensor_confirmations,
            sensor_seed=world.seed,
            heartbeat_s=s.heartbeat_s,
            rto_s=s.rto_s,
            encoding=s.encoding,
            max_time_s=s.max_time_s,
            safety=EntryRule(world.safety.entry_threshold, world.safety.map_prior) if world.safety.enabled else None,
            scout=world.safety.enabled and world.safety.scout,
            scout_horizon=world.safety.scout_horizon,
        )
        return replace(base, **overrides)

    def sensor(self) -> SensorModel:
        """The robots' sensing (`semcov.mission.sensing.SensorModel`)."""
        return SensorModel(self.sensor_radius, self.sensor_error, self.sensor_confirmations, self.sensor_seed)


def team_belief(grid: SemanticGrid, lut: np.ndarray, config: MissionConfig) -> TeamBelief | None:
    """The entry rule's belief (`semcov.mission.safety`) over the perceived `grid` for the
    capability table `lut` under `config` (its sensing's error and confirmations); None when
    `config.safety` is off. The in-process loop shares one among its robots; an agent process
    keeps its own."""
    if config.safety is None:
        return None
    rule = replace(config.safety, confirmations=config.sensor_confirmations)
    return TeamBelief(grid.classes, lut, config.sensor_error, rule, grid.posterior)


def fault_plan_from_spec(spec) -> FaultPlan | None:
    """FaultPlan from a world's `faults` section (None stays None)."""
    if spec is None:
        return None
    lf = lambda s: LinkFaults(**s.model_dump())  # noqa: E731
    return FaultPlan(lf(spec.default), {k: lf(v) for k, v in spec.links.items()}, spec.until_s, spec.seed)


@dataclass
class MissionResult:
    """What a closed-loop mission did.

    Time series are sampled every `record_every_s`: `times` (s), `inconsistency` (T, N) the most
    cells in which robot i's map differed from the server's during the interval ending at that time,
    `coverage_curve` (T,) percentage of known cells covered so far. `converged` is True only for a
    mission that settled with every truly reachable cell covered and no robot stranded
    (`figures["end"]` gives the reasons otherwise); `holds` are the entry rule's decisions.
    """

    duration_s: float
    converged: bool
    times: np.ndarray
    inconsistency: np.ndarray
    coverage_curve: np.ndarray
    replans: list[Replan]
    corrections: list[tuple[float, int, int]]  # (t, robot, cells in the delta)
    events: list[tuple[float, str]]
    figures: dict[str, Any]
    wire_log: list
    server_map: np.ndarray
    robot_maps: list[np.ndarray]
    holds: list[Hold] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """JSON-ready headline figures."""
        return dict(self.figures)


def world_path_check(world, session=None):
    """(check, note) for replanned paths in `world` (see `semcov.mission.replan.dynamics_path_check`),
    judged by `session` (the run's `dynamics.feasibility.GroundingSession`; a new one for the world
    when None)."""
    from dynamics.feasibility import GroundingSession

    return dynamics_path_check(session if session is not None else GroundingSession.for_world(world))


def run_world_mission(world, plan: Plan, faults: FaultPlan | None = None, path_check=None, session=None, **overrides) -> MissionResult:
    """Run the closed loop of a loaded world (its truth, sharing and faults sections); `session`
    is the run's grounding session (the one that grounded `plan`), whose verdicts, cache and
    refused steps every replan reuses; with `sharing.transport: zenoh` every message goes through
    Zenoh sessions on `sharing.endpoint`."""
    truth = world_truth(world)
    config = MissionConfig.from_world(world, **overrides)
    if path_check is None and config.use_dynamics:
        path_check = world_path_check(world, session)
    if faults is None:
        faults = fault_plan_from_spec(world.faults)
    if world.sharing.transport != "zenoh":
        return run_mission(world.grid, world.team, plan, truth, config, faults, world.taxonomy.num_classes, path_check=path_check)
    from semcov.sharing.zenoh_transport import ZenohBus

    bus = ZenohBus([r.name for r in world.team], "run", world.sharing.endpoint, faults)
    try:
        return run_mission(world.grid, world.team, plan, truth, config, faults, world.taxonomy.num_classes, transport=bus, path_check=path_check)
    finally:
        bus.close()


def run_mission(
    grid: SemanticGrid,
    team: Sequence[Robot],
    plan: Plan,
    truth: Truth,
    config: MissionConfig = MissionConfig(),
    faults: FaultPlan | None = None,
    num_classes: int = 10,
    transport: Transport | None = None,
    path_check=None,
) -> MissionResult:
    """Execute `plan` in `truth` with the closed loop (see the module docstring).

    Args:
        grid: the perceived map every robot and the server start from.
        team, plan: the robots and their initial plan (from any planner).
        truth: the true world (`semcov.mission.truth`), reset before the run.
        config: timing and sensing; faults: per-link faults of the transport.
        transport: a `Transport` (default: a new InProcessBus with `faults`).
        path_check: (check, note) from `semcov.mission.replan.dynamics_path_check`, applied to every
            replanned route when `config.use_dynamics` (None: capability constraints only).
    """
    if len(plan.paths) != len(team):
        raise SemcovError(f"mission: plan has {len(plan.paths)} paths for {len(team)} robots")
    if len(team) > 255:
        raise SemcovError("mission: at most 255 robots share one server (1-byte sender id)")
    truth.reset()
    shape = grid.shape
    n_cells = shape[0] * shape[1]
    dt = 1.0 / config.f_hz
    move_every = max(1, int(round(config.f_hz / config.speed_cells_per_s)))
    codec = Codec(shape, num_classes, None, config.encoding)
    bus = transport or InProcessBus(faults)
    server = MapServer(grid.classes, codec, range(len(team)))
    lut = capability_lut(team, num_classes)
    starts = np.array([r.start for r in team], dtype=np.int64)
    owner0 = plan.assignment().reshape(-1).astype(np.int64)
    check, dyn_note = path_check if (path_check and config.use_dynamics) else (None, "dynamics check not requested")
    dyn_ok = check.cell_ok() if check is not None and hasattr(check, "cell_ok") else None
    robots = []
    sensor = config.sensor()
    belief = team_belief(grid, lut, config)
    rule = None if belief is None else belief.rule
    scouts = belief is not None and config.scout and any(r.platform == "uav" for r in team)
    board = ScoutBoard(config.scout_horizon, move_every * dt) if scouts else None
    for i, robot in enumerate(team):
        ep = RobotEndpoint(i, grid.classes, codec, EndpointConfig(config.rto_s, config.gap_timeout_s, config.resync_interval_s))
        path = np.asarray(plan.paths[i], dtype=np.int64).reshape(-1, 2)
        mr = MissionRobot(
            i, robot, ep, path[1:].copy(), owner0.copy(), lut, tuple(robot.start),
            np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool), path_check=check, dyn_ok=dyn_ok,
            sensor=sensor, belief=belief, board=board,
        )
        if check is not None:
            _ground_initial_route(mr, ownership(grid.classes, owner0, lut, starts, dyn_ok) if dyn_ok is not None else None)
        mr.visited[robot.start] = True
        mr.covered[robot.start] = bool(lut[i, truth.classes[robot.start] + 1])
        robots.append(mr)
    names = [r.name for r in team]
    longest = max(len(p) for p in plan.paths)
    last_event = max([e.t_s for e in truth.events], default=0.0)
    until = (faults.until_s or 0.0) if faults else 0.0
    max_time = config.max_time_s or (3.0 * longest / config.speed_cells_per_s + last_event + until + 60.0)
    max_time_cap = max(max_time, 3.0 * n_cells / config.speed_cells_per_s + last_event + until + 60.0)
    replans_seen = [0] * len(robots)  # per robot: replans that already extended the default max_time

    known_true = (truth.final() >= 0).sum()
    assigned0 = plan.allocation.any(axis=0) & grid.known
    conflicts: set[int] = set()
    corrections: list[tuple[float, int, int]] = []
    false_cells = 0  # cells corrected to a class that was not their truth at the time (misreadings)
    events_log: list[tuple[float, str]] = []
    times, incons, cov_curve = [], [], []
    updates_per_robot = np.zeros(len(team), dtype=np.int64)
    delta_model_bytes = 0
    meter = PolicyMeter([RawImagePolicy(), PeriodicFullMapPolicy(), EventFullMapPolicy(), EventDeltaPolicy(config.encoding, num_classes)])
    no_change = np.zeros(0, dtype=np.int64)
    next_heartbeat = config.heartbeat_s
    next_record = 0.0
    current = np.zeros(len(team), dtype=np.int64)
    peak = current.copy()
    tick = 0
    converged = False
    t = 0.0
    while True:
        t = tick * dt
        for e in truth.advance(t):
            events_log.append((t, e.label or f"{e.cells.size} cells -> class {e.cls}"))
            for mr in robots:  # the world changed under a robot: standing where it may not is a violation
                if mr._flat(mr.pos) in set(e.cells.tolist()) and not lut[mr.index, truth.classes[mr.pos] + 1]:
                    mr.violations += 1
        origins = np.array([mr.pos for mr in robots], dtype=np.int64)
        delivered = bus.deliver(t)
        dirty = bool(delivered)
        for dst, data in delivered:
            if dst == SERVER:
                for to, out in server.handle(data):
                    targets = range(len(team)) if to is None else [to]
                    for j in targets:
                        bus.send(SERVER, names[j], out, t)
            else:
                j = names.index(dst)
                changed = robots[j].endpoint.receive(data, t)
                robots[j].integrate(changed, owner0, origins, t, "relay")
        if t >= next_heartbeat:
            hb = server.heartbeat()
            for name in names:
                bus.send(SERVER, name, hb, t)
            next_heartbeat += config.heartbeat_s
        for mr in robots:
            for out in mr.endpoint.due(t):
                bus.send(names[mr.index], SERVER, out, t)
            seen = mr.observe(truth.classes, t, owner0, origins)
            if board is not None and mr.index in board.errands:
                cell = board.errands[mr.index].cell
                if belief is not None and belief.read_from(mr.index, mr._flat(mr.pos), cell):
                    board.resolve(cell, mr.index, t)
                    mr._reroute(t, "scouted")
            meter.observe(mr.index, mr.endpoint.next_seq - 1, mr.endpoint.local, no_change if seen is None else seen[1])
            if seen is not None:
                msg, cells, cls = seen
                false_cells += int((cls != truth.classes.reshape(-1)[cells]).sum())
                own = owner0[cells]
                hit = (own >= 0) & ~lut[np.maximum(own, 0), cls.astype(np.int64) + 1] & assigned0.reshape(-1)[cells]
                conflicts.update(cells[hit].tolist())
                bus.send(names[mr.index], SERVER, msg, t)
                corrections.append((t, mr.index, int(cells.size)))
                updates_per_robot[mr.index] += 1
                delta_model_bytes += cells.size * 3 + 4
                dirty = True
        if tick % move_every == 0:
            if board is not None:
                board.post_ahead([mr for mr in robots if not mr.is_scout], t)
            gave_up = sum(len(mr.unconfirmed) for mr in robots)
            for mr in robots:
                if not mr.step(truth.classes, t) and mr.has_work():
                    mr.waited_moves += 1
            if sum(len(mr.unconfirmed) for mr in robots) != gave_up:  # cells behind them go to who can reach them
                positions = np.array([mr.pos for mr in robots], dtype=np.int64)
                for mr in robots:
                    mr.reassign(owner0, positions, t)
        if dirty:  # maps change only when a message arrives or a robot corrects itself
            current = np.array([int((mr.endpoint.local != server.map).sum()) for mr in robots])
            peak = np.maximum(peak, current)
        if t >= next_record:
            times.append(t)
            incons.append(peak.tolist())  # the worst over the interval, not just a sample
            peak = current.copy()
            cov_curve.append(100.0 * _covered_any(robots).sum() / max(1, known_true))
            next_record += config.record_every_s
        done = (
            not any(mr.has_work() for mr in robots)
            and (board is None or not board.errands)
            and t >= last_event
            and t >= until
            and bus.in_flight == 0
            and all(mr.endpoint.settled and np.array_equal(mr.endpoint.local, server.map) for mr in robots)
        )
        if done:
            converged = True  # settled; whether it covered what it should is judged below
            break
        if config.max_time_s is None:
            for mr in robots:
                if len(mr.replans) > replans_seen[mr.index]:
                    replans_seen[mr.index] = len(mr.replans)
                    max_time = min(max_time_cap, max(max_time, t + 3.0 * len(mr.route) / config.speed_cells_per_s + 60.0))
        if t >= max_time:
            break
        tick += 1
    times.append(t)
    incons.append([int((mr.endpoint.local != server.map).sum()) for mr in robots])
    cov_curve.append(100.0 * _covered_any(robots).sum() / max(1, known_true))

    figures = _figures(grid, team, plan, truth, robots, server, bus, conflicts, corrections, updates_per_robot,
                       delta_model_bytes, t, converged, config, check is not None, n_cells, meter)
    figures["dynamics_note"] = dyn_note
    figures["end"] = _ending(truth.final(), server.map, team, robots, converged, t, max_time)
    converged = figures["converged"] = figures["end"]["status"] == "complete"
    holds = [h for mr in robots for h in mr.holds]
    figures["safety"] = {"entry_rule": None if rule is None else asdict(rule),
                         "holds": len(holds), "decisions": {d: sum(h.decision == d for h in holds) for d in sorted({h.decision for h in holds})},
                         "waiting_s": float(sum(mr.waited_moves for mr in robots) * move_every * dt),
                         "cells_entered": int(sum(mr.entered for mr in robots)),
                         "violations_per_1000_entered": 1000.0 * sum(mr.violations for mr in robots) / max(1, sum(mr.entered for mr in robots))}
    figures["scouting"] = None if board is None else _scouting_figures(board)
    final = truth.classes.reshape(-1)
    figures["sensor"] = {"radius": sensor.radius, "error": sensor.error, "confirmations": sensor.confirmations,
                         "readings": sum(mr.reader.readings for mr in robots),
                         "misreadings": sum(mr.reader.misreadings for mr in robots),
                         "falsely_corrected_cells": false_cells,
                         "server_map_wrong_cells": int(((server.map.reshape(-1) != final) & (final >= 0)).sum())}
    return MissionResult(
        duration_s=t,
        converged=converged,
        times=np.array(times),
        inconsistency=np.array(incons),
        coverage_curve=np.array(cov_curve),
        replans=[rp for mr in robots for rp in mr.replans],
        corrections=corrections,
        events=events_log,
        figures=figures,
        wire_log=bus.log,
        server_map=server.map.copy(),
        robot_maps=[mr.endpoint.local.copy() for mr in robots],
        holds=holds,
    )


def _ground_initial_route(mr: MissionRobot, owner: np.ndarray | None) -> None:
    """Before execution: take the ownership that excludes dynamically refused cells, re-order the
    robot's region if it gained cells or a splice cannot avoid refused ones, and pass the route
    through the dynamics check."""
    gained = False
    if owner is not None:
        gained = bool(np.any((owner == mr.index) & (mr.owner != mr.index)))
        mr.owner = owner
    allowed = mr.allowed()
    route = None if gained else splice_route(allowed, mr.pos, mr.route)
    if route is None:
        route, missed = regional_route(allowed, mr.targets(), mr.pos)
        mr.unreachable.update(map(tuple, missed.tolist()))
    mr.route = mr.grounded(route, allowed)


def _ending(final_truth: np.ndarray, final_map: np.ndarray, team, robots: list[MissionRobot], settled: bool, t: float,
            max_time: float) -> dict[str, Any]:
    """How a mission ended, judged against the true world `final_truth` (R, C) and the server's
    `final_map` (R, C): status "complete" (settled, every truly reachable cell covered, nobody
    stranded), "out of time" (stopped at `max_time` s before it settled) or "incomplete", with one
    reason per cause and the uncovered truly reachable cells by cause: never confirmed enterable
    (the entry rule kept them out), mapped off-limits or unknown on the final map, cut off (mapped
    enterable, but no robot can reach them from where it stands), other."""
    lut = robots[0].lut
    dyn_ok = robots[0].dyn_ok
    shape = final_truth.shape
    uncovered = _reachable_truth(final_truth, team, lut, dyn_ok, [mr.pos for mr in robots]) & ~_covered_any(robots)
    flat = np.flatnonzero(uncovered.reshape(-1))
    deferred = set().union(*(mr.deferred | mr.unconfirmed for mr in robots))
    unconfirmed = np.array([c in deferred for c in flat.tolist()], dtype=bool)
    admits = lut[:, final_map.reshape(-1) + 1]  # (N, R*C) the final map admits robot i
    if dyn_ok is not None:
        admits &= dyn_ok.reshape(len(robots), -1)
    reach_map, reach_safe = np.zeros_like(admits), np.zeros_like(admits)
    for i, mr in enumerate(robots):
        for reach, avoid in ((reach_map, ()), (reach_safe, mr.deferred | mr.unconfirmed)):
            ok = admits[i].copy()
            ok[list(avoid)] = False
            ok = np.ascontiguousarray(ok.reshape(shape))
            ok[mr.pos] = True
            reach[i] = (bfs_distance(ok, *mr.pos) >= 0).reshape(-1) & admits[i]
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


def _scouting_figures(board: ScoutBoard) -> dict[str, Any]:
    """Served scouting requests: counts, lead times (s) of ahead requests and the waiting (s) that
    waiting requests ended."""
    lead = [s.lead_s for s in board.served if s.lead_s is not None]
    waited = [s.waited_s for s in board.served if s.waited_s is not None]
    return {"served_ahead": len(lead), "served_waiting": len(waited), "dropped_waiting": board.dropped,
            "lead_s_median": float(np.median(lead)) if lead else None, "lead_s_min": float(min(lead)) if lead else None,
            "waiting_ended_s_total": float(sum(waited))}


def _covered_any(robots: list[MissionRobot]) -> np.ndarray:
    out = np.zeros_like(robots[0].covered)
    for mr in robots:
        out |= mr.covered
    return out


def _reachable_truth(truth_map: np.ndarray, team, lut, dyn_ok=None, positions=()) -> np.ndarray:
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


def _figures(grid, team, plan, truth, robots, server, bus, conflicts, corrections, updates, delta_model_bytes, t,
             converged, config, dynamics_on, n_cells, meter) -> dict[str, Any]:
    lut = robots[0].lut
    known = grid.known
    assigned = plan.allocation.any(axis=0) & known
    n_assigned = int(assigned.sum())
    final_truth = truth.final()
    known_true = final_truth >= 0
    covered = _covered_any(robots)
    reach = _reachable_truth(final_truth, team, lut, robots[0].dyn_ok, [mr.pos for mr in robots])
    promised = 100.0 * n_assigned / max(1, int(known.sum()))
    lost = assigned & ~reach  # assigned cells the truth made unreachable for every robot
    # measured over the cells the perceived map knows (the plan's denominator)
    achieved = 100.0 * int((covered & known_true & known).sum()) / max(1, int(known.sum()))
    reach_cov = 100.0 * int((covered & reach & known).sum()) / max(1, int((reach & known).sum()))
    # and over every truly reachable cell, those the perceived map left unknown included (a
    # labelled truth knows cells the segmentation did not)
    reach_cov_all = 100.0 * int((covered & reach).sum()) / max(1, int(reach.sum()))
    floor = promised - 100.0 * int(lost.sum()) / max(1, int(known.sum()))
    replans = [rp for mr in robots for rp in mr.replans]
    rp_ms = np.array([1e3 * rp.seconds for rp in replans]) if replans else np.zeros(0)
    wire_bytes = bytes_by_kind(bus.log)
    uplink_delta = sum(r.nbytes for r in bus.log if r.dst == SERVER and r.kind in wire.DELTA_TYPES)
    conflict_cells = np.array(sorted(conflicts), dtype=np.int64)
    corrected = all(
        server.map.reshape(-1)[c] == final_truth.reshape(-1)[c] or truth.classes.reshape(-1)[c] == server.map.reshape(-1)[c]
        for c in conflict_cells
    )
    return {
        "duration_s": t,
        "converged": converged,
        "maps_equal_server": all(np.array_equal(mr.endpoint.local, server.map) for mr in robots),
        "cells_assigned_first_pass_pct": 100.0 * n_assigned / max(1, int(known.sum())),
        "conflicts": int(conflict_cells.size),
        "conflicts_pct_of_assigned": 100.0 * conflict_cells.size / max(1, n_assigned),
        "conflicts_corrected": bool(corrected),
        "corrections": len(corrections),
        "cells_corrected": int(sum(c for _, _, c in corrections)),
        "server_accepted": server.stats.accepted,
        "server_duplicates": server.stats.duplicates,
        "server_snapshots": server.stats.snapshots,
        "accepted_log_len": len(server.log),
        "replans": len(replans),
        "replans_splice": sum(rp.kind == "splice" for rp in replans),
        "replans_regional": sum(rp.kind == "regional" for rp in replans),
        "replans_dynamics": sum(rp.kind == "dynamics" for rp in replans),
        "replan_ms_median": float(np.median(rp_ms)) if rp_ms.size else 0.0,
        "replan_ms_max": float(rp_ms.max()) if rp_ms.size else 0.0,
        "replan_ms_total": float(rp_ms.sum()),
        "violations": int(sum(mr.violations for mr in robots)),
        "dynamics_checked": dynamics_on,
        "dynamics_rejections": int(sum(mr.dynamics_rejections for mr in robots)),
        "coverage_promised_pct": promised,
        "truth_unreachable_assigned_cells": int(lost.sum()),
        "coverage_floor_pct": floor,
        "coverage_achieved_pct": achieved,
        "coverage_of_reachable_truth_pct": reach_cov,
        "coverage_of_all_reachable_truth_pct": reach_cov_all,
        "coverage_target_met": bool(achieved + 1e-9 >= floor),
        "observations": meter.observations,
        "observations_with_update": meter.updates,
        "bytes_per_policy": {
            "raw_image_streaming": int(meter.totals["raw_image_streaming"]),
            "periodic_full_map": meter.observations * n_cells,
            "event_triggered_full_map": int(meter.paper_full_map),
            "event_triggered_delta_model": int(delta_model_bytes),
            "periodic_full_map_encoded": int(meter.totals["periodic_full_map"]),
            "event_triggered_full_map_encoded": int(meter.totals["event_triggered_full_map"]),
            "event_triggered_delta_encoded": int(meter.totals["event_triggered_delta"]),
            "delta_uplink_on_wire": int(uplink_delta),
            "all_protocol_messages_on_wire": int(sum(r.nbytes for r in bus.log)),
        },
        "bytes_on_wire_by_type": wire_bytes,
        "messages_on_wire": len(bus.log),
        "messages_lost": int(sum(r.copies == 0 for r in bus.log)),
        "robots": [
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
        ],
    }
