"""python -m semcov.mission.agent WORLD --robot NAME [--keys FILE] [--state FILE] [--endpoint LOCATOR] [--key K] [--out FILE]

One robot as a process: plans the world's initial coverage (the same deterministic plan every
process computes), then executes its path in real time against the world's truth, sends an
authenticated delta (wire format v2) to the edge server over Zenoh whenever it observes a
contradiction, integrates relayed deltas and replans locally. Each start takes a new robot epoch
(one more than the one in its state file, or, without one, past what the server reports), so a
restarted agent's corrections are never taken for duplicates of its previous life. It announces
DONE when its route is finished and exits once the server's heartbeats flag every robot done and its
map has settled on the server's, or after --max-wall-s; then writes FILE (JSON: final map, counters).

Exit status: 0 converged; 2 bad arguments, world or keys; 3 not converged by --max-wall-s (the
reason is printed); 4 the server lost corrections it had acknowledged (the evidence is printed).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semcov.config.world import World
from semcov.core.errors import SemcovError
from semcov.mission.loop import MissionConfig, fault_plan_from_spec, team_belief, world_path_check
from semcov.core.team import capability_lut
from semcov.mission.robot import MissionRobot
from semcov.mission.server import EXIT_OK, EXIT_STATE, EXIT_UNCONVERGED, EXIT_USAGE, NO_KEYS
from semcov.mission.truth import Truth, world_truth
from semcov.pipeline import PlannedWorld, load_world, plan_world
from semcov.pipeline.sharing import keyring_for_world, world_codec
from semcov.sharing.auth import Security
from semcov.sharing.codec import Codec
from semcov.sharing.sync import EndpointConfig, RobotEndpoint
from semcov.sharing.transport import bytes_by_kind
from semcov.sharing.zenoh_transport import SERVER, ZenohOptions, ZenohTransport

STATE_FORMAT = "semcov-agent-state/1"


def next_epoch(path: Path, robot: str) -> int:
    """Read the robot epoch in `path` (0 if absent), store the next one and return it: one more,
    and at least the current UNIX time in seconds. The new value is on disk (written to a temporary
    file, fsynced, renamed over the old one) before this returns, so no two starts of the agent
    share an epoch."""
    last = 0
    if path.exists():
        try:
            doc = json.loads(path.read_text())
            if doc.get("format") != STATE_FORMAT or doc.get("robot") != robot:
                raise SemcovError(f"{path}: not the agent state of robot {robot!r}")
            last = int(doc["epoch"])
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as e:
            raise SemcovError(f"{path}: unreadable agent state ({e}); delete it to start at epoch 1") from None
    epoch = max(last + 1, int(time.time()))  # the clock floor survives a lost or restored state file
    if epoch > 0xFFFFFFFF:
        raise SemcovError(f"{path}: epoch space exhausted")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as f:
        json.dump({"format": STATE_FORMAT, "robot": robot, "epoch": epoch}, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    try:
        fd = os.open(path.parent, os.O_RDONLY)
        os.fsync(fd)
        os.close(fd)
    except OSError:
        pass
    return epoch


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m semcov.mission.agent", description=__doc__.split("\n\n")[1])
    p.add_argument("world", type=Path)
    p.add_argument("--robot", required=True, help="robot name in the world's team")
    p.add_argument("--endpoint", help="Zenoh locator of the server (default: the world's sharing.endpoint)")
    p.add_argument("--key", default="mission")
    p.add_argument("--keys", type=Path, help="key file (default: the world's sharing.auth)")
    p.add_argument("--state", type=Path, help="agent state file holding its last epoch (default: out/sharing/<key>-<robot>.json)")
    p.add_argument("--no-state", action="store_true", help="keep no state file; ask the server for the epoch at start")
    p.add_argument("--no-zenoh-auth", action="store_true", help="no Zenoh user/password (wire tags still checked)")
    p.add_argument("--clock-origin", type=float, help="UNIX time of mission t = 0 (a restarted agent passes the first start's)")
    p.add_argument("--speedup", type=float, default=1.0, help="mission seconds per wall second")
    p.add_argument("--max-wall-s", type=float, default=600.0)
    p.add_argument("--no-faults", action="store_true")
    p.add_argument("--no-dynamics", action="store_true", help="plan and replan without motion grounding (faster start)")
    p.add_argument("--wire-log", type=Path, help="write every message this process sent (CSV, hex)")
    p.add_argument("--crash-after-moves", type=int, metavar="N",
                   help="fault injection for restart tests: SIGKILL this process right after its N-th move along its route")
    p.add_argument("--out", type=Path)
    return p


@dataclass
class AgentNode:
    """A started agent process: its world, its robot (index `i` in `names`), the mission robot that
    moves, senses and replans, its sharing endpoint and its Zenoh bus."""

    world: World
    names: list[str]
    i: int
    cfg: MissionConfig
    truth: Truth
    ep: RobotEndpoint
    mr: MissionRobot
    bus: ZenohTransport
    owner0: np.ndarray
    starts: np.ndarray
    epoch: int | None
    moves: int = 0
    corrections: int = 0
    converged: bool = False
    t0: float = field(default_factory=time.monotonic)


def open_agent(args: argparse.Namespace) -> AgentNode:
    """Load the world and keys, plan it (the plan `python -m semcov.run` makes), take the next robot
    epoch and connect to the server. SemcovError for bad arguments, world or keys."""
    world = load_world(args.world)
    names = [r.name for r in world.team]
    if args.robot not in names:
        raise SemcovError(f"--robot: {args.robot!r} is not in the world's team {names}")
    i = names.index(args.robot)
    keyring = keyring_for_world(world, args.keys)
    if keyring is None:
        raise SemcovError(NO_KEYS)
    keyring.robot(args.robot)
    cfg = MissionConfig.from_world(world)
    planned = plan_world(world, dynamics=not args.no_dynamics)
    truth = world_truth(world)
    codec = world_codec(world, version=2, encoding=cfg.encoding)
    epoch = None if args.no_state else next_epoch(args.state or Path("out/sharing") / f"{args.key}-{args.robot}.json", args.robot)
    faults = None if args.no_faults else fault_plan_from_spec(world.faults)
    bus = ZenohTransport(args.robot, args.key, args.endpoint or world.sharing.endpoint, faults, keyring=keyring,
                         options=ZenohOptions(max_message_bytes=codec.max_bytes, zenoh_auth=not args.no_zenoh_auth))
    try:
        ep, mr = _robot(world, args, planned, codec, Security(keyring, args.key, names), epoch, cfg)
    except BaseException:
        bus.close()
        raise
    origin = time.time() if args.clock_origin is None else args.clock_origin
    t0 = time.monotonic() - max(0.0, time.time() - origin)  # mission t = 0 on this process's clock
    starts = np.array([r.start for r in world.team], dtype=np.int64)
    owner0 = planned.plan.assignment().reshape(-1).astype(np.int64)
    return AgentNode(world, names, i, cfg, truth, ep, mr, bus, owner0, starts, epoch, t0=t0)


def _robot(world: World, args: argparse.Namespace, planned: PlannedWorld, codec: Codec, security: Security, epoch: int | None,
           cfg: MissionConfig) -> tuple[RobotEndpoint, MissionRobot]:
    """This robot's sharing endpoint and the mission robot that walks its planned path."""
    team = world.team
    i = [r.name for r in team].index(args.robot)
    lut = capability_lut(team, world.taxonomy.num_classes)
    ep = RobotEndpoint(i, world.grid.classes, codec, EndpointConfig(cfg.rto_s, cfg.gap_timeout_s, cfg.resync_interval_s,
                                                                     hold_bytes=world.sharing.hold_bytes),
                       security=security, epoch=epoch)
    path = np.asarray(planned.plan.paths[i], dtype=np.int64).reshape(-1, 2)
    start = (int(team[i].start[0]), int(team[i].start[1]))
    owner0 = planned.plan.assignment().reshape(-1).astype(np.int64)
    mr = MissionRobot(i, team[i], ep, path[1:].copy(), owner0.copy(), lut, start,
                      np.zeros(world.grid.shape, bool), np.zeros(world.grid.shape, bool),
                      path_check=None if args.no_dynamics else world_path_check(world, planned.session)[0],
                      sensor=cfg.sensor(), belief=team_belief(world.grid, lut, cfg))
    mr.visited[start] = True
    return ep, mr


