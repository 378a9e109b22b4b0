"""Consistency protocol between the edge map server and the robots, independent of the transport.

Uplink (robot -> server): each robot numbers its corrections 1, 2, 3, ... (16-bit on the wire,
unwrapped here with serial-number arithmetic). The server applies a robot's deltas exactly once
and in order: an old sequence number is a duplicate (re-acknowledged, not applied again), a future
one is held until the gap fills. Robots retransmit a correction until it is acknowledged, so an
accepted correction is never lost and a lost one is eventually accepted.

Downlink (server -> robots): every accepted change is relayed as a DELTA from the server with the
server's own sequence number. A robot applies relays in order; a gap that persists (seen from a
held-back future relay, or from a heartbeat ACK announcing a newer server sequence number) makes it
send RESYNC, answered with a SNAPSHOT of the authoritative map.

A robot's local map is the server's map as far as it has received it, overlaid with its own
corrections that the server has not yet confirmed; a correction leaves the overlay once it is
acknowledged and the robot's view has caught up with the server sequence number of that
acknowledgement. When faults stop, every local map therefore converges to the server's.

Version 2 (`Codec(version=2)`, with a `semcov.sharing.auth.Security`) adds, per docs/wire_format.md:

- epochs: every server start takes a new server epoch (from its `ServerStore`), every robot process
  a new robot epoch; robot sequence numbers count from 1 within an epoch. The server keeps each
  robot's latest epoch, drops messages of older ones (`stale_epoch`) and answers them with an ACK
  naming the current epoch, so a robot that restarted without its state file moves past it. A robot
  that sees a new server epoch drops held relays, asks for a snapshot and retransmits at once.
- authentication: a message is decoded only after its tag checks under the key of the link it came
  on, and its header sender must be that link's robot; every rejection is counted with its reason.
- mission identity: keys are derived per mission id (`semcov.sharing.auth.mission_keyring`); a
  robot learns the id with HELLO (a fresh nonce), answered by MISSION on its own key; it accepts a
  SNAPSHOT, and its own ACK record, only under its own key, never the broadcast key.
- bounds: a message longer than the longest valid one for the grid is dropped before anything else;
  early deltas and relays are held up to `hold_bytes` per robot; RESYNC is answered at most once per
  `resync_min_interval_s` per robot; DONE carries the robot's last correction number, and a robot is
  flagged done in heartbeats only once all its corrections are accepted.
"""

from __future__ import annotations

import secrets
from collections import Counter
from dataclasses import dataclass, field
from functools import cached_property
from typing import Iterable

import numpy as np

from semcov.core.errors import SemcovError
from semcov.sharing import wire


def unwrap(seq16: int, reference: int) -> int:
    """The unwrapped sequence number closest to `reference` whose low 16 bits are `seq16`."""
    return int(reference) + wire.seq_diff(seq16, int(reference) & 0xFFFF)


