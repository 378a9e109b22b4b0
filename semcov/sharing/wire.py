"""Wire codec for semantic state sharing (byte-by-byte spec: docs/wire_format.md, version 2).

Two header versions are decoded (all integers big-endian):

    version 1 (4 bytes)                         version 2 (8 bytes + 16-byte tag at the end)
    byte 0      (type << 4) | 1                 byte 0      (type << 4) | 2
    byte 1      sender id                       byte 1      sender id
    bytes 2-3   sequence number (uint16)        bytes 2-3   sequence number (uint16)
                                                bytes 4-7   sender's epoch (uint32, >= 1)
                                                last 16     HMAC-SHA-256-128 tag (`semcov.sharing.auth`)

Bodies (the same in both versions unless noted):

    DELTA (1)          n >= 1 records of (uint16 cell index, uint8 class)    grids <= 65,536 cells
    DELTA_WIDE (2)     n >= 1 records of (uint32 cell index, uint8 class)    grids <= 2**32 cells
    SNAPSHOT (3)       uint16 rows, uint16 cols, rows*cols class bytes (row-major)
    RESYNC (4)         empty; seq = the last in-order server sequence number the sender holds
    ACK (5)            v1: n >= 0 records of (uint8 robot, uint16 seq)
                       v2: n >= 0 records of (uint8 robot, uint32 robot epoch, uint16 seq, uint8 flags)
    DELTA_COMPACT (6)  n >= 1 bit-packed records of (cell index, class), see `encode_compact`
    DONE (7, v2 only)  empty; seq = the robot's last correction number in its epoch
    HELLO (8, v2 only) 16-byte nonce: a robot asks for the mission id (epoch may be 0)
    MISSION (9, v2)    16-byte nonce (the HELLO's) + 16-byte mission id: the server's answer

A cell index is row * cols + col (row-major, row 0 at the top). A class byte is a class id 0..254;
255 means unknown (-1). Decoding never raises anything but SemcovError, whose message names the
offending byte offset and what was expected. Length limits are checked before anything is
allocated, and every body is validated in chunks of `CHUNK` records, so decoding a message costs at
most about twice its size in memory (the returned arrays included) plus a fixed working set.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Iterable

import numpy as np

from semcov.core.errors import SemcovError
from semcov.sharing.wire_records import (  # noqa: F401  (first_repeat, CHUNK: public names of this module too)
    CHUNK,
    NARROW_LIMIT,
    UNKNOWN_BYTE,
    _bit_fields,
    _class_values,
    _fail,
    _records,
    _valid_list,
    first_repeat,
)

VERSION = 1  # the version `encode_*` writes unless told otherwise (the in-process loop's)
VERSIONS = (1, 2)
SERVER_ID = 255
HEADER_BYTES = 4  # version 1
HEADER_V2 = 8
TAG_BYTES = 16  # version 2 trailer
SIGNATURE_BYTES = 64  # version 2 trailer of the server's broadcasts (edition 3): an Ed25519 signature
ACK_RECORD = {1: 3, 2: 8}
ACK_DONE = 0x01  # v2 ACK record flag: the robot announced DONE and all its corrections are accepted
MAX_ROBOTS = 255  # robot ids 0..254

DELTA, DELTA_WIDE, SNAPSHOT, RESYNC, ACK, DELTA_COMPACT, DONE, HELLO, MISSION = 1, 2, 3, 4, 5, 6, 7, 8, 9
NONCE_BYTES = MISSION_ID_BYTES = 16
FIXED_BODY = {RESYNC: 0, DONE: 0, HELLO: NONCE_BYTES, MISSION: NONCE_BYTES + MISSION_ID_BYTES}  # bytes
TYPE_NAMES = {
    DELTA: "DELTA",
    DELTA_WIDE: "DELTA_WIDE",
    SNAPSHOT: "SNAPSHOT",
    RESYNC: "RESYNC",
    ACK: "ACK",
    DELTA_COMPACT: "DELTA_COMPACT",
    DONE: "DONE",
    HELLO: "HELLO",
    MISSION: "MISSION",
}
TYPES_BY_VERSION = {1: (DELTA, DELTA_WIDE, SNAPSHOT, RESYNC, ACK, DELTA_COMPACT), 2: tuple(TYPE_NAMES)}
DELTA_TYPES = (DELTA, DELTA_WIDE, DELTA_COMPACT)
SIGNED_TYPES = (*DELTA_TYPES, ACK)  # what the server broadcasts, signed: relays and heartbeats
WIDE_LIMIT = 1 << 32


def header_bytes(version: int) -> int:
    """Header length in bytes: 4 (v1) or 8 (v2)."""
    return HEADER_V2 if version == 2 else HEADER_BYTES


def trailer_bytes(version: int) -> int:
    """Bytes after the body: 0 (v1) or the 16-byte tag (v2)."""
    return TAG_BYTES if version == 2 else 0


@dataclass(frozen=True)
class Message:
    """One decoded message.

    Attributes:
        kind: message type (DELTA ... DONE).
        sender: sender id (SERVER_ID for the edge server).
        seq: sequence number 0..65535 (meaning depends on the type, see the module docstring).
        cells: (n,) row-major cell indices (deltas; uint16 on grids of <= 65,536 cells, else
            uint32), empty otherwise.
        classes: (n,) class ids, -1 for unknown (deltas; int8 when every id of the class table is
            <= 126, else int16); for a snapshot the (rows, cols) map.
        acks: for ACK, tuple of (robot id, seq) pairs.
        version: header version (1 or 2).
        epoch: v2 sender epoch (0 for v1).
        ack_epochs, ack_flags: for a v2 ACK, each record's robot epoch and flags (empty for v1).
        tag: v2 authentication tag (16 bytes; b"" for v1); checked by `semcov.sharing.auth`.
        nonce: for HELLO and MISSION, the robot's 16-byte challenge (b"" otherwise).
        mission: for MISSION, the 16-byte mission id (b"" otherwise).
    """

    kind: int
    sender: int
    seq: int
    cells: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    classes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int16))
    acks: tuple[tuple[int, int], ...] = ()
    version: int = 1
    epoch: int = 0
    ack_epochs: tuple[int, ...] = ()
    ack_flags: tuple[int, ...] = ()
    tag: bytes = b""
    nonce: bytes = b""
    mission: bytes = b""

    @property
    def type_name(self) -> str:
        """Human-readable type name."""
        return TYPE_NAMES[self.kind]


# ---------------------------------------------------------------------------------------------
# argument checks shared by encoders and the decoder


def _int(value, what: str) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise SemcovError(f"wire: {what} must be an integer, got {type(value).__name__} {value!r}")
    return int(value)


def check_shape(shape) -> tuple[int, int]:
    """(rows, cols) as ints, each >= 1 and rows*cols <= 2**32; SemcovError otherwise."""
    try:
        rows, cols = shape
    except (TypeError, ValueError):
        raise SemcovError(f"wire: shape must be (rows, cols), got {shape!r}") from None
    rows, cols = _int(rows, "shape rows"), _int(cols, "shape cols")
    if rows < 1 or cols < 1 or rows * cols > WIDE_LIMIT:
        raise SemcovError(f"wire: shape {rows}x{cols} invalid; expected rows, cols >= 1 and rows*cols <= 2**32")
    return rows, cols


def check_num_classes(num_classes) -> int:
    """Class-table size K (ids 0..K-1) as an int in 1..255; SemcovError otherwise."""
    k = _int(num_classes, "num_classes")
    if not 1 <= k <= 255:
        raise SemcovError(f"wire: num_classes {k} out of range; expected 1..255 (class byte 255 means unknown)")
    return k


def class_table(classes: Iterable[int] | None, num_classes: int) -> np.ndarray:
    """(256,) bool lookup of accepted class bytes: the ids of `classes` (default 0..num_classes-1)
    plus 255 (unknown). Every id must lie in 0..num_classes-1. Read-only (cached per table)."""
    if classes is None or isinstance(classes, (frozenset, tuple)):
        try:
            return _class_table_cached(classes, num_classes)
        except TypeError:
            pass
    return _class_table(classes, num_classes)


@lru_cache(maxsize=64)
def _class_table_cached(classes, num_classes) -> np.ndarray:
    table = _class_table(classes, num_classes)
    table.flags.writeable = False
    return table


def _class_table(classes, num_classes) -> np.ndarray:
    k = check_num_classes(num_classes)
    valid = np.zeros(256, dtype=bool)
    if classes is None:
        valid[:k] = True
    else:
        try:
            ids = [_int(c, "class id") for c in classes]
        except TypeError:
            raise SemcovError(f"wire: classes must be an iterable of class ids, got {type(classes).__name__}") from None
        for c in ids:
            if not 0 <= c < k:
                raise SemcovError(f"wire: class id {c} outside 0..{k - 1} (num_classes {k})")
        valid[ids] = True
    valid[UNKNOWN_BYTE] = True
    return valid


def _check_version(version) -> int:
    v = _int(version, "version")
    if v not in VERSIONS:
        raise SemcovError(f"wire: version {v} unsupported; expected one of {list(VERSIONS)}")
    return v


# ---------------------------------------------------------------------------------------------
# encoding


def _array(values, what: str) -> np.ndarray:
    try:
        arr = values if isinstance(values, np.ndarray) else np.asarray(list(values))
    except TypeError:
        raise SemcovError(f"wire: {what} must be a sequence of integers, got {type(values).__name__}") from None
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        raise SemcovError(f"wire: {what} must be integers, got dtype {arr.dtype}")
    return arr.astype(np.int64).ravel()


def _header(kind: int, sender, seq, version: int = VERSION, epoch=0) -> bytes:
    sender, seq, version = _int(sender, "sender id"), _int(seq, "sequence number"), _check_version(version)
    if not 0 <= sender <= 255:
        raise SemcovError(f"wire: sender id {sender} out of range; expected 0..255")
    if not 0 <= seq <= 0xFFFF:
        raise SemcovError(f"wire: sequence number {seq} out of range; expected 0..65535")
    if kind not in TYPES_BY_VERSION[version]:
        raise SemcovError(f"wire: message type {TYPE_NAMES.get(kind, kind)} does not exist in version {version}")
    head = bytes(((kind << 4) | version, sender)) + seq.to_bytes(2, "big")
    if version == 2:
        epoch = _int(epoch, "epoch")
        low = 0 if kind in (RESYNC, HELLO) else 1  # epoch 0: a robot that asks the server for its epoch
        if not low <= epoch <= 0xFFFFFFFF:
            raise SemcovError(f"wire: epoch {epoch} out of range; expected {low}..4294967295")
        head += epoch.to_bytes(4, "big")
    return head


def _class_bytes(classes: np.ndarray) -> np.ndarray:
    classes = np.asarray(classes, dtype=np.int64)
    if classes.size and (classes.min() < -1 or classes.max() > 254):
        raise SemcovError("wire: class ids must lie in -1..254 (-1 unknown)")
    return np.where(classes < 0, UNKNOWN_BYTE, classes).astype(np.uint8)


def _check_cells(cells, classes, n_cells, limit: int) -> tuple[np.ndarray, np.ndarray]:
    cells, classes = _array(cells, "cells"), _array(classes, "classes")
    n_cells = _int(n_cells, "n_cells")
    if n_cells < 1:
        raise SemcovError(f"wire: n_cells must be >= 1, got {n_cells}")
    if cells.size == 0 or cells.size != classes.size:
        raise SemcovError(f"wire: a delta needs >= 1 cell and one class per cell, got {cells.size} cells, {classes.size} classes")
    if n_cells > limit:
        raise SemcovError(f"wire: grid of {n_cells} cells exceeds the {limit} cells this encoding addresses")
    if cells.min() < 0 or cells.max() >= n_cells:
        raise SemcovError(f"wire: cell index out of range 0..{n_cells - 1}")
    if np.unique(cells).size != cells.size:
        raise SemcovError("wire: a delta may name each cell at most once")
    return cells, classes


def encode_delta(sender: int, seq: int, cells: Iterable[int], classes: Iterable[int], n_cells: int,
                 *, version: int = VERSION, epoch: int = 0) -> bytes:
    """DELTA (2-byte index) if the grid has <= 65,536 cells, else DELTA_WIDE (4-byte index).

    Args:
        sender, seq: header fields (seq 0..65535).
        cells: row-major cell indices; classes: their new class ids (-1 unknown).
        n_cells: rows * cols of the grid (decides the index width).
        version, epoch: header version; v2 writes the sender's epoch (1..2**32-1). A v2 message is
            complete only once `semcov.sharing.auth.seal` appends its tag.
    """
    cells, classes = _check_cells(cells, classes, n_cells, WIDE_LIMIT)
    wide = int(n_cells) > NARROW_LIMIT
    rec = np.zeros(cells.size, dtype=[("i", ">u4" if wide else ">u2"), ("c", "u1")])
    rec["i"] = cells
    rec["c"] = _class_bytes(classes)
    return _header(DELTA_WIDE if wide else DELTA, sender, seq, version, epoch) + rec.tobytes()


def encode_validated_delta(sender: int, seq: int, cells: np.ndarray, classes: np.ndarray, n_cells: int,
                           *, version: int = VERSION, epoch: int = 0) -> bytes:
    """`encode_delta` for records that are already known to be valid (non-empty, distinct cells
    below n_cells, classes -1..254: e.g. taken from a decoded message), without checking them
    again; the server's relays use it."""
    wide = int(n_cells) > NARROW_LIMIT
    rec = np.empty(len(cells), dtype=[("i", ">u4" if wide else ">u2"), ("c", "u1")])
    rec["i"] = cells
    rec["c"] = np.asarray(classes).astype(np.int16) & 0xFF  # -1 -> 255
    return _header(DELTA_WIDE if wide else DELTA, sender, seq, version, epoch) + rec.tobytes()


