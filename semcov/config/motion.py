"""Motion limits, model parameters and planner settings of the grounding stage, as pydantic models.

A robot's `motion:` mapping in the world file is validated here against its platform's schema
(`QuadrupedMotion` or `UAVMotion`), the world's optional `geometry:` mapping against `GeometrySpec`
and `grounding:` against `GroundingSpec`, once, when the world is read (`semcov.config.world`). Every
field has a default (a ~13 kg Go1-class quadruped, a 0.775 kg quadrotor), so a world may give
none, some or all. SI units throughout: metres, seconds, radians unless a field name
says `_deg`, kilograms, newtons. Bad values raise SemcovError naming the field.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any, Literal, Mapping

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from semcov.config.validation import Float, Int, Seed, field_errors
from semcov.core.errors import SemcovError
from semcov.core.team import Robot


MODELS_DIR = Path(__file__).resolve().parents[2] / "dynamics" / "models"
"""Where `QuadrupedMotion.model` files live (dynamics/models/ of the source tree)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    def signature(self) -> str:
        """A short stable hash of every field (cache keys depend on it)."""
        blob = json.dumps(self.model_dump(mode="json"), sort_keys=True).encode()
        return hashlib.sha1(blob).hexdigest()[:16]


class PlannerSettings(_Strict):
    """OMPL control-space planning of one segment between consecutive waypoints.

    planner: "auto" picks the first available of RRT, KPIECE1, EST; or name one of them.
    time_budget_s: search budget of one OMPL solve, counted in propagation steps (a fixed number per second
        of budget, so the result does not depend on machine load), with a wall-clock safety net at 30x;
        running out of either is reported as planner_timeout.
    goal_tolerance_m: distance from the goal waypoint (metres) at which a segment counts as arrived.
    propagation_step_s: integration step of the reduced-order dynamics.
    max_control_steps: longest duration of one control, in propagation steps.
    """

    planner: Literal["auto", "RRT", "KPIECE1", "EST"] = "auto"
    time_budget_s: Float = Field(default=1.0, gt=0, le=60)
    goal_tolerance_m: Float = Field(default=0.35, gt=0)
    propagation_step_s: Float = Field(default=0.1, gt=0, le=1)
    max_control_steps: Int = Field(default=8, ge=1, le=100)


class QuadrupedMotion(_Strict):
    """Limits of a legged ground robot (defaults: a Go1-class ~13 kg quadruped).

    max_speed_mps, max_accel_mps2, max_yaw_rate_rps: reduced-order (unicycle) limits.
    body_length_m, body_width_m: footprint rectangle that must fit the terrain (x forward, y left).
    max_step_height_m: highest vertical face of the support surface (the height difference between
        two adjacent support samples: a kerb, a riser, the edge of a debris piece) the robot steps
        over; a flight of lower risers is climbable whatever its total height.
    max_slope_deg: steepest local gradient of the base ground anywhere under the footprint (not a
        mean over it).
    wall_height_m: faces taller than this are walls (reported as such when explaining a refusal);
        must exceed the step height.
    swing_clearance_m: how far a swinging foot clears the highest ground under its swing.
    model: URDF of the Drake model, relative to dynamics/models/.
    """

    max_speed_mps: Float = Field(default=1.0, gt=0, le=10)
    max_accel_mps2: Float = Field(default=1.5, gt=0, le=20)
    max_yaw_rate_rps: Float = Field(default=1.5, gt=0, le=10)
    body_length_m: Float = Field(default=0.60, gt=0.05, le=3)
    body_width_m: Float = Field(default=0.30, gt=0.05, le=3)
    max_step_height_m: Float = Field(default=0.15, ge=0, le=1)
    max_slope_deg: Float = Field(default=25.0, ge=0, lt=80)
    wall_height_m: Float = Field(default=0.40, gt=0, le=5)
    swing_clearance_m: Float = Field(default=0.04, ge=0, le=0.3)
    model: str = Field(default="quadruped.urdf", pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]{0,100}\.urdf$")
    planner: PlannerSettings = PlannerSettings()

    @model_validator(mode="after")
    def _consistent(self) -> "QuadrupedMotion":
        if not (MODELS_DIR / self.model).is_file():
            shipped = sorted(p.name for p in MODELS_DIR.glob("*.urdf")) if MODELS_DIR.is_dir() else []
            raise ValueError(f"model: no URDF {self.model!r} in dynamics/models/; expected one of {shipped}")
        if self.wall_height_m <= self.max_step_height_m:
            raise ValueError(
                f"wall_height_m ({self.wall_height_m}) must exceed max_step_height_m ({self.max_step_height_m})"
            )
        return self


