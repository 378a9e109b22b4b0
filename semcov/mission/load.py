"""Load benchmark: one edge map server process and N robot agents each sending R deltas per second
over Zenoh on loopback for D seconds (default 100 x 10 Hz x 60 s on a 256x256 grid).

Agents run as Zenoh client sessions, one per robot, spread over --procs worker processes; each
sends one-cell DELTA messages through its own `RobotEndpoint` (wire format v2: authenticated with
its own key, sequence numbers, retransmission on timeout; Zenoh user/password and ACL on) and times
every delta from its first send to the server's acknowledgement, which the server sends only after
committing the delta to its SQLite state (--durability full: fsync per commit). Reported: deltas
sent, accepted by the server, lost (sent but never accepted), latency percentiles (delta -> server
accept + commit -> ack back; one-way is about half), and bytes per delta. Writes load.json into --out.

    python -m semcov.bench load [--robots 100] [--rate 10] [--duration 60] [--procs 4] [--durability full|normal]
    python -m semcov.mission.load --broadcast-cost   # per-relay cost of the server's signature and a robot's check
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

SIZE = 256  # 65,536 cells: the largest grid the 2-byte DELTA index addresses


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_world(path: Path, n_robots: int, seed: int = 0) -> None:
    """A 256x256 scene world with n UAV robots at distinct admitted cells."""
    from semcov.maps.scenes import generate_grid
    from semcov.core.taxonomy import DEFAULT_PROFILES

    grid, _ = generate_grid(SIZE, SIZE, seed=seed, pixels_per_cell=2)
    cells = np.argwhere(grid.admitted(DEFAULT_PROFILES["uav"]))
    pick = np.random.default_rng(seed).choice(len(cells), size=n_robots, replace=False)
    doc = {
        "name": "load",
        "seed": seed,
        "map": {"scene": {"rows": SIZE, "cols": SIZE, "seed": seed, "pixels_per_cell": 2}},
        "robots": [{"name": f"r{i}", "platform": "uav", "start": [int(cells[k][0]), int(cells[k][1])], "capabilities": "uav"}
                   for i, k in enumerate(pick)],
        "sharing": {"heartbeat_s": 1.0, "rto_s": 2.0},
    }
    path.write_text(yaml.safe_dump(doc))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robots", type=int, default=100)
    parser.add_argument("--rate", type=float, default=10.0, help="deltas per second per robot")
    parser.add_argument("--duration", type=float, default=60.0, help="seconds of sending")
    parser.add_argument("--procs", type=int, default=4, help="worker processes hosting the agents")
    parser.add_argument("--durability", choices=["full", "normal"], default="full", help="server state commits (see the server)")
    parser.add_argument("--zenoh-auth", choices=["on", "off"], default="on",
                        help="Zenoh user/password login and access control (off: wire tags only, for comparison)")
    parser.add_argument("--out", type=Path, default=Path("out/bench"))


def main(args: argparse.Namespace) -> int:
    args.out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="semcov-load-"))
    world = tmp / "load.yaml"
    write_world(world, args.robots)
    from semcov.sharing.auth import generate, write_keys

    keys = tmp / "keys.json"
    write_keys(generate([f"r{i}" for i in range(args.robots)]), keys)
    ep = f"tcp/127.0.0.1:{_free_port()}"
    py = sys.executable
    procs = []
    try:
        server = subprocess.Popen([py, "-m", "semcov.mission.server", str(world), "--endpoint", ep, "--key", "load", "--idle-s", "3",
                                   "--keys", str(keys), "--state", str(tmp / "state.sqlite"), "--durability", args.durability,
                                   *(["--no-zenoh-auth"] if args.zenoh_auth == "off" else []),
                                   "--max-wall-s", str(args.duration + 120), "--out", str(tmp / "server.json")])
        procs.append(server)
        time.sleep(2.0)
        chunks = np.array_split(np.arange(args.robots), args.procs)
        start_at = time.time() + 3.0
        for k, chunk in enumerate(chunks):
            procs.append(subprocess.Popen([py, "-m", "semcov.mission.load", "--worker", str(world), "--endpoint", ep,
                                           "--first", str(chunk[0]), "--count", str(len(chunk)), "--rate", str(args.rate),
                                           "--duration", str(args.duration), "--start-at", str(start_at), "--keys", str(keys),
                                           "--zenoh-auth", args.zenoh_auth,
                                           "--out", str(tmp / f"w{k}.json")]))
        for p in procs[1:]:
            p.wait(timeout=args.duration + 180)
        try:
            server.wait(timeout=60)
        except subprocess.TimeoutExpired:  # not every robot done: stop it, it still writes its counters
            server.send_signal(signal.SIGTERM)
            server.wait(timeout=60)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    missing = [p.name for p in [tmp / "server.json", *(tmp / f"w{k}.json" for k in range(len(chunks)))] if not p.exists()]
    if missing:  # a process that could not start (its error is on stderr above)
        print(f"error: no result from {missing} (server exit status {server.returncode}); nothing measured", file=sys.stderr)
        return 1
    s = json.loads((tmp / "server.json").read_text())
    workers = [json.loads((tmp / f"w{k}.json").read_text()) for k in range(len(chunks))]
    sent = {name: n for w in workers for name, n in w["sent"].items()}
    lat = np.concatenate([np.array(w["latency_s"]) for w in workers])
    lost = sum(max(0, n - s["accepted_through"][name]) for name, n in sent.items())
    doc = {
        "robots": args.robots, "rate_hz": args.rate, "duration_s": args.duration,
        "deltas_sent": int(sum(sent.values())), "server_accepted": s["accepted"], "lost": int(lost),
        "retransmissions": int(sum(w["retransmissions"] for w in workers)),
        "latency_ms": {q: float(1e3 * np.percentile(lat, p)) for q, p in (("median", 50), ("p95", 95), ("p99", 99), ("max", 100))},
        "acked": int(lat.size), "server_duplicates": s["duplicates"], "server_rejections": s["rejections"],
        "bytes_per_delta": workers[0]["bytes_per_delta"], "wire_version": 2, "authenticated": True,
        "zenoh_login": args.zenoh_auth == "on", "mission_bound_tags": True,
        "wire_edition": 3, "relays_signed": True,
        "bytes_per_relay": s["bytes_sent_by_type"].get("DELTA", 0) / max(1, s["seq"]),  # each relay a server seq
        "server_durability": args.durability, "server_exit_code": server.returncode,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end",
    }
    print(json.dumps(doc, indent=1))
    (args.out / "load.json").write_text(json.dumps(doc, indent=1))
    return 0 if lost == 0 else 1


def worker(argv: list[str]) -> int:
    """One worker process: `count` robots from `first`, each its own Zenoh client session."""
    p = argparse.ArgumentParser()
    p.add_argument("world", type=Path)
    p.add_argument("--endpoint", required=True)
    p.add_argument("--first", type=int, required=True)
    p.add_argument("--count", type=int, required=True)
    p.add_argument("--rate", type=float, required=True)
    p.add_argument("--duration", type=float, required=True)
    p.add_argument("--start-at", type=float, required=True)
    p.add_argument("--keys", type=Path, required=True)
    p.add_argument("--zenoh-auth", choices=["on", "off"], default="on")
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    import threading

    from semcov.sharing import wire
    from semcov.sharing.auth import Keyring, Security, to_key, up_key
    from semcov.pipeline import load_world
    from semcov.pipeline.sharing import world_codec
    from semcov.sharing.sync import EndpointConfig, RobotEndpoint
    from semcov.sharing.zenoh_transport import ZENOH_MARGIN, open_session, zenoh_password

    world = load_world(a.world)
    names = [r.name for r in world.team]
    ring = Keyring.load(a.keys)
    sec = Security(ring, "load", names)
    codec = world_codec(world, version=2)
    base = np.full((SIZE, SIZE), 6, dtype=np.int16)
    ids = list(range(a.first, a.first + a.count))
    eps = {i: RobotEndpoint(i, base, codec, EndpointConfig(rto_s=2.0), security=sec, epoch=1) for i in ids}
    sent_at: dict[int, dict[int, float]] = {i: {} for i in ids}
    latency: list[float] = []
    lock = threading.Lock()
    sessions, pubs, subs = [], {}, []

    def on_ack(i):
        def cb(sample):
            now = time.monotonic()
            data = bytes(sample.payload.to_bytes())
            if not data or data[0] >> 4 not in (wire.ACK, wire.MISSION):
                return
            with lock:
                eps[i].receive(data, now, broadcast=False)
                acked = eps[i].acked
                for s in [s for s in sent_at[i] if s <= acked]:
                    latency.append(now - sent_at[i].pop(s))
        return cb

    for i in ids:
        user = (names[i], zenoh_password(ring.robot(names[i]))) if a.zenoh_auth == "on" else None
        sess = open_session("client", connect=[a.endpoint], wait_s=15.0, user=user,
                            max_message_bytes=codec.max_bytes + ZENOH_MARGIN)
        sessions.append(sess)
        subs.append(sess.declare_subscriber(to_key("load", names[i]), on_ack(i)))
        pubs[i] = sess.declare_publisher(up_key("load", names[i]))
    rng = np.random.default_rng(a.first)
    period = 1.0 / a.rate
    # the handshake: each robot asks HELLO until the server's MISSION answer binds it to the mission
    while time.time() < a.start_at or any(eps[i].mission_id is None for i in ids):
        now = time.monotonic()
        for i in ids:
            with lock:
                hello = eps[i].due(now) if eps[i].mission_id is None else []
            for m in hello:
                pubs[i].put(m)
        time.sleep(0.05)
    t0 = time.monotonic()
    n_ticks = int(round(a.duration * a.rate))
    offsets = (np.arange(len(ids)) / len(ids)) * period
    for k in range(n_ticks):
        for j, i in enumerate(ids):
            target = t0 + k * period + offsets[j]
            delay = target - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            now = time.monotonic()
            cell = np.array([int(rng.integers(SIZE * SIZE))])
            with lock:
                msg = eps[i].correct(cell, np.array([int(rng.integers(10))]), now)
                sent_at[i][eps[i].next_seq - 1] = now
                extra = eps[i].due(now)
            pubs[i].put(msg)
            for m in extra:
                if m[0] >> 4 != wire.RESYNC:
                    pubs[i].put(m)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline and any(sent_at[i] for i in ids):
        now = time.monotonic()
        for i in ids:
            with lock:
                extra = eps[i].due(now)
            for m in extra:
                if m[0] >> 4 != wire.RESYNC:
                    pubs[i].put(m)
        time.sleep(0.05)
    for i in ids:
        with lock:
            pubs[i].put(eps[i].done_message())
    time.sleep(0.5)
    doc = {
        "sent": {f"r{i}": eps[i].next_seq - 1 for i in ids},
        "unacked": {f"r{i}": len(sent_at[i]) for i in ids},
        "retransmissions": sum(eps[i].stats.retransmissions for i in ids),
        "latency_s": latency,
        "bytes_per_delta": len(eps[ids[0]].codec.delta(ids[0], 1, np.array([0]), np.array([1]), 1)) + wire.TAG_BYTES,
    }
    a.out.write_text(json.dumps(doc))
    for sess in sessions:
        sess.close()
    return 0


def broadcast_cost(messages: int = 2000, rounds: int = 7, seed: int = 0) -> dict[str, object]:
    """Seconds per one-cell relay of what a broadcast costs at each end, edition 3 (the server's
    Ed25519 signature, a robot's verification) against edition 2 (an HMAC tag under the broadcast
    key, made and checked), measured in this process: `rounds` interleaved rounds of `messages`
    operations each; the median round, in microseconds per message, with the load average."""
    from semcov.sharing import wire
    from semcov.sharing.auth import Keyring, Security, bcast_key, seal, verify
    from semcov.sharing.auth import mission_key as auth_mission_key
    from semcov.sharing.simnet import seeded_keyring

    names = ["r0", "r1"]
    full = seeded_keyring(names, seed)
    mission = np.random.default_rng(seed).bytes(16)
    server = Security(full, "load", names, mission)
    robot = Security(Keyring(None, {"r0": full.robot("r0")}, full.public_key()), "load", names, mission)
    hmac_key = auth_mission_key(full.server_key(), mission)  # edition 2's broadcast key of this mission
    relays = [wire.encode_delta(255, k & 0xFFFF, [k % 65536], [k % 10], 65536, version=2, epoch=1) for k in range(messages)]
    signed = [server.seal_down(None, m) for m in relays]
    tagged = [seal(hmac_key, bcast_key("load"), m) for m in relays]
    def check_all() -> None:
        for d in tagged:
            verify(hmac_key, bcast_key("load"), d)

    ops: dict[str, Callable[[], object]] = {
        "sign_ed25519": lambda: [server.seal_down(None, m) for m in relays],
        "verify_ed25519": lambda: [robot.verify_down(0, d, broadcast=True) for d in signed],
        "tag_hmac": lambda: [seal(hmac_key, bcast_key("load"), m) for m in relays],
        "check_hmac": check_all,
    }
    times: dict[str, list[float]] = {k: [] for k in ops}
    for _ in range(rounds):
        for name, op in ops.items():
            t = time.perf_counter()
            op()
            times[name].append((time.perf_counter() - t) / messages)
    doc: dict[str, object] = {f"{k}_us": float(np.median(v) * 1e6) for k, v in times.items()}
    doc.update(messages=messages, rounds=rounds, relay_bytes_signed=len(signed[0]), relay_bytes_tagged=len(tagged[0]),
               machine=f"{platform.machine()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f} at the end")
    return doc


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        sys.exit(worker(sys.argv[2:]))
    if len(sys.argv) > 1 and sys.argv[1] == "--broadcast-cost":
        print(json.dumps(broadcast_cost(), indent=1))
        sys.exit(0)
    parser = argparse.ArgumentParser(prog="python -m semcov.mission.load")
    add_arguments(parser)
    sys.exit(main(parser.parse_args()))
