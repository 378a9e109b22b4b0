"""python -m semcov.mission.server WORLD [--keys FILE] [--state FILE] [--endpoint LOCATOR] [--key K] [--out FILE]

The edge map server as a process: holds the authoritative semantic map of WORLD, accepts robot
corrections over Zenoh (wire format v2: authenticated, exactly once, in order per robot epoch),
relays them, answers resync requests with snapshots and sends heartbeats. Every accepted correction
is committed to the SQLite state file before it is acknowledged; a restarted server resumes the same
map, counters and log under a new epoch. It ends when every robot has announced DONE with all its
corrections accepted and no valid message arrived for --idle-s seconds, after --max-wall-s, or on
SIGTERM/SIGINT, and then writes FILE (JSON: final map, counters, rejections by reason, bytes).

Exit status: 0 the mission converged (every robot done); 2 bad arguments, world or keys; 3 it ended
before every robot was done (the reason is printed); 4 the state file is unreadable, inconsistent
or damaged (the first bad entry is named; --recover-to-last-good resumes from the entries before
it); 5 another server holds the state file (its pid and host are named).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from semcov.core.errors import SemcovError
from semcov.mission.loop import fault_plan_from_spec
from semcov.config.world import World
from semcov.pipeline import load_world
from semcov.pipeline.sharing import keyring_for_world, world_codec
from semcov.sharing.auth import Security
from semcov.sharing.store import ServerStore, StateBusyError, StateError, fingerprint, state_key
from semcov.sharing.sync import MapServer, ServerConfig
from semcov.sharing.transport import bytes_by_kind
from semcov.sharing.zenoh_transport import SERVER, ZenohOptions, ZenohTransport

EXIT_OK, EXIT_USAGE, EXIT_UNCONVERGED, EXIT_STATE, EXIT_BUSY = 0, 2, 3, 4, 5
NO_KEYS = ("no keys: the v2 protocol authenticates every message; give --keys FILE or sharing.auth in the world "
           "(write one with: python -m semcov.sharing.auth WORLD --out keys.json)")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m semcov.mission.server", description=__doc__.split("\n\n")[1])
    p.add_argument("world", type=Path)
    p.add_argument("--endpoint", help="Zenoh locator to listen on (default: the world's sharing.endpoint)")
    p.add_argument("--key", default="mission", help="mission key (topic prefix)")
    p.add_argument("--keys", type=Path, help="key file (default: the world's sharing.auth)")
    p.add_argument("--state", type=Path, help="SQLite state file (default: out/sharing/<key>.sqlite)")
    p.add_argument("--fresh", action="store_true", help="start a new mission even if the state file holds an unfinished one")
    p.add_argument("--recover-to-last-good", action="store_true",
                   help="a damaged state file: resume from the log entries before the first bad one (default: refuse, exit 4)")
    p.add_argument("--durability", choices=["full", "normal"], default="full",
                   help="full: fsync every commit (survives power loss); normal: survives a crash of the process")
    p.add_argument("--no-zenoh-auth", action="store_true", help="no Zenoh user/password and ACL (wire tags still checked)")
    p.add_argument("--operator", action="append", default=[], metavar="NAME", help="a participant that is no robot, e.g. the ROS 2 "
                   "bridge (python -m semcov.export bridge): its key robots.NAME in the key file, its corrections applied like a robot's")
    p.add_argument("--speedup", type=float, default=1.0, help="mission seconds per wall second")
    p.add_argument("--idle-s", type=float, default=2.0, help="wall seconds of silence after all robots are done")
    p.add_argument("--max-wall-s", type=float, default=600.0)
    p.add_argument("--no-faults", action="store_true", help="ignore the world's faults section")
    p.add_argument("--wire-log", type=Path, help="write every message this process sent (CSV, hex)")
    p.add_argument("--out", type=Path, help="write the final state here (JSON)")
    return p


@dataclass
class ServerNode:
    """A started server process: its world, team names, state file, `MapServer` and Zenoh bus."""

    world: World
    names: list[str]
    state_path: Path
    store: ServerStore
    server: MapServer
    bus: ZenohTransport
    t0: float = field(default_factory=time.monotonic)
    rx_bytes: int = 0


def open_server(args: argparse.Namespace) -> ServerNode:
    """Load the world and keys, open (and lock) the state file, resume its mission and open the Zenoh
    router. Raises StateBusyError, StateError or SemcovError; nothing stays open when it does."""
    world = load_world(args.world)
    names = [r.name for r in world.team] + list(getattr(args, "operator", []))  # operators after the team
    if len(set(names)) != len(names):
        raise SemcovError(f"--operator: {names[len(world.team):]} repeats a name or takes one of the team's")
    keyring = keyring_for_world(world, args.keys)
    if keyring is None:
        raise SemcovError(NO_KEYS)
    keyring.require(names)
    codec = world_codec(world, version=2)
    state_path = args.state or Path("out/sharing") / f"{args.key}.sqlite"
    fp = fingerprint(world.grid.classes, world.taxonomy.ids, names, codec.encoding)
    store = ServerStore(state_path, fp, fresh=args.fresh, synchronous=args.durability.upper(), mac_key=state_key(keyring),
                        n_robots=len(names), classes=world.taxonomy.ids, repair=args.recover_to_last_good)
    try:
        config = ServerConfig(hold_bytes=world.sharing.hold_bytes, resync_min_interval_s=world.sharing.resync_min_interval_s)
        server = MapServer(world.grid.classes, codec, range(len(names)), config, security=Security(keyring, args.key, names), store=store)
        faults = None if args.no_faults else fault_plan_from_spec(world.faults)
        bus = ZenohTransport(SERVER, args.key, args.endpoint or world.sharing.endpoint, faults, names, keyring=keyring,
                             options=ZenohOptions(max_message_bytes=codec.max_bytes, zenoh_auth=not args.no_zenoh_auth))
    except BaseException:
        store.close()
        raise
    return ServerNode(world, names, state_path, store, server, bus)


def startup_failure(e: SemcovError) -> tuple[int, str]:
    """(exit status, message) of a server that could not start: 5 another server holds the state
    file, 4 the state file is lost, inconsistent or damaged, 2 anything else (arguments, world, keys)."""
    if isinstance(e, StateBusyError):
        return EXIT_BUSY, str(e)
    if isinstance(e, StateError):
        return EXIT_STATE, f"state lost, inconsistent or damaged: {e}"
    return EXIT_USAGE, str(e)


def serve(node: ServerNode, args: argparse.Namespace, stop: dict[str, str | None]) -> str:
    """Receive, handle (committed before anything is sent), relay and send heartbeats until the
    mission converges, --max-wall-s passes, a signal arrives or the state file fails; returns why
    it ended ("converged", "max-wall-s", the signal's name, "busy: ..." or "state: ...")."""
    server, bus, names, heartbeat_s = node.server, node.bus, node.names, node.world.sharing.heartbeat_s
    last_rx, next_hb = node.t0, 0.0
    try:
        while not stop["signal"]:
            wall = time.monotonic()
            now = (wall - node.t0) * args.speedup
            batch = bus.deliver(now)
            if batch:
                rejected = server.stats.rejected
                items = [(names.index(ch) if ch in names else None, data) for ch, data in batch]
                node.rx_bytes += sum(len(d) for _, d in batch)
                for to, out in server.handle_batch(items, now):  # committed before anything is sent
                    bus.send(SERVER, None if to is None else names[to], out, now)
                if server.stats.rejected - rejected < len(batch):
                    last_rx = wall
            if now >= next_hb:
                bus.send(SERVER, None, server.heartbeat(), now)
                next_hb += heartbeat_s
            if server.all_done and wall - last_rx >= args.idle_s:
                return "converged"
            if wall - node.t0 >= args.max_wall_s:
                return "max-wall-s"
            time.sleep(0.002)
        return str(stop["signal"])
    except StateBusyError as e:
        return f"busy: {e}"
    except StateError as e:
        return f"state: {e}"
    finally:
        bus.close()


def outcome(node: ServerNode, ended: str) -> tuple[int, str]:
    """(exit status, reason) of a server loop that ended for `ended` (`serve`); a converged
    mission's state file is marked complete here."""
    server, names = node.server, node.names
    if ended == "converged":
        try:
            node.store.mark_complete()
        except StateBusyError as e:
            return EXIT_BUSY, f"converged, but the state file could not be marked complete: {e}"
        except StateError as e:
            return EXIT_STATE, f"converged, but the state file could not be marked complete: {e}"
        return EXIT_OK, "every robot announced DONE and all its corrections are accepted"
    if ended.startswith("busy: "):
        return EXIT_BUSY, ended[6:]
    if ended.startswith("state: "):
        return EXIT_STATE, f"state file failed: {ended[7:]}"
    missing = [f"{names[r]} (accepted {server.accepted_through(r)}, DONE {server.done_seq[r]})" for r in range(len(names)) if not server.is_done(r)]
    held = {names[r]: len(h) for r, h in server.held.items() if h}
    return EXIT_UNCONVERGED, (f"ended by {ended} before the mission converged: not done: {missing or 'none'}"
                              + (f"; early deltas held: {held}" if held else ""))


def final_state(node: ServerNode, code: int, reason: str) -> dict[str, Any]:
    """The --out document: exit status and reason, final map, counters, rejections, bytes."""
    server, names, bus = node.server, node.names, node.bus
    return {
        "exit_code": code,
        "exit_reason": reason,
        "epoch": server.epoch,
        "resumed": server.resumed,
        "mission": (server.mission_id or b"").hex(),
        "repaired": server.repaired,
        "map": server.map.tolist(),
        "seq": server.seq,
        "accepted": server.stats.accepted,
        "accepted_log": len(server.log),
        "duplicates": server.stats.duplicates,
        "rejected": server.stats.rejected,
        "rejections": dict(server.stats.rejections),
        "snapshots": server.stats.snapshots,
        "accepted_through": {names[r]: server.accepted_through(r) for r in range(len(names))},
        "robot_epochs": {names[r]: server.robot_epoch[r] for r in range(len(names))},
        "done": {names[r]: server.is_done(r) for r in range(len(names))},
        "bytes_received": node.rx_bytes,
        "bytes_sent_by_type": bytes_by_kind(bus.log),
        "messages_sent": len(bus.log),
        "messages_dropped_by_faults": bus.gate.dropped,
        "messages_duplicated_by_faults": bus.gate.duplicated,
        "inbox_dropped": bus.inbox_dropped,
        "oversize_dropped": bus.oversize_dropped,
        "wall_s": time.monotonic() - node.t0,
    }


def main(argv: list[str] | None = None) -> int:
    """`python -m semcov.mission.server`: see the module docstring for arguments and exit statuses."""
    args = build_parser().parse_args(argv)
    stop: dict[str, str | None] = {"signal": None}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(signal="SIGTERM"))
    signal.signal(signal.SIGINT, lambda *_: stop.update(signal="SIGINT"))
    try:
        node = open_server(args)
    except SemcovError as e:
        code, what = startup_failure(e)
        print(f"error: {what}", file=sys.stderr)
        return code
    server = node.server
    how = f"resumed {len(server.log)} accepted corrections, relay seq {server.seq}" if server.resumed else "new mission"
    for note in server.repaired:
        print(f"server: --recover-to-last-good: {note}", flush=True)
    print(f"server: listening on {args.endpoint or node.world.sharing.endpoint}, key {args.key}, {len(node.names)} robots, "
          f"epoch {server.epoch}, mission {(server.mission_id or b'').hex()[:8]}, state {node.state_path} ({how})", flush=True)
    code, reason = outcome(node, serve(node, args, stop))
    node.store.close()
    doc = final_state(node, code, reason)
    if args.out:
        args.out.write_text(json.dumps(doc))
    if args.wire_log:
        from semcov.mission.report import write_wire_log

        write_wire_log(node.bus.log, args.wire_log)
    print(f"server: accepted {server.stats.accepted} corrections, seq {server.seq}, epoch {server.epoch}, "
          f"rejected {dict(server.stats.rejections)}, {doc['wall_s']:.1f} s", flush=True)
    print(f"server: exit {code}: {reason}", file=sys.stderr if code else sys.stdout, flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