class UAVMotion(_Strict):
    """Limits and model parameters of a quadrotor (defaults: Drake's 0.775 kg QuadrotorPlant).

    mass_kg, arm_length_m: the Drake QuadrotorPlant's mass and rotor arm length.
    max_thrust_per_rotor_n: thrust at which a rotor saturates (hover needs m g / 4).
    flight_altitude_m: coverage altitude above the ground plane z = 0; geometry within the
        clearance of it blocks a cell unless a higher ceiling lets the UAV climb over.
    max_altitude_m: ceiling up to which the UAV may climb over geometry (default: the flight
        altitude, i.e. fixed-altitude coverage); a cell needing more (geometry + clearance) is
        refused for clearance.
    clearance_m: minimum distance kept above geometry (buildings, canopy, vehicles).
    radius_m: horizontal radius of the airframe used when clearing geometry.
    cruise_speed_mps: coverage ground speed; a segment of horizontal length d between waypoint
        altitudes dz apart must be flown in segment_time_factor * d / cruise_speed_mps +
        |dz| / max_climb_rate_mps seconds (the coverage schedule).
    max_speed_mps, max_climb_rate_mps: velocity limits of the reduced-order model.
    max_tilt_deg: largest tilt the autopilot commands (bounds horizontal acceleration).
    velocity_gain_per_s, vertical_gain_per_s: gains of the reduced-order model's horizontal and
        vertical velocity loops (a = gain (u - v)); climbing needs no tilt, so it responds faster.
    thrust_margin: share of the rotors' thrust range the planned trajectory leaves free at both
        ends (for attitude control): the reduced-order model's total thrust stays within
        [margin, 1 - margin] of four rotors at full thrust.
    tracking_tolerance_m: largest position error of the closed-loop Drake simulation.
    saturation_tolerance_s: longest time rotor commands may stay outside [0, max thrust].
    """

    mass_kg: Float = Field(default=0.775, gt=0, le=50)
    arm_length_m: Float = Field(default=0.15, gt=0, le=2)
    max_thrust_per_rotor_n: Float = Field(default=4.0, gt=0, le=500)
    flight_altitude_m: Float = Field(default=20.0, gt=0, le=500)
    max_altitude_m: Float | None = Field(default=None, gt=0, le=1000)
    clearance_m: Float = Field(default=2.0, ge=0, le=100)
    radius_m: Float = Field(default=0.3, ge=0, le=5)
    cruise_speed_mps: Float = Field(default=2.0, gt=0, le=30)
    segment_time_factor: Float = Field(default=3.0, ge=1, le=20)
    max_speed_mps: Float = Field(default=5.0, gt=0, le=50)
    max_climb_rate_mps: Float = Field(default=4.0, gt=0, le=50)
    max_tilt_deg: Float = Field(default=20.0, gt=0, lt=80)
    velocity_gain_per_s: Float = Field(default=1.5, gt=0, le=20)
    vertical_gain_per_s: Float = Field(default=3.0, gt=0, le=20)
    thrust_margin: Float = Field(default=0.2, ge=0, lt=0.5)
    tracking_tolerance_m: Float = Field(default=0.35, gt=0, le=10)
    saturation_tolerance_s: Float = Field(default=0.05, ge=0, le=10)
    planner: PlannerSettings = PlannerSettings(time_budget_s=2.0, goal_tolerance_m=0.35, propagation_step_s=0.1)

    @model_validator(mode="after")
    def _consistent(self) -> "UAVMotion":
        if self.max_altitude_m is not None and self.max_altitude_m < self.flight_altitude_m:
            raise ValueError(f"max_altitude_m ({self.max_altitude_m}) is below flight_altitude_m ({self.flight_altitude_m})")
        hover = self.mass_kg * 9.81 / 4
        if self.max_thrust_per_rotor_n * (1 - self.thrust_margin) <= hover:
            raise ValueError(
                f"max_thrust_per_rotor_n ({self.max_thrust_per_rotor_n} N) cannot hover this mass with thrust_margin "
                f"{self.thrust_margin}; expected more than m g / 4 / (1 - thrust_margin) = {hover / (1 - self.thrust_margin):.3f} N"
            )
        return self

    @property
    def ceiling_m(self) -> float:
        """Highest altitude (m) the UAV may fly: max_altitude_m, else the flight altitude."""
        return self.flight_altitude_m if self.max_altitude_m is None else self.max_altitude_m

    @property
    def hover_thrust_n(self) -> float:
        """Per-rotor thrust at hover, newtons."""
        return self.mass_kg * 9.81 / 4

    @property
    def max_accel_up_mps2(self) -> float:
        """Largest vertical acceleration all four rotors at full thrust give, m/s^2."""
        return 4 * self.max_thrust_per_rotor_n / self.mass_kg - 9.81

    @property
    def max_total_accel_mps2(self) -> float:
        """Norm of the largest thrust acceleration (all rotors at full thrust), m/s^2."""
        return 4 * self.max_thrust_per_rotor_n / self.mass_kg


