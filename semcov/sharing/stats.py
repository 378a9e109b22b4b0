"""Counters of the sharing endpoints: what the edge server and each robot received, accepted and
rejected (every rejection by its reason, the names `semcov.sharing.map_server` and
`semcov.sharing.endpoint` give)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field


@dataclass
class Counters:
    """What both ends count: messages rejected (in all and by reason), duplicates, snapshots."""

    rejected: int = 0
    duplicates: int = 0
    snapshots: int = 0
    rejections: Counter = field(default_factory=Counter)

    def reject(self, reason: str) -> None:
        """Count one rejected message under `reason`."""
        self.rejected += 1
        self.rejections[reason] += 1


@dataclass
class ServerStats(Counters):
    """Counters of the edge server (messages, corrections, cells); snapshots: RESYNCs answered."""

    received: int = 0
    held: int = 0
    accepted: int = 0
    cells_changed: int = 0


@dataclass
class RobotStats(Counters):
    """Counters of one robot's sharing endpoint (messages, corrections, cells, epochs)."""

    corrections: int = 0
    cells_corrected: int = 0
    retransmissions: int = 0
    """uplink: corrections made, their cells, retransmissions of unacknowledged ones"""
    relays_applied: int = 0
    resyncs: int = 0
    """downlink: relays applied in order, RESYNCs sent"""
    epoch_changes: int = 0
    server_epochs: int = 0
    hellos: int = 0
    missions: int = 0
    """epochs and the handshake: own epochs moved to, server epochs seen, HELLOs sent, MISSION answers taken"""
