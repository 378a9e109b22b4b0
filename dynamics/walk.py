"""Drake contact simulation of the quadruped walking a planned base path with a crawl gait.

Gait: the crawl of `dynamics.gait` (one leg in the air at a time, footholds chosen on the terrain).
The trunk's height, roll and pitch follow the plane through the feet that carry it
(`QuadrupedModel.body_frame`).

Control, every 10 ms. Joint targets are the legs' analytic inverse kinematics (dimensions read
from the plant's joint frames) of foot targets in the trunk frame: stance feet placed from the
reference trunk pose (so the stance legs carry the trunk to its reference), the swing foot from
the measured trunk pose (so a sagging or turning trunk does not drag it along the ground), with a
smooth hand-over after lift-off and after landing, once the landed leg has taken its load.
Reference joint velocities are differences of the reference itself. A foot that touches the
ground in the second half of its swing is latched there (early touchdown); one that lands is
latched where it is. Feed-forward torques hold the robot up: vertical foot forces balancing
gravity on the floating base, shared by a weighted least-norm rule that unloads a leg before it
lifts and loads it after landing, mapped through the foot Jacobians. The plant's PD actuators (kp
400 N m/rad, kd 8 N m s/rad) add feedback; the sum is clamped at the URDF effort limits. Plant: a
discrete MultibodyPlant (2 ms; Drake's SAP solver, lagged contact approximation) on a half-space
at the lowest ground of the walked corridor and one box per rectangle of equal-height terrain
cells above it (Coulomb friction 0.9). Speed: a 0.16 m stride per 3 s gait cycle (~0.05 m/s).

Verdict: `fall` if the trunk's height above the terrain drops below `floor_m` or its tilt from the
reference attitude exceeds `max_tilt_rad` (the simulation stops there); `torque` if a joint's
torque demand (feed-forward + PD), averaged over 30 ms, exceeds its effort limit; `tracking` if
the trunk leaves the gait's reference position by more than `max_error_m`, or the planned path
point (same progress) by more than `max_deviation_m`. Frames: world x east, y north, z up,
metres; the trunk frame is x forward, y left, z up.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from dynamics.gait import GaitConfig, Phase, _Path, _Schedule, _smooth, _swing_point, load_shares, plan_crawl
from dynamics.quadruped import FOOT_RADIUS, LEGS, MODELS, HeightFn, QuadrupedModel
from semcov.core.errors import SemcovError

JOINTS = ("hip", "thigh", "calf")
LOG_DT = 0.01  # s, reference knots and state log period


@dataclass
class WalkResult:
    """Outcome of a simulated walk. Errors in metres / radians, torque as |demand| / effort limit
    (30 ms mean), `distance_m` the planned arc length the gait had reached when the simulation
    ended (the whole path unless it fell), times in seconds."""

    ok: bool
    reason: str
    detail: str
    max_tracking_error_m: float  # trunk xy from the gait's reference trunk position
    max_path_deviation_m: float  # trunk xy from the planned path point at the same arc length
    max_tilt_rad: float
    max_torque_ratio: float
    min_height_m: float
    distance_m: float
    sim_time_s: float
    wall_s: float
    swings: int
    times: np.ndarray | None = None  # (N,) s, log times
    trunk_xyz: np.ndarray | None = None  # (N, 3) world m, simulated trunk positions
    reference_xy: np.ndarray | None = None  # (N, 2) world m, planned path points at the same progress
    gait_xy: np.ndarray | None = None  # (N, 2) world m, the gait's reference trunk positions (path + sway)
    tilt_rad: np.ndarray | None = None  # (N,) trunk tilt from the reference attitude
    torque_ratio: np.ndarray | None = None  # (N, A) |torque demand| / effort limit per actuator
    actuators: tuple[str, ...] = ()  # joint names of torque_ratio's columns


class LegIK:
    """Closed-form inverse kinematics of the model's legs (trunk frame), dimensions read from a
    finalized MultibodyPlant of the model (hip, thigh and knee joint frames, foot frame)."""

    def __init__(self, plant):
        ctx = plant.CreateDefaultContext()  # zero joint angles: legs straight down
        trunk = plant.GetBodyByName("trunk").body_frame()

        def at(frame):
            return plant.CalcRelativeTransform(ctx, trunk, frame).translation()

        self.hip, self.offset, self.l1, self.l2 = {}, {}, {}, {}
        for leg in LEGS:
            hip, thigh, calf = (plant.GetJointByName(f"{leg}_{j}_joint") for j in JOINTS)
            self.hip[leg] = at(hip.frame_on_child()).copy()
            t = at(thigh.frame_on_child()) - self.hip[leg]
            self.offset[leg] = (float(t[0]), float(t[1]))
            self.l1[leg] = float(np.linalg.norm(at(calf.frame_on_child()) - at(thigh.frame_on_child())))
            self.l2[leg] = float(np.linalg.norm(at(plant.GetFrameByName(f"{leg}_foot")) - at(calf.frame_on_child())))
        self._stacked = (np.array([self.hip[lg] for lg in LEGS]), np.array([self.offset[lg][0] for lg in LEGS]),
                         np.array([self.offset[lg][1] for lg in LEGS]), np.array([self.l1[lg] for lg in LEGS]),
                         np.array([self.l2[lg] for lg in LEGS]))

    def solve(self, leg: str, p_b: np.ndarray) -> np.ndarray:
        """(K, 3) joint angles (abduction, hip, knee; rad) putting the foot centre at (K, 3) trunk-
        frame points `p_b`; targets out of reach are clamped to the reachable workspace."""
        ox, d = self.offset[leg]
        return _leg_angles(np.atleast_2d(p_b) - self.hip[leg], ox, d, self.l1[leg], self.l2[leg])

    def solve_all(self, p_b: np.ndarray) -> np.ndarray:
        """(4, 3) joint angles of the four legs (LEGS order) for their feet at the (4, 3) trunk-frame
        points `p_b`: `solve` of each leg, in one vectorised pass."""
        hip, ox, d, l1, l2 = self._stacked
        return _leg_angles(p_b - hip, ox, d, l1, l2)


def _leg_angles(p, ox, d, l1, l2) -> np.ndarray:
    """Closed-form leg IK on hip-relative trunk-frame foot points p (K, 3); the leg dimensions are
    scalars or (K,) arrays (abduction offsets ox, d and link lengths l1, l2, metres)."""
    r = np.maximum(np.hypot(p[:, 1], p[:, 2]), abs(d) + 1e-6)
    q1 = np.arctan2(p[:, 2], p[:, 1]) + np.arccos(np.clip(d / r, -1, 1))
    q1 = (q1 + math.pi) % (2 * math.pi) - math.pi
    x = p[:, 0] - ox
    z = -np.sin(q1) * p[:, 1] + np.cos(q1) * p[:, 2]
    c3 = np.clip((x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
    q3 = -np.arccos(c3)
    q2 = np.arctan2(-x, -z) - np.arctan2(l2 * np.sin(q3), l1 + l2 * np.cos(q3))
    return np.column_stack([q1, q2, q3])


def _terrain_boxes(height: HeightFn, lo: np.ndarray, hi: np.ndarray,
                   res: float) -> tuple[float, list[tuple[tuple[float, float, float], tuple[float, float, float]]]]:
    """Ground of the corridor [lo, hi] (world x, y): lowest height and boxes (centre, size) for
    runs along x of equal-height cells above it; cells are [k res, (k+1) res) squares."""
    ix = np.arange(math.floor(lo[0] / res), math.ceil(hi[0] / res))
    iy = np.arange(math.floor(lo[1] / res), math.ceil(hi[1] / res))
    cx, cy = (ix + 0.5) * res, (iy + 0.5) * res
    gx, gy = np.meshgrid(cx, cy, indexing="ij")
    h = np.asarray(height(gx, gy), dtype=np.float64)
    ground = float(h.min())
    # runs of equal height along x in each row, then identical runs of consecutive rows merged
    # into one rectangle (few anchored geometries keep SceneGraph's broadphase small)
    open_runs: dict[tuple, list] = {}
    boxes: list[tuple[tuple, list]] = []
    for j in range(len(iy)):
        row = h[:, j]
        runs = set()
        k = 0
        while k < len(ix):
            if row[k] <= ground + 1e-3:
                k += 1
                continue
            e = k
            while e + 1 < len(ix) and abs(row[e + 1] - row[k]) < 1e-4:
                e += 1
            runs.add((int(ix[k]), int(ix[e]), round(float(row[k]), 4)))
            k = e + 1
        for key in list(open_runs):
            if key not in runs:
                boxes.append((key, open_runs.pop(key)))
        for key in runs:
            open_runs.setdefault(key, [int(iy[j]), int(iy[j])])[1] = int(iy[j])
    boxes.extend(open_runs.items())
    out = []
    for (k0, k1, top), (j0, j1) in boxes:
        x0, x1, y0, y1 = k0 * res, (k1 + 1) * res, j0 * res, (j1 + 1) * res
        out.append(((0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (ground + top)), (x1 - x0, y1 - y0, top - ground)))
    return ground, out


@dataclass(frozen=True)
class WalkTolerances:
    """When a walk is refused (module docstring): metres and radians."""

    max_error_m: float = 0.10  # trunk xy from the gait's reference trunk position
    max_deviation_m: float = 0.15  # trunk xy from the planned path point at the same progress
    max_tilt_rad: float = 0.3  # trunk tilt from the reference attitude (a fall beyond it)
    floor_m: float = 0.15  # trunk height above the terrain (a fall below it)


@dataclass(frozen=True)
class WalkConfig:
    """Everything `simulate_walk` takes besides the model, the path and the ground.

    Attributes:
        dt: the plant's discrete time step (s), 0 < dt <= 0.005.
        horizon_m: progress to walk (see `_Path`); the whole path when None.
        gait: the crawl (`GaitConfig`).
        gains: joint PD gains (kp N m/rad, kd N m s/rad) of the plant's actuators.
        terrain_res: spacing (m) of the terrain boxes built from the height function.
        tolerances: when the walk is refused (`WalkTolerances`).
        effort_scale: multiplies every actuator's effort limit (what-if checks).
        trunk_mass_kg: replaces the trunk's mass when given (what-if checks).
    """

    dt: float = 2e-3
    horizon_m: float | None = None
    gait: GaitConfig = GaitConfig()
    gains: tuple[float, float] = (400.0, 8.0)
    terrain_res: float = 0.05
    tolerances: WalkTolerances = WalkTolerances()
    effort_scale: float = 1.0
    trunk_mass_kg: float | None = None

    def validated(self) -> "WalkConfig":
        """This config, or SemcovError naming the field that is out of range."""
        if not (0 < self.dt <= 0.005):
            raise SemcovError(f"walk dt: expected 0 < dt <= 0.005 s, got {self.dt}")
        if self.effort_scale <= 0 or (self.trunk_mass_kg is not None and self.trunk_mass_kg <= 0):
            raise SemcovError("walk: effort_scale and trunk_mass_kg must be positive")
        return self


class WalkPlant:
    """The plant: a discrete MultibodyPlant (Drake's SAP) of the model on the terrain of the walked
    corridor (a half-space at its lowest ground, one box per run of equal-height cells above it),
    its actuators' PD gains and effort limits set, inside a DiagramBuilder diagram and Simulator.

    Input ports: the desired joint state (`command`: positions and velocities, actuator order)
    and feed-forward actuation; output: the state (`trunk_pose`, `positions`, `velocities`,
    `foot`). World frame, metres, radians, N m."""

    def __init__(self, model: QuadrupedModel, height: HeightFn, corridor_xy: np.ndarray, config: WalkConfig):
        from pydrake.geometry import Box, HalfSpace
        from pydrake.math import RigidTransform
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
        from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder

        self.gains = config.gains
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlantSceneGraph(builder, config.dt)
        (instance,) = Parser(plant).AddModels(str(MODELS / model.motion.model))
        friction = CoulombFriction(0.9, 0.8)
        lo, hi = corridor_xy.min(axis=0) - 0.45, corridor_xy.max(axis=0) + 0.45
        ground, boxes = _terrain_boxes(height, lo, hi, config.terrain_res)
        plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, ground]), HalfSpace(), "ground", friction)
        for k, (c, size) in enumerate(boxes):
            plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform(list(c)), Box(*size), f"terrain{k}", friction)
        acts = []
        for k in range(plant.num_actuators()):
            act = plant.get_joint_actuator(JointActuatorIndex(k))
            act.set_controller_gains(PdControllerGains(p=config.gains[0], d=config.gains[1]))
            if config.effort_scale != 1.0:
                act.set_effort_limit(act.effort_limit() * config.effort_scale)
            leg, joint = act.joint().name().split("_")[:2]
            acts.append((leg, JOINTS.index(joint), act))
        plant.Finalize()
        self.plant, self.acts = plant, acts
        self.ik = LegIK(plant)
        self.act_leg = np.array([LEGS.index(leg) for leg, _, _ in acts])  # (leg, joint) of each actuator in solve_all's output
        self.act_joint = np.array([j for _, j, _ in acts])
        self.sim = Simulator(builder.Build())
        self.ctx = plant.GetMyMutableContextFromRoot(self.sim.get_mutable_context())
        self.trunk = plant.GetBodyByName("trunk")
        self.feet_frames = [plant.GetFrameByName(f"{leg}_foot") for leg in LEGS]
        if config.trunk_mass_kg is not None:
            self.trunk.SetMass(self.ctx, float(config.trunk_mass_kg))
        self.qpos = np.array([act.joint().position_start() for _, _, act in acts])
        self.vpos = np.array([act.joint().velocity_start() for _, _, act in acts])
        self.limits = np.array([act.effort_limit() for _, _, act in acts])
        self._desired = plant.get_desired_state_input_port(instance)
        self._actuation = plant.get_actuation_input_port(instance)

    @property
    def actuator_names(self) -> tuple[str, ...]:
        """Joint names of the actuators, in actuator order."""
        return tuple(act.joint().name() for _, _, act in self.acts)

    def start(self, rot: np.ndarray, pos: np.ndarray, q: np.ndarray, shares: np.ndarray) -> np.ndarray:
        """Place the trunk at (rot, pos) and the joints at q (actuator order), command q at rest
        with the feed-forward torques carrying the load `shares` there, and initialise the
        simulator. Returns those torques (N m, actuator order)."""
        from pydrake.math import RigidTransform, RotationMatrix

        self.plant.SetFreeBodyPose(self.ctx, self.trunk, RigidTransform(RotationMatrix(rot), pos))
        for a, (_, _, act) in enumerate(self.acts):
            act.joint().set_angle(self.ctx, float(q[a]))
        self.desire(q, np.zeros(len(self.acts)))
        u_ff = self.support_torques(shares)
        self.feed_forward(u_ff)
        self.sim.Initialize()
        return u_ff

    def desire(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Hold the desired joint state (q rad, qd rad/s; actuator order)."""
        self._desired.FixValue(self.ctx, np.concatenate([q, qd]))

    def feed_forward(self, u_ff: np.ndarray) -> None:
        """Hold the feed-forward actuator torques u_ff (N m; actuator order)."""
        self._actuation.FixValue(self.ctx, u_ff)

    def advance(self, t: float) -> None:
        """Simulate up to time t (s)."""
        self.sim.AdvanceTo(t)

    def trunk_pose(self):
        """The trunk's RigidTransform in the world."""
        return self.plant.EvalBodyPoseInWorld(self.ctx, self.trunk)

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of the actuated joints (actuator order)."""
        return self.plant.GetPositions(self.ctx)[self.qpos], self.plant.GetVelocities(self.ctx)[self.vpos]

    def foot(self, leg: int) -> np.ndarray:
        """(3,) world position of the foot centre of leg `leg` (LEGS order)."""
        return self.plant.CalcPointsPositions(self.ctx, self.feet_frames[leg], np.zeros(3), self.plant.world_frame()).ravel()

    def torque_ratio(self, u_ff: np.ndarray, q_ref: np.ndarray, qd_ref: np.ndarray) -> np.ndarray:
        """(A,) |torque demand| / effort limit per actuator: feed-forward plus PD on the reference
        (q_ref, qd_ref) held over the interval just simulated."""
        q, qd = self.joint_state()
        return np.abs(u_ff + self.gains[0] * (q_ref - q) + self.gains[1] * (qd_ref - qd)) / self.limits

    def support_torques(self, shares: np.ndarray) -> np.ndarray:
        """Feed-forward actuator torques (N m, actuator order) holding the robot up quasi-statically
        at the simulated state: vertical foot forces balancing gravity on the floating base, split
        by the weighted least-norm rule f = C A^T (A C A^T)^+ b with C = diag(shares), pulling
        forces dropped; u = -(tau_g + sum_i f_i J_z,i) on the leg joints."""
        from pydrake.multibody.tree import JacobianWrtVariable

        plant, ctx = self.plant, self.ctx
        tau_g = plant.CalcGravityGeneralizedForces(ctx)
        jz = np.stack([plant.CalcJacobianTranslationalVelocity(ctx, JacobianWrtVariable.kV, f, np.zeros(3),
                                                               plant.world_frame(), plant.world_frame())[2]
                       for f in self.feet_frames])  # (4, nv)
        a = jz[:, :6].T
        c = np.maximum(shares, 1e-3)
        f = c * (a.T @ np.linalg.pinv((a * c) @ a.T) @ -tau_g[:6])
        f = np.where(shares > 0, np.maximum(f, 0.0), 0.0)
        return -(tau_g + f @ jz)[self.vpos]


@dataclass
class CrawlCommand:
    """What the controller asks of the plant at one control tick: joint targets `q` (rad) and
    their velocities `qd` (rad/s) in actuator order, the legs' load `shares` (LEGS order), and the
    reference trunk frame (`rot`, `pos`, world) and planned path pose (`pose`: x, y, yaw)."""

    q: np.ndarray
    qd: np.ndarray
    shares: np.ndarray
    rot: np.ndarray
    pos: np.ndarray
    pose: np.ndarray


class CrawlController:
    """The controller: from the crawl's schedule and the measured trunk pose, the joint targets
    of every control tick (module docstring: stance feet from the reference trunk pose, the swing
    foot from the measured one, touchdown latches) and the legs' load shares.

    `foot_at(leg)` gives the simulated foot position (world, m) for the latches."""

    def __init__(self, model: QuadrupedModel, path: _Path, schedule: _Schedule, height: HeightFn, plant: WalkPlant):
        self.model, self.path, self.schedule, self.height = model, path, schedule, height
        self.ik, self.act_leg, self.act_joint = plant.ik, plant.act_leg, plant.act_joint
        self.foot_at = plant.foot
        self.stance = model.footholds(path.pose(0.0), height)
        self.current: Phase | None = None
        self.down = False

    def reference(self, t: float, stance_feet: np.ndarray, measured: tuple[np.ndarray, np.ndarray] | None = None,
                  down: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(joint targets, trunk rot, trunk pos, path pose, load shares) at time t for the stance
        feet `stance_feet` (4, 3), with the swing foot placed from the `measured` (rot, pos) trunk
        frame when given; `down`: the swing foot has touched down."""
        ph, u = self.schedule.at(t)
        w = _smooth(u)
        pose = self.path.pose(ph.s_from + (ph.s_to - ph.s_from) * float(w))
        pose_b = pose.copy()
        pose_b[:2] += ph.sway_from + (ph.sway_to - ph.sway_from) * w
        # trunk height, roll and pitch from the plane through the feet that carry it (the swing
        # foot's share moves from lift-off to landing), so the reference attitude never jumps
        support = stance_feet.copy()
        feet = stance_feet.copy()
        swinging = ph.leg >= 0 and not down
        if swinging:
            support[ph.leg] = stance_feet[ph.leg] + (ph.feet_to[ph.leg] - stance_feet[ph.leg]) * w
            feet[ph.leg] = _swing_point(stance_feet[ph.leg], ph.feet_to[ph.leg], ph.apex, u)
        rot, pos, _ = self.model.body_frame(pose_b, support)
        p_b = (feet - pos) @ rot
        if measured is not None:
            # the swing foot follows its world-frame path from where the trunk really is (a
            # sagging or pitching trunk must not drag it over the ground or push it into it);
            # a stance foot is placed from the reference trunk pose, so the stance legs carry the
            # trunk to its reference. Between the two, the weight `c` ramps after lift-off and
            # while a landed leg takes its load, so no joint target jumps.
            c = np.zeros(4)
            if ph.leg >= 0:
                c[ph.leg] = 1.0 if down else _smooth(u / 0.3)
            if ph.load >= 0:
                c[ph.load] = 1.0 - _smooth((u - 0.5) / 0.5)  # once it carries its share of the load
            p_b += c[:, None] * ((feet - measured[1]) @ measured[0] - p_b)
        return self.ik.solve_all(p_b)[self.act_leg, self.act_joint], rot, pos, pose, load_shares(ph, u)

    def _latch(self, leg: int, only_on_ground: bool = False) -> bool:
        """Latch the foot of `leg` where the simulation has it (it is a stance foot from now on);
        with `only_on_ground`, only if it touches the ground (within 3 mm). Returns whether it did."""
        foot = self.foot_at(leg)
        if only_on_ground:
            ring = FOOT_RADIUS * np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])
            ground_z = float(np.max(self.height(foot[0] + ring[:, 0], foot[1] + ring[:, 1])))
            if foot[2] - FOOT_RADIUS - ground_z > 0.003:
                return False
        self.stance[leg] = foot
        return True

    def update(self, t: float, measured: tuple[np.ndarray, np.ndarray]) -> CrawlCommand:
        """The command at control tick t (s) from the measured trunk frame (rot, pos): phase
        hand-overs and touchdown latches first, then the reference and its velocity."""
        ph, u = self.schedule.at(t)
        current = self.current
        if current is not None and ph is not current:
            if current.leg >= 0 and not self.down and not self._latch(current.leg, only_on_ground=True):
                self.stance[current.leg] = current.feet_to[current.leg]  # not down yet: it goes on to its foothold
            self.down = False
        elif ph.leg >= 0 and u > 0.5 and not self.down and self._latch(ph.leg, only_on_ground=True):
            self.down = True  # touched down early: the foot stays where it landed
        self.current = current = ph
        q_t, rot, pos, pose, shares = self.reference(t, self.stance, measured, self.down)
        # reference joint velocity from the reference itself (same footholds), so a touchdown
        # latch never turns into a velocity spike
        ahead = self.stance
        if current.leg >= 0 and not self.down and self.schedule.at(t + LOG_DT)[0] is not current:
            ahead = self.stance.copy()  # the swing ends within the step: its foot is down on its foothold
            ahead[current.leg] = current.feet_to[current.leg]
        qd_t = (self.reference(t + LOG_DT, ahead, measured, self.down)[0] - q_t) / LOG_DT
        return CrawlCommand(q_t, qd_t, shares, rot, pos, pose)