class HeightDist(_Strict):
    """A truncated normal distribution of heights in metres."""

    mean: Float = Field(ge=0)
    std: Float = Field(default=0.0, ge=0)
    min: Float = Field(default=0.0, ge=0)
    max: Float = Field(default=math.inf, gt=0)

    @model_validator(mode="after")
    def _order(self) -> "HeightDist":
        if self.min > self.max:
            raise ValueError(f"min ({self.min}) exceeds max ({self.max})")
        return self


class DebrisSpec(_Strict):
    """Debris on blocked roads: pieces per cell (Poisson mean), piece edge length range and heights."""

    pieces_per_cell: Float = Field(default=4.0, ge=0, le=100)
    size_m: tuple[Float, Float] = (0.2, 0.7)
    height_m: HeightDist = HeightDist(mean=0.10, std=0.06, min=0.02, max=0.35)

    @model_validator(mode="after")
    def _sizes(self) -> "DebrisSpec":
        if not 0 < self.size_m[0] <= self.size_m[1]:
            raise ValueError(f"size_m must be 0 < low <= high, got {list(self.size_m)}")
        return self


class TreeSpec(_Strict):
    """Trees: canopy top height, canopy base height and trunk radius (metres)."""

    canopy_height_m: HeightDist = HeightDist(mean=7.0, std=1.5, min=3.0, max=15.0)
    canopy_base_m: Float = Field(default=2.0, gt=0)
    trunk_radius_m: Float = Field(default=0.15, gt=0, le=2)


class BoxObstacle(_Strict):
    """An extra axis-aligned box (metres, x east / y north of the grid's bottom-left corner).

    height_m is the height of its top above the base ground; bottom_m that of its underside: 0 (the
    default) stands on the ground, more makes an overhang a ground robot may pass under if its
    trunk fits (a canopy, a beam, a slab resting on rubble).
    """

    center_m: tuple[Float, Float]
    size_m: tuple[Float, Float]
    height_m: Float = Field(gt=0)
    bottom_m: Float = Field(default=0.0, ge=0)

    @model_validator(mode="after")
    def _positive(self) -> "BoxObstacle":
        if min(self.size_m) <= 0:
            raise ValueError(f"size_m must be positive, got {list(self.size_m)}")
        if self.bottom_m >= self.height_m:
            raise ValueError(f"bottom_m ({self.bottom_m}) must be below height_m ({self.height_m})")
        return self


