"""World-file section `operations:`: robots that share the ground and the air, and robots that drop out.

    operations:
      deconfliction:               # plan.json's `deconfliction` section (semcov.run.deconfliction)
        enabled: true
        ground_separation_cells: 0 # ground robots never in one cell at once (Chebyshev cells)
        uav_separation_cells: 1    # UAVs never in one cell or in touching cells
        orders: 8                  # priority orders tried
      dropout:                     # the closed loop's liveliness (semcov.mission.dropout)
        heartbeat_s: 1.0           # a live robot announces itself this often
        timeout_s: 3.0             # a robot not heard from for longer is declared lost
        lost:                      # scripted losses (tests, benchmarks): the robot falls silent at t
          - {robot: spot, t: 60.0, back: 120.0}   # and, with `back`, is heard again then

Times in seconds of the mission clock. `check_operations` checks the robot names against the team.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from semcov.config.mission import MAX_TIME_S
from semcov.config.validation import Bool, Float, Int
from semcov.core.errors import SemcovError


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class DeconflictionSpec(_Strict):
    """`operations.deconfliction`: separations (cells, Chebyshev) and the priority orders tried."""

    enabled: Bool = True
    ground_separation_cells: Int = Field(default=0, ge=0, le=10)
    uav_separation_cells: Int = Field(default=1, ge=0, le=10)
    orders: Int = Field(default=8, ge=1, le=1000)


class LossSpec(_Strict):
    """One scripted loss: `robot` falls silent at `t` (s) and, with `back` (s, later than t), is heard again."""

    robot: str = Field(min_length=1, max_length=200)
    t: Float = Field(ge=0, le=MAX_TIME_S)
    back: Float | None = Field(default=None, ge=0, le=MAX_TIME_S)

    @model_validator(mode="after")
    def _order(self) -> "LossSpec":
        if self.back is not None and self.back <= self.t:
            raise ValueError(f"back ({self.back} s) must be later than t ({self.t} s)")
        return self


class DropoutSpec(_Strict):
    """`operations.dropout`: liveliness heartbeat and timeout (s), and the scripted losses."""

    heartbeat_s: Float = Field(default=1.0, gt=0, le=3600)
    timeout_s: Float = Field(default=3.0, gt=0, le=MAX_TIME_S)
    lost: list[LossSpec] = Field(default_factory=list, max_length=1000)

    @model_validator(mode="after")
    def _timeout(self) -> "DropoutSpec":
        if self.timeout_s <= self.heartbeat_s:
            raise ValueError(f"timeout_s ({self.timeout_s} s) must exceed heartbeat_s ({self.heartbeat_s} s): "
                             "a live robot would be declared lost between two heartbeats")
        return self


class OperationsSpec(_Strict):
    """The `operations:` section."""

    deconfliction: DeconflictionSpec = DeconflictionSpec()
    dropout: DropoutSpec = DropoutSpec()


def check_operations(spec: OperationsSpec, robot_names: list[str]) -> None:
    """SemcovError unless every scripted loss names a robot of the team and one robot's losses do
    not overlap (a robot is lost again only after it came back)."""
    last: dict[str, float | None] = {}
    for i, loss in enumerate(sorted(spec.dropout.lost, key=lambda x: x.t)):
        where = f"operations.dropout.lost[{spec.dropout.lost.index(loss)}]"
        if loss.robot not in robot_names:
            raise SemcovError(f"{where}.robot: no robot named {loss.robot!r} in the team (robots: {', '.join(robot_names)})")
        if loss.robot in last:
            prev = last[loss.robot]
            if prev is None or loss.t < prev:
                raise SemcovError(f"{where}.t: {loss.robot} is lost again at {loss.t} s before it came back "
                                  f"({'never' if prev is None else f'at {prev} s'})")
        last[loss.robot] = loss.back