def encode_snapshot(sender: int, seq: int, classes: np.ndarray, *, version: int = VERSION, epoch: int = 0) -> bytes:
    """SNAPSHOT of a whole (rows, cols) class map; seq is the last server sequence number it includes."""
    classes = np.asarray(classes)
    if classes.ndim != 2 or not (1 <= classes.shape[0] <= 0xFFFF and 1 <= classes.shape[1] <= 0xFFFF):
        raise SemcovError(f"wire: snapshot needs a 2-D map of 1..65535 rows and cols, got shape {classes.shape}")
    if classes.size and not np.issubdtype(classes.dtype, np.integer):
        raise SemcovError(f"wire: snapshot classes must be integers, got dtype {classes.dtype}")
    dims = int(classes.shape[0]).to_bytes(2, "big") + int(classes.shape[1]).to_bytes(2, "big")
    return _header(SNAPSHOT, sender, seq, version, epoch) + dims + _class_bytes(classes).tobytes()


def snapshot_size(shape: tuple[int, int], version: int = 1) -> int:
    """Bytes of a SNAPSHOT of a (rows, cols) map: header + 4 dimension bytes + rows*cols (+ tag)."""
    return header_bytes(version) + 4 + int(shape[0]) * int(shape[1]) + trailer_bytes(version)


