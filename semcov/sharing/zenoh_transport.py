"""Zenoh pub/sub transport for multi-process runs (edge server + robot agents).

Key expressions, for a mission key K (`semcov.sharing.auth` binds them into every v2 tag):

    semcov/K/up/<robot>      robot -> server wire messages (DELTA*, RESYNC, DONE)
    semcov/K/to/<robot>      server -> one robot (snapshots, acks)
    semcov/K/bcast           server -> every robot (relayed deltas, heartbeats)

Sessions are configured for loopback or explicit peers only: multicast and gossip scouting are
disabled and the server listens on, and agents connect to, explicit endpoints (by default
tcp/127.0.0.1:7447). Zenoh's largest accepted message (`transport/link/rx/max_message_size`, 1 GiB
by default) is lowered to the longest valid wire message for the grid plus 4 kB. With keys, the
router also authenticates every client (Zenoh user/password: the robot's name and a password
derived from its key, `zenoh_password`) and enforces an access-control list: a robot may publish
only on its own `up` key and subscribe only to its own `to` key and `bcast`; clients without
credentials are refused. Faults are injected on the sending side by a `FaultGate`; bytes are
counted per message put (payload bytes; Zenoh's own framing is not included).
"""

from __future__ import annotations

import heapq
import hmac
import json
import os
import re
import shutil
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Sequence

from semcov.core.errors import SemcovError
from semcov.sharing.auth import Keyring, bcast_key, to_key, up_key
from semcov.sharing.faults import FaultGate, FaultPlan
from semcov.sharing.transport import WireRecord, message_kind

SERVER = "server"
NAME_RE = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
ZENOH_MARGIN = 4096  # bytes above the longest wire message that Zenoh still accepts


def check_names(names) -> None:
    """Robot names must be usable in key expressions and Zenoh user names: [A-Za-z0-9_.-]{1,64}."""
    for n in names:
        if not NAME_RE.match(str(n)) or n == SERVER:
            raise SemcovError(f"robots: name {n!r} cannot be used over Zenoh; expected 1..64 of A-Z a-z 0-9 _ . - (and not 'server')")


def zenoh_password(robot_key: bytes) -> str:
    """The Zenoh user/password secret of a robot, derived from its wire key (hex, 32 chars)."""
    return hmac.new(robot_key, b"semcov zenoh usrpwd", "sha256").hexdigest()[:32]


