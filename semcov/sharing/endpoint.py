"""A robot's side of the sharing protocol (`semcov.sharing.sync` describes the protocol): its
local map, its corrections until acknowledged, the server's relays applied in order, snapshots,
epochs and the HELLO / MISSION handshake."""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from semcov.core.errors import SemcovError
from semcov.sharing import wire
from semcov.sharing.auth import Security
from semcov.sharing.codec import Codec, Rejected, unwrap, verified
from semcov.sharing.stats import RobotStats


@dataclass(frozen=True)
class EndpointConfig:
    """Timing (seconds on the caller's clock) and the hold limit of a `RobotEndpoint`.

    Attributes:
        rto_s: first retransmission timeout; gap_timeout_s: a downlink gap older than this
            triggers RESYNC; resync_interval_s: at most one RESYNC (and HELLO) per this many seconds.
        silence_s: v2, after this many seconds without a verified server message the robot asks
            HELLO again (a server that started another mission is detected so: `state_lost`).
        hold_bytes: bytes of early relays held.
    """

    rto_s: float = 1.0
    gap_timeout_s: float = 0.5
    resync_interval_s: float = 2.0
    silence_s: float = 5.0
    hold_bytes: int = 1 << 20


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
        config: timing and the hold limit (`EndpointConfig`; default: its defaults).
        security: v2 keys; epoch: this incarnation's robot epoch (v2, >= 1; a restarted process
            must use a larger one, e.g. from the agent's state file); None: ask the server (a
            RESYNC of epoch 0) and take the epoch after the one it records; corrections made
            before the answer are sent once it arrives.
        mission_id: v2, the mission's 16-byte id if known; None (default): learn it with HELLO
            (sent every `resync_interval_s` until a MISSION answer echoes its nonce; corrections
            made before are sent once it arrives).
    """

    def __init__(self, robot_id: int, classes: np.ndarray, codec: Codec, config: EndpointConfig | None = None,
                 security: Security | None = None, epoch: int | None = 1, mission_id: bytes | None = None):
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
        self.security = None if security is None or mission_id is None or not self.v2 else security.for_mission(mission_id)
        self.mission_id = None if mission_id is None else bytes(mission_id)
        self.nonces: list[bytes] = []  # HELLO nonces not answered yet (newest last)
        self.last_hello = -np.inf
        self.last_heard: float | None = None  # time of the last verified server message
        config = config or EndpointConfig()
        self.silence_s = config.silence_s
        self.epoch = 0 if epoch is None else int(epoch)  # 0: not known yet (asked with RESYNC)
        self.view = np.array(classes, dtype=np.int16, copy=True)
        self.local = self.view.copy()
        self.down = 0  # unwrapped server seq applied in order
        self.held: dict[int, wire.Message] = {}
        self.held_bytes = 0
        self.hold_bytes = config.hold_bytes
        self.next_seq = 1
        self.pending: dict[int, _Pending] = {}
        self.barriers: list[tuple[int, int]] = []  # (acked robot seq, server seq to reach)
        self.confirmed: list[tuple[int, np.ndarray, np.ndarray]] = []  # (server seq to reach, cells, classes) of a past epoch
        self.acked = 0
        self.gap_since: float | None = None
        self.server_ahead = 0  # newest server seq announced by an ACK
        self.last_resync = -np.inf
        self.rto_s, self.gap_timeout_s, self.resync_interval_s = config.rto_s, config.gap_timeout_s, config.resync_interval_s
        self.stats = RobotStats()
        # v2
        self.server_epoch = 0  # latest server epoch seen (0: none yet)
        self.acked_server_epoch = 0  # server epoch of the ACK that gave `acked`
        self.need_snapshot = self.v2  # a new incarnation (or a new server epoch) asks for the map
        self.team_done: dict[int, bool] = {}  # from the latest heartbeat
        self.state_lost: list[str] = []  # evidence that the server lost accepted state
        self.notes: list[str] = []  # epoch changes forced by what the server reported
        self.history: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] | None = None  # set to {} to record (epoch, seq) -> (cells, classes) of every delta sent (checks)

    def _up(self, msg: bytes) -> bytes:
        return self._keys().seal_up(self.id, msg) if self.v2 else msg

    def _keys(self, base: bool = False) -> Security:
        """The mission-bound keys (base: the long-term ones of the handshake); v2 only."""
        sec = self.base_security if base else self.security
        if sec is None:
            raise SemcovError("robot: no keys for this message (wire version 1, or no mission id yet)")
        return sec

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
        return self._keys(base=True).seal_hello(self.id, wire.encode_hello(self.id, nonce, epoch=self.epoch))

    def _reject(self, reason: str) -> np.ndarray:
        self.stats.reject(reason)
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
        or either (None); the tag (on the broadcast key: the server's signature) is checked before
        anything is decoded."""
        if len(data) > self.codec.max_bytes:
            return self._reject("too_long")
        security = self.security
        if self.v2:
            if len(data) and data[0] == (wire.MISSION << 4) | 2:
                return self._on_mission(data, now, broadcast)
            if security is None:
                return self._reject("no_mission")
        try:
            msg = verified(self.codec, data, (lambda: security.verify_down(self.id, data, broadcast)) if security is not None else None)
        except Rejected as e:
            return self._reject(e.reason)
        via_bcast = len(msg.tag) == wire.SIGNATURE_BYTES  # under the server's signature, not this robot's key
        if msg.sender != wire.SERVER_ID:
            return self._reject("not_from_server")
        if msg.kind not in wire.DELTA_TYPES and msg.kind not in (wire.SNAPSHOT, wire.ACK):
            return self._reject("not_for_robot")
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
                # the snapshot is the server's word on its head: a newer head claimed by an
                # earlier heartbeat is believed again only when a heartbeat repeats it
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
            self._keys(base=True).verify_mission(self.id, data)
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
        self.security = self._keys(base=True).for_mission(msg.mission)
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
        heads: dict[int, int] = {}
        for acked, head in self.barriers:
            for s in self.pending:
                if s <= acked:
                    heads[s] = min(heads.get(s, head), head)
        keep: dict[int, _Pending] = {}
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
