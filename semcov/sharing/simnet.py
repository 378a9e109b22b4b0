"""An in-process version-2 network on a simulated clock, for restart and attack scenarios.

`SecureNet` wires one `MapServer` (SQLite state file, `semcov.sharing.store`) and N `RobotEndpoint`s
through a deterministic message queue with per-link faults, on the same key expressions and keys as
the Zenoh processes (`semcov.sharing.auth`). The server can be killed at any point — between
batches, or in the middle of one, before its commit — and restarted on its state file; robots can be
killed and restarted with a new epoch (from a state file) or with epoch 1 (none); raw bytes can be
injected on any key. Times are simulated seconds.

    net = SecureNet((10, 10), 3, tmp / "s.sqlite", seed=0)
    for t in net.ticks(0, 30):
        net.random_corrections(t, rate=0.1)
        if t == 12.0:
            net.kill_server(mid_batch=True); net.start_server()
    assert net.converged() and net.every_correction_accepted()
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from semcov.core.errors import SemcovError
from semcov.sharing import wire
from semcov.sharing.auth import FORMAT, Keyring, Security
from semcov.sharing.faults import FaultGate, FaultPlan
from semcov.sharing.store import ServerStore, state_key
from semcov.sharing.sync import Codec, EndpointConfig, MapServer, RobotEndpoint, ServerConfig


def seeded_keyring(names, seed: int) -> Keyring:
    """Keys drawn from a seeded generator: for tests and simulations only (real keys come from
    `semcov.sharing.auth.generate`)."""
    rng = np.random.default_rng([seed, 0x6B657973])
    doc = {"format": FORMAT, "server": rng.bytes(32).hex(), "robots": {n: rng.bytes(32).hex() for n in names}}
    return Keyring.from_doc(doc)


@dataclass(frozen=True)
class NetConfig:
    """The grid, keys and timing of a `SecureNet`.

    Attributes:
        mission: key-expression prefix of the mission (`semcov.sharing.auth.up_key` ...).
        num_classes, classes, encoding: the codec's class table and delta encoding.
        base_class: the class of every cell of the initial map.
        tick_s: simulated seconds per step; heartbeat_s, rto_s, gap_timeout_s, resync_interval_s:
            protocol timing (s); hold_bytes: early deltas and relays held per robot (bytes).
    """

    mission: str = "sim"
    num_classes: int = 10
    classes: frozenset[int] | None = None
    encoding: str = "delta"
    base_class: int = 6
    tick_s: float = 0.1
    heartbeat_s: float = 1.0
    rto_s: float = 0.5
    gap_timeout_s: float = 0.3
    resync_interval_s: float = 1.0
    hold_bytes: int = 1 << 20


class SecureNet:
    """See the module docstring.

    Args:
        shape: grid (rows, cols); the initial map is all class `config.base_class`.
        n_robots: robots r0..r{n-1}.
        state_path: the server's SQLite file.
        seed: seeds the keys, the corrections and the faults.
        faults: per-link faults (links "rI->server", "server->rI").
        config: grid, keys and timing (`NetConfig`; default: its defaults).
    """

    def __init__(self, shape: tuple[int, int], n_robots: int, state_path: str | Path, seed: int = 0,
                 faults: FaultPlan | None = None, config: NetConfig | None = None):
        c = config or NetConfig()
        self.names = [f"r{i}" for i in range(n_robots)]
        self.keyring = seeded_keyring(self.names, seed)
        self.security = Security(self.keyring, c.mission, self.names)
        self.codec = Codec((int(shape[0]), int(shape[1])), c.num_classes, None if c.classes is None else frozenset(c.classes), c.encoding, 2)
        self.base = np.full(tuple(shape), c.base_class, dtype=np.int16)
        self.state_path = Path(state_path)
        self.rng = np.random.default_rng([seed, 1])
        self.gate = FaultGate(faults)
        self.tick_s, self.heartbeat_s = c.tick_s, c.heartbeat_s
        self.endpoint_config = EndpointConfig(c.rto_s, c.gap_timeout_s, c.resync_interval_s, hold_bytes=c.hold_bytes)
        self.hold_bytes = c.hold_bytes
        self._queue: list = []
        self._count = 0
        self.server: MapServer | None = None
        self.robots: list[RobotEndpoint | None] = [None] * n_robots
        self.sent: list[tuple[int, int, int]] = []  # (robot, robot epoch, seq) of every correction made
        self.epochs_seen: list[int] = []
        self._crash_mid_batch = False
        self._next_hb = 0.0
        self.start_server(epoch_floor=0)
        for i in range(n_robots):
            self.start_robot(i, epoch=1)

    # ---- nodes ----------------------------------------------------------------------------------
    def start_server(self, epoch_floor: int | None = 0, fresh: bool = False, repair: bool = False) -> MapServer:
        """Start a server on the state file (epoch_floor 0: the stored epoch + 1; `repair`: resume a
        damaged file from its last good entry)."""
        store = ServerStore(self.state_path, "simnet", fresh=fresh, synchronous="NORMAL", mac_key=state_key(self.keyring),
                            n_robots=len(self.names), classes=range(self.codec.num_classes) if self.codec.classes is None else self.codec.classes,
                            repair=repair)
        self.server = MapServer(self.base, self.codec, range(len(self.names)), ServerConfig(hold_bytes=self.hold_bytes, epoch_floor=epoch_floor),
                                security=self.security, store=store)
        self.epochs_seen.append(self.server.epoch)
        return self.server

    def kill_server(self, mid_batch: bool = False) -> None:
        """SIGKILL the server: nothing after its last commit survives and every message in flight
        is lost (the router dies with it). mid_batch: the kill happens in the middle of the next
        batch it processes, after it applied part of it but before the commit."""
        if mid_batch:
            self._crash_mid_batch = True
            return
        self._die()

    def _die(self) -> None:
        if self.server is not None and self.server.store is not None:
            self.server.store.release()  # no commit: SQLite rolls the open transaction back; the lock goes with the process
        self.server = None
        self._queue = []

    def start_robot(self, i: int, epoch: int | None = None) -> RobotEndpoint:
        """(Re)start robot i with `epoch` (from its state file), or None: ask the server."""
        ep = self.robots[i] = RobotEndpoint(i, self.base, self.codec, self.endpoint_config, security=self.robot_security(i), epoch=epoch)
        ep.history = {}
        self._queue = [m for m in self._queue if m[4] != ("down", i)]
        return ep

    def robot_security(self, i: int) -> Security:
        """What robot i holds: its own key and the server's public key (its share), no server key."""
        name = self.names[i]
        share = Keyring(None, {name: self.keyring.robot(name)}, self.keyring.public_key())
        return Security(share, self.security.mission, self.names)

    def live_server(self) -> MapServer:
        """The running server (SemcovError when it is down)."""
        if self.server is None:
            raise SemcovError("simnet: the server is down")
        return self.server

    def robot(self, i: int) -> RobotEndpoint:
        """Live robot i (SemcovError when it is down)."""
        ep = self.robots[i]
        if ep is None:
            raise SemcovError(f"simnet: robot {i} is down")
        return ep

    def handshake(self, i: int, now: float = 0.0) -> None:
        """Robot i's HELLO and the server's MISSION answer exchanged at once, without the queue
        (for tests that drive the endpoints by hand)."""
        ep = self.robot(i)
        for _, out in self.live_server().handle(ep.hello_message(now), None, origin=i):
            ep.receive(out, now, broadcast=False)

    def kill_robot(self, i: int) -> None:
        """SIGKILL robot i: its state is gone; messages to it are lost."""
        self.robots[i] = None
        self._queue = [m for m in self._queue if m[4] != ("down", i)]

    # ---- messages -------------------------------------------------------------------------------
    def _send(self, src: str, dst: str, route, data: bytes, now: float) -> None:
        for t in self.gate.schedule(src, dst, now):
            self._count += 1
            heapq.heappush(self._queue, (t, self._count, src, dst, route, bytes(data)))

    def inject(self, route, data: bytes, now: float) -> None:
        """Put raw bytes on a key at `now`, with no faults: route ("up", i) = robot i's uplink key,
        ("to", i) = robot i's own downlink key, ("bcast", None) = the broadcast key."""
        kind, i = route
        self._count += 1
        if kind == "bcast":
            for j in range(len(self.names)):
                heapq.heappush(self._queue, (now, self._count, "attacker", self.names[j], ("down", j, True), bytes(data)))
                self._count += 1
        elif kind == "to":
            heapq.heappush(self._queue, (now, self._count, "attacker", self.names[i], ("down", i, False), bytes(data)))
        else:
            heapq.heappush(self._queue, (now, self._count, "attacker", "server", ("up", i), bytes(data)))

    def correct(self, i: int, cells, classes, now: float) -> bytes:
        """Robot i corrects `cells` to `classes` and sends the delta; returns its bytes."""
        ep = self.robot(i)
        msg = ep.correct(np.asarray(cells), np.asarray(classes), now)
        self.sent.append((i, ep.epoch, ep.next_seq - 1))
        if msg:  # b"": the robot still waits for its epoch
            self._send(self.names[i], "server", ("up", i), msg, now)
        return msg

    def random_corrections(self, now: float, rate: float = 0.1, max_cells: int = 3) -> None:
        """Each live robot corrects 1..max_cells random cells with probability `rate` (seeded)."""
        n = self.codec.n_cells
        for i, ep in enumerate(self.robots):
            if ep is not None and self.rng.random() < rate:
                cells = self.rng.choice(n, size=int(self.rng.integers(1, max_cells + 1)), replace=False)
                self.correct(i, cells, self.rng.integers(0, self.codec.num_classes, size=cells.size), now)

    def step(self, now: float) -> None:
        """Deliver what is due by `now`, send heartbeats and retransmissions."""
        due = []
        while self._queue and self._queue[0][0] <= now:
            due.append(heapq.heappop(self._queue))
        ups = [(m[4][1], m[5]) for m in due if m[4][0] == "up"]
        if ups and self.server is not None:
            if self._crash_mid_batch:
                self._crash_mid_batch = False
                for origin, data in ups[: max(1, len(ups) // 2)]:
                    self.server._handle(data, now, origin)  # applied, not committed, nothing sent
                self._die()
            else:
                for to, out in self.server.handle_batch(ups, now):
                    self._route(to, out, now)
        for m in due:
            if m[4][0] == "down" and self.robots[m[4][1]] is not None:
                self.robots[m[4][1]].receive(m[5], now, broadcast=m[4][2])
        if self.server is not None and now >= self._next_hb:
            self._route(None, self.server.heartbeat(), now)
            self._next_hb = now + self.heartbeat_s
        for i, ep in enumerate(self.robots):
            if ep is not None:
                for out in ep.due(now):
                    self._send(self.names[i], "server", ("up", i), out, now)

    def _route(self, to, data: bytes, now: float) -> None:
        targets = range(len(self.names)) if to is None else [to]
        for j in targets:
            if self.robots[j] is not None:
                self._send("server", self.names[j], ("down", j, to is None), data, now)

    def ticks(self, start: float, end: float) -> Iterator[float]:
        """Step through [start, end) and yield each time (s) after its step."""
        k0 = int(round(start / self.tick_s))
        for k in range(k0, int(round(end / self.tick_s))):
            t = round(k * self.tick_s, 9)
            self.step(t)
            yield t

    # ---- checks ---------------------------------------------------------------------------------
    def converged(self) -> bool:
        """Server up, every live robot settled with its map equal to the server's."""
        return self.server is not None and all(
            ep is not None and ep.settled and np.array_equal(ep.local, self.server.map) for ep in self.robots)

    def accepted_keys(self) -> set[tuple[int, int, int]]:
        """(robot, robot epoch, seq) of every correction in the server's log."""
        return {(e[1], e[5], e[2]) for e in self.live_server().log}

    def acknowledged(self) -> set[tuple[int, int, int]]:
        """(robot, robot epoch, seq) of every correction the live robots have seen acknowledged."""
        return {(i, ep.epoch, s) for i, ep in enumerate(self.robots) if ep is not None for s in range(1, ep.acked + 1)}

    def every_correction_accepted(self) -> bool:
        """The log names no correction twice, and every correction of each live robot's current
        incarnation (1 .. its last number) is in it with the content the robot sent."""
        server = self.live_server()
        log = {(e[1], e[5], e[2]): e for e in server.log}
        if len(log) != len(server.log):
            return False
        for i, ep in enumerate(self.robots):
            if ep is None:
                continue
            if server.robot_epoch[i] != ep.epoch and ep.next_seq > 1:
                return False
            history = ep.history or {}
            for s in range(1, ep.next_seq):
                e = log.get((i, ep.epoch, s))
                if e is None or (ep.epoch, s) not in history:
                    return False
                cells, classes = history[(ep.epoch, s)]
                if not (np.array_equal(e[3], cells) and np.array_equal(e[4], classes)):
                    return False
        return True

    def close(self) -> None:
        """Close the server's state file."""
        if self.server is not None and self.server.store is not None:
            self.server.store.close()

    @property
    def mission_security(self) -> Security:
        """The running server's mission-bound keys (what an insider robot holds for its own key)."""
        sec = self.live_server().security
        if sec is None:
            raise SemcovError("simnet: the server has no keys")
        return sec


__all__ = ["NetConfig", "SecureNet", "seeded_keyring", "wire"]