def acl_config(mission: str, names) -> dict:
    """Zenoh access control for the router: each robot (by user name) may put on its own up key,
    subscribe to its own to key and bcast, and receive only those; everything else is denied."""
    rules, subjects, policies = [], [], []
    for n in names:
        rules += [
            {"id": f"up-{n}", "messages": ["put"], "flows": ["ingress"], "permission": "allow", "key_exprs": [up_key(mission, n)]},
            {"id": f"sub-{n}", "messages": ["declare_subscriber"], "flows": ["ingress"], "permission": "allow",
             "key_exprs": [to_key(mission, n), bcast_key(mission)]},
            {"id": f"down-{n}", "messages": ["put"], "flows": ["egress"], "permission": "allow",
             "key_exprs": [to_key(mission, n), bcast_key(mission)]},
            # a publisher learns of the server's subscriber before it sends (write-side filtering)
            {"id": f"match-{n}", "messages": ["declare_subscriber"], "flows": ["egress"], "permission": "allow",
             "key_exprs": [up_key(mission, n)]},
        ]
        subjects.append({"id": f"robot-{n}", "usernames": [n]})
        policies.append({"rules": [f"up-{n}", f"sub-{n}", f"down-{n}", f"match-{n}"], "subjects": [f"robot-{n}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


def zenoh_config(mode: str, listen: list[str] | None = None, connect: list[str] | None = None,
                 max_message_bytes: int | None = None, user: tuple[str, str] | None = None,
                 dictionary_file: str | None = None, acl: dict | None = None):
    """A Zenoh Config with scouting off and explicit endpoints (mode "router", "peer" or "client").

    Args:
        max_message_bytes: Zenoh's largest accepted (reassembled) message, bytes (None: Zenoh's 1 GiB).
        user: (name, password) a client authenticates with; dictionary_file: the router's
            "name:password" lines; acl: access-control section (`acl_config`).
    """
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
    if mode == "client":  # reconnect quickly to a restarted server
        cfg.insert_json5("connect/retry", json.dumps({"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}))
    if max_message_bytes is not None:
        cfg.insert_json5("transport/link/rx/max_message_size", json.dumps(int(max_message_bytes)))
    if user is not None:
        cfg.insert_json5("transport/auth/usrpwd/user", json.dumps(user[0]))
        cfg.insert_json5("transport/auth/usrpwd/password", json.dumps(user[1]))
    if dictionary_file is not None:
        cfg.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(dictionary_file))
    if acl is not None:
        cfg.insert_json5("access_control", json.dumps(acl))
    return cfg


def open_session(mode: str, listen: list[str] | None = None, connect: list[str] | None = None, wait_s: float = 0.0, **kw):
    """Open a Zenoh session (`zenoh_config`, extra keywords passed on); a client whose endpoint
    does not answer yet retries every 0.2 s for up to `wait_s` seconds, then raises Zenoh's error."""
    import zenoh

    give_up = time.monotonic() + wait_s
    while True:
        try:
            return zenoh.open(zenoh_config(mode, listen=listen, connect=connect, **kw))
        except Exception:  # zenoh raises its own ZError
            if time.monotonic() >= give_up:
                raise
            time.sleep(0.2)


@dataclass(frozen=True)
class ZenohOptions:
    """Connection and size limits of a `ZenohTransport`.

    Attributes:
        connect_wait_s: how long an agent keeps trying to reach a server that is not up yet (s).
        max_message_bytes: longest wire message accepted (bytes); longer ones are dropped by Zenoh
            and, should one get through, by the transport; None: Zenoh's default.
        zenoh_auth: with a keyring, Zenoh user/password login and the access-control list.
        inbox_bytes: received bytes buffered between `deliver` calls; beyond it messages are
            dropped and counted in `inbox_dropped`.
    """

    connect_wait_s: float = 15.0
    max_message_bytes: int | None = None
    zenoh_auth: bool = True
    inbox_bytes: int = 64 << 20


class ZenohTransport:
    """One node's view of the Zenoh bus, with the same send/deliver/log surface as InProcessBus.

    `deliver` returns (channel, bytes) pairs: on the server the channel is the robot name of the
    `up` key the message arrived on (the identity the wire tag is checked against); on a robot it
    is "bcast" or "to".

    Args:
        node: "server" or a robot name.
        key: mission key K.
        endpoint: locator the server listens on and agents connect to.
        faults: FaultPlan applied to what this node sends.
        robots: robot names (the server sends per-robot messages to them).
        keyring: with keys and `options.zenoh_auth`, Zenoh user/password authentication and the ACL.
        options: connection wait, size limits, login (`ZenohOptions`; default: its defaults).
    """

    def __init__(self, node: str, key: str, endpoint: str, faults: FaultPlan | None = None, robots: Sequence[str] = (),
                 keyring: Keyring | None = None, options: ZenohOptions | None = None):
        opts = options or ZenohOptions()
        connect_wait_s, max_message_bytes, inbox_bytes = opts.connect_wait_s, opts.max_message_bytes, opts.inbox_bytes
        self.node, self.key = node, key
        self.gate = FaultGate(faults)
        self.log: list[WireRecord] = []
        self._inbox: deque[tuple[str, bytes]] = deque()
        self._inbox_size = 0
        self.inbox_bytes = inbox_bytes
        self.inbox_dropped = 0
        self.oversize_dropped = 0
        self.max_message_bytes = max_message_bytes
        self._outbox: list[tuple[float, int, str, bytes]] = []
        self._count = 0
        self._lock = threading.Lock()
        self._tmp: str | None = None
        server = node == SERVER
        robots = list(robots)
        check_names(robots if server else [node])
        zlimit = None if max_message_bytes is None else int(max_message_bytes) + ZENOH_MARGIN
        kw: dict[str, Any] = {"max_message_bytes": zlimit}
        if keyring is not None and opts.zenoh_auth:
            if server:
                keyring.require(robots)
                self._tmp = tempfile.mkdtemp(prefix="semcov-zenoh-")
                path = os.path.join(self._tmp, "usrpwd.txt")
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
                with os.fdopen(fd, "w") as f:
                    f.writelines(f"{n}:{zenoh_password(keyring.robot(n))}\n" for n in robots)
                kw.update(dictionary_file=path, acl=acl_config(key, robots))
            else:
                kw["user"] = (node, zenoh_password(keyring.robot(node)))
        try:
            if server:
                self.session = open_session("router", listen=[endpoint], **kw)
            else:  # an agent may start before its server listens
                self.session = open_session("client", connect=[endpoint], wait_s=connect_wait_s, **kw)
        except Exception as e:  # zenoh raises its own ZError
            self._cleanup()
            raise SemcovError(f"sharing: cannot open a Zenoh session on {endpoint}: {e}") from None
        self._subs: list[Any] = []
        if server:
            for n in robots:  # one subscriber per robot: the ACL matches exact key expressions
                self._subs.append(self.session.declare_subscriber(up_key(key, n), self._receiver(n)))
        else:
            self._subs.append(self.session.declare_subscriber(to_key(key, node), self._receiver("to")))
            self._subs.append(self.session.declare_subscriber(bcast_key(key), self._receiver("bcast")))
        self._pubs: dict[str, Any] = {}

    def _receiver(self, channel: str):
        def cb(sample) -> None:
            data = bytes(sample.payload.to_bytes())
            if self.max_message_bytes is not None and len(data) > self.max_message_bytes:
                self.oversize_dropped += 1
                return
            with self._lock:
                if self._inbox_size + len(data) > self.inbox_bytes:
                    self.inbox_dropped += 1
                    return
                self._inbox.append((channel, data))
                self._inbox_size += len(data)
        return cb

    def _key_for(self, dst: str | None) -> str:
        if self.node != SERVER:
            return up_key(self.key, self.node)
        return bcast_key(self.key) if dst is None else to_key(self.key, dst)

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
        """(channel, bytes) received since the last call (and flush due outgoing ones)."""
        self.pump(now)
        with self._lock:
            out = list(self._inbox)
            self._inbox.clear()
            self._inbox_size = 0
        return out

    @property
    def in_flight(self) -> int:
        """Messages held back by injected delay."""
        return len(self._outbox)

    def _cleanup(self) -> None:
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None

    def close(self) -> None:
        """Close the Zenoh session."""
        try:
            self.session.close()
        except Exception:
            pass
        self._cleanup()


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
        self._inbox: deque[tuple[int, str, bytes]] = deque()
        self._probes: set[str] = set()
        self._put = 0
        self.sessions: dict[str, Any] = {}
        self._subs: list[Any] = []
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
        out: list[tuple[int, str, bytes]] = []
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
