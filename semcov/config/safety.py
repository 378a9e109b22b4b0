"""World-file section `safety:`: how the closed loop keeps robots out of cells a wrong map admits.

    safety:
      enabled: true          # false: robots step onto every cell their map admits (the earlier loop)
      entry_threshold: 0.99  # a robot enters a cell only when the team's belief that the cell
                             # admits it (map prior x every viewpoint's reading) reaches this
      map_prior: 0.9         # belief in a mapped class where the grid carries no class posterior
      planning_threshold: 0.7  # a cell is planned for a robot only when the segmenter's posterior
                             # mass on the robot's capability set reaches this (0: every cell the
                             # map's class admits; grids without a posterior, and enabled: false,
                             # are not affected; a robot's start cell is always its own)
      scout: true            # robots that can see ahead (UAVs) order their coverage so that cells on
                             # the ground robots' next steps are read before those robots get there
      scout_horizon: 8       # steps of a ground robot's route that scouting looks ahead

The rule itself is `semcov.mission.safety`; the defaults are measured in BENCHMARKS.md
("Safe coverage with an imperfect map").
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


PLANNING_THRESHOLD = 0.7
"""Default `safety.planning_threshold` (posterior mass 0..1): measured in BENCHMARKS.md ("Planning
only what the segmenter is sure of")."""


class SafetySpec(BaseModel):
    """The `safety:` section (probabilities 0..1, steps)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = True
    entry_threshold: float = Field(default=0.99, gt=0, lt=1)
    map_prior: float = Field(default=0.9, gt=0, lt=1)
    planning_threshold: float = Field(default=PLANNING_THRESHOLD, ge=0, lt=1)
    scout: bool = True
    scout_horizon: int = Field(default=8, ge=1, le=1000)
