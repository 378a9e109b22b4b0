"""Drake check of a UAV segment: a closed-loop simulation of a quadrotor tracking the trajectory.

The plant is pydrake's `QuadrotorPlant` (state: position, roll-pitch-yaw, their rates; input: four
rotor thrusts in newtons with force constant 1) with the world's mass and arm length (inertia scaled
from Drake's 0.775 kg / 0.15 m default by m L^2). A time-varying LQR-around-hover tracker commands
u = u_ff(t) + K (x_ref(t) - x), with a differential-flatness feed-forward: the reference attitude
tilts the thrust along the trajectory's acceleration and u_ff = m |a + g e_z| / 4 per rotor. The
command passes a Saturation block (0..max thrust) into the plant; the unclipped command is logged.
A segment is refused for `thrust` when the command stays outside [0, max thrust] longer than the
saturation tolerance, and for `tracking` when the position error exceeds the tolerance.
Frames: x east, y north, z up, metres; time in seconds from the segment start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from semcov.config.motion import UAVMotion

G = 9.81


@dataclass
class TrackingResult:
    """Outcome of one closed-loop simulation.

    Attributes:
        ok: within thrust and tracking limits.
        reason: "" when ok, else "thrust" or "tracking".
        max_error_m: largest position error over the trajectory.
        saturated_s: time any rotor command lay outside [0, max thrust].
        peak_thrust_n: largest per-rotor command.
        times, positions: the simulated trajectory (s; (K, 3) m), for plots.
        note: why the simulation stopped early, if it did.
    """

    ok: bool
    reason: str
    max_error_m: float
    saturated_s: float
    peak_thrust_n: float
    times: np.ndarray
    positions: np.ndarray
    note: str = ""


class UAVModel:
    """A Drake quadrotor with the world's parameters and its hover LQR gain.

    The feed-forward acceleration is low-passed with `attitude_time_constant_s` (the airframe
    cannot change its tilt instantly)."""

    attitude_time_constant_s = 0.05

    def __init__(self, limits: UAVMotion):
        from pydrake.examples import QuadrotorPlant
        from pydrake.systems.controllers import LinearQuadraticRegulator

        self.limits = limits
        scale = (limits.mass_kg / 0.775) * (limits.arm_length_m / 0.15) ** 2
        self.inertia = np.diag([0.0015, 0.0025, 0.0035]) * scale
        self._make_plant = lambda: QuadrotorPlant(limits.mass_kg, limits.arm_length_m, self.inertia, 1.0, 0.0245)
        plant = self._make_plant()
        ctx = plant.CreateDefaultContext()
        plant.get_input_port(0).FixValue(ctx, np.full(4, limits.hover_thrust_n))
        ctx.SetContinuousState(np.zeros(12))
        q = np.diag([50.0, 50.0, 50.0, 1.0, 1.0, 1.0, 5.0, 5.0, 5.0, 0.5, 0.5, 0.5])
        self.gain = np.array(LinearQuadraticRegulator(plant, ctx, q, np.eye(4)).D())  # u = u0 + D (x - x0)

    def reference(self, times: np.ndarray, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(12, K) reference states and (4, K) feed-forward rotor thrusts for a trajectory sampled
        at `times` with positions, velocities and accelerations (K, 3)."""
        acc = _lowpass(times, acc, self.attitude_time_constant_s)
        f = acc + np.array([0.0, 0.0, G])
        pitch = np.arctan2(f[:, 0], f[:, 2])
        roll = np.arctan2(-f[:, 1], np.hypot(f[:, 0], f[:, 2]))
        x_ref = np.zeros((12, len(times)))
        x_ref[0:3] = pos.T
        x_ref[3], x_ref[4] = roll, pitch
        x_ref[6:9] = vel.T
        u_ff = np.tile(self.limits.mass_kg * np.linalg.norm(f, axis=1) / 4, (4, 1))
        return x_ref, u_ff

    def track(self, times: np.ndarray, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, settle_s: float = 0.3) -> TrackingResult:
        """Simulate the closed loop from rest on the reference's first state; see the module
        docstring for the verdict. `acc` holds the acceleration applied from each sample on."""
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.primitives import Adder, Gain, LogVectorOutput, MatrixGain, Saturation, TrajectorySource
        from pydrake.trajectories import PiecewisePolynomial

        lim = self.limits
        x_ref, u_ff = self.reference(times, pos, vel, acc)
        b = DiagramBuilder()
        plant = b.AddSystem(self._make_plant())
        ref = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, x_ref)))
        ff = b.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, u_ff)))
        neg = b.AddSystem(Gain(-1.0, 12))
        err = b.AddSystem(Adder(2, 12))
        fb = b.AddSystem(MatrixGain(self.gain))
        cmd = b.AddSystem(Adder(2, 4))
        sat = b.AddSystem(Saturation(np.zeros(4), np.full(4, lim.max_thrust_per_rotor_n)))
        b.Connect(ref.get_output_port(), neg.get_input_port())
        b.Connect(plant.get_output_port(0), err.get_input_port(0))
        b.Connect(neg.get_output_port(), err.get_input_port(1))
        b.Connect(err.get_output_port(), fb.get_input_port())
        b.Connect(fb.get_output_port(), cmd.get_input_port(0))
        b.Connect(ff.get_output_port(), cmd.get_input_port(1))
        b.Connect(cmd.get_output_port(), sat.get_input_port())
        b.Connect(sat.get_output_port(), plant.get_input_port(0))
        dt = 0.005
        ulog = LogVectorOutput(cmd.get_output_port(), b, dt)
        xlog = LogVectorOutput(plant.get_output_port(0), b, dt)
        diagram = b.Build()
        sim = Simulator(diagram)
        ctx = sim.get_mutable_context()
        x0 = x_ref[:, 0].copy()
        x0[3:6] = 0.0  # starts level, at rest
        x0[6:] = 0.0
        diagram.GetMutableSubsystemContext(plant, ctx).SetContinuousState(x0)
        t_end = float(times[-1])
        try:
            sim.AdvanceTo(t_end + settle_s)
        except RuntimeError as e:  # the attitude diverged (e.g. into gimbal lock): judge what was logged
            u = ulog.FindLog(ctx).data()
            out = (u > lim.max_thrust_per_rotor_n + 1e-9) | (u < -1e-9)
            saturated = float(out.any(axis=0).sum() * dt) if u.size else 0.0
            reason = "thrust" if saturated > lim.saturation_tolerance_s else "tracking"
            peak = float(u.max()) if u.size else 0.0
            return TrackingResult(False, reason, math.inf, saturated, peak, np.zeros(0), np.zeros((0, 3)), str(e).split(".")[0])
        u = ulog.FindLog(ctx).data()
        tl = xlog.FindLog(ctx).sample_times()
        xs = xlog.FindLog(ctx).data()
        inside = tl <= t_end + 1e-9
        ref_pos = np.stack([np.interp(tl[inside], times, pos[:, k]) for k in range(3)], axis=1)
        err_m = np.linalg.norm(xs[0:3, inside].T - ref_pos, axis=1)
        out_of_range = (u > lim.max_thrust_per_rotor_n + 1e-9) | (u < -1e-9)
        saturated = float(out_of_range.any(axis=0).sum() * dt)
        max_err = float(err_m.max()) if len(err_m) else 0.0
        reason = ""
        if saturated > lim.saturation_tolerance_s:
            reason = "thrust"
        elif max_err > lim.tracking_tolerance_m:
            reason = "tracking"
        return TrackingResult(reason == "", reason, max_err, saturated, float(u.max()), tl, xs[0:3].T.copy())