@dataclass(frozen=True)
class Codec:
    """What both ends agree on: grid shape, class table, delta encoding and header version.

    Attributes:
        shape: (rows, cols) of the grid.
        num_classes: class-table size K (ids 0..K-1, 1..255).
        classes: the ids of the class table (None: all of 0..K-1); the decoder rejects any other.
        encoding: "delta" (DELTA / DELTA_WIDE) or "compact" (DELTA_COMPACT).
        version: 1 (4-byte header, no tag) or 2 (epoch + 16-byte tag); the decoder accepts only it.
    """

    shape: tuple[int, int]
    num_classes: int = 10
    classes: frozenset[int] | None = None
    encoding: str = "delta"  # "delta" (DELTA / DELTA_WIDE) or "compact" (DELTA_COMPACT)
    version: int = 1

    def __post_init__(self) -> None:
        if self.encoding not in ("delta", "compact"):
            raise SemcovError(f"sharing.encoding: expected 'delta' or 'compact', got {self.encoding!r}")
        wire.check_shape(self.shape)
        wire.class_table(self.classes, self.num_classes)  # SemcovError for a bad table
        if self.version not in wire.VERSIONS:
            raise SemcovError(f"sharing: wire version {self.version!r} unsupported; expected 1 or 2")

    @property
    def n_cells(self) -> int:
        """rows * cols."""
        return self.shape[0] * self.shape[1]

    @cached_property
    def max_bytes(self) -> int:
        """Longest valid message of any type on this grid (bytes)."""
        return wire.max_any_message_bytes(self.shape, self.num_classes, self.version)

    def delta(self, sender: int, seq: int, cells: np.ndarray, classes: np.ndarray, epoch: int = 0) -> bytes:
        """Encode a delta in the agreed encoding (v2: unsealed, with `epoch` in the header)."""
        kw = {"version": self.version, "epoch": epoch}
        if self.encoding == "compact":
            return wire.encode_compact(sender, seq & 0xFFFF, cells, classes, self.n_cells, self.num_classes, **kw)
        return wire.encode_delta(sender, seq & 0xFFFF, cells, classes, self.n_cells, **kw)

    def relay(self, seq: int, cells: np.ndarray, classes: np.ndarray, epoch: int = 0) -> bytes:
        """A server relay of records taken from an accepted (decoded, hence valid) delta."""
        if self.encoding == "compact":
            return wire.encode_compact(wire.SERVER_ID, seq & 0xFFFF, cells, classes, self.n_cells, self.num_classes,
                                       version=self.version, epoch=epoch)
        return wire.encode_validated_delta(wire.SERVER_ID, seq & 0xFFFF, cells, classes, self.n_cells, version=self.version, epoch=epoch)

    def decode(self, data: bytes) -> wire.Message:
        """Decode and validate against the grid, the class table and the version."""
        return wire.decode(data, self.shape, self.classes, self.num_classes, self.version)


def world_codec(world, version: int = 1, encoding: str | None = None) -> Codec:
    """The codec of a loaded world: its grid, its class table (sparse tables enforced) and encoding."""
    return Codec(tuple(world.grid.shape), world.taxonomy.num_classes, frozenset(world.taxonomy.ids),
                 encoding or world.sharing.encoding, version)


@dataclass
class ServerStats:
    """Counters of the edge server; `rejections` counts every rejected message by reason."""

    received: int = 0
    rejected: int = 0
    duplicates: int = 0
    held: int = 0
    accepted: int = 0
    cells_changed: int = 0
    snapshots: int = 0
    rejections: Counter = field(default_factory=Counter)


