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
from pathlib import Path

from semcov.core.errors import SemcovError
from semcov.mission.loop import fault_plan_from_spec
from semcov.sharing.auth import Security, keyring_for_world
from semcov.sharing.store import ServerStore, StateBusyError, StateError, fingerprint, state_key
from semcov.sharing.sync import MapServer, world_codec
from semcov.sharing.transport import bytes_by_kind
from semcov.sharing.zenoh_transport import SERVER, ZenohTransport
from semcov.pipeline import load_world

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
    p.add_argument("--speedup", type=float, default=1.0, help="mission seconds per wall second")
    p.add_argument("--idle-s", type=float, default=2.0, help="wall seconds of silence after all robots are done")
    p.add_argument("--max-wall-s", type=float, default=600.0)
    p.add_argument("--no-faults", action="store_true", help="ignore the world's faults section")
    p.add_argument("--wire-log", type=Path, help="write every message this process sent (CSV, hex)")
    p.add_argument("--out", type=Path, help="write the final state here (JSON)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    stop = {"signal": None}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(signal="SIGTERM"))
    signal.signal(signal.SIGINT, lambda *_: stop.update(signal="SIGINT"))
    store = None
    try:
        world = load_world(args.world)
        names = [r.name for r in world.team]
        keyring = keyring_for_world(world, args.keys)
        if keyring is None:
            raise SemcovError(NO_KEYS)
        keyring.require(names)
        codec = world_codec(world, version=2)
        state_path = args.state or Path("out/sharing") / f"{args.key}.sqlite"
        fp = fingerprint(world.grid.classes, world.taxonomy.ids, names, codec.encoding)
        store = ServerStore(state_path, fp, fresh=args.fresh, synchronous=args.durability.upper(), mac_key=state_key(keyring),
                            n_robots=len(names), classes=world.taxonomy.ids, repair=args.recover_to_last_good)
        server = MapServer(world.grid.classes, codec, range(len(names)), hold_bytes=world.sharing.hold_bytes,
                           security=Security(keyring, args.key, names), store=store,
                           resync_min_interval_s=world.sharing.resync_min_interval_s)
        faults = None if args.no_faults else fault_plan_from_spec(world.faults)
        bus = ZenohTransport(SERVER, args.key, args.endpoint or world.sharing.endpoint, faults, names,
                             max_message_bytes=codec.max_bytes, keyring=keyring, zenoh_auth=not args.no_zenoh_auth)
    except StateBusyError as e:
        if store is not None:
            store.close()
        print(f"error: {e}", file=sys.stderr)
        return EXIT_BUSY
    except StateError as e:
        if store is not None:
            store.close()
        print(f"error: state lost, inconsistent or damaged: {e}", file=sys.stderr)
        return EXIT_STATE
    except SemcovError as e:
        if store is not None:
            store.close()
        print(f"error: {e}", file=sys.stderr)
        return EXIT_USAGE
    how = f"resumed {len(server.log)} accepted corrections, relay seq {server.seq}" if server.resumed else "new mission"
    for note in server.repaired:
        print(f"server: --recover-to-last-good: {note}", flush=True)
    print(f"server: listening on {args.endpoint or world.sharing.endpoint}, key {args.key}, {len(names)} robots, "
          f"epoch {server.epoch}, mission {server.mission_id.hex()[:8]}, state {state_path} ({how})", flush=True)
    t0 = time.monotonic()
    last_rx = t0
    next_hb = 0.0
    rx_bytes = 0
    ended = "max-wall-s"
    try:
        while True:
            if stop["signal"]:
                ended = stop["signal"]
                break
            wall = time.monotonic()
            now = (wall - t0) * args.speedup
            batch = bus.deliver(now)
            if batch:
                rejected = server.stats.rejected
                items = [(names.index(ch) if ch in names else None, data) for ch, data in batch]
                rx_bytes += sum(len(d) for _, d in batch)
                for to, out in server.handle_batch(items, now):  # committed before anything is sent
                    bus.send(SERVER, None if to is None else names[to], out, now)
                if server.stats.rejected - rejected < len(batch):
                    last_rx = wall
            if now >= next_hb:
                bus.send(SERVER, None, server.heartbeat(), now)
                next_hb += world.sharing.heartbeat_s
            if server.all_done and wall - last_rx >= args.idle_s:
                ended = "converged"
                break
            if wall - t0 >= args.max_wall_s:
                break
            time.sleep(0.002)
    except StateBusyError as e:
        ended = f"busy: {e}"
    except StateError as e:
        ended = f"state: {e}"
    finally:
        bus.close()
    if ended == "converged":
        code, reason = EXIT_OK, "every robot announced DONE and all its corrections are accepted"
        try:
            store.mark_complete()
        except StateBusyError as e:
            code, reason = EXIT_BUSY, f"converged, but the state file could not be marked complete: {e}"
        except StateError as e:
            code, reason = EXIT_STATE, f"converged, but the state file could not be marked complete: {e}"
    elif ended.startswith("busy: "):
        code, reason = EXIT_BUSY, ended[6:]
    elif ended.startswith("state: "):
        code, reason = EXIT_STATE, f"state file failed: {ended[7:]}"
    else:
        missing = [f"{names[r]} (accepted {server.accepted_through(r)}, DONE {server.done_seq[r]})" for r in range(len(names)) if not server.is_done(r)]
        held = {names[r]: len(h) for r, h in server.held.items() if h}
        code = EXIT_UNCONVERGED
        reason = f"ended by {ended} before the mission converged: not done: {missing or 'none'}" + (f"; early deltas held: {held}" if held else "")
    store.close()
    doc = {
        "exit_code": code,
        "exit_reason": reason,
        "epoch": server.epoch,
        "resumed": server.resumed,
        "mission": server.mission_id.hex(),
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
        "bytes_received": rx_bytes,
        "bytes_sent_by_type": bytes_by_kind(bus.log),
        "messages_sent": len(bus.log),
        "messages_dropped_by_faults": bus.gate.dropped,
        "messages_duplicated_by_faults": bus.gate.duplicated,
        "inbox_dropped": bus.inbox_dropped,
        "oversize_dropped": bus.oversize_dropped,
        "wall_s": time.monotonic() - t0,
    }
    if args.out:
        args.out.write_text(json.dumps(doc))
    if args.wire_log:
        from semcov.mission.report import write_wire_log

        write_wire_log(bus.log, args.wire_log)
    print(f"server: accepted {server.stats.accepted} corrections, seq {server.seq}, epoch {server.epoch}, "
          f"rejected {dict(server.stats.rejections)}, {doc['wall_s']:.1f} s", flush=True)
    print(f"server: exit {code}: {reason}", file=sys.stderr if code else sys.stdout, flush=True)
    return code


if __name__ == "__main__":
    sys.exit(main())