def encode_resync(sender: int, last_seq: int, *, version: int = VERSION, epoch: int = 0) -> bytes:
    """RESYNC request: the sender asks for a snapshot; last_seq is its last in-order server seq."""
    return _header(RESYNC, sender, last_seq, version, epoch)


def encode_done(sender: int, last_seq: int, *, epoch: int) -> bytes:
    """DONE (v2): robot `sender` finished its route; last_seq is its last correction number in
    `epoch` (0 if it sent none)."""
    return _header(DONE, sender, last_seq, 2, epoch)


def _fixed(value, what: str) -> bytes:
    if not isinstance(value, (bytes, bytearray)) or len(value) != NONCE_BYTES:
        raise SemcovError(f"wire: {what} must be {NONCE_BYTES} bytes, got {type(value).__name__} of length {len(value) if hasattr(value, '__len__') else '?'}")
    return bytes(value)


def encode_hello(sender: int, nonce: bytes, *, epoch: int) -> bytes:
    """HELLO (v2): robot `sender` (in `epoch`, 0 if it has none yet) asks which mission the server
    runs; `nonce` is 16 fresh random bytes the answer must echo."""
    return _header(HELLO, sender, 0, 2, epoch) + _fixed(nonce, "HELLO nonce")


def encode_mission(seq: int, nonce: bytes, mission: bytes, *, epoch: int) -> bytes:
    """MISSION (v2) from the server: the answer to a HELLO with nonce `nonce`, naming the 16-byte
    mission id under which every other message of the mission is authenticated; seq is the
    server's latest relay number, epoch the server epoch."""
    return _header(MISSION, SERVER_ID, seq, 2, epoch) + _fixed(nonce, "MISSION nonce") + _fixed(mission, "mission id")


