"""Seeded fault injection on transport links: loss, delay (with jitter), reordering, duplication.

A link is one direction between two nodes, named "SRC->DST" (e.g. "spot->server",
"server->hawk"). A `FaultPlan` gives default faults for every link, overrides per link, and the
time after which all links become perfect (so convergence after the faults stop can be checked).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semcov.core.errors import SemcovError


@dataclass(frozen=True)
class LinkFaults:
    """Faults of one link.

    Attributes:
        loss: probability a message is dropped, 0..1.
        delay_s: base one-way delay, seconds.
        jitter_s: extra uniform random delay in [0, jitter_s], seconds (reorders messages that are
            closer together than the jitter).
        reorder: probability a message is held back an extra `reorder_s` seconds.
        reorder_s: hold-back of a reordered message, seconds.
        duplicate: probability a message is delivered twice (the copy with its own delay).
    """

    loss: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    reorder: float = 0.0
    reorder_s: float = 0.2
    duplicate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("loss", "reorder", "duplicate"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise SemcovError(f"faults.{name}: probability expected in 0..1, got {v}")
        for name in ("delay_s", "jitter_s", "reorder_s"):
            if getattr(self, name) < 0:
                raise SemcovError(f"faults.{name}: expected >= 0 seconds, got {getattr(self, name)}")

    @property
    def perfect(self) -> bool:
        """No loss, no delay, no reordering, no duplication."""
        return self == LinkFaults(reorder_s=self.reorder_s)


PERFECT = LinkFaults()


@dataclass(frozen=True)
class FaultPlan:
    """Faults for every link: `default`, overridden per link name in `links`; all links are
    perfect from `until_s` on (None: faults never stop)."""

    default: LinkFaults = PERFECT
    links: dict[str, LinkFaults] = field(default_factory=dict)
    until_s: float | None = None
    seed: int = 0

    def for_link(self, src: str, dst: str, now: float) -> LinkFaults:
        """Faults in force on src->dst at time `now` (seconds)."""
        if self.until_s is not None and now >= self.until_s:
            return PERFECT
        return self.links.get(f"{src}->{dst}", self.default)


class FaultGate:
    """Applies a FaultPlan to messages: `schedule` returns the delivery times of one send."""

    def __init__(self, plan: FaultPlan | None = None):
        self.plan = plan or FaultPlan()
        self._rngs: dict[str, np.random.Generator] = {}
        self.dropped = 0
        self.duplicated = 0

    def _rng(self, link: str) -> np.random.Generator:
        if link not in self._rngs:
            key = [self.plan.seed] + [ord(ch) for ch in link]
            self._rngs[link] = np.random.default_rng(key)
        return self._rngs[link]

    def schedule(self, src: str, dst: str, now: float) -> list[float]:
        """Delivery times (seconds, same clock as `now`) of a message sent now on src->dst: empty
        if lost, two entries if duplicated."""
        f = self.plan.for_link(src, dst, now)
        if f.perfect:
            return [now]
        rng = self._rng(f"{src}->{dst}")
        if rng.random() < f.loss:
            self.dropped += 1
            return []
        copies = 2 if rng.random() < f.duplicate else 1
        self.duplicated += copies - 1
        times = []
        for _ in range(copies):
            t = now + f.delay_s + (rng.uniform(0.0, f.jitter_s) if f.jitter_s > 0 else 0.0)
            if rng.random() < f.reorder:
                t += f.reorder_s
            times.append(t)
        return times
