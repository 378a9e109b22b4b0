"""Zenoh pub/sub transport for multi-process runs (edge server + robot agents).

Key expressions, for a mission key K:

    semcov/K/up/<robot>      robot -> server wire messages
    semcov/K/to/<robot>      server -> one robot (snapshots, acks)
    semcov/K/bcast           server -> every robot (relayed deltas, heartbeats)
    semcov/K/done/<robot>    control plane: a robot finished its route (not part of the wire format)

Sessions are configured for loopback or explicit peers only: multicast and gossip scouting are
disabled and the server listens on, and agents connect to, explicit endpoints (by default
tcp/127.0.0.1:7447). Faults are injected on the sending side by a `FaultGate`; bytes are counted per
message put (payload bytes; Zenoh's own framing is not included).
"""

from __future__ import annotations

import heapq
import json
import threading
import time
from collections import deque

from semcov.errors import SemcovError
from semcov.sharing.faults import FaultGate, FaultPlan
from semcov.sharing.transport import WireRecord, message_kind

SERVER = "server"


def zenoh_config(mode: str, listen: list[str] | None = None, connect: list[str] | None = None):
    """A Zenoh Config with scouting off and explicit endpoints (mode "router", "peer" or "client")."""
    import zenoh

    for ep in (listen or []) + (connect or []):
        if not isinstance(ep, str) or "/" not in ep:
            raise SemcovError(f"sharing.endpoint: expected a Zenoh locator like tcp/127.0.0.1:7447, got {ep!r}")
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(listen or []))
    cfg.insert_json5("connect/endpoints", json.dumps(connect or []))
    return cfg


def open_session(mode: str, listen: list[str] | None = None, connect: list[str] | None = None, wait_s: float = 0.0):
    """Open a Zenoh session (`zenoh_config`); a client whose endpoint does not answer yet retries
    every 0.2 s for up to `wait_s` seconds, then raises Zenoh's error."""
    import zenoh

    give_up = time.monotonic() + wait_s
    while True:
        try:
            return zenoh.open(zenoh_config(mode, listen=listen, connect=connect))
        except Exception:  # zenoh raises its own ZError
            if time.monotonic() >= give_up:
                raise
            time.sleep(0.2)


class ZenohTransport:
    """One node's view of the Zenoh bus, with the same send/deliver/log surface as InProcessBus.

    Args:
        node: "server" or a robot name.
        key: mission key K.
        endpoint: locator the server listens on and agents connect to.
        faults: FaultPlan applied to what this node sends.
        robots: robot names (the server sends per-robot messages to them).
        connect_wait_s: how long an agent keeps trying to reach a server that is not up yet (s).
    """

    def __init__(self, node: str, key: str, endpoint: str, faults: FaultPlan | None = None, robots=(),
                 connect_wait_s: float = 15.0):
        self.node, self.key = node, key
        self.gate = FaultGate(faults)
        self.log: list[WireRecord] = []
        self._inbox: deque[tuple[str, bytes]] = deque()
        self._outbox: list[tuple[float, int, str, bytes]] = []
        self._count = 0
        self.done: set[str] = set()
        self._lock = threading.Lock()
        server = node == SERVER
        try:
            if server:
                self.session = open_session("router", listen=[endpoint])
            else:  # an agent may start before its server listens
                self.session = open_session("client", connect=[endpoint], wait_s=connect_wait_s)
        except Exception as e:  # zenoh raises its own ZError
            raise SemcovError(f"sharing: cannot open a Zenoh session on {endpoint}: {e}") from None
        self._subs = []
        if server:
            self._subs.append(self.session.declare_subscriber(f"semcov/{key}/up/*", self._on_message))
        else:
            self._subs.append(self.session.declare_subscriber(f"semcov/{key}/to/{node}", self._on_message))
            self._subs.append(self.session.declare_subscriber(f"semcov/{key}/bcast", self._on_message))
        self._subs.append(self.session.declare_subscriber(f"semcov/{key}/done/*", self._on_done))
        self._pubs: dict[str, object] = {}

    def _on_message(self, sample) -> None:
        self._inbox.append((self.node, bytes(sample.payload.to_bytes())))

    def _on_done(self, sample) -> None:
        with self._lock:
            self.done.add(str(sample.key_expr).rsplit("/", 1)[-1])

    def _key_for(self, dst: str | None) -> str:
        if self.node != SERVER:
            return f"semcov/{self.key}/up/{self.node}"
        return f"semcov/{self.key}/bcast" if dst is None else f"semcov/{self.key}/to/{dst}"

    def send(self, src: str, dst: str | None, data: bytes, now: float) -> None:
        """Queue `data` for dst (None: every robot, one put on the broadcast key) at time `now`."""
        times = self.gate.schedule(src, dst or "*", now)
        self.log.append(WireRecord(now, src, dst or "*", message_kind(data), len(data), len(times), bytes(data)))
        for t in times:
            self._count += 1
            heapq.heappush(self._outbox, (t, self._count, self._key_for(dst), bytes(data)))
        self.pump(now)

    def pump(self, now: float) -> None:
        """Put every queued message whose (fault-delayed) send time has come."""
        while self._outbox and self._outbox[0][0] <= now:
            _, _, key, data = heapq.heappop(self._outbox)
            pub = self._pubs.get(key)
            if pub is None:
                pub = self._pubs[key] = self.session.declare_publisher(key)
            pub.put(data)

    def deliver(self, now: float) -> list[tuple[str, bytes]]:
        """Messages received since the last call (and flush due outgoing ones)."""
        self.pump(now)
        out = []
        while self._inbox:
            out.append(self._inbox.popleft())
        return out

    def announce_done(self) -> None:
        """Publish on the control-plane key that this robot finished its route."""
        self.session.put(f"semcov/{self.key}/done/{self.node}", b"1")

    @property
    def in_flight(self) -> int:
        """Messages held back by injected delay."""
        return len(self._outbox)

    def close(self) -> None:
        """Close the Zenoh session."""
        try:
            self.session.close()
        except Exception:
            pass


