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
from typing import Any, Protocol, Sequence

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.plans import Plan
from semcov.core.team import Robot
from semcov.mission.outcome import MissionOutcome, MissionTally, covered_any, mission_ending, mission_figures, scouting_figures
from semcov.mission.replan import PathCheck, dynamics_path_check, regional_route, splice_route
from semcov.mission.dropout import DropoutPlan, Dropouts, dropout_plan
from semcov.core.team import capability_lut
from semcov.mission.robot import Hold, MissionRobot, Replan, ownership
from semcov.mission.safety import EntryRule, TeamBelief
from semcov.mission.scouting import ScoutBoard
from semcov.mission.sensing import SensorModel
from semcov.mission.truth import Truth, world_truth
from semcov.sharing.faults import FaultPlan, LinkFaults
from semcov.sharing.policies import EventDeltaPolicy, EventFullMapPolicy, PeriodicFullMapPolicy, PolicyMeter, RawImagePolicy
from semcov.sharing.sync import Codec, EndpointConfig, MapServer, RobotEndpoint
from semcov.sharing.transport import InProcessBus, Transport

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
    dropout: DropoutPlan | None = None  # scripted losses and liveliness (semcov.mission.dropout); None: nobody is lost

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
            dropout=dropout_plan(world),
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


def world_path_check(world, session=None) -> tuple[PathCheck, str]:
    """(check, note) for replanned paths in `world` (see `semcov.mission.replan.dynamics_path_check`),
    judged by `session` (the run's `dynamics.feasibility.GroundingSession`; a new one for the world
    when None)."""
    from semcov.pipeline.grounding import grounding_session

    return dynamics_path_check(session if session is not None else grounding_session(world))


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
        return run_mission(world.grid, world.team, plan, truth, config, faults, world.taxonomy.num_classes,
                           MissionHooks(path_check=path_check))
    from semcov.sharing.zenoh_transport import ZenohBus

    bus = ZenohBus([r.name for r in world.team], "run", world.sharing.endpoint, faults)
    try:
        return run_mission(world.grid, world.team, plan, truth, config, faults, world.taxonomy.num_classes,
                           MissionHooks(transport=bus, path_check=path_check))
    finally:
        bus.close()


class _Bus(Transport, Protocol):
    """A transport that says how many messages are still on their way (the loop settles only
    when none is): the in-process bus and the Zenoh bus."""

    @property
    def in_flight(self) -> int:
        """Messages sent but not yet delivered."""
        ...


@dataclass(frozen=True)
class MissionHooks:
    """What a mission plugs in besides its settings: `transport` (a `Transport` with `in_flight`;
    None: a new in-process bus with the run's faults) and `path_check` ((check, note) from
    `semcov.mission.replan.dynamics_path_check`, applied to every replanned route when
    `MissionConfig.use_dynamics`; None: capability constraints only)."""

    transport: Transport | None = None
    path_check: tuple[PathCheck, str] | None = None


def run_mission(
    grid: SemanticGrid,
    team: Sequence[Robot],
    plan: Plan,
    truth: Truth,
    config: MissionConfig = MissionConfig(),
    faults: FaultPlan | None = None,
    num_classes: int = 10,
    hooks: MissionHooks = MissionHooks(),
) -> MissionResult:
    """Execute `plan` in `truth` with the closed loop (see the module docstring).

    Args:
        grid: the perceived map every robot and the server start from.
        team, plan: the robots and their initial plan (from any planner).
        truth: the true world (`semcov.mission.truth`), reset before the run.
        config: timing and sensing; faults: per-link faults of the transport.
        num_classes: classes of the taxonomy (the wire codec's and the capability table's size).
        hooks: the transport and the dynamics check of replanned routes (`MissionHooks`).
    """
    if len(plan.paths) != len(team):
        raise SemcovError(f"mission: plan has {len(plan.paths)} paths for {len(team)} robots")
    if len(team) > 255:
        raise SemcovError("mission: at most 255 robots share one server (1-byte sender id)")
    truth.reset()
    return _Mission(grid, team, plan, truth, config, faults, num_classes, hooks).run()