class MapServer:
    """The edge map server: the authoritative map and the per-robot acceptance state.

    `handle` takes one incoming message and returns the messages to send as (destination, bytes)
    pairs, destination a robot id or None for every robot. Accepted corrections are appended to
    `log` as (server seq, robot id, robot seq, cells, classes, robot epoch) and are never discarded.

    Args:
        classes: (rows, cols) initial map.
        codec: grid, class table, encoding and version.
        robots: robot ids.
        hold_limit: early deltas held per robot (count); hold_bytes: and in bytes.
        security: v2 keys (`semcov.sharing.auth.Security`); required for version 2.
        store: `semcov.sharing.store.ServerStore`; the server resumes from it and commits every
            batch before returning its ACKs and relays.
        resync_min_interval_s: RESYNC answers per robot at most once in this many seconds (of the
            `now` passed to `handle`; without `now` no rate limit applies).
        epoch: server epoch when there is no store (v2).
        epoch_floor: with a store, the least new epoch (default: UNIX seconds; see `ServerStore.recover`).
        mission_id: v2, the 16-byte mission id when there is no store (default: 16 random bytes);
            with a store, the one its mission recorded. Every message but HELLO / MISSION is
            authenticated under keys derived from it (`semcov.sharing.auth.mission_keyring`).
    """

    def __init__(self, classes: np.ndarray, codec: Codec, robots: Iterable[int], hold_limit: int = 4096,
                 hold_bytes: int = 1 << 20, security=None, store=None, resync_min_interval_s: float = 1.0, epoch: int = 1,
                 epoch_floor: int | None = None, mission_id: bytes | None = None):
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
        self.hold_limit, self.hold_bytes = hold_limit, hold_bytes
        self.resync_min_interval_s = resync_min_interval_s
        self.last_snapshot = {r: -np.inf for r in self.expected}
        self.last_hello = {r: -np.inf for r in self.expected}
        self.log: list[tuple[int, int, int, np.ndarray, np.ndarray, int]] = []
        self._index: dict[tuple[int, int, int], int] = {}  # (robot, robot epoch, seq) -> position in log
        self.stats = ServerStats()
        self.epoch = epoch
        self.resumed = False
        self.repaired: list[str] = []  # what the store's repair dropped or rebuilt
        if store is not None:
            self._recover(store.recover(self.map.size, epoch_floor))
        if self.v2:
            if self.mission_id is None:
                self.mission_id = secrets.token_bytes(16)
            self.security = security.for_mission(self.mission_id)

    def _recover(self, state) -> None:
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
        return self.security.seal_down(robot, msg) if self.v2 else msg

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
        self.stats.rejected += 1
        self.stats.rejections[reason] += 1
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
                self.security.verify_up(origin, data)
            except SemcovError:
                return self._reject("bad_tag")
        try:
            msg = self.codec.decode(data)
        except SemcovError:
            return self._reject("malformed")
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
            self.base_security.verify_hello(origin, data)
        except SemcovError:
            return self._reject("bad_tag")
        try:
            msg = self.codec.decode(data)
        except SemcovError:
            return self._reject("malformed")
        if msg.sender != origin:
            return self._reject("sender_mismatch")
        if now is not None and now - self.last_hello[origin] < self.resync_min_interval_s:
            return self._reject("rate_limited")
        if now is not None:
            self.last_hello[origin] = now
        answer = wire.encode_mission(self.seq & 0xFFFF, msg.nonce, self.mission_id, epoch=self.epoch)
        return [(origin, self.base_security.seal_mission(origin, answer))]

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


@dataclass
class RobotStats:
    """Counters of one robot's sharing endpoint; `rejections` counts rejected messages by reason."""

    corrections: int = 0
    cells_corrected: int = 0
    retransmissions: int = 0
    relays_applied: int = 0
    duplicates: int = 0
    resyncs: int = 0
    snapshots: int = 0
    rejected: int = 0
    epoch_changes: int = 0
    server_epochs: int = 0
    hellos: int = 0
    missions: int = 0
    rejections: Counter = field(default_factory=Counter)


@dataclass
class _Pending:
    cells: np.ndarray
    classes: np.ndarray
    sent_at: float
    rto: float = 1.0
    acked: bool = False


