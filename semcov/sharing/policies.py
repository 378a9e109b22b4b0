"""Sharing policies: what a robot transmits after each observation.

Each policy sees, per observation, the robot's local map and the cells the observation changed, and
returns the messages it would put on the wire (real encoded bytes, except raw images, whose size
alone is returned to avoid allocating frames):

- `RawImagePolicy`: one uncompressed frame per observation (reference upper bound);
- `PeriodicFullMapPolicy`: a SNAPSHOT of the local map per observation;
- `EventFullMapPolicy`: a SNAPSHOT only when the observation changed the map;
- `EventDeltaPolicy`: a DELTA (or DELTA_COMPACT) with just the changed cells, only on change.

`PolicyMeter` runs all four side by side and totals their bytes, both as encoded here and as the
paper counts them (full map = one byte per cell, no header).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from semcov.sharing import wire


class SharingPolicy(Protocol):
    """What a robot puts on the wire after one observation."""

    name: str

    def messages(self, sender: int, seq: int, local: np.ndarray, changed: np.ndarray) -> list[int]:
        """Sizes (bytes) of the messages sent for one observation: `local` is the robot's (R, C)
        map after it, `changed` the flat indices of the cells it changed."""
        ...


@dataclass
class RawImagePolicy:
    """Uncompressed frames of width x height x channels bytes."""

    width: int = 1920
    height: int = 1080
    channels: int = 3
    name: str = "raw_image_streaming"

    def messages(self, sender: int, seq: int, local: np.ndarray, changed: np.ndarray) -> list[int]:
        """Sizes (bytes) of the messages sent for one observation."""
        return [self.width * self.height * self.channels]


@dataclass
class PeriodicFullMapPolicy:
    """A snapshot every observation."""

    name: str = "periodic_full_map"

    def messages(self, sender, seq, local, changed) -> list[int]:
        """Sizes (bytes) of the messages sent for one observation."""
        return [wire.snapshot_size(local.shape)]  # == len(wire.encode_snapshot(...)), without encoding


@dataclass
class EventFullMapPolicy:
    """A snapshot whenever the observation changed the map."""

    name: str = "event_triggered_full_map"

    def messages(self, sender, seq, local, changed) -> list[int]:
        """Sizes (bytes) of the messages sent for one observation."""
        return [len(wire.encode_snapshot(sender, seq & 0xFFFF, local))] if changed.size else []


@dataclass
class EventDeltaPolicy:
    """A delta of the changed cells whenever the observation changed the map."""

    encoding: str = "delta"
    num_classes: int = 10
    name: str = "event_triggered_delta"

    def messages(self, sender, seq, local, changed) -> list[int]:
        """Sizes (bytes) of the messages sent for one observation."""
        if not changed.size:
            return []
        cls = local.reshape(-1)[changed]
        if self.encoding == "compact":
            return [len(wire.encode_compact(sender, seq & 0xFFFF, changed, cls, local.size, self.num_classes))]
        return [len(wire.encode_delta(sender, seq & 0xFFFF, changed, cls, local.size))]


@dataclass
class PolicyMeter:
    """Bytes every policy would send over a mission, fed one observation at a time."""

    policies: list[SharingPolicy] = field(default_factory=lambda: [RawImagePolicy(), PeriodicFullMapPolicy(), EventFullMapPolicy(), EventDeltaPolicy()])
    totals: dict = field(default_factory=dict)
    observations: int = 0
    updates: int = 0
    paper_full_map: int = 0  # event-triggered full map counted as the paper does (1 B per cell)

    def observe(self, sender: int, seq: int, local: np.ndarray, changed: np.ndarray) -> None:
        """Account one observation of robot `sender` whose local map is `local` after it."""
        changed = np.asarray(changed, dtype=np.int64)
        self.observations += 1
        self.updates += int(changed.size > 0)
        self.paper_full_map += local.size if changed.size else 0
        for p in self.policies:
            self.totals[p.name] = self.totals.get(p.name, 0) + sum(p.messages(sender, seq, local, changed))