class _Mission:
    """One closed-loop run: its fixed parts (set up once) and its state, advanced tick by tick."""

    def __init__(self, grid: SemanticGrid, team: Sequence[Robot], plan: Plan, truth: Truth, config: MissionConfig,
                 faults: FaultPlan | None, num_classes: int, hooks: MissionHooks) -> None:
        self.grid, self.team, self.plan, self.truth, self.config = grid, team, plan, truth, config
        shape = grid.shape
        self.n_cells = shape[0] * shape[1]
        self.dt = 1.0 / config.f_hz
        self.move_every = max(1, int(round(config.f_hz / config.speed_cells_per_s)))
        self.codec = Codec(shape, num_classes, None, config.encoding)
        self.bus: _Bus = hooks.transport or InProcessBus(faults)  # type: ignore[assignment]
        self.server = MapServer(grid.classes, self.codec, range(len(team)))
        self.lut = capability_lut(team, num_classes)
        self.owner0 = plan.assignment().reshape(-1).astype(np.int64)
        self.check: PathCheck | None = None
        self.dyn_note = "dynamics check not requested"
        if hooks.path_check and config.use_dynamics:
            self.check, self.dyn_note = hooks.path_check
        cell_ok = getattr(self.check, "cell_ok", None)  # a grounding session's check says which cells it admits
        self.dyn_ok = cell_ok() if cell_ok is not None else None
        self.sensor = config.sensor()
        self.belief = team_belief(grid, self.lut, config)
        self.rule = None if self.belief is None else self.belief.rule
        scouts = self.belief is not None and config.scout and any(r.platform == "uav" for r in team)
        self.board = ScoutBoard(config.scout_horizon, self.move_every * self.dt) if scouts else None
        self.robots = self._make_robots()
        self.dropouts = Dropouts(config.dropout, len(team), self.dt) if config.dropout is not None else None
        self.names = [r.name for r in team]
        self.last_event = max([e.t_s for e in truth.events], default=0.0)
        self.until = (faults.until_s or 0.0) if faults else 0.0
        longest = max(len(p) for p in plan.paths)
        margin = self.last_event + self.until + 60.0
        self.max_time = config.max_time_s or (3.0 * longest / config.speed_cells_per_s + margin)
        self.max_time_cap = max(self.max_time, 3.0 * self.n_cells / config.speed_cells_per_s + margin)
        self.replans_seen = [0] * len(self.robots)  # per robot: replans that already extended the default max_time
        self.known_true = (truth.final() >= 0).sum()
        self.assigned0 = plan.allocation.any(axis=0) & grid.known
        self.tally = MissionTally(set(), [], np.zeros(len(team), dtype=np.int64))
        self.events_log: list[tuple[float, str]] = []
        self.times: list[float] = []
        self.incons: list[list[int]] = []
        self.cov_curve: list[float] = []
        self.meter = PolicyMeter([RawImagePolicy(), PeriodicFullMapPolicy(), EventFullMapPolicy(),
                                  EventDeltaPolicy(config.encoding, num_classes)])
        self.next_heartbeat = config.heartbeat_s
        self.next_record = 0.0
        self.current = np.zeros(len(team), dtype=np.int64)
        self.peak = self.current.copy()

    def _make_robots(self) -> list[MissionRobot]:
        """The robots at their start cells, each with its endpoint and planned route (grounded
        first when a dynamics check is on)."""
        grid, config, owner0, lut = self.grid, self.config, self.owner0, self.lut
        shape = grid.shape
        starts = np.array([r.start for r in self.team], dtype=np.int64)
        robots = []
        for i, robot in enumerate(self.team):
            ep = RobotEndpoint(i, grid.classes, self.codec, EndpointConfig(config.rto_s, config.gap_timeout_s, config.resync_interval_s))
            path = np.asarray(self.plan.paths[i], dtype=np.int64).reshape(-1, 2)
            start = (int(robot.start[0]), int(robot.start[1]))
            mr = MissionRobot(
                i, robot, ep, path[1:].copy(), owner0.copy(), lut, start,
                np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool), path_check=self.check, dyn_ok=self.dyn_ok,
                sensor=self.sensor, belief=self.belief, board=self.board,
            )
            if self.check is not None:
                dyn_ok = self.dyn_ok
                _ground_initial_route(mr, ownership(grid.classes, owner0, lut, starts, dyn_ok) if dyn_ok is not None else None)
            mr.visited[robot.start] = True
            mr.covered[robot.start] = bool(lut[i, self.truth.classes[robot.start] + 1])
            robots.append(mr)
        return robots

    def run(self) -> MissionResult:
        """Tick until the mission settles or runs out of time; its result."""
        tick = 0
        converged = False
        t = 0.0
        while True:
            t = tick * self.dt
            self._fire_events(t)
            if self.dropouts is not None:
                self.dropouts.tick(t, self.robots, self.owner0)
            origins = np.array([mr.pos for mr in self.robots], dtype=np.int64)
            dirty = self._deliver(t, origins)
            self._heartbeat(t)
            dirty = self._observe(t, origins) or dirty
            if tick % self.move_every == 0:
                self._move(t)
            self._record(t, dirty)
            if self._settled(t):
                converged = True  # settled; whether it covered what it should is judged in `_result`
                break
            self._extend_budget(t)
            if t >= self.max_time:
                break
            tick += 1
        return self._result(t, converged)

    def _down(self, i: int, t: float) -> bool:
        """Whether robot `i` is silent at `t` (a scripted loss, `semcov.mission.dropout`)."""
        return self.dropouts is not None and self.dropouts.down(i, t)

    def _fire_events(self, t: float) -> None:
        """Apply the truth events due by `t`; a robot the change leaves on a cell it may not occupy
        counts a violation."""
        truth, lut = self.truth, self.lut
        for e in truth.advance(t):
            self.events_log.append((t, e.label or f"{e.cells.size} cells -> class {e.cls}"))
            for mr in self.robots:  # the world changed under a robot: standing where it may not is a violation
                if mr._flat(mr.pos) in set(e.cells.tolist()) and not lut[mr.index, truth.classes[mr.pos] + 1]:
                    mr.violations += 1

    def _deliver(self, t: float, origins: np.ndarray) -> bool:
        """Deliver the messages due: the server answers (relays, snapshots), robots integrate what
        it relays. True when any message arrived."""
        delivered = self.bus.deliver(t)
        for dst, data in delivered:
            if dst == SERVER:
                for to, out in self.server.handle(data):
                    targets = range(len(self.team)) if to is None else [to]
                    for j in targets:
                        self.bus.send(SERVER, self.names[j], out, t)
            else:
                j = self.names.index(dst)
                if self._down(j, t):
                    continue  # a silent robot hears nothing
                changed = self.robots[j].endpoint.receive(data, t)
                self.robots[j].integrate(changed, self.owner0, origins, t, "relay")
        return bool(delivered)

    def _heartbeat(self, t: float) -> None:
        """The server's heartbeat to every robot when due."""
        if t >= self.next_heartbeat:
            hb = self.server.heartbeat()
            for name in self.names:
                self.bus.send(SERVER, name, hb, t)
            self.next_heartbeat += self.config.heartbeat_s

    def _observe(self, t: float, origins: np.ndarray) -> bool:
        """Per robot: retransmit what is due, read the cells around it, serve a scouting errand its
        reading settled, and send one delta with the contradictions it confirmed. True when a robot
        corrected its map."""
        dirty = False
        board, belief, truth, tally = self.board, self.belief, self.truth, self.tally
        no_change = np.zeros(0, dtype=np.int64)
        for mr in self.robots:
            if self._down(mr.index, t):
                continue
            name = self.names[mr.index]
            for out in mr.endpoint.due(t):
                self.bus.send(name, SERVER, out, t)
            seen = mr.observe(truth.classes, t, self.owner0, origins)
            if board is not None and mr.index in board.errands:
                cell = board.errands[mr.index].cell
                if belief is not None and belief.read_from(mr.index, mr._flat(mr.pos), cell):
                    board.resolve(cell, mr.index, t)
                    mr._reroute(t, "scouted")
            self.meter.observe(mr.index, mr.endpoint.next_seq - 1, mr.endpoint.local, no_change if seen is None else seen[1])
            if seen is not None:
                msg, cells, cls = seen
                tally.false_cells += int((cls != truth.classes.reshape(-1)[cells]).sum())
                own = self.owner0[cells]
                hit = (own >= 0) & ~self.lut[np.maximum(own, 0), cls.astype(np.int64) + 1] & self.assigned0.reshape(-1)[cells]
                tally.conflicts.update(cells[hit].tolist())
                self.bus.send(name, SERVER, msg, t)
                tally.corrections.append((t, mr.index, int(cells.size)))
                tally.updates_per_robot[mr.index] += 1
                tally.delta_model_bytes += cells.size * 3 + 4
                dirty = True
        return dirty

    def _move(self, t: float) -> None:
        """Scouting requests, then one step per robot (or a hold); cells given up go to the robots
        that can reach them."""
        robots = self.robots
        if self.board is not None:
            self.board.post_ahead([mr for mr in robots if not mr.is_scout], t)
        gave_up = sum(len(mr.unconfirmed) for mr in robots)
        for mr in robots:
            if self._down(mr.index, t):
                continue
            if not mr.step(self.truth.classes, t) and mr.has_work():
                mr.waited_moves += 1
        if sum(len(mr.unconfirmed) for mr in robots) != gave_up:  # cells behind them go to who can reach them
            positions = np.array([mr.pos for mr in robots], dtype=np.int64)
            for mr in robots:
                mr.reassign(self.owner0, positions, t)

    def _record(self, t: float, dirty: bool) -> None:
        """Track the worst map inconsistency; sample the time series every `record_every_s`."""
        if dirty:  # maps change only when a message arrives or a robot corrects itself
            self.current = np.array([int((mr.endpoint.local != self.server.map).sum()) for mr in self.robots])
            self.peak = np.maximum(self.peak, self.current)
        if t >= self.next_record:
            self.times.append(t)
            self.incons.append(self.peak.tolist())  # the worst over the interval, not just a sample
            self.peak = self.current.copy()
            self.cov_curve.append(100.0 * covered_any(self.robots).sum() / max(1, self.known_true))
            self.next_record += self.config.record_every_s

    def _settled(self, t: float) -> bool:
        """Every route done, no scouting errand open, every event fired, the faults over, nothing
        in flight and every robot's map the server's."""
        server = self.server
        robots = [mr for mr in self.robots if self.dropouts is None or not self.dropouts.out(mr.index, t)]
        return (
            not any(mr.has_work() for mr in robots)
            and (self.dropouts is None or not self.dropouts.unheard(t))
            and (self.board is None or not self.board.errands)
            and t >= self.last_event
            and t >= self.until
            and self.bus.in_flight == 0
            and all(mr.endpoint.settled and np.array_equal(mr.endpoint.local, server.map) for mr in robots)
        )

    def _extend_budget(self, t: float) -> None:
        """With the default budget, each new replan extends it (see `MissionConfig.max_time_s`)."""
        if self.config.max_time_s is not None:
            return
        for mr in self.robots:
            if len(mr.replans) > self.replans_seen[mr.index]:
                self.replans_seen[mr.index] = len(mr.replans)
                grown = t + 3.0 * len(mr.route) / self.config.speed_cells_per_s + 60.0
                self.max_time = min(self.max_time_cap, max(self.max_time, grown))

    def _result(self, t: float, converged: bool) -> MissionResult:
        """The mission's result after it stopped at `t` (`converged`: it settled)."""
        robots, server = self.robots, self.server
        self.times.append(t)
        self.incons.append([int((mr.endpoint.local != server.map).sum()) for mr in robots])
        self.cov_curve.append(100.0 * covered_any(robots).sum() / max(1, self.known_true))
        outcome = MissionOutcome(self.grid, self.team, self.plan, self.truth, robots, server, self.bus.log, self.meter,
                                 self.tally, self.n_cells, self.check is not None)
        figures = mission_figures(outcome, t, converged)
        figures["dynamics_note"] = self.dyn_note
        figures["end"] = mission_ending(self.truth.final(), server.map, self.team, robots, converged, t, self.max_time)
        if self.dropouts is not None:
            figures["end"] = self.dropouts.amend_ending(figures["end"], robots, self.names)
            figures["dropout"] = self.dropouts.figures(robots, self.names, server.map)
        converged = figures["converged"] = figures["end"]["status"] == "complete"
        holds = [h for mr in robots for h in mr.holds]
        figures["safety"] = self._safety_figures(holds)
        figures["scouting"] = None if self.board is None else scouting_figures(self.board)
        figures["sensor"] = self._sensor_figures()
        return MissionResult(
            duration_s=t,
            converged=converged,
            times=np.array(self.times),
            inconsistency=np.array(self.incons),
            coverage_curve=np.array(self.cov_curve),
            replans=[rp for mr in robots for rp in mr.replans],
            corrections=self.tally.corrections,
            events=self.events_log,
            figures=figures,
            wire_log=self.bus.log,
            server_map=server.map.copy(),
            robot_maps=[mr.endpoint.local.copy() for mr in robots],
            holds=holds,
        )

    def _safety_figures(self, holds: list[Hold]) -> dict[str, Any]:
        """The entry rule, its holds by decision, the waiting (s), cells entered and violations per
        1,000 cells entered."""
        robots = self.robots
        entered = sum(mr.entered for mr in robots)
        return {"entry_rule": None if self.rule is None else asdict(self.rule),
                "holds": len(holds), "decisions": {d: sum(h.decision == d for h in holds) for d in sorted({h.decision for h in holds})},
                "waiting_s": float(sum(mr.waited_moves for mr in robots) * self.move_every * self.dt),
                "cells_entered": int(entered),
                "violations_per_1000_entered": 1000.0 * sum(mr.violations for mr in robots) / max(1, entered)}

    def _sensor_figures(self) -> dict[str, Any]:
        """The sensing model, readings, misreadings, cells corrected to a wrong class and the server
        map's wrong cells at the end."""
        robots, sensor = self.robots, self.sensor
        final = self.truth.classes.reshape(-1)
        return {"radius": sensor.radius, "error": sensor.error, "confirmations": sensor.confirmations,
                "readings": sum(mr.reader.readings for mr in robots),
                "misreadings": sum(mr.reader.misreadings for mr in robots),
                "falsely_corrected_cells": self.tally.false_cells,
                "server_map_wrong_cells": int(((self.server.map.reshape(-1) != final) & (final >= 0)).sum())}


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