def run_agent(node: AgentNode, args: argparse.Namespace) -> None:
    """Move, sense, correct, integrate relays and announce DONE in real time until the team is done
    and this robot's map has settled on the server's (`node.converged`), or --max-wall-s passes."""
    ep, mr, bus, truth, cfg = node.ep, node.mr, node.bus, node.truth, node.cfg
    last_event = max([e.t_s for e in truth.events], default=0.0)
    dt, move_dt = 1.0 / cfg.f_hz, 1.0 / cfg.speed_cells_per_s
    started = time.monotonic()
    next_move = (int(((time.monotonic() - node.t0) * args.speedup) / move_dt) + 1) * move_dt
    next_done, settled_since, finished = 0.0, None, False
    try:
        while time.monotonic() - started < args.max_wall_s:
            wall = time.monotonic()
            now = (wall - node.t0) * args.speedup
            truth.advance(now)
            for channel, data in bus.deliver(now):
                mr.integrate(ep.receive(data, now, broadcast=channel == "bcast"), node.owner0, node.starts, now, "relay")
            for out in ep.due(now):
                bus.send(args.robot, SERVER, out, now)
            seen = mr.observe(truth.classes, now, node.owner0, node.starts)
            if seen is not None:
                if seen[0]:
                    bus.send(args.robot, SERVER, seen[0], now)
                node.corrections += 1
            if now >= next_move:
                mr.step(truth.classes, now)
                next_move += move_dt
                node.moves += 1
                if args.crash_after_moves is not None and node.moves >= args.crash_after_moves and mr.route.size:
                    print(f"agent {args.robot}: crashing after move {node.moves} (--crash-after-moves)", flush=True)
                    os.kill(os.getpid(), signal.SIGKILL)
            if not mr.has_work() and now >= last_event:
                if not finished:
                    finished = True
                    print(f"agent {args.robot}: route finished after {node.moves} moves, announcing DONE", flush=True)
                if now >= next_done:
                    done = ep.done_message()
                    if done:
                        bus.send(args.robot, SERVER, done, now)
                    next_done = now + cfg.heartbeat_s
                quiet = ep.settled and ep.team_finished(range(len(node.names))) and np.array_equal(ep.local, ep.view)
                settled_since = (settled_since if settled_since is not None else now) if quiet else None
                if settled_since is not None and now - settled_since >= 2.5 * cfg.heartbeat_s:
                    node.converged = True
                    return
            time.sleep(max(0.0, dt / args.speedup - (time.monotonic() - wall)))
    finally:
        bus.close()