def encode_ack(seq: int, acks: Iterable[tuple], sender: int = SERVER_ID, *, version: int = VERSION, epoch: int = 0) -> bytes:
    """ACK / heartbeat from the server: seq is its latest sequence number; acks are
    (robot id, highest in-order accepted seq) pairs (v1) or (robot id, seq, robot epoch, flags)
    records (v2; epoch 0..2**32-1, flags 0..1)."""
    version = _check_version(version)
    body = bytearray()
    for rec in acks:
        if version == 1:
            robot, acked = (_int(x, "ack field") for x in rec)
            r_epoch = flags = 0
        else:
            robot, acked, r_epoch, flags = (_int(x, "ack field") for x in rec)
        if not (0 <= robot <= 254 and 0 <= acked <= 0xFFFF and 0 <= r_epoch <= 0xFFFFFFFF and flags in (0, ACK_DONE)):
            raise SemcovError(f"wire: ack record {tuple(rec)} out of range; expected robot 0..254, seq 0..65535, epoch 0..2**32-1, flags 0..1")
        if version == 1:
            body += bytes((robot,)) + acked.to_bytes(2, "big")
        else:
            body += bytes((robot,)) + r_epoch.to_bytes(4, "big") + acked.to_bytes(2, "big") + bytes((flags,))
    return _header(ACK, sender, seq, version, epoch) + bytes(body)


