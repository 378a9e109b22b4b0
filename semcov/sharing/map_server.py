"""The edge map server's side of the sharing protocol (`semcov.sharing.sync` describes the
protocol): the authoritative map, per-robot acceptance in order and exactly once, relays, snapshots,
heartbeats, and the state file it commits every batch to."""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from semcov.core.errors import SemcovError
from semcov.sharing import wire
from semcov.sharing.auth import Security
from semcov.sharing.codec import Codec, Rejected, unwrap, verified
from semcov.sharing.stats import ServerStats
from semcov.sharing.store import RecoveredState, ServerStore


@dataclass(frozen=True)
class ServerConfig:
    """Limits and epochs of a `MapServer`.

    Attributes:
        hold_limit: early deltas held per robot (count); hold_bytes: and in bytes.
        resync_min_interval_s: RESYNC (and HELLO) answers per robot at most once in this many
            seconds (of the `now` passed to `handle`; without `now` no rate limit applies).
        epoch: server epoch when there is no store (v2).
        epoch_floor: with a store, the least new epoch (default: UNIX seconds; see `ServerStore.recover`).
    """

    hold_limit: int = 4096
    hold_bytes: int = 1 << 20
    resync_min_interval_s: float = 1.0
    epoch: int = 1
    epoch_floor: int | None = None