class ZenohBus:
    """The in-process bus's surface (send / deliver / log / in_flight) carried over real Zenoh
    sessions in one process: a router session for the server (listening on `endpoint`) and one
    client session per robot. `deliver(now)` puts every message due by `now` on its destination's
    key and waits until Zenoh has handed all of them over, so a simulated-clock mission runs the
    same over Zenoh as over `InProcessBus`.

    Keys: semcov/K/node/<name> for messages, semcov/K/probe/<name> for the start-up handshake.
    """

    def __init__(self, names: list[str], key: str, endpoint: str, faults: FaultPlan | None = None, timeout_s: float = 5.0):
        import zenoh

        self.key, self.timeout_s = key, timeout_s
        self.gate = FaultGate(faults)
        self.log: list[WireRecord] = []
        self._queue: list[tuple[float, int, str, str, bytes]] = []
        self._count = 0
        self._inbox: deque[tuple[str, bytes]] = deque()
        self._probes: set[str] = set()
        self._put = 0
        self.sessions: dict[str, object] = {}
        self._subs = []
        try:
            self.sessions[SERVER] = zenoh.open(zenoh_config("router", listen=[endpoint]))
            for name in names:
                self.sessions[name] = zenoh.open(zenoh_config("client", connect=[endpoint]))
        except Exception as e:
            self.close()
            raise SemcovError(f"sharing: cannot open Zenoh sessions on {endpoint}: {e}") from None
        for name, sess in self.sessions.items():
            self._subs.append(sess.declare_subscriber(f"semcov/{key}/node/{name}", self._receiver(name)))
            self._subs.append(sess.declare_subscriber(f"semcov/{key}/probe/{name}", self._prober(name)))
        self._pubs = {
            (src, dst): self.sessions[src].declare_publisher(f"semcov/{key}/node/{dst}")
            for src in self.sessions for dst in self.sessions if (src == SERVER) != (dst == SERVER)
        }
        deadline = time.monotonic() + timeout_s
        while self._probes != set(self.sessions):  # every node reachable from the other side
            for name in set(self.sessions) - self._probes:
                src = names[0] if name == SERVER else SERVER
                self.sessions[src].put(f"semcov/{key}/probe/{name}", b"?")
            time.sleep(0.02)
            if time.monotonic() > deadline:
                self.close()
                raise SemcovError(f"sharing: Zenoh nodes {sorted(set(self.sessions) - self._probes)} unreachable on {endpoint}")

    def _receiver(self, name: str):
        def cb(sample) -> None:
            order = int(bytes(sample.attachment.to_bytes())) if sample.attachment is not None else -1
            self._inbox.append((order, name, bytes(sample.payload.to_bytes())))
        return cb

    def _prober(self, name: str):
        def cb(sample) -> None:
            self._probes.add(name)
        return cb

    def send(self, src: str, dst: str, data: bytes, now: float) -> None:
        """Queue `data` on the src->dst link at time `now` (faults applied)."""
        times = self.gate.schedule(src, dst, now)
        self.log.append(WireRecord(now, src, dst, message_kind(data), len(data), len(times), bytes(data)))
        for t in times:
            self._count += 1
            heapq.heappush(self._queue, (t, self._count, src, dst, bytes(data)))

    def deliver(self, now: float) -> list[tuple[str, bytes]]:
        """Put the messages due by `now` over Zenoh and return them as received."""
        import time

        sent = 0
        while self._queue and self._queue[0][0] <= now:
            _, _, src, dst, data = heapq.heappop(self._queue)
            # the attachment (not the payload) carries the pop order, so messages from different
            # sessions are handed over in the order they were due, as on the in-process bus
            self._pubs[(src, dst)].put(data, attachment=str(sent).encode())
            sent += 1
        out = []
        deadline = time.monotonic() + self.timeout_s
        while len(out) < sent:
            while self._inbox:
                out.append(self._inbox.popleft())
            if len(out) < sent:
                if time.monotonic() > deadline:
                    raise SemcovError(f"sharing: {sent - len(out)} Zenoh messages not delivered within {self.timeout_s} s")
                time.sleep(0.0002)
        out.sort(key=lambda m: m[0])
        return [(name, data) for _, name, data in out]

    @property
    def in_flight(self) -> int:
        """Messages queued (delayed by faults) but not yet put."""
        return len(self._queue)

    def close(self) -> None:
        """Close every session."""
        for sess in self.sessions.values():
            try:
                sess.close()
            except Exception:
                pass
        self.sessions = {}