def compact_widths(n_cells: int, num_classes: int) -> tuple[int, int, int]:
    """Bit widths (index bits, class bits, record bits) of DELTA_COMPACT for a grid of n_cells and a
    class table of ids 0..num_classes-1 (plus unknown). Records are at least 8 bits wide, so the
    record count is implied by the body length."""
    n_cells, num_classes = _int(n_cells, "n_cells"), _int(num_classes, "num_classes")
    if not 1 <= n_cells <= WIDE_LIMIT or not 1 <= num_classes <= 255:
        raise SemcovError(f"wire: compact encoding needs 1 <= n_cells <= 2**32 and 1 <= num_classes <= 255, got {n_cells}, {num_classes}")
    ib = max(1, (n_cells - 1).bit_length())
    cb = max(1, num_classes.bit_length())  # values 0..num_classes, the last one meaning unknown
    return ib, cb, max(8, ib + cb)


def encode_compact(sender: int, seq: int, cells: Iterable[int], classes: Iterable[int], n_cells: int, num_classes: int,
                   *, version: int = VERSION, epoch: int = 0) -> bytes:
    """DELTA_COMPACT: records bit-packed MSB first, each `ib` index bits then `cb` class bits (class
    value num_classes = unknown) then zero bits up to the record width, the bit string zero-padded
    to a whole byte. On a 20x20 grid with 10 classes a record takes 13 bits instead of 24."""
    cells, classes = _check_cells(cells, classes, n_cells, WIDE_LIMIT)
    ib, cb, wb = compact_widths(n_cells, num_classes)
    if classes.max() >= num_classes or classes.min() < -1:
        raise SemcovError(f"wire: class ids must lie in -1..{num_classes - 1} (num_classes {num_classes})")
    values = (cells << (wb - ib)) | (np.where(classes < 0, num_classes, classes) << (wb - ib - cb))
    bits = ((values[:, None] >> np.arange(wb - 1, -1, -1)) & 1).astype(np.uint8).ravel()
    return _header(DELTA_COMPACT, sender, seq, version, epoch) + np.packbits(bits).tobytes()


# ---------------------------------------------------------------------------------------------
# length limits


def max_message_bytes(kind: int, shape: tuple[int, int], num_classes: int = 10, version: int = 1) -> int:
    """Length in bytes of the longest valid message of type `kind` on a (rows, cols) grid with
    num_classes classes: a delta naming every cell once, a full snapshot, an ACK with a record for
    each of the 255 robot ids (header and v2 tag included)."""
    rows, cols = check_shape(shape)
    return _max_bytes(kind, rows, cols, check_num_classes(num_classes), _check_version(version))


@lru_cache(maxsize=256)
def _max_bytes(kind: int, rows: int, cols: int, num_classes: int, version: int) -> int:
    n = rows * cols
    h, t = header_bytes(version), trailer_bytes(version)
    if kind == DELTA:
        return h + 3 * min(n, NARROW_LIMIT) + t
    if kind == DELTA_WIDE:
        return h + 5 * n + t
    if kind == DELTA_COMPACT:
        return h + (n * compact_widths(n, num_classes)[2] + 7) // 8 + t
    if kind == SNAPSHOT:
        return h + 4 + n + t
    if kind == ACK:
        return h + ACK_RECORD[version] * MAX_ROBOTS + t
    if kind in FIXED_BODY:
        return h + FIXED_BODY[kind] + t
    raise SemcovError(f"wire: unknown message type {kind}")


def max_any_message_bytes(shape: tuple[int, int], num_classes: int = 10, version: int = 1) -> int:
    """The longest valid tagged message of any type of `version` on the grid (v2: a signed
    broadcast may be longer, `max_signed_bytes`)."""
    return max(max_message_bytes(k, shape, num_classes, version) for k in TYPES_BY_VERSION[version])


def max_signed_bytes(shape: tuple[int, int], num_classes: int = 10) -> int:
    """The longest valid signed v2 broadcast (a relay or heartbeat ending in a 64-byte signature
    instead of the 16-byte tag) on the grid (bytes)."""
    return max(max_message_bytes(k, shape, num_classes, 2) for k in SIGNED_TYPES) + SIGNATURE_BYTES - TAG_BYTES


# ---------------------------------------------------------------------------------------------
# decoding


@dataclass(frozen=True)
class _Frame:
    """A message whose header checked out: its header fields and the receiver's grid and table.

    h: header bytes; size: message bytes; body: the bytes between header and tag; n_cells: cells
    of the receiver's grid (None: unknown); valid: the class table as a 256-entry mask;
    cls_dtype: the dtype of decoded class ids."""

    kind: int
    sender: int
    seq: int
    version: int
    epoch: int
    tag: bytes
    h: int
    size: int
    body: memoryview
    n_cells: int | None
    valid: np.ndarray
    cls_dtype: type
    num_classes: int

    def message(self, **fields: Any) -> Message:
        """The decoded message: this frame's header fields and the body's `fields`."""
        return Message(self.kind, self.sender, self.seq, version=self.version, epoch=self.epoch, tag=self.tag, **fields)