class MapServer:
    """The edge map server: the authoritative map and the per-robot acceptance state.

    `handle` takes one incoming message and returns the messages to send as (destination, bytes)
    pairs, destination a robot id or None for every robot. Accepted corrections are appended to
    `log` as (server seq, robot id, robot seq, cells, classes, robot epoch) and are never discarded.

    Args:
        classes: (rows, cols) initial map.
        codec: grid, class table, encoding and version.
        robots: robot ids.
        config: hold limits, RESYNC rate limit and epochs (`ServerConfig`; default: its defaults).
        security: v2 keys (`semcov.sharing.auth.Security`); required for version 2.
        store: `semcov.sharing.store.ServerStore`; the server resumes from it and commits every
            batch before returning its ACKs and relays.
        mission_id: v2, the 16-byte mission id when there is no store (default: 16 random bytes);
            with a store, the one its mission recorded. Every message but HELLO / MISSION is
            authenticated under keys derived from it (`semcov.sharing.auth.mission_keyring`).
    """

    def __init__(self, classes: np.ndarray, codec: Codec, robots: Iterable[int], config: ServerConfig | None = None,
                 security: Security | None = None, store: ServerStore | None = None, mission_id: bytes | None = None):
        self.map = np.array(classes, dtype=np.int16, copy=True)
        if self.map.shape != tuple(codec.shape):
            raise SemcovError(f"server: map shape {self.map.shape} differs from the codec's {codec.shape}")
        if codec.version == 2 and security is None:
            raise SemcovError("server: wire version 2 needs keys (sharing.auth or --keys)")
        self.codec = codec
        self.v2 = codec.version == 2
        self.base_security = security
        self.security = security
        self.mission_id = mission_id
        self.store = store
        self.seq = 0  # unwrapped server sequence number of the last relayed change
        self.expected = {int(r): 1 for r in robots}  # next uplink seq per robot (in its epoch)
        self.robot_epoch = {r: 0 for r in self.expected}  # v2: latest epoch seen per robot
        self.done_seq: dict[int, int | None] = {r: None for r in self.expected}
        self.held: dict[int, dict[int, tuple[wire.Message, int]]] = {r: {} for r in self.expected}
        self.held_bytes = {r: 0 for r in self.expected}
        config = config or ServerConfig()
        self.hold_limit, self.hold_bytes = config.hold_limit, config.hold_bytes
        self.resync_min_interval_s = config.resync_min_interval_s
        self.last_snapshot = {r: -np.inf for r in self.expected}
        self.last_hello = {r: -np.inf for r in self.expected}
        self.log: list[tuple[int, int, int, np.ndarray, np.ndarray, int]] = []
        self._index: dict[tuple[int, int, int], int] = {}  # (robot, robot epoch, seq) -> position in log
        self.stats = ServerStats()
        self.epoch = config.epoch
        self.resumed = False
        self.repaired: list[str] = []  # what the store's repair dropped or rebuilt
        if store is not None:
            self._recover(store.recover(self.map.size, config.epoch_floor))
        if self.v2:
            if self.mission_id is None:
                self.mission_id = secrets.token_bytes(16)
            self.security = self._keys(base=True).for_mission(self.mission_id)

    def _keys(self, base: bool = False) -> Security:
        """The mission-bound keys (base: the long-term ones of the handshake); v2 only."""
        sec = self.base_security if base else self.security
        if sec is None:
            raise SemcovError("server: wire version 1 carries no keys")
        return sec

    def _recover(self, state: RecoveredState) -> None:
        flat = self.map.reshape(-1)
        for entry in state.log:
            flat[entry[3]] = entry[4]
        self.log = list(state.log)
        self._index = {(e[1], e[5], e[2]): k for k, e in enumerate(self.log)}
        self.seq = state.seq
        self.epoch = state.epoch
        self.resumed = state.resumed
        self.repaired = list(state.repaired)
        self.mission_id = state.mission_id
        for r, (ep, acc, done) in state.robots.items():
            if r in self.expected:
                self.robot_epoch[r], self.expected[r], self.done_seq[r] = ep, acc + 1, done

    # ---- state --------------------------------------------------------------------------------
    def accepted_through(self, robot: int) -> int:
        """Highest in-order uplink sequence number accepted from `robot` (in its current epoch)."""
        return self.expected[robot] - 1

    def is_done(self, robot: int) -> bool:
        """Robot announced DONE and every correction up to its DONE seq is accepted."""
        d = self.done_seq[robot]
        return d is not None and self.accepted_through(robot) >= d

    @property
    def all_done(self) -> bool:
        """Every robot done and no early delta held."""
        return all(self.is_done(r) for r in self.expected) and not any(self.held.values())

    def _record(self, r: int) -> tuple:
        acc = self.accepted_through(r) & 0xFFFF
        if not self.v2:
            return (r, acc)
        return (r, acc, self.robot_epoch[r], wire.ACK_DONE if self.is_done(r) else 0)

    def _down(self, robot: int | None, msg: bytes) -> bytes:
        return self._keys().seal_down(robot, msg) if self.v2 else msg

    def heartbeat(self) -> bytes:
        """ACK to everyone: the latest server seq and every robot's highest accepted seq (v2: its
        epoch and done flag too)."""
        msg = wire.encode_ack(self.seq & 0xFFFF, [self._record(r) for r in sorted(self.expected)],
                              version=self.codec.version, epoch=self.epoch)
        return self._down(None, msg)

    def snapshot(self, robot: int | None = None) -> bytes:
        """SNAPSHOT of the authoritative map at the current server seq (v2: sealed for `robot`)."""
        msg = wire.encode_snapshot(wire.SERVER_ID, self.seq & 0xFFFF, self.map, version=self.codec.version, epoch=self.epoch)
        return self._down(robot, msg)

    def _ack(self, robot: int) -> bytes:
        msg = wire.encode_ack(self.seq & 0xFFFF, [self._record(robot)], version=self.codec.version, epoch=self.epoch)
        return self._down(robot, msg)

    def _reject(self, reason: str) -> list:
        self.stats.reject(reason)
        return []

    # ---- input --------------------------------------------------------------------------------
    def handle(self, data: bytes, now: float | None = None, origin: int | None = None) -> list[tuple[int | None, bytes]]:
        """Process one message from a robot (committed to the store before returning).

        Args:
            data: the message bytes.
            now: seconds on the caller's clock (for the RESYNC rate limit; None: no limit).
            origin: the robot whose uplink key the message arrived on (required for v2: the tag is
                checked under that robot's key and the header's sender must equal it).
        """
        out = self._handle(data, now, origin)
        if self.store is not None:
            self.store.commit()
        return out

    def handle_batch(self, items: Iterable[tuple[int | None, bytes]], now: float | None = None) -> list[tuple[int | None, bytes]]:
        """Process (origin, data) messages in one store transaction; the outputs of all of them are
        returned after the commit (group commit)."""
        out: list[tuple[int | None, bytes]] = []
        for origin, data in items:
            out.extend(self._handle(data, now, origin))
        if self.store is not None:
            self.store.commit()
        return out

    def _handle(self, data: bytes, now: float | None, origin: int | None) -> list[tuple[int | None, bytes]]:
        self.stats.received += 1
        if len(data) > self.codec.max_bytes:
            return self._reject("too_long")
        if self.v2:
            if origin is None or origin not in self.expected:
                return self._reject("unknown_origin")
            if len(data) and data[0] == (wire.HELLO << 4) | 2:
                return self._hello(data, now, origin)
        try:
            msg = verified(self.codec, data, (lambda: self._keys().verify_up(origin, data)) if self.v2 and origin is not None else None)
        except Rejected as e:
            return self._reject(e.reason)
        robot = msg.sender
        if robot not in self.expected:
            return self._reject("unknown_sender")
        if origin is not None and robot != origin:
            return self._reject("sender_mismatch")
        if msg.kind not in wire.DELTA_TYPES and msg.kind not in (wire.RESYNC, wire.DONE):
            return self._reject("not_for_server")
        if self.v2 and not (msg.kind == wire.RESYNC and msg.epoch == 0):  # epoch 0: "which is my epoch?"
            if msg.epoch < self.robot_epoch[robot]:
                self._reject("stale_epoch")
                return [(robot, self._ack(robot))]  # tells a restarted robot which epoch to pass
            if msg.epoch > self.robot_epoch[robot]:
                self._new_robot_epoch(robot, msg.epoch)
        if msg.kind == wire.RESYNC:
            if now is not None and now - self.last_snapshot[robot] < self.resync_min_interval_s:
                return self._reject("rate_limited")
            if now is not None:
                self.last_snapshot[robot] = now
            self.stats.snapshots += 1
            return [(robot, self.snapshot(robot)), (robot, self._ack(robot))]
        if msg.kind == wire.DONE:
            done = unwrap(msg.seq, self.expected[robot])
            if self.done_seq[robot] != done:
                self.done_seq[robot] = max(0, done)
                self._store_robot(robot)
            return [(robot, self._ack(robot))]
        out: list[tuple[int | None, bytes]] = []
        seq = unwrap(msg.seq, self.expected[robot])
        if seq < self.expected[robot]:
            if self.v2 and self._reused(robot, seq, msg):
                # the same (epoch, seq) with other content: a second life reused this epoch; fence
                # it off, so that the robot moves past it and resends (docs/wire_format.md "Epochs")
                self._reject("epoch_reused")
                self._new_robot_epoch(robot, self.robot_epoch[robot] + 1)
                return [(robot, self._ack(robot))]
            self.stats.duplicates += 1
            return [(robot, self._ack(robot))]
        if seq > self.expected[robot]:
            held = self.held[robot]
            if seq not in held:
                cost = len(data) + 256  # the decoded arrays take at most the message's size, plus bookkeeping
                if len(held) >= self.hold_limit or self.held_bytes[robot] + cost > self.hold_bytes:
                    self._reject("hold_full")
                else:
                    held[seq] = (msg, cost)
                    self.held_bytes[robot] += cost
                    self.stats.held += 1
            return [(robot, self._ack(robot))]
        self._accept(robot, seq, msg, out)
        held = self.held[robot]
        while self.expected[robot] in held:
            nxt = self.expected[robot]
            m, cost = held.pop(nxt)
            self.held_bytes[robot] -= cost
            self._accept(robot, nxt, m, out)
        self._store_robot(robot)
        out.append((robot, self._ack(robot)))
        return out

    def _hello(self, data: bytes, now: float | None, origin: int) -> list[tuple[int | None, bytes]]:
        """HELLO under the robot's long-term key: answer MISSION (nonce echoed, the mission id),
        at most once per `resync_min_interval_s` per robot. Nothing of the mission's state changes."""
        try:
            msg = verified(self.codec, data, lambda: self._keys(base=True).verify_hello(origin, data))
        except Rejected as e:
            return self._reject(e.reason)
        if msg.sender != origin:
            return self._reject("sender_mismatch")
        if now is not None and now - self.last_hello[origin] < self.resync_min_interval_s:
            return self._reject("rate_limited")
        if now is not None:
            self.last_hello[origin] = now
        answer = wire.encode_mission(self.seq & 0xFFFF, msg.nonce, self._keys().mission_id or b"", epoch=self.epoch)
        return [(origin, self._keys(base=True).seal_mission(origin, answer))]

    def _reused(self, robot: int, seq: int, msg: wire.Message) -> bool:
        k = self._index.get((robot, self.robot_epoch[robot], seq))
        if k is None:
            return False
        entry = self.log[k]
        return not (np.array_equal(entry[3], msg.cells.astype(np.int64)) and np.array_equal(entry[4], msg.classes.astype(np.int16)))

    def _new_robot_epoch(self, robot: int, epoch: int) -> None:
        """A new incarnation of `robot`: its numbering restarts at 1; early deltas and DONE of the
        old one are dropped (its accepted corrections stay in the map and the log)."""
        self.robot_epoch[robot] = epoch
        self.expected[robot] = 1
        self.done_seq[robot] = None
        self.held[robot].clear()
        self.held_bytes[robot] = 0
        self._store_robot(robot)

    def _store_robot(self, robot: int) -> None:
        if self.store is not None:
            self.store.record_robot(robot, self.robot_epoch[robot], self.accepted_through(robot), self.done_seq[robot])

    def _accept(self, robot: int, seq: int, msg: wire.Message, out: list) -> None:
        self.expected[robot] = seq + 1
        self.stats.accepted += 1
        flat = self.map.reshape(-1)
        cells = msg.cells.astype(np.int64)
        changed = flat[cells] != msg.classes
        entry = (self.seq + (1 if changed.any() else 0), robot, seq, cells, msg.classes.astype(np.int16), self.robot_epoch[robot])
        self._index[(robot, entry[5], seq)] = len(self.log)
        self.log.append(entry)
        if changed.any():
            cells, classes = cells[changed], msg.classes[changed]
            flat[cells] = classes
            self.stats.cells_changed += int(changed.sum())
            self.seq += 1
            out.append((None, self._down(None, self.codec.relay(self.seq, cells, classes, self.epoch))))
        if self.store is not None:
            self.store.record_accept(entry[0], robot, entry[5], seq, entry[3], entry[4])
