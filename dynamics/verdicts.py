"""Verdicts of motion grounding: accept, refuse (a REASONS key, measured value, limit, place) or undecided.

An undecided verdict (an OMPL search ran out of its budget) is never counted as reachable unless
the world opts in (`grounding: {undecided: admit}`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any


REASONS = {
    "step_height": "a face of the terrain on the way is higher than the step the robot climbs",
    "narrow_gap": "the free passage is narrower than the robot's body",
    "slope": "the ground is steeper than the robot's slope limit",
    "overhead": "something hangs lower over the way than the robot's trunk stands",
    "foothold": "a foot cannot reach its foothold within the joint limits",
    "leg_collision": "a leg would cut into the ground or debris",
    "swing": "a swinging foot cannot clear the ground under its path",
    "torque": "the stance needs more joint torque than the effort limits",
    "ceiling": "the geometry plus clearance needs an altitude above the UAV's ceiling",
    "thrust": "the segment needs more rotor thrust than the rotors give",
    "tracking": "the closed-loop flight leaves the trajectory by more than the tolerance",
    "unreachable": "every way there from the robot's start is refused",
    "planner_timeout": "undecided: OMPL found no trajectory within its budget (not counted as reachable)",
    "undecided": "undecided: the only ways there are steps whose search ran out of budget",
}
STATUSES = ("accept", "refuse", "undecided")


@dataclass
class Verdict:
    """One cell, edge or transition verdict.

    Attributes:
        status: "accept", "refuse" or "undecided".
        reason: "" when accepted, else a key of REASONS.
        detail: a sentence with the numbers behind the reason.
        value, limit: the measured quantity and the limit it breaks (metres; degrees for a slope;
            a ratio for torque), when the check measures one.
        place: world (x east, y north) metres of the hazard, when known.
        planner, solve_s: OMPL planner that ran (transitions) and its solve time.
        trajectory: for transitions: {"t": (K,), "xyz": (K, 3) relative to the start waypoint,
            metres[, "yaw": (K,)]} (None otherwise or when no trajectory was found).
        check: the Drake check's numbers (torque ratio, tracking error, saturation time).
    """

    status: str
    reason: str = ""
    detail: str = ""
    value: float | None = None
    limit: float | None = None
    place: tuple[float, float] | None = None
    planner: str | None = None
    solve_s: float = 0.0
    trajectory: dict | None = None
    check: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"Verdict.status must be one of {STATUSES}, got {self.status!r}")

    @classmethod
    def accept(cls, **kw) -> "Verdict":
        """An accepting verdict."""
        return cls("accept", **kw)

    @classmethod
    def refuse(cls, reason: str, detail: str = "", **kw) -> "Verdict":
        """A refusal for `reason` (a REASONS key)."""
        return cls("refuse", reason, detail, **kw)

    @classmethod
    def undecided_because(cls, reason: str, detail: str = "", **kw) -> "Verdict":
        """A verdict that could not be settled."""
        return cls("undecided", reason, detail, **kw)

    @property
    def ok(self) -> bool:
        """Accepted."""
        return self.status == "accept"

    @property
    def infeasible(self) -> bool:
        """Refused (an undecided verdict is not)."""
        return self.status == "refuse"

    @property
    def undecided(self) -> bool:
        """Not settled either way."""
        return self.status == "undecided"

    def to_json(self) -> dict:
        """status, reason, detail, value, limit, place (only the fields that are set)."""
        out: dict[str, Any] = {"status": self.status, "reason": self.reason}
        if self.detail:
            out["detail"] = self.detail
        for name in ("value", "limit"):
            x = getattr(self, name)
            if x is not None and math.isfinite(x):
                out[name] = round(float(x), 4)
        if self.place is not None:
            out["place_m"] = [round(float(c), 3) for c in self.place]
        return out