class RobotEndpoint:
    """A robot's side of the protocol: its local map, outgoing corrections, incoming relays.

    Times are seconds on the caller's clock (simulated or wall). `local` is the map the robot plans
    on; `view` is the server's map as far as this robot has received it.

    Args:
        robot_id: 0..254.
        classes: (rows, cols) initial map.
        codec: grid, class table, encoding and version.
        rto_s: first retransmission timeout (s); gap_timeout_s: a downlink gap older than this
            triggers RESYNC (s); resync_interval_s: at most one RESYNC per this many seconds.
        security: v2 keys; epoch: this incarnation's robot epoch (v2, >= 1; a restarted process
            must use a larger one, e.g. from the agent's state file); None: ask the server (a
            RESYNC of epoch 0) and take the epoch after the one it records; corrections made
            before the answer are sent once it arrives.
        hold_bytes: bytes of early relays held.
        mission_id: v2, the mission's 16-byte id if known; None (default): learn it with HELLO
            (sent every `resync_interval_s` until a MISSION answer echoes its nonce; corrections
            made before are sent once it arrives).
        silence_s: v2, after this many seconds without a verified server message the robot asks
            HELLO again (a server that started another mission is detected so: `state_lost`).
    """

    def __init__(
        self,
        robot_id: int,
        classes: np.ndarray,
        codec: Codec,
        rto_s: float = 1.0,
        gap_timeout_s: float = 0.5,
        resync_interval_s: float = 2.0,
        security=None,
        epoch: int = 1,
        hold_bytes: int = 1 << 20,
        mission_id: bytes | None = None,
        silence_s: float = 5.0,
    ):
        if not 0 <= robot_id <= 254:
            raise SemcovError(f"robot id {robot_id} out of range; expected 0..254 (255 is the server)")
        if codec.version == 2 and security is None:
            raise SemcovError("robot: wire version 2 needs keys (sharing.auth or --keys)")
        if epoch is None and codec.version != 2:
            raise SemcovError("robot: learning the epoch from the server needs wire version 2")
        if epoch is not None and not 1 <= int(epoch) <= 0xFFFFFFFF:
            raise SemcovError(f"robot: epoch {epoch} out of range; expected 1..4294967295 (None: learn it from the server)")
        self.id = robot_id
        self.codec = codec
        self.v2 = codec.version == 2
        self.base_security = security
        self.security = None if not self.v2 else (security.for_mission(mission_id) if mission_id is not None else None)
        self.mission_id = None if mission_id is None else bytes(mission_id)
        self.nonces: list[bytes] = []  # HELLO nonces not answered yet (newest last)
        self.last_hello = -np.inf
        self.last_heard: float | None = None  # time of the last verified server message
        self.silence_s = silence_s
        self.epoch = 0 if epoch is None else int(epoch)  # 0: not known yet (asked with RESYNC)
        self.view = np.array(classes, dtype=np.int16, copy=True)
        self.local = self.view.copy()
        self.down = 0  # unwrapped server seq applied in order
        self.held: dict[int, wire.Message] = {}
        self.held_bytes = 0
        self.hold_bytes = hold_bytes
        self.next_seq = 1
        self.pending: dict[int, _Pending] = {}
        self.barriers: list[tuple[int, int]] = []  # (acked robot seq, server seq to reach)
        self.confirmed: list[tuple[int, np.ndarray, np.ndarray]] = []  # (server seq to reach, cells, classes) of a past epoch
        self.acked = 0
        self.gap_since: float | None = None
        self.server_ahead = 0  # newest server seq announced by an ACK
        self.last_resync = -np.inf
        self.rto_s, self.gap_timeout_s, self.resync_interval_s = rto_s, gap_timeout_s, resync_interval_s
        self.stats = RobotStats()
        # v2
        self.server_epoch = 0  # latest server epoch seen (0: none yet)
        self.acked_server_epoch = 0  # server epoch of the ACK that gave `acked`
        self.need_snapshot = self.v2  # a new incarnation (or a new server epoch) asks for the map
        self.team_done: dict[int, bool] = {}  # from the latest heartbeat
        self.state_lost: list[str] = []  # evidence that the server lost accepted state
        self.notes: list[str] = []  # epoch changes forced by what the server reported
        self.history: dict | None = None  # set to {} to record (epoch, seq) -> (cells, classes) of every delta sent (checks)

    def _up(self, msg: bytes) -> bytes:
        return self.security.seal_up(self.id, msg) if self.v2 else msg

    @property
    def ready(self) -> bool:
        """Can send corrections: v1, or v2 with a mission id and an epoch."""
        return not self.v2 or (self.security is not None and self.epoch != 0)

    def hello_message(self, now: float) -> bytes:
        """A HELLO now (v2): asks the server for its mission id with a fresh nonce."""
        nonce = secrets.token_bytes(wire.NONCE_BYTES)
        self.nonces = (self.nonces + [nonce])[-4:]
        self.last_hello = now
        self.stats.hellos += 1
        return self.base_security.seal_hello(self.id, wire.encode_hello(self.id, nonce, epoch=self.epoch))

    def _reject(self, reason: str) -> np.ndarray:
        self.stats.rejected += 1
        self.stats.rejections[reason] += 1
        return np.zeros(0, dtype=np.int64)

    # ---- outgoing -----------------------------------------------------------------------------
    def _delta(self, seq: int, cells: np.ndarray, classes: np.ndarray) -> bytes:
        if not self.ready:
            return b""  # no mission id or epoch yet: kept pending, sent once the server's answers give them
        if self.history is not None:
            self.history[(self.epoch, seq)] = (cells, classes)
        return self._up(self.codec.delta(self.id, seq, cells, classes, self.epoch))

    def correct(self, cells: np.ndarray, classes: np.ndarray, now: float) -> bytes:
        """Record a local correction (cells now observed as `classes`) and return its DELTA
        (b"" while a v2 robot still waits for its epoch: `due` sends it later)."""
        cells = np.asarray(cells, dtype=np.int64)
        classes = np.asarray(classes, dtype=np.int16)
        seq = self.next_seq
        self.next_seq += 1
        self.pending[seq] = _Pending(cells.copy(), classes.copy(), now if self.ready else -np.inf, self.rto_s)
        self.local.reshape(-1)[cells] = classes
        self.stats.corrections += 1
        self.stats.cells_corrected += int(cells.size)
        return self._delta(seq, cells, classes)

    def done_message(self) -> bytes:
        """DONE (v2): this robot finished; carries its last correction number in this epoch."""
        if not self.v2:
            raise SemcovError("robot: DONE exists in wire version 2 only")
        if not self.ready:
            return b""
        return self._up(wire.encode_done(self.id, (self.next_seq - 1) & 0xFFFF, epoch=self.epoch))

    def resync_message(self, now: float) -> bytes:
        """A RESYNC now (counts against the resync interval)."""
        self.last_resync = now
        self.stats.resyncs += 1
        return self._up(wire.encode_resync(self.id, self.down & 0xFFFF, version=self.codec.version, epoch=self.epoch))

    def due(self, now: float) -> list[bytes]:
        """Retransmissions of unacknowledged corrections whose timeout ran out (the timeout of a
        correction doubles with each retransmission, up to 8 x rto_s), and a RESYNC if a downlink
        gap has lasted longer than the gap timeout (v2: or a snapshot is needed after a new
        incarnation or server epoch)."""
        out = []
        if self.v2:
            silent = self.last_heard is not None and now - self.last_heard >= self.silence_s
            if (self.security is None or silent) and now - self.last_hello >= self.resync_interval_s:
                out.append(self.hello_message(now))
            if self.security is None:
                return out
        for seq, p in self.pending.items():
            if self.v2 and self.epoch == 0:
                break
            if not p.acked and now - p.sent_at >= p.rto:
                p.sent_at = now
                p.rto = min(2.0 * p.rto, 8.0 * self.rto_s)
                self.stats.retransmissions += 1
                out.append(self._delta(seq, p.cells, p.classes))
        if self.server_ahead > self.down and self.gap_since is None:
            self.gap_since = now
        gap = self.gap_since is not None and now - self.gap_since >= self.gap_timeout_s
        if (gap or self.need_snapshot) and now - self.last_resync >= self.resync_interval_s:
            out.append(self.resync_message(now))
        return out

    # ---- incoming -----------------------------------------------------------------------------
    def receive(self, data: bytes, now: float, broadcast: bool | None = None) -> np.ndarray:
        """Integrate one message from the server; returns the flat cells whose local class changed.

        `broadcast` (v2): whether it came on the broadcast key (True), this robot's own key (False)
        or either (None); the tag is checked under that key before anything is decoded."""
        if len(data) > self.codec.max_bytes:
            return self._reject("too_long")
        via_bcast = False
        if self.v2:
            if len(data) and data[0] == (wire.MISSION << 4) | 2:
                return self._on_mission(data, now, broadcast)
            if self.security is None:
                return self._reject("no_mission")
            try:
                via_bcast = self.security.verify_down(self.id, data, broadcast)
            except SemcovError:
                return self._reject("bad_tag")
        try:
            msg = self.codec.decode(data)
        except SemcovError:
            return self._reject("malformed")
        if msg.sender != wire.SERVER_ID:
            return self._reject("not_from_server")
        if msg.kind not in wire.DELTA_TYPES and msg.kind not in (wire.SNAPSHOT, wire.ACK):
            return self._reject("not_for_robot")
        if via_bcast and msg.kind == wire.SNAPSHOT:
            # the server sends snapshots under the recipient's own key only: one under the
            # broadcast key, which every robot holds, can only be a robot's forgery
            return self._reject("snapshot_on_broadcast")
        if self.v2:
            self.last_heard = now
            if msg.epoch < self.server_epoch:
                return self._reject("stale_epoch")
            if msg.epoch > self.server_epoch:
                self._new_server_epoch(msg.epoch, now)
        before = self.local.copy()
        touched: list[np.ndarray] = []
        if msg.kind in wire.DELTA_TYPES:
            seq = unwrap(msg.seq, self.down)
            if seq <= self.down or seq in self.held:
                self.stats.duplicates += 1
            elif seq > self.down + 1 and self.held_bytes + msg.cells.nbytes + msg.classes.nbytes + 256 > self.hold_bytes:
                self._reject("hold_full")
            else:
                self.held[seq] = msg
                self.held_bytes += msg.cells.nbytes + msg.classes.nbytes + 256
                # while a snapshot is awaited, relays wait for it: applied now they could run ahead of
                # a snapshot taken before them and make it look as if the server had lost state
                while self.down + 1 in self.held and not self.need_snapshot:
                    m = self._pop_held(self.down + 1)
                    self.view.reshape(-1)[m.cells] = m.classes
                    self.down += 1
                    self.stats.relays_applied += 1
                    touched.append(m.cells.astype(np.int64))
        elif msg.kind == wire.SNAPSHOT:
            seq = unwrap(msg.seq, self.down)
            self.stats.snapshots += 1
            if seq >= self.down or self.need_snapshot:
                if seq < self.down:
                    self.state_lost.append(f"server epoch {self.server_epoch}: snapshot at relay {seq} is behind relay {self.down} already applied")
                self.need_snapshot = False
                self.view = msg.classes.astype(np.int16).copy()
                self.down = seq
                # the snapshot is the server's word on its head: a newer head claimed by a
                # broadcast heartbeat (forgeable by any robot) is believed again only when repeated
                self.server_ahead = min(self.server_ahead, seq)
                for s in [s for s in self.held if s <= seq]:
                    self._pop_held(s)
                while self.down + 1 in self.held:
                    m = self._pop_held(self.down + 1)
                    self.view.reshape(-1)[m.cells] = m.classes
                    self.down += 1
                touched.append(np.arange(self.codec.n_cells))
        else:  # ACK
            self._on_ack(msg, unicast=not via_bcast)
        # gap bookkeeping
        if self.held or self.server_ahead > self.down:
            if self.gap_since is None:
                self.gap_since = now
        else:
            self.gap_since = None
        touched.extend(self._release())
        if not touched:
            return np.zeros(0, dtype=np.int64)
        cells = np.unique(np.concatenate(touched))
        self._refresh(cells)
        return cells[before.reshape(-1)[cells] != self.local.reshape(-1)[cells]]

    def _pop_held(self, seq: int) -> wire.Message:
        m = self.held.pop(seq)
        self.held_bytes -= m.cells.nbytes + m.classes.nbytes + 256
        return m

    def _on_ack(self, msg: wire.Message, unicast: bool = True) -> None:
        """An ACK: the server's head, every robot's done flag; this robot's own record only from a
        unicast ACK (v2: under this robot's own key, which no other robot holds), so that no robot
        can acknowledge another's corrections with a forged heartbeat."""
        head = unwrap(msg.seq, self.down)
        self.server_ahead = max(self.server_ahead, head)
        for k, (robot, acked16) in enumerate(msg.acks):
            if self.v2:
                self.team_done[robot] = bool(msg.ack_flags[k] & wire.ACK_DONE)
            if robot != self.id or (self.v2 and not unicast):
                continue
            if self.v2:
                r_epoch = msg.ack_epochs[k]
                if self.epoch == 0:  # the answer to our epoch-0 RESYNC: take the next epoch
                    self._new_own_epoch(r_epoch + 1)
                    continue
                if r_epoch > self.epoch:  # a later incarnation, or an epoch the server fenced off
                    self._new_own_epoch(r_epoch + 1, forget_acks=True)
                    continue
                if r_epoch < self.epoch:  # the server has not seen this incarnation yet
                    continue
                if unwrap(acked16, self.acked) > self.next_seq - 1:
                    # more acknowledged than this incarnation ever sent: an earlier life used this
                    # epoch too; none of our acknowledgements can be trusted, start a new epoch
                    self.notes.append(f"epoch {self.epoch} was used before (server acknowledges {unwrap(acked16, self.acked)}, "
                                      f"this incarnation sent {self.next_seq - 1}); moved to {self.epoch + 1}")
                    self._new_own_epoch(self.epoch + 1, forget_acks=True)
                    continue
            acked = unwrap(acked16, self.acked)
            if self.v2 and msg.epoch > self.acked_server_epoch:
                if self.acked_server_epoch and acked < self.acked:
                    self.state_lost.append(
                        f"server epoch {msg.epoch} acknowledges correction {acked} of robot epoch {self.epoch}; "
                        f"server epoch {self.acked_server_epoch} had acknowledged {self.acked}")
                self.acked_server_epoch = msg.epoch
            if acked > self.acked:
                self.acked = acked
                self.barriers.append((acked, head))
            for s, p in self.pending.items():
                if s <= self.acked:
                    p.acked = True

    def _on_mission(self, data: bytes, now: float, broadcast: bool | None) -> np.ndarray:
        """MISSION: the server's answer to one of our HELLOs (its nonce), under this robot's
        long-term key on its own key expression. A first answer binds the endpoint to the mission;
        one naming another mission than the bound one means the server lost this mission
        (`state_lost` if it had acknowledged anything): every correction is sent again in the new
        one."""
        if broadcast is True:
            return self._reject("bad_tag")
        try:
            self.base_security.verify_mission(self.id, data)
            msg = self.codec.decode(data)
        except SemcovError:
            return self._reject("bad_tag")
        if msg.nonce not in self.nonces:
            return self._reject("stale_mission")  # an answer to a HELLO we did not send now: a replay
        self.nonces = []
        self.last_heard = now
        if msg.mission == self.mission_id:
            return np.zeros(0, dtype=np.int64)
        if self.mission_id is not None:
            if self.acked or self.confirmed or any(p.acked for p in self.pending.values()):
                self.state_lost.append(f"the server now runs mission {msg.mission.hex()[:8]}, not {self.mission_id.hex()[:8]}: "
                                       f"the corrections it acknowledged in that mission are gone")
            redo = [(c, k) for _, c, k in self.confirmed] + [(self.pending[s].cells, self.pending[s].classes) for s in sorted(self.pending)]
            self.pending = {j + 1: _Pending(c, k, -np.inf, self.rto_s) for j, (c, k) in enumerate(redo)}
            self.next_seq = len(self.pending) + 1
            self.confirmed, self.barriers, self.acked, self.acked_server_epoch = [], [], 0, 0
            self.server_epoch, self.server_ahead = 0, 0
            for s in list(self.held):
                self._pop_held(s)
        self.mission_id = msg.mission
        self.security = self.base_security.for_mission(msg.mission)
        self.stats.missions += 1
        self.need_snapshot = True
        self.last_resync = -np.inf
        for p in self.pending.values():
            p.sent_at, p.rto = -np.inf, self.rto_s
        return np.zeros(0, dtype=np.int64)

    def _new_server_epoch(self, epoch: int, now: float) -> None:
        """The server restarted (or this is the first message from it): drop early relays, ask for
        a snapshot and retransmit every unacknowledged correction at the next `due`."""
        first = self.server_epoch == 0
        self.server_epoch = epoch
        self.stats.server_epochs += 1
        for s in list(self.held):
            self._pop_held(s)
        self.need_snapshot = True
        if not first:
            self.last_resync = -np.inf
            self.gap_since = None
        for p in self.pending.values():
            if not p.acked:
                p.sent_at, p.rto = -np.inf, self.rto_s

    def _new_own_epoch(self, epoch: int, forget_acks: bool = False) -> None:
        """Move this robot to `epoch`: unacknowledged corrections are renumbered from 1 and sent at
        the next `due`; acknowledged ones stay in the overlay until the view reaches their relay
        (forget_acks: every correction counts as unacknowledged)."""
        if epoch > 0xFFFFFFFF:
            raise SemcovError("robot: epoch space exhausted")
        if forget_acks:
            for p in self.pending.values():
                p.acked = False
            self.barriers = []
        self.epoch = epoch
        self.stats.epoch_changes += 1
        heads = {}
        for acked, head in self.barriers:
            for s in self.pending:
                if s <= acked:
                    heads[s] = min(heads.get(s, head), head)
        keep = {}
        for s in sorted(self.pending):
            p = self.pending[s]
            if p.acked:
                self.confirmed.append((heads.get(s, self.down), p.cells, p.classes))
            else:
                p.sent_at, p.rto = -np.inf, self.rto_s
                keep[len(keep) + 1] = p
        self.pending = keep
        self.next_seq = len(keep) + 1
        if self.need_snapshot:
            self.last_resync = -np.inf
        self.barriers = []
        self.acked = 0
        self.acked_server_epoch = 0

    def _release(self) -> list[np.ndarray]:
        """Drop acknowledged corrections whose server sequence number the view has reached."""
        freed: list[np.ndarray] = []
        keep = []
        for acked, head in self.barriers:
            if self.down >= head:
                for s in [s for s in self.pending if s <= acked]:
                    freed.append(self.pending.pop(s).cells)
            else:
                keep.append((acked, head))
        self.barriers = keep
        if self.confirmed:
            freed.extend(c for h, c, _ in self.confirmed if self.down >= h)
            self.confirmed = [e for e in self.confirmed if self.down < e[0]]
        return freed

    def _refresh(self, cells: np.ndarray) -> None:
        """local[cells] = view[cells] overlaid with the pending corrections, in sequence order."""
        flat_local, flat_view = self.local.reshape(-1), self.view.reshape(-1)
        flat_local[cells] = flat_view[cells]
        if self.pending or self.confirmed:
            mark = np.zeros(self.codec.n_cells, dtype=bool)
            mark[cells] = True
            overlay = [(c, k) for _, c, k in self.confirmed] + [(self.pending[s].cells, self.pending[s].classes) for s in sorted(self.pending)]
            for c, k in overlay:
                sel = mark[c]
                flat_local[c[sel]] = k[sel]

    @property
    def settled(self) -> bool:
        """No correction in flight, no gap: local equals the server's map as received."""
        return (not self.pending and not self.confirmed and not self.held and self.server_ahead <= self.down
                and not (self.v2 and (self.need_snapshot or self.security is None)))

    def team_finished(self, robots: Iterable[int]) -> bool:
        """v2: the latest heartbeat flags every robot of `robots` done."""
        return all(self.team_done.get(r, False) for r in robots)