def outcome(node: AgentNode, max_wall_s: float) -> tuple[int, str]:
    """(exit status, reason) of an agent whose loop has ended (`run_agent`)."""
    ep = node.ep
    if ep.state_lost:
        return EXIT_STATE, "the server lost acknowledged state: " + "; ".join(ep.state_lost[:3])
    if node.converged:
        return EXIT_OK, "converged: every robot done, local map equal to the server's"
    not_done = [n for k, n in enumerate(node.names) if not ep.team_done.get(k, False)]
    return EXIT_UNCONVERGED, (f"not converged after {max_wall_s:g} s wall: route left {len(node.mr.route)} cells, "
                              f"{len(ep.pending)} corrections unacknowledged, robots not flagged done {not_done}, "
                              f"server epoch {ep.server_epoch or 'never heard'}, "
                              f"mission {ep.mission_id.hex()[:8] if ep.mission_id else 'never learned'}, rejected {dict(ep.stats.rejections)}")


def final_state(node: AgentNode, code: int, reason: str, speedup: float) -> dict[str, Any]:
    """The --out document: exit status and reason, final map, counters, bytes."""
    ep, mr, bus = node.ep, node.mr, node.bus
    return {
        "robot": node.names[node.i],
        "exit_code": code,
        "exit_reason": reason,
        "epoch": ep.epoch,
        "server_epoch": ep.server_epoch,
        "mission": None if ep.mission_id is None else ep.mission_id.hex(),
        "map": ep.local.tolist(),
        "view_equals_local": bool(np.array_equal(ep.local, ep.view)),
        "server_seq_seen": ep.down,
        "corrections": ep.stats.corrections,
        "acked_through": ep.acked,
        "retransmissions": ep.stats.retransmissions,
        "resyncs": ep.stats.resyncs,
        "rejected": ep.stats.rejected,
        "rejections": dict(ep.stats.rejections),
        "epoch_changes": ep.stats.epoch_changes,
        "epoch_notes": ep.notes,
        "replans": len(mr.replans),
        "violations": mr.violations,
        "holds": [{"t_s": h.t, "cell": list(h.cell), "admission": h.admission, "decision": h.decision} for h in mr.holds],
        "cells_covered": int(mr.covered.sum()),
        "bytes_sent_by_type": bytes_by_kind(bus.log),
        "bytes_sent": sum(r.nbytes for r in bus.log),
        "messages_sent": len(bus.log),
        "messages_dropped_by_faults": bus.gate.dropped,
        "messages_duplicated_by_faults": bus.gate.duplicated,
        "mission_s": (time.monotonic() - node.t0) * speedup,
    }


def main(argv: list[str] | None = None) -> int:
    """`python -m semcov.mission.agent`: see the module docstring for arguments and exit statuses."""
    args = build_parser().parse_args(argv)
    try:
        node = open_agent(args)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    print(f"agent {args.robot}: epoch {node.epoch or 'from the server'}, connected to {args.endpoint or node.world.sharing.endpoint}", flush=True)
    run_agent(node, args)
    code, reason = outcome(node, args.max_wall_s)
    doc = final_state(node, code, reason, args.speedup)
    if args.out:
        args.out.write_text(json.dumps(doc))
    if args.wire_log:
        from semcov.mission.report import write_wire_log

        write_wire_log(node.bus.log, args.wire_log)
    print(f"agent {args.robot}: {node.corrections} corrections, {len(node.mr.replans)} replans, {doc['bytes_sent']} bytes sent", flush=True)
    print(f"agent {args.robot}: exit {code}: {reason}", file=sys.stderr if code else sys.stdout, flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