class WalkLog:
    """The logger: trunk states, references, tilts, heights and torque ratios every LOG_DT, and
    the verdict of the walk over them (`result`)."""

    def __init__(self, tolerances: WalkTolerances):
        self.tol = tolerances
        self.times: list[float] = []
        self.xyz: list[np.ndarray] = []
        self.ref_xy: list[np.ndarray] = []
        self.gait_xy: list[np.ndarray] = []
        self.tilts: list[float] = []
        self.heights: list[float] = []
        self.ratios: list[np.ndarray] = []

    def record(self, t: float, trunk_rot: np.ndarray, trunk_p: np.ndarray, cmd: CrawlCommand, ground_z: float) -> bool:
        """Log one tick (simulated trunk rotation and position, the command's references, the
        ground height under the trunk); returns whether the robot fell (height or tilt)."""
        self.times.append(t)
        self.xyz.append(trunk_p.copy())
        self.ref_xy.append(cmd.pose[:2])
        self.gait_xy.append(cmd.pos[:2])
        self.tilts.append(float(np.arccos(np.clip(trunk_rot[:, 2] @ cmd.rot[:, 2], -1, 1))))
        self.heights.append(float(trunk_p[2] - ground_z))
        return self.heights[-1] < self.tol.floor_m or self.tilts[-1] > self.tol.max_tilt_rad

    def result(self, fell: bool, actuators: tuple[str, ...], distance_m: float, swings: int, wall_s: float) -> WalkResult:
        """The WalkResult of the logged walk (module docstring: fall, torque, tracking)."""
        tol = self.tol
        times, xyz, ref_xy, gait_xy = np.array(self.times), np.array(self.xyz), np.array(self.ref_xy), np.array(self.gait_xy)
        ratio = np.array(self.ratios).T  # (A, N)
        err = np.hypot(*(xyz[:, :2] - gait_xy).T)
        dev = np.hypot(*(xyz[:, :2] - ref_xy).T)
        w = max(1, int(round(0.03 / LOG_DT)))
        mean_ratio = np.array([np.convolve(r, np.ones(w) / w, mode="valid") for r in ratio]) if ratio.shape[1] >= w else ratio
        worst_torque = float(mean_ratio.max())
        max_err, max_tilt, min_h = float(err.max()), float(max(self.tilts)), float(min(self.heights))
        reason, detail = ("fall", "") if fell else ("", "")
        if fell:
            detail = (f"fell at t = {times[-1]:.2f} s: trunk {min_h:.3f} m above the ground (floor {tol.floor_m} m), "
                      f"tilt {max_tilt:.2f} rad (limit {tol.max_tilt_rad})")
        elif worst_torque > 1.0:
            a = int(np.unravel_index(mean_ratio.argmax(), mean_ratio.shape)[0])
            reason = "torque"
            t_bad = float(times[int(np.unravel_index(mean_ratio.argmax(), mean_ratio.shape)[1]) + w - 1])
            detail = f"{actuators[a]} needs {worst_torque:.2f} x its effort limit at t = {t_bad:.2f} s"
        elif max_err > tol.max_error_m:
            reason = "tracking"
            detail = f"trunk {max_err:.3f} m off the gait's reference (tolerance {tol.max_error_m} m)"
        elif float(dev.max()) > tol.max_deviation_m:
            reason = "tracking"
            detail = f"trunk {float(dev.max()):.3f} m off the planned path (tolerance {tol.max_deviation_m} m)"
        return WalkResult(ok=not reason, reason=reason, detail=detail, max_tracking_error_m=max_err,
                          max_path_deviation_m=float(dev.max()), max_tilt_rad=max_tilt, max_torque_ratio=worst_torque,
                          min_height_m=min_h, distance_m=distance_m, sim_time_s=float(times[-1]),
                          wall_s=wall_s, swings=swings, times=times, trunk_xyz=xyz,
                          reference_xy=ref_xy, gait_xy=gait_xy, tilt_rad=np.array(self.tilts), torque_ratio=ratio.T,
                          actuators=actuators)