class GeometrySpec(_Strict):
    """Per-class 3D geometry of a world (the world file's optional `geometry:` section).

    Building heights per damage level, rubble, debris, vehicles, trees and water turn the semantic
    grid into a height field; `elevation_m` optionally gives a per-cell ground elevation (R x C,
    bilinear between cell centres: slopes), `boxes` adds extra obstacles. `resolution_m` is the
    height-field spacing (cell_size_m must be a whole multiple of it); by default the spacing
    nearest 0.1 m that divides the cell. `seed` defaults to the world's seed.
    """

    resolution_m: Float | None = Field(default=None, gt=0.01, le=1.0)
    seed: Seed | None = None
    building_no_damage: HeightDist = HeightDist(mean=9.0, std=2.0, min=3.0, max=25.0)
    building_medium_damage: HeightDist = HeightDist(mean=7.0, std=2.0, min=2.5, max=20.0)
    building_major_damage: HeightDist = HeightDist(mean=4.0, std=1.5, min=1.0, max=12.0)
    building_total_destruction: HeightDist = HeightDist(mean=1.5, std=0.6, min=0.3, max=4.0)
    vehicle: HeightDist = HeightDist(mean=1.6, std=0.2, min=1.2, max=3.5)
    debris: DebrisSpec = DebrisSpec()
    tree: TreeSpec = TreeSpec()
    water_depth_m: Float = Field(default=1.0, ge=0)
    elevation_m: list[list[Float]] | None = None
    boxes: list[BoxObstacle] = Field(default_factory=list, max_length=10_000)

    @model_validator(mode="after")
    def _rectangular(self) -> "GeometrySpec":
        e = self.elevation_m
        if e is not None:
            widths = {len(row) for row in e}
            if not e or len(widths) != 1 or 0 in widths:
                raise ValueError("elevation_m: expected a non-empty rectangular list of rows (one height per cell), "
                                 f"got {len(e)} rows of lengths {sorted(widths)[:6]}")
            if any(abs(v) > 10_000 for row in e for v in row):
                raise ValueError("elevation_m: expected heights within +-10000 m")
        return self


class GroundingSpec(_Strict):
    """How the grounding stage treats what it could not decide (the world file's `grounding:`).

    undecided: "exclude" (default) keeps a cell whose only ways in ran out of planning budget out of
        the robot's admitted cells, so it is never counted as covered; "admit" is the optimistic
        opt-in that lets such cells stay (they are still reported as undecided).
    """

    undecided: Literal["exclude", "admit"] = "exclude"


def motion_limits(platform: str, motion: dict[str, Any], where: str = "motion") -> QuadrupedMotion | UAVMotion | None:
    """Validate a robot's `motion` mapping for its platform; None for platform "other" without one.

    Raises SemcovError naming the offending field, e.g. `robots[0].motion.max_step_height_m`; a
    `motion` mapping on a robot whose platform is "other" (or omitted) is an error naming the
    platform field, since no model could apply those limits.
    """
    schemas: dict[str, type[QuadrupedMotion] | type[UAVMotion]] = {"quadruped": QuadrupedMotion, "uav": UAVMotion}
    schema = schemas.get(platform)
    if schema is None:
        if motion:
            owner = where.rsplit(".", 1)[0] if "." in where else "robot"
            raise SemcovError(
                f"{owner}.platform: motion limits are given ({', '.join(sorted(motion))}) but the platform is "
                f"{platform!r}, which has no motion model; expected platform: quadruped or uav"
            )
        return None
    try:
        return schema.model_validate(dict(motion or {}))
    except ValidationError as e:
        raise SemcovError("; ".join(field_errors(e, where))) from None


def geometry_spec(doc: dict[str, Any] | None, where: str = "geometry") -> GeometrySpec:
    """Validate a world's `geometry` mapping (None gives the defaults); SemcovError names the field."""
    try:
        return GeometrySpec.model_validate(dict(doc or {}))
    except ValidationError as e:
        raise SemcovError("; ".join(field_errors(e, where))) from None


def motion_of(robot: Robot) -> QuadrupedMotion | UAVMotion | None:
    """The motion limits in force for `robot`: those its world gave (`Robot.motion`, validated when
    the world was read), else its platform's defaults; None for platform "other". A robot built in
    code may carry a raw mapping, validated here."""
    if isinstance(robot.motion, (QuadrupedMotion, UAVMotion)):
        return robot.motion
    if robot.motion is not None and not isinstance(robot.motion, Mapping):
        raise SemcovError(f"robot {robot.name!r}.motion: expected QuadrupedMotion, UAVMotion, a mapping of limits or None, "
                          f"got {type(robot.motion).__name__}")
    return motion_limits(robot.platform, dict(robot.motion or {}))
