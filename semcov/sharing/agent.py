"""python -m semcov.sharing.agent WORLD --robot NAME [--endpoint LOCATOR] [--key K] [--speedup X] [--out FILE]

One robot as a process: plans the world's initial coverage (the same deterministic plan every
process computes), then executes its path in real time against the world's truth, sends a delta to
the edge server over Zenoh whenever it observes a contradiction, integrates relayed deltas and
replans locally. It exits once it and every other robot of the world are done and its map has
settled on the server's, or after --max-wall-s; then writes FILE (JSON: final map, counters).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from semcov.errors import SemcovError
from semcov.mission.loop import MissionConfig, fault_plan_from_spec, world_path_check
from semcov.mission.robot import MissionRobot, capability_lut
from semcov.mission.truth import build_truth
from semcov.pipeline import plan_world
from semcov.sharing.sync import Codec, RobotEndpoint
from semcov.sharing.transport import bytes_by_kind
from semcov.sharing.zenoh_transport import SERVER, ZenohTransport
from semcov.world import load_world


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m semcov.sharing.agent", description=__doc__.split("\n\n")[1])
    p.add_argument("world", type=Path)
    p.add_argument("--robot", required=True, help="robot name in the world's team")
    p.add_argument("--endpoint", help="Zenoh locator of the server (default: the world's sharing.endpoint)")
    p.add_argument("--key", default="mission")
    p.add_argument("--speedup", type=float, default=1.0, help="mission seconds per wall second")
    p.add_argument("--max-wall-s", type=float, default=600.0)
    p.add_argument("--no-faults", action="store_true")
    p.add_argument("--wire-log", type=Path, help="write every message this process sent (CSV, hex)")
    p.add_argument("--out", type=Path)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        world = load_world(args.world)
        names = [r.name for r in world.team]
        if args.robot not in names:
            raise SemcovError(f"--robot: {args.robot!r} is not in the world's team {names}")
        i = names.index(args.robot)
        cfg = MissionConfig.from_world(world)
        planned = plan_world(world)  # the plan `python -m semcov.run` makes, grounding included
        plan = planned.plan
        truth = build_truth(world.truth, world.grid, [r.capabilities for r in world.team], world.seed, world.taxonomy.profiles)
        codec = Codec(world.grid.shape, world.taxonomy.num_classes, None, cfg.encoding)
        faults = None if args.no_faults else fault_plan_from_spec(world.faults)
        bus = ZenohTransport(args.robot, args.key, args.endpoint or world.sharing.endpoint, faults)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    team = world.team
    lut = capability_lut(team, world.taxonomy.num_classes)
    starts = np.array([r.start for r in team], dtype=np.int64)
    owner0 = plan.assignment().reshape(-1).astype(np.int64)
    ep = RobotEndpoint(i, world.grid.classes, codec, cfg.rto_s, cfg.gap_timeout_s, cfg.resync_interval_s)
    path = np.asarray(plan.paths[i], dtype=np.int64).reshape(-1, 2)
    mr = MissionRobot(i, team[i], ep, path[1:].copy(), owner0.copy(), lut, tuple(team[i].start),
                      np.zeros(world.grid.shape, bool), np.zeros(world.grid.shape, bool), path_check=world_path_check(world, planned.session)[0])
    mr.visited[team[i].start] = True
    last_event = max([e.t_s for e in truth.events], default=0.0)
    dt = 1.0 / cfg.f_hz
    move_dt = 1.0 / cfg.speed_cells_per_s
    t0 = time.monotonic()
    next_move, next_done, settled_since = move_dt, 0.0, None
    corrections = 0
    try:
        while True:
            wall = time.monotonic()
            now = (wall - t0) * args.speedup
            truth.advance(now)
            for _, data in bus.deliver(now):
                mr.integrate(ep.receive(data, now), owner0, starts, now, "relay")
            for out in ep.due(now):
                bus.send(args.robot, SERVER, out, now)
            seen = mr.observe(truth.classes, cfg.sensor_radius, now, owner0, starts)
            if seen is not None:
                bus.send(args.robot, SERVER, seen[0], now)
                corrections += 1
            if now >= next_move:
                mr.step(truth.classes)
                next_move += move_dt
            if mr.route.size == 0 and now >= last_event:
                if now >= next_done:
                    bus.announce_done()
                    next_done = now + cfg.heartbeat_s
                quiet = ep.settled and set(names) <= bus.done and np.array_equal(ep.local, ep.view)
                settled_since = (settled_since if settled_since is not None else now) if quiet else None
                if settled_since is not None and now - settled_since >= 2.5 * cfg.heartbeat_s:
                    break
            if wall - t0 >= args.max_wall_s:
                break
            time.sleep(max(0.0, dt / args.speedup - (time.monotonic() - wall)))
    finally:
        bus.close()
    doc = {
        "robot": args.robot,
        "map": ep.local.tolist(),
        "view_equals_local": bool(np.array_equal(ep.local, ep.view)),
        "server_seq_seen": ep.down,
        "corrections": ep.stats.corrections,
        "retransmissions": ep.stats.retransmissions,
        "resyncs": ep.stats.resyncs,
        "replans": len(mr.replans),
        "violations": mr.violations,
        "cells_covered": int(mr.covered.sum()),
        "bytes_sent_by_type": bytes_by_kind(bus.log),
        "bytes_sent": sum(r.nbytes for r in bus.log),
        "messages_sent": len(bus.log),
        "messages_dropped_by_faults": bus.gate.dropped,
        "messages_duplicated_by_faults": bus.gate.duplicated,
        "mission_s": (time.monotonic() - t0) * args.speedup,
    }
    if args.out:
        args.out.write_text(json.dumps(doc))
    if args.wire_log:
        from semcov.mission.report import write_wire_log

        write_wire_log(bus.log, args.wire_log)
    print(f"agent {args.robot}: {corrections} corrections, {len(mr.replans)} replans, {doc['bytes_sent']} bytes sent", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