def simulate_walk(model: QuadrupedModel, trajectory: np.ndarray, height: HeightFn,
                  config: WalkConfig = WalkConfig()) -> WalkResult:
    """Walk the planned base path `trajectory` ((K, 2) world x, y or (K, 3) with yaw; metres,
    radians) over the ground `height(x, y)` in a discrete (`config.dt` s) Drake contact simulation
    with the crawl gait of the module docstring, up to `config.horizon_m` of progress (arc length
    with turns counted as the feet's travel, see `_Path`; whole path if None).

    Composed like a pydrake diagram of small systems: a `CrawlController` (the gait's reference
    and touchdown latches) commands the `WalkPlant` (desired joint state and feed-forward
    torques, every LOG_DT = 10 ms), and a `WalkLog` records the plant's state and judges it.
    Stops early on a fall. Returns a `WalkResult`; ok when tracking, path deviation, tilt, height
    and torque stayed within `config.tolerances`.

    Example:
        >>> r = simulate_walk(model, np.column_stack([np.linspace(0, 1, 30), np.zeros(30)]),
        ...                   lambda x, y: np.zeros_like(x), WalkConfig(effort_scale=0.5))  # doctest: +SKIP
    """
    config = config.validated()
    logging.getLogger("drake").setLevel(logging.ERROR)
    wall0 = time.perf_counter()
    path = _Path(trajectory)
    s_end = path.length if config.horizon_m is None else min(path.length, float(config.horizon_m))
    phases, swings = plan_crawl(model, path, height, s_end, config.gait)
    t_end = float(sum(ph.duration for ph in phases))
    schedule = _Schedule(phases)
    plant = WalkPlant(model, height, path.pose(np.linspace(0, s_end, 50))[:, :2], config)
    controller = CrawlController(model, path, schedule, height, plant)
    log = WalkLog(config.tolerances)

    q0, rot0, pos0, _, _ = controller.reference(0.0, controller.stance)
    q_prev, qd_prev = q0, np.zeros(len(plant.acts))
    u_ff = plant.start(rot0, pos0, q0, np.ones(4))
    fell = False
    for k in range(1, int(math.ceil(t_end / LOG_DT)) + 1):
        t = min(k * LOG_DT, t_end)
        plant.advance(t)
        x_wb = plant.trunk_pose()
        p = x_wb.translation()
        # torque demand (feed-forward + PD) during the interval just simulated (inputs held over it)
        log.ratios.append(plant.torque_ratio(u_ff, q_prev, qd_prev))
        rot_wb = x_wb.rotation().matrix()
        cmd = controller.update(t, (rot_wb, p))
        ground_z = float(np.asarray(height(np.array([p[0]]), np.array([p[1]])), dtype=float).ravel()[0])
        fell = log.record(t, rot_wb, p, cmd, ground_z)
        plant.desire(cmd.q, cmd.qd)
        u_ff = plant.support_torques(cmd.shares)
        plant.feed_forward(u_ff)
        q_prev, qd_prev = cmd.q, cmd.qd
        if fell:
            break
    distance = path.arc_length(schedule.progress(float(log.times[-1])))
    return log.result(fell, plant.actuator_names, distance, swings, time.perf_counter() - wall0)
