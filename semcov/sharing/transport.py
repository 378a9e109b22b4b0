"""Transports carrying wire messages between named nodes ("server" and robot names).

Every transport has the surface of the `Transport` protocol:

    send(src, dst, data, now)   queue one message (faults applied by a FaultGate)
    deliver(now) -> list[(dst, data)]   messages due for delivery by `now`
    log                         one `WireRecord` per message put on the wire

`InProcessBus` is the default: a deterministic priority queue on the caller's clock (simulated
seconds). `semcov.sharing.zenoh_transport.ZenohTransport` carries the same bytes over Zenoh.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass
from typing import Protocol

from semcov.sharing import wire
from semcov.sharing.faults import FaultGate, FaultPlan


@dataclass(frozen=True)
class WireRecord:
    """One message put on the wire: send time (s), link, message type, size in bytes, how many
    copies the faults let through, and the message bytes themselves."""

    t: float
    src: str
    dst: str
    kind: int
    nbytes: int
    copies: int  # 0 lost, 1 delivered, 2 duplicated
    data: bytes = b""


class Transport(Protocol):
    """Carries wire messages between named nodes ("server" and robot names); times in seconds of
    the caller's clock."""

    log: list[WireRecord]

    def send(self, src: str, dst: str, data: bytes, now: float) -> None:
        """Put `data` on the src -> dst link at time `now`."""
        ...

    def deliver(self, now: float) -> list[tuple[str, bytes]]:
        """The (destination, message) pairs due by `now`, in delivery order."""
        ...


def message_kind(data: bytes) -> int:
    """Message type from the first byte (0 if the message is empty)."""
    return data[0] >> 4 if data else 0


class InProcessBus:
    """Deterministic in-process message bus with per-link faults."""

    def __init__(self, faults: FaultPlan | None = None):
        self.gate = FaultGate(faults)
        self._queue: list[tuple[float, int, str, bytes]] = []
        self._count = 0
        self.log: list[WireRecord] = []

    def send(self, src: str, dst: str, data: bytes, now: float) -> None:
        """Put `data` on the src->dst link at time `now` (seconds)."""
        times = self.gate.schedule(src, dst, now)
        self.log.append(WireRecord(now, src, dst, message_kind(data), len(data), len(times), bytes(data)))
        for t in times:
            self._count += 1
            heapq.heappush(self._queue, (t, self._count, dst, bytes(data)))

    def deliver(self, now: float) -> list[tuple[str, bytes]]:
        """Pop every message due by `now`, in delivery-time order."""
        out = []
        while self._queue and self._queue[0][0] <= now:
            _, _, dst, data = heapq.heappop(self._queue)
            out.append((dst, data))
        return out

    @property
    def in_flight(self) -> int:
        """Messages queued but not yet delivered."""
        return len(self._queue)


def bytes_by_kind(log: list[WireRecord]) -> dict[str, int]:
    """Total bytes put on the wire per message type name."""
    out: dict[str, int] = {}
    for r in log:
        name = wire.TYPE_NAMES.get(r.kind, "?")
        out[name] = out.get(name, 0) + r.nbytes
    return out
