"""What both ends of the sharing protocol agree on: the `Codec` (grid shape, class table, delta
encoding, header version) and 16-bit sequence-number unwrapping. The protocol itself is described in
`semcov.sharing.sync`; the bytes in docs/wire_format.md."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Callable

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
        """Longest valid message of any type on this grid, signed broadcasts included (bytes)."""
        longest = wire.max_any_message_bytes(self.shape, self.num_classes, self.version)
        return max(longest, wire.max_signed_bytes(self.shape, self.num_classes)) if self.version == 2 else longest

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

    def decode(self, data: bytes, signed: bool = False) -> wire.Message:
        """Decode and validate against the grid, the class table and the version (`signed`: a v2
        server broadcast, ending in a 64-byte signature instead of the tag)."""
        return wire.decode(data, self.shape, self.classes, self.num_classes, self.version, signed)


class Rejected(Exception):
    """A message refused before it was decoded, or by the decoder; `reason` names why."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def verified(codec: Codec, data: bytes, verify: Callable[[], bool | None] | None) -> wire.Message:
    """`data` decoded by `codec` once `verify()` (None: no check, wire version 1) has accepted it;
    `verify` raises SemcovError for a tag or signature that does not check and returns True for a
    message that ends in the server's broadcast signature. Raises Rejected("bad_tag") or
    Rejected("malformed")."""
    signed = False
    if verify is not None:
        try:
            signed = bool(verify())
        except SemcovError:
            raise Rejected("bad_tag") from None
    try:
        return codec.decode(data, signed)
    except SemcovError:
        raise Rejected("malformed") from None
