"""Drake checks of a quadruped along a trajectory: footholds, whole-leg clearance, swing, torques.

The robot is a MultibodyPlant loaded from `dynamics/models/quadruped.urdf` (floating trunk, legs
FL, FR, RL, RR of hip abduction, hip flexion and knee joints with position and effort limits).
For each body pose (x, y, yaw) sampled along a trajectory over a height field:

  footholds   each foot lands below its hip's nominal stance position, on the ground there; the
              trunk pitches and rolls with the plane through the four footholds and stands the
              nominal stance height above it;
  reach       inverse kinematics on the plant (Drake InverseKinematics, joint limits on) must put
              each foot on its foothold                                  -> else "foothold";
  clearance   the leg's collision cylinders (thigh and shank, from the model file) must stay above
              the ground along their whole length                        -> else "leg_collision";
  swing       between poses each moving foot swings over the highest ground under its path plus
              the swing clearance; the swing apex must be reachable with the leg clear
                                                                         -> else "swing";
  posture     where a stance fails, the trunk rises by 3 or 6 cm and tries again;
  torques     in the four-leg stance and in both diagonal (trot) stances, the quasi-static joint
              torques u = -(tau_g + sum J_i^T f_i) with vertical foot forces f_i balancing the
              floating base must stay within the joints' effort limits  -> else "torque".

Inverse-kinematics solutions are cached per leg and 1 cm foothold offset, torque checks per
quantised stance, so flat ground costs a handful of solves for a whole map. Frames: x east,
y north, z up, metres; the trunk frame is x forward, y left, z up.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from semcov.config.motion import QuadrupedMotion

LEGS = ("FL", "FR", "RL", "RR")
MODELS = Path(__file__).parent / "models"
NOMINAL = (0.0, 0.9, -1.8)  # hip abduction, hip flexion, knee (rad): the standing posture
FOOT_RADIUS = 0.02
QUANTUM = 0.01
LIFTS = (0.0, 0.03, 0.06)  # trunk rises (m) tried when the nominal stance fails

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass
class PoseCheck:
    """Verdict of a sequence of poses: ok, the first failing check's reason and a detail line, and
    the largest joint-torque / effort-limit ratio met."""

    ok: bool
    reason: str = ""
    detail: str = ""
    torque_ratio: float = 0.0
    poses: int = 0


@dataclass
class _LegSolution:
    q: np.ndarray | None
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # trunk frame
    radii: np.ndarray = field(default_factory=lambda: np.zeros(0))


class QuadrupedModel:
    """The Drake model of the quadruped with cached IK and torque checks (one per motion spec)."""

    def __init__(self, motion: QuadrupedMotion):
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
        from pydrake.systems.framework import DiagramBuilder

        path = MODELS / motion.model
        self.motion = motion
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        Parser(plant).AddModels(str(path))
        plant.Finalize()
        self.plant = plant
        self.ctx = plant.CreateDefaultContext()
        self.trunk = plant.GetBodyByName("trunk")
        self.mass = float(plant.CalcTotalMass(self.ctx))
        self.feet = {leg: plant.GetFrameByName(f"{leg}_foot") for leg in LEGS}
        self.joints = {leg: [plant.GetJointByName(f"{leg}_{j}_joint") for j in ("hip", "thigh", "calf")] for leg in LEGS}
        self.qidx = {leg: [j.position_start() for j in js] for leg, js in self.joints.items()}
        self.vidx = {leg: [j.velocity_start() for j in js] for leg, js in self.joints.items()}
        self.effort = {leg: np.array([plant.get_joint_actuator(a).effort_limit() for a in self._actuators(leg)]) for leg in LEGS}
        self.q_nominal = plant.GetPositions(self.ctx).copy()
        for leg in LEGS:
            self.q_nominal[self.qidx[leg]] = NOMINAL
        plant.SetPositions(self.ctx, self.q_nominal)
        self.nominal_feet = np.array(
            [plant.CalcPointsPositions(self.ctx, self.feet[leg], np.zeros(3), self.trunk.body_frame()).ravel() for leg in LEGS]
        )
        self.stand_height = float(-self.nominal_feet[:, 2].mean()) + FOOT_RADIUS
        inspector = scene_graph.model_inspector()
        half_z = [inspector.GetShape(g).height() / 2 + abs(inspector.GetPoseInFrame(g).translation()[2])
                  for g in plant.GetCollisionGeometriesForBody(self.trunk) if type(inspector.GetShape(g)).__name__ == "Box"]
        # trunk top above the ground the feet stand on, in the nominal stance (m)
        self.body_top_m = self.stand_height + (max(half_z) if half_z else 0.0)
        self._cylinders: dict[str, list] = {}
        for leg in LEGS:
            cyl = []
            for link in ("thigh", "calf"):
                body = plant.GetBodyByName(f"{leg}_{link}")
                for gid in plant.GetCollisionGeometriesForBody(body):
                    shape = inspector.GetShape(gid)
                    if type(shape).__name__ == "Cylinder":
                        cyl.append((body, inspector.GetPoseInFrame(gid), shape.radius(), shape.length(), link))
            self._cylinders[leg] = cyl
        self.walked_step_limit_m = walked_step_limit(motion.model)
        self._ik: dict[tuple, _LegSolution] = {}
        self._torque: dict[tuple, float] = {}
        self.ik_solves = 0

    def _actuators(self, leg: str):
        from pydrake.multibody.tree import JointActuatorIndex

        plant = self.plant
        by_joint = {}
        for i in range(plant.num_actuators()):
            a = plant.get_joint_actuator(JointActuatorIndex(i))
            by_joint[a.joint().name()] = a.index()
        if not by_joint:
            # URDF joints without <transmission> carry their effort limit on the joint itself
            return []
        return [by_joint[j.name()] for j in self.joints[leg]]

    def effort_limits(self, leg: str) -> np.ndarray:
        """(3,) effort limits (N m) of the leg's joints, from the model file."""
        lim = self.effort.get(leg)
        if lim is None or len(lim) == 0:
            lim = np.array([_urdf_effort(self.motion.model, j.name()) for j in self.joints[leg]])
            self.effort[leg] = lim
        return lim

    # ---- kinematics ---------------------------------------------------------------------------
    def leg_ik(self, leg: str, p_b: np.ndarray) -> _LegSolution:
        """IK of one leg: joint angles putting the foot centre at `p_b` (trunk frame, m) within
        joint limits (cached on a 1 cm grid), with the leg's collision points in the trunk frame."""
        key = (leg, *np.round(np.asarray(p_b) / QUANTUM).astype(int).tolist())
        hit = self._ik.get(key)
        if hit is not None:
            return hit
        from pydrake.multibody.inverse_kinematics import InverseKinematics
        from pydrake.solvers import Solve

        plant = self.plant
        target = np.array(key[1:], dtype=float) * QUANTUM
        ik = InverseKinematics(plant, with_joint_limits=True)
        q, prog = ik.q(), ik.prog()
        free = self.qidx[leg]
        fixed = [i for i in range(plant.num_positions()) if i not in free]
        prog.AddBoundingBoxConstraint(self.q_nominal[fixed], self.q_nominal[fixed], q[fixed])
        tol = 0.5 * QUANTUM
        ik.AddPositionConstraint(self.feet[leg], np.zeros(3), self.trunk.body_frame(), target - tol, target + tol)
        prog.AddQuadraticErrorCost(np.eye(3), self.q_nominal[free], q[free])
        result = Solve(prog, self.q_nominal)
        self.ik_solves += 1
        if not result.is_success():
            sol = _LegSolution(None)
        else:
            qs = result.GetSolution(q)
            sol = _LegSolution(qs[free].copy(), *self._leg_points(leg, qs))
        self._ik[key] = sol
        return sol

    def _leg_points(self, leg: str, q_full: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        plant = self.plant
        plant.SetPositions(self.ctx, q_full)
        pts, radii = [], []
        for body, x_bg, radius, length, link in self._cylinders[leg]:
            # sample the cylinder axis every 1 cm; leave the shank's last 4 cm above the foot out
            top = length / 2
            bottom = -length / 2 + (0.04 if link == "calf" else 0.0)
            s = np.linspace(bottom, top, max(2, int((top - bottom) / 0.01) + 1))
            p_g = np.stack([np.zeros_like(s), np.zeros_like(s), s])
            p_body = x_bg.rotation().matrix() @ p_g + x_bg.translation()[:, None]
            p_t = plant.CalcPointsPositions(self.ctx, body.body_frame(), p_body, self.trunk.body_frame())
            pts.append(p_t.T)
            radii.append(np.full(len(s), radius))
        return np.concatenate(pts), np.concatenate(radii)

    # ---- statics ------------------------------------------------------------------------------
    def stance_torque_ratio(self, qlegs: dict[str, np.ndarray], rpy: tuple[float, float], keys: tuple) -> float:
        """Largest |joint torque| / effort limit over the four-leg and both diagonal stances, for
        the trunk at roll/pitch `rpy` (rad) and the legs at `qlegs`; inf when the stance cannot
        balance the weight with pushing (non-negative) foot forces."""
        hit = self._torque.get(keys)
        if hit is not None:
            return hit
        from pydrake.math import RigidTransform, RollPitchYaw
        from pydrake.multibody.tree import JacobianWrtVariable

        plant = self.plant
        q = self.q_nominal.copy()
        for leg, ql in qlegs.items():
            q[self.qidx[leg]] = ql
        plant.SetPositions(self.ctx, q)
        plant.SetFreeBodyPose(self.ctx, self.trunk, RigidTransform(RollPitchYaw(rpy[0], rpy[1], 0.0), np.zeros(3)))
        tau_g = plant.CalcGravityGeneralizedForces(self.ctx)
        jz = {
            leg: plant.CalcJacobianTranslationalVelocity(
                self.ctx, JacobianWrtVariable.kV, self.feet[leg], np.zeros(3), plant.world_frame(), plant.world_frame()
            )[2]
            for leg in LEGS
        }
        worst = 0.0
        for stance in (LEGS, ("FL", "RR"), ("FR", "RL")):
            a = np.stack([jz[leg][:6] for leg in stance], axis=1)
            f, *_ = np.linalg.lstsq(a, -tau_g[:6], rcond=None)
            if (f < -1e-6).any():
                worst = math.inf
                break
            gen = tau_g + sum(fi * jz[leg] for fi, leg in zip(f, stance))
            for leg in LEGS:
                u = -gen[self.vidx[leg]] if leg in stance else -tau_g[self.vidx[leg]]
                worst = max(worst, float(np.max(np.abs(u) / self.effort_limits(leg))))
        self._torque[keys] = worst
        return worst

    # ---- poses --------------------------------------------------------------------------------
    def footholds(self, pose: np.ndarray, height: HeightFn) -> np.ndarray:
        """(4, 3) world footholds under the hips of a body pose (x, y, yaw): foot-centre points,
        FOOT_RADIUS above the highest ground within the foot's radius."""
        c, s = math.cos(pose[2]), math.sin(pose[2])
        xy = pose[:2] + self.nominal_feet[:, :2] @ np.array([[c, s], [-s, c]])
        ring = FOOT_RADIUS * np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])
        pts = xy[:, None, :] + ring[None]
        z = height(pts[..., 0], pts[..., 1]).max(axis=1)
        return np.column_stack([xy, z + FOOT_RADIUS])

    def body_frame(self, pose: np.ndarray, feet: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
        """Trunk pose over footholds: rotation R_WB (3, 3), position p_WB (3,) and (roll, pitch)
        of the plane through the footholds; the trunk stands the nominal height above it."""
        c, s = math.cos(pose[2]), math.sin(pose[2])
        d = feet[:, :2] - pose[:2]
        u, w = d @ np.array([c, s]), d @ np.array([-s, c])
        a = np.column_stack([np.ones(4), u, w])
        z0, su, sw = np.linalg.lstsq(a, feet[:, 2], rcond=None)[0]
        roll, pitch = math.atan(sw), -math.atan(su)
        return _rpy_matrix(roll, pitch, pose[2]), np.array([pose[0], pose[1], z0 + self.stand_height - FOOT_RADIUS]), (roll, pitch)

    def _clear(self, rot: np.ndarray, pos: np.ndarray, sol: _LegSolution, height: HeightFn) -> bool:
        p = rot @ sol.points.T + pos[:, None]
        ground = height(p[0], p[1])
        return bool(np.all(p[2] - sol.radii >= ground - 0.005))

    def _stance(self, pose: np.ndarray, feet: np.ndarray, lift: float, height: HeightFn, k: int):
        """Reach, clearance and torque of one stance with the trunk `lift` m above nominal.
        Returns (failure or None, (R_WB, p_WB), torque ratio)."""
        rot, pos, rpy = self.body_frame(pose, feet)
        pos = pos + np.array([0.0, 0.0, lift])
        p_bs = (feet - pos) @ rot  # rows: R^T (p - pos)
        qlegs, keys = {}, []
        for i, leg in enumerate(LEGS):
            sol = self.leg_ik(leg, p_bs[i])
            if sol.q is None:
                return PoseCheck(False, "foothold", f"{leg} foot cannot reach its foothold at z={feet[i, 2] - FOOT_RADIUS:.2f} m within joint limits", 0.0, k), (rot, pos), 0.0
            if not self._clear(rot, pos, sol, height):
                return PoseCheck(False, "leg_collision", f"{leg} leg would cut the ground or debris at pose {k}", 0.0, k), (rot, pos), 0.0
            qlegs[leg] = sol.q
            keys.append(tuple(np.round(p_bs[i] / QUANTUM).astype(int).tolist()))
        ratio = self.stance_torque_ratio(qlegs, rpy, (tuple(keys), round(rpy[0], 2), round(rpy[1], 2)))
        if ratio > 1.0:
            return PoseCheck(False, "torque", f"stance needs {ratio:.2f} x the joints' effort limits", ratio, k), (rot, pos), ratio
        return None, (rot, pos), ratio

    def check_poses(self, poses: np.ndarray, height: HeightFn) -> PoseCheck:
        """Run the checks of the module docstring over consecutive body poses (K, 3) = (x, y, yaw)
        (metres, radians) on the ground `height(x, y)`; stops at the first failure. Where the
        nominal stance fails, the trunk may rise by up to `LIFTS` to clear the legs."""
        m = self.motion
        prev_feet: np.ndarray | None = None
        prev_frame: tuple[np.ndarray, np.ndarray] | None = None
        worst = 0.0
        t = np.linspace(0, 1, 7)
        for k, pose in enumerate(np.asarray(poses, dtype=float)):
            feet = self.footholds(pose, height)
            for lift in LIFTS:
                fail, frame, ratio = self._stance(pose, feet, lift, height, k)
                if fail is None:
                    break
            if fail is not None:
                fail.torque_ratio = max(worst, fail.torque_ratio)
                return fail
            worst = max(worst, ratio)
            if prev_feet is not None and prev_frame is not None:
                rot, pos = prev_frame
                for i, leg in enumerate(LEGS):
                    a, b = prev_feet[i], feet[i]
                    if np.hypot(*(b[:2] - a[:2])) < 0.01 and abs(b[2] - a[2]) < 0.01:
                        continue
                    line = a[None, :2] + t[:, None] * (b[:2] - a[:2])[None]
                    apex_z = float(height(line[:, 0], line[:, 1]).max()) + m.swing_clearance_m + FOOT_RADIUS
                    apex = np.array([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, max(apex_z, a[2], b[2])])
                    sol = self.leg_ik(leg, rot.T @ (apex - pos))
                    if sol.q is None:
                        return PoseCheck(False, "swing", f"{leg} foot cannot swing to {apex[2] - FOOT_RADIUS:.2f} m over the ground", worst, k)
                    if not self._clear(rot, pos, sol, height):
                        return PoseCheck(False, "swing", f"{leg} leg hits the ground while swinging at pose {k}", worst, k)
            prev_feet, prev_frame = feet, frame
        return PoseCheck(True, "", "", worst, len(poses))

    def step_limit(self, step: float = 0.01) -> float:
        """The highest step (m) this model climbs by its own checks: the body walks straight onto a
        block (edge across its path) and every pose passes reach, clearance, swing and torque.
        Found by bisection on a `step` grid up to the motion's wall height."""
        lo, hi = 0, int(math.floor(self.motion.wall_height_m / step))
        if not self._climbs(lo * step):
            return 0.0
        if self._climbs(hi * step):
            return hi * step
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (mid, hi) if self._climbs(mid * step) else (lo, mid)
        return lo * step

    def _climbs(self, h: float) -> bool:
        x = np.arange(-0.6, 0.6 + self.motion.body_length_m, 0.05)
        poses = np.column_stack([x, np.zeros_like(x), np.zeros_like(x)])
        return self.check_poses(poses, lambda px, py: np.where(np.asarray(px) >= 0.0, h, 0.0)).ok


def walked_step_limit(model: str) -> float | None:
    """The highest step (m) the crawl controller of `dynamics.walk` has been measured to walk onto
    with this model file (`dynamics/models/<model stem>.walked.json`, written by
    `python -m semcov.bench walkable-step --write`), or None where it was never measured. The
    quasi-static checks let the default model climb 0.18 m; the contact walk falls short of it
    (joint torque over the effort limits while stepping up), so grounding uses the lower."""
    import json

    path = MODELS / f"{Path(model).stem}.walked.json"
    if not path.exists():
        return None
    return float(json.loads(path.read_text())["walked_step_limit_m"])


def _urdf_effort(model: str, joint: str) -> float:
    import xml.etree.ElementTree as ET

    root = ET.parse(MODELS / model).getroot()
    for j in root.iter("joint"):
        if j.get("name") == joint:
            limit = j.find("limit")
            effort = None if limit is None else limit.get("effort")
            if effort is None:
                raise KeyError(f"{joint}: no <limit effort=...> in {model}")
            return float(effort)
    raise KeyError(joint)


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation matrix of Drake's RollPitchYaw convention: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def simulate_stance(model: QuadrupedModel, pose: np.ndarray, height: HeightFn, duration_s: float = 0.4,
                    gains: tuple[float, float] = (120.0, 3.0)) -> dict:
    """Drake simulation of the four-leg stance the checks chose at a body pose (x, y, yaw).

    A discrete (1 ms) MultibodyPlant of the model stands on the ground: a half-space at the lowest
    foothold and a 0.12 m column under every higher foot, Coulomb friction 0.9. The joints hold
    the stance angles with the plant's PD actuators, clamped at the model's effort limits.
    Returns {"ok", "drift_m", "tilt_rad", "seconds"}: ok when the trunk moves less than 3 cm and
    tilts less than 0.05 rad over `duration_s` (the stance carries the robot's weight).
    """
    import time as _time

    from pydrake.geometry import Box, HalfSpace
    from pydrake.math import RigidTransform, RotationMatrix
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
    from pydrake.multibody.tree import JointActuatorIndex, PdControllerGains
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    logging.getLogger("drake").setLevel(logging.ERROR)  # half-space vs deformables note
    t0 = _time.perf_counter()
    feet = model.footholds(np.asarray(pose, dtype=float), height)
    for lift in LIFTS:
        fail, (rot, pos), _ = model._stance(np.asarray(pose, dtype=float), feet, lift, height, 0)
        if fail is None:
            break
    if fail is not None:
        return {"ok": False, "drift_m": math.inf, "tilt_rad": math.inf, "seconds": 0.0, "why": fail.reason}
    p_bs = (feet - pos) @ rot
    qj: dict[str, np.ndarray] = {}
    for i, leg in enumerate(LEGS):
        q = model.leg_ik(leg, p_bs[i]).q
        assert q is not None  # the stance check above solved every leg
        qj[leg] = q

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 1e-3)
    (instance,) = Parser(plant).AddModels(str(MODELS / model.motion.model))
    friction = CoulombFriction(0.9, 0.8)
    ground_z = float((feet[:, 2] - FOOT_RADIUS).min())
    plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([0, 0, ground_z]), HalfSpace(), "ground", friction)
    for i, (x, y, z) in enumerate(feet):
        top = z - FOOT_RADIUS
        if top > ground_z + 1e-3:
            hgt = top - ground_z
            plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([x, y, ground_z + hgt / 2]),
                                            Box(0.12, 0.12, hgt), f"column{i}", friction)
    plant.Finalize()
    order = []
    for k in range(plant.num_actuators()):
        act = plant.get_joint_actuator(JointActuatorIndex(k))
        act.set_controller_gains(PdControllerGains(p=gains[0], d=gains[1]))
        leg, joint = act.joint().name().split("_")[:2]
        order.append(qj[leg][("hip", "thigh", "calf").index(joint)])
    desired = builder.AddSystem(ConstantVectorSource(np.concatenate([order, np.zeros(len(order))])))
    builder.Connect(desired.get_output_port(), plant.get_desired_state_input_port(instance))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(plant.num_actuators())))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(instance))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    trunk = plant.GetBodyByName("trunk")
    x_wb = RigidTransform(RotationMatrix(rot), pos)
    plant.SetFreeBodyPose(ctx, trunk, x_wb)
    for leg in LEGS:
        for j, name in enumerate(("hip", "thigh", "calf")):
            plant.GetJointByName(f"{leg}_{name}_joint").set_angle(ctx, float(qj[leg][j]))
    sim.AdvanceTo(duration_s)
    end = plant.EvalBodyPoseInWorld(ctx, trunk)
    drift = float(np.linalg.norm(end.translation() - pos))
    tilt = float(RotationMatrix(rot).InvertAndCompose(end.rotation()).ToAngleAxis().angle())
    return {"ok": drift < 0.03 and tilt < 0.05, "drift_m": drift, "tilt_rad": tilt, "seconds": _time.perf_counter() - t0}