def _lowpass(times: np.ndarray, x: np.ndarray, tau: float) -> np.ndarray:
    """First-order low-pass of samples x (K, D) at `times`, starting from x[0]."""
    out = np.array(x, dtype=float, copy=True)
    for k in range(1, len(out)):
        a = 1.0 - math.exp(-(times[k] - times[k - 1]) / tau)
        out[k] = out[k - 1] + a * (x[k] - out[k - 1])
    return out


def climb_time_lower_bound(dz: float, limits: UAVMotion) -> float:
    """Least time (s) to climb dz metres from vertical rest with all rotors at full thrust and the
    climb-rate limit (a bound no real flight beats); 0 for dz <= 0."""
    if dz <= 0:
        return 0.0
    a = limits.max_accel_up_mps2
    v = limits.max_climb_rate_mps
    if dz <= v * v / (2 * a):
        return math.sqrt(2 * dz / a)
    return v / a + (dz - v * v / (2 * a)) / v


def descent_time_lower_bound(dz: float, limits: UAVMotion) -> float:
    """Least time (s) to descend dz metres from vertical rest (free fall at most, descent-rate
    limit); 0 for dz <= 0."""
    if dz <= 0:
        return 0.0
    v = limits.max_climb_rate_mps
    if dz <= v * v / (2 * G):
        return math.sqrt(2 * dz / G)
    return v / G + (dz - v * v / (2 * G)) / v


def refly(model: "UAVModel", times: np.ndarray, positions: np.ndarray):
    """Fly recorded positions (K, 3) (world or local metres) at `times` (K,) s closed-loop with
    `model`, from the positions alone: velocities and accelerations from a not-a-knot cubic spline
    through them (a segment may start and end at cruise speed), so the flight does not reuse what
    the planner knew. Returns the TrackingResult."""
    from scipy.interpolate import CubicSpline

    t = np.asarray(times, dtype=float)
    pos = np.asarray(positions, dtype=float)
    keep = np.concatenate([[True], np.diff(t) > 1e-6])
    t, pos = t[keep], pos[keep]
    spline = CubicSpline(t, pos)
    return model.track(t, pos, spline(t, 1), spline(t, 2))