def decode(
    data: bytes | bytearray | memoryview,
    shape: tuple[int, int] | None = None,
    classes: Iterable[int] | None = None,
    num_classes: int = 10,
    version: int | None = None,
    signed: bool = False,
) -> Message:
    """Decode one message, validating every field in the order docs/wire_format.md lists.

    Args:
        data: the message bytes (bytes, bytearray or memoryview; not copied).
        shape: (rows, cols) of the receiver's grid; cell indices must lie below rows*cols, a
            snapshot must have this shape and no message may be longer than the longest valid one
            of its type on this grid. None skips those checks (index width limits still apply).
        classes: class ids accepted (default 0..num_classes-1); unknown (255) is always accepted.
        num_classes: class-table size K (1..255), needed by DELTA_COMPACT.
        version: the only header version this receiver accepts (None: 1 or 2).
        signed: a v2 server broadcast (a relay or heartbeat): it ends in a 64-byte signature
            instead of the 16-byte tag (checked by `semcov.sharing.auth`), and only those types
            are accepted.
    Raises:
        SemcovError naming the byte offset for truncated input, bad type or version, a message
        longer than allowed, index out of range, repeated cell, unknown class, trailing bytes or
        non-zero padding; SemcovError for invalid arguments.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise SemcovError(f"wire: expected bytes, got {type(data).__name__}")
    view = memoryview(data).cast("B") if isinstance(data, memoryview) else memoryview(data)
    grid = None if shape is None else (shape if type(shape) is tuple and len(shape) == 2 and type(shape[0]) is int
                                       and type(shape[1]) is int and shape[0] >= 1 and shape[1] >= 1
                                       and shape[0] * shape[1] <= WIDE_LIMIT else check_shape(shape))
    valid = class_table(classes, num_classes)
    accept = None if version is None else _check_version(version)
    frame = _frame(view, grid, valid, num_classes, accept, signed)
    if frame.kind in (DELTA, DELTA_WIDE):
        return _decode_delta(frame)
    if frame.kind == DELTA_COMPACT:
        return _decode_compact(frame)
    if frame.kind == SNAPSHOT:
        return _decode_snapshot(frame, grid)
    if frame.kind in FIXED_BODY:
        return _decode_fixed(frame)
    return _decode_ack(frame)


def _frame(view: memoryview, grid: tuple[int, int] | None, valid: np.ndarray, num_classes: int, accept: int | None,
           signed: bool = False) -> _Frame:
    """Check the header (type, version, length limits, epoch, who may send the type) and cut the
    message into header, body and tag (`signed`: a v2 broadcast's signature)."""
    size = len(view)
    if size < 1:
        raise _fail(0, "empty message; a header needs at least 4 bytes")
    kind, ver = view[0] >> 4, view[0] & 0x0F
    if ver not in VERSIONS:
        raise _fail(0, f"unsupported version {ver}; expected 1 or 2")
    if kind not in TYPES_BY_VERSION[ver]:
        raise _fail(0, f"unknown message type {kind} for version {ver}; expected one of {list(TYPES_BY_VERSION[ver])}")
    if accept is not None and ver != accept:
        raise _fail(0, f"version {ver} not accepted by this receiver; expected {accept}")
    if signed and (ver != 2 or kind not in SIGNED_TYPES):
        raise _fail(0, f"{TYPE_NAMES[kind]} version {ver} is not a signed broadcast; expected a version 2 relay or heartbeat")
    h, t = header_bytes(ver), (SIGNATURE_BYTES if signed else trailer_bytes(ver))
    if grid is not None and kind not in FIXED_BODY:  # those have a fixed length, checked below
        limit = _max_bytes(kind, grid[0], grid[1], check_num_classes(num_classes), ver) + t - trailer_bytes(ver)
        if size > limit:
            raise _fail(limit, f"{TYPE_NAMES[kind]} of {size} bytes is longer than the longest valid one ({limit} bytes) on a {grid[0]}x{grid[1]} grid")
    if size < h + t:
        what = "header" if size < h else ("signature" if signed else "tag")
        raise _fail(size, f"truncated {what}: message has {size} bytes, a version {ver} header{(' and signature' if signed else ' and tag') if t else ''} need {h + t}")
    sender, seq = view[1], int.from_bytes(view[2:4], "big")
    epoch = 0
    if ver == 2:
        epoch = int.from_bytes(view[4:8], "big")
        if epoch == 0 and kind not in (RESYNC, HELLO):
            raise _fail(4, "epoch 0; expected 1..4294967295 (0 only in RESYNC and HELLO)")
    if kind in (SNAPSHOT, ACK, MISSION) and sender != SERVER_ID:
        raise _fail(1, f"{TYPE_NAMES[kind]} from sender {sender}; only the server (255) sends it")
    if kind in (RESYNC, DONE, HELLO) and sender == SERVER_ID:
        raise _fail(1, f"{TYPE_NAMES[kind]} from sender 255; only robots (0..254) send it")
    return _Frame(kind, sender, seq, ver, epoch, bytes(view[size - t :]) if t else b"", h, size, view[h : size - t],
                  None if grid is None else grid[0] * grid[1], valid,
                  np.int8 if not valid[127:255].any() else np.int16, num_classes)


def _decode_delta(f: _Frame) -> Message:
    """DELTA / DELTA_WIDE: (uint16 or uint32 cell index, uint8 class) records."""
    h, body, valid, kind = f.h, f.body, f.valid, f.kind
    width = 2 if kind == DELTA else 4
    rec_len = width + 1
    if len(body) == 0:
        raise _fail(h, f"{TYPE_NAMES[kind]} without records; expected at least one {rec_len}-byte record")
    if len(body) % rec_len:
        cut = h + (len(body) // rec_len) * rec_len
        raise _fail(cut, f"truncated record: {len(body) % rec_len} of {rec_len} bytes")
    rec = np.frombuffer(body, dtype=[("i", f">u{width}"), ("c", "u1")])
    limit = f.n_cells if f.n_cells is not None else (NARROW_LIMIT if kind == DELTA else WIDE_LIMIT)

    def fields(a: int, b: int) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        c, k = rec["i"][a:b], rec["c"][a:b]
        return c, k, (c >= limit, ~valid[k])

    def where(j: int, fld: int) -> int:
        return h + j * rec_len + (width if fld == 1 else 0)

    def what(j: int, fld: int) -> str:
        if fld == 0:
            return f"record {j}: cell index {int(rec['i'][j])} out of range; expected 0..{limit - 1}"
        return f"record {j}: unknown class {int(rec['c'][j])}; expected one of {_valid_list(valid)}"

    cells, cls = _records(rec.size, limit, f.size, f.cls_dtype, fields, where, what, CHUNK)
    return f.message(cells=cells, classes=cls)


def _decode_compact(f: _Frame) -> Message:
    """DELTA_COMPACT: bit-packed (cell index, class, zero padding) records, see `encode_compact`."""
    h, body, valid, n_cells = f.h, f.body, f.valid, f.n_cells
    if n_cells is None:
        raise SemcovError("wire: DELTA_COMPACT can only be decoded with the receiver's grid shape")
    k_classes = check_num_classes(f.num_classes)
    ib, cb, wb = compact_widths(n_cells, k_classes)
    if len(body) == 0:
        raise _fail(h, "DELTA_COMPACT without records; expected at least one record")
    n = (8 * len(body)) // wb
    if len(body) != (n * wb + 7) // 8:
        raise _fail(h + len(body) - 1, f"body of {len(body)} bytes is not a whole number of {wb}-bit records")
    raw = np.frombuffer(body, dtype=np.uint8)
    pb = wb - ib - cb
    lanes = np.arange(8, dtype=np.uint64)
    got: dict[str, Any] = {}

    def fields(a: int, b: int) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        values = _bit_fields(raw, np.arange(a, b, dtype=np.uint64) * np.uint64(wb), wb, lanes)
        idx = values >> np.uint64(wb - ib)
        cval = (values >> np.uint64(pb)) & np.uint64((1 << cb) - 1)
        cbyte = np.where(cval == k_classes, UNKNOWN_BYTE, np.minimum(cval, 254)).astype(np.uint8)
        got.update(a=a, idx=idx, cval=cval)
        return idx, cbyte, (idx >= np.uint64(n_cells), (cval > k_classes) | ~valid[cbyte], (values & np.uint64((1 << pb) - 1)) != 0)

    def where(j: int, fld: int) -> int:
        return h + (j * wb + (0, ib, ib + cb)[fld]) // 8

    def what(j: int, fld: int) -> str:
        if fld == 0:
            return f"record {j}: cell index {int(got['idx'][j - got['a']])} out of range; expected 0..{n_cells - 1}"
        if fld == 1:
            v = int(got["cval"][j - got["a"]])
            if v > k_classes:
                return f"record {j}: class value {v} above {k_classes} (unknown)"
            return f"record {j}: unknown class {v}; expected one of {_valid_list(valid)}"
        return f"record {j}: non-zero padding bits after the class field (the low {pb} bits of the record)"

    cells, cls = _records(n, n_cells, f.size, f.cls_dtype, fields, where, what, CHUNK // 4)
    tail_bits = len(body) * 8 - n * wb
    if tail_bits and int(raw[-1]) & ((1 << tail_bits) - 1):
        raise _fail(h + (n * wb) // 8, "non-zero padding bits after the last record")
    return f.message(cells=cells, classes=cls)


def _decode_snapshot(f: _Frame, grid: tuple[int, int] | None) -> Message:
    """SNAPSHOT: uint16 rows, uint16 cols, then rows*cols class bytes (row-major)."""
    h, body, valid, t = f.h, f.body, f.valid, trailer_bytes(f.version)
    if len(body) < 4:
        raise _fail(f.size - t, "truncated snapshot: needs 2-byte rows and 2-byte cols after the header")
    rows, cols = int.from_bytes(body[0:2], "big"), int.from_bytes(body[2:4], "big")
    if rows == 0:
        raise _fail(h, "snapshot rows is 0; expected >= 1")
    if cols == 0:
        raise _fail(h + 2, "snapshot cols is 0; expected >= 1")
    if grid is not None and (rows, cols) != grid:
        raise _fail(h, f"snapshot of {rows}x{cols} cells; the receiver's grid is {grid[0]}x{grid[1]}")
    payload = body[4:]
    if len(payload) != rows * cols:
        at = h + 4 + min(len(payload), rows * cols)
        what = "truncated" if len(payload) < rows * cols else "trailing bytes in"
        raise _fail(at, f"{what} snapshot: {len(payload)} class bytes, expected {rows}x{cols} = {rows * cols}")
    raw = np.frombuffer(payload, dtype=np.uint8)
    out: np.ndarray = np.empty(raw.size, dtype=f.cls_dtype)
    for a in range(0, raw.size, 16 * CHUNK):
        k = raw[a : a + 16 * CHUNK]
        bad = ~valid[k]
        if bad.any():
            j = a + int(np.argmax(bad))
            raise _fail(h + 4 + j, f"unknown class {int(raw[j])} for cell {j}; expected one of {_valid_list(valid)}")
        out[a : a + 16 * CHUNK] = _class_values(k, f.cls_dtype)
    return f.message(classes=out.reshape(rows, cols))


def _decode_fixed(f: _Frame) -> Message:
    """RESYNC and DONE (no body), HELLO (a nonce) and MISSION (the nonce and the mission id)."""
    h, body = f.h, f.body
    if f.kind in (RESYNC, DONE):
        if len(body):
            raise _fail(h, f"{TYPE_NAMES[f.kind]} has no body; got {len(body)} trailing bytes")
        return f.message()
    want = FIXED_BODY[f.kind]
    if len(body) != want:
        raise _fail(h + min(len(body), want), f"{TYPE_NAMES[f.kind]} body of {len(body)} bytes; expected {want}")
    raw = bytes(body)
    return f.message(nonce=raw[:NONCE_BYTES], mission=raw[NONCE_BYTES:])


def _decode_ack(f: _Frame) -> Message:
    """ACK: v1 (uint8 robot, uint16 seq) records; v2 (uint8 robot, uint32 epoch, uint16 seq, uint8 flags)."""
    h, body, ver = f.h, f.body, f.version
    rl = ACK_RECORD[ver]
    if len(body) % rl:
        raise _fail(h + (len(body) // rl) * rl, f"truncated ack record: {len(body) % rl} of {rl} bytes")
    if len(body) // rl > MAX_ROBOTS:
        raise _fail(h + MAX_ROBOTS * rl, f"ack with {len(body) // rl} records; at most {MAX_ROBOTS} robots")
    acks: list[tuple[int, int]] = []
    epochs: list[int] = []
    flags: list[int] = []
    seen: set[int] = set()
    for j in range(len(body) // rl):
        o = j * rl
        robot = body[o]
        if robot == SERVER_ID:
            raise _fail(h + o, f"ack record {j}: robot id 255 is the server; expected 0..254")
        if robot in seen:
            raise _fail(h + o, f"robot id {robot} acknowledged twice")
        seen.add(robot)
        if ver == 1:
            acks.append((robot, int.from_bytes(body[o + 1 : o + 3], "big")))
        else:
            fl = body[o + 7]
            if fl & ~ACK_DONE:
                raise _fail(h + o + 7, f"ack record {j}: flags {fl:#04x} has unknown bits; only bit 0 (done) is defined")
            acks.append((robot, int.from_bytes(body[o + 5 : o + 7], "big")))
            epochs.append(int.from_bytes(body[o + 1 : o + 5], "big"))
            flags.append(fl)
    return f.message(acks=tuple(acks), ack_epochs=tuple(epochs), ack_flags=tuple(flags))


def seq_diff(a: int, b: int) -> int:
    """Signed distance a - b between two 16-bit sequence numbers (serial-number arithmetic):
    in -32768..32767, so sequences compare correctly across the wrap at 65536."""
    d = (int(a) - int(b)) & 0xFFFF
    return d - 0x10000 if d >= 0x8000 else d
