"""OMPL control-space planning of one segment between consecutive waypoints (OMPL 2.x bindings).

Each segment starts at rest at waypoint A and must arrive, nearly at rest, within the goal tolerance
of waypoint B, inside the local patch of the transition (`dynamics.terrain`). States and controls
live in the patch's local frame (x east, y north, z up, metres; origin at the A u B box's
south-west corner).

  quadruped  state (x, y, yaw, v): a unicycle with forward speed v; control (a, omega):
             forward acceleration (m/s^2) and yaw rate (rad/s), bounded by the motion limits;
             a state is valid where the footprint C-space (`terrain.quadruped_cspace`) admits it.
  uav        state (x, y, z, vx, vy, vz, t): a point mass with velocity and elapsed time;
             control (vx, vy, vz): the autopilot's velocity setpoint, tracked with an
             acceleration clipped to the rotors' thrust band (less a control margin); valid above
             the clearance surface, below the ceiling and within the segment's time budget.

`plan_quadruped_segment` / `plan_uav_segment` return a time-parametrised trajectory or the reason
it has none (`timeout`: the planner spent its budget). Which planner ran is recorded. A quadruped
trajectory the planner found is then shortcut by forward curves inside the same C-space and
retimed under the same limits (`dynamics.shortcut`), so it neither wiggles nor spins on the spot.

Reproducibility: every solve takes a seed (callers derive it with `segment_seed` from the world
seed, the platform and limits, the segment's local geometry key and the attempt number) and
reseeds OMPL's generator with it before building any OMPL object, so a segment's result does not
depend on what was planned before it in the process. A solve ends on a deterministic budget of
propagation steps; the wall clock is only a safety net, reported as `stop="wall_clock"`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from semcov.config.motion import PlannerSettings, QuadrupedMotion, UAVMotion
from dynamics.shortcut import retime, shortcut
from dynamics.terrain import YAW_BINS, LocalPatch

G = 9.81
PLANNER_ORDER = ("RRT", "KPIECE1", "EST")


@dataclass
class Segment:
    """The result of one OMPL solve.

    Attributes:
        status: "exact" (arrived within tolerance) or "timeout" (no exact solution in the budget).
        planner: the OMPL planner class that ran.
        times: (K,) seconds from the segment start.
        states: (K, D) states in the local frame (layout in the module docstring).
        controls: (K-1, U) control applied from times[k] to times[k+1].
        solve_s: wall-clock time of the solve.
        seed: the seed OMPL's generator and the goal sampler were reseeded with.
        propagations: propagation steps the solve used (its deterministic budget is
            PROPAGATIONS_PER_SECOND * time_budget_s).
        stop: "solved", "budget" (propagation budget spent: deterministic) or "wall_clock"
            (the safety-net time limit was hit first: the result may depend on machine load).
    """

    status: str
    planner: str
    times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    controls: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    solve_s: float = 0.0
    seed: int = 0
    propagations: int = 0
    stop: str = "solved"

    def describe_timeout(self, settings: PlannerSettings) -> str:
        """Why a "timeout" segment has no trajectory, in words."""
        if self.stop == "wall_clock":
            return (f"{self.planner} hit the {WALL_SAFETY_FACTOR * settings.time_budget_s:g} s wall-clock safety net "
                    f"after {self.propagations} propagation steps (seed {self.seed})")
        return (f"{self.planner} found no trajectory in its budget of {self.propagations} propagation steps "
                f"(seed {self.seed})")


def available_planners() -> list[str]:
    """OMPL control planners of this build that construct (SST and PDST lack a constructor in
    the 2.0.1 wheel)."""
    from ompl import base as ob, control as oc

    space = ob.RealVectorStateSpace(1)
    b = ob.RealVectorBounds(1)
    b.setLow(0.0)
    b.setHigh(1.0)
    space.setBounds(b)
    cspace = oc.RealVectorControlSpace(space, 1)
    si = oc.SpaceInformation(space, cspace)
    names = []
    for name in PLANNER_ORDER:
        try:
            p = getattr(oc, name)(si)
            del p
            names.append(name)
        except Exception:  # noqa: BLE001 - a missing constructor raises TypeError in nanobind
            continue
    del si, cspace, space, b
    return names


# Deterministic budget: a solve stops after this many propagation steps per second of
# `PlannerSettings.time_budget_s` (the measured rate of the Python propagators, ~57-74k steps/s, on the 2-core dev
# machine, so an unloaded machine spends roughly the configured time). The wall clock is only a
# safety net at WALL_SAFETY_FACTOR times the budget; hitting it is reported (stop="wall_clock").
PROPAGATIONS_PER_SECOND = 60000
WALL_SAFETY_FACTOR = 30.0  # only against hangs: a loaded machine must not turn a solvable segment undecided


def segment_seed(*key) -> int:
    """A 31-bit seed (never 0) from any repr-able key, e.g. (world seed, platform, limits
    signature, local geometry key, attempt): equal keys give equal seeds in every process."""
    h = hashlib.sha256(repr(key).encode()).digest()
    return int.from_bytes(h[:4], "little") & 0x7FFFFFFF or 1


def reseed_ompl(seed: int) -> None:
    """Reseed OMPL's seed generator so every RNG the next solve constructs (planner, state and
    control samplers, nearest-neighbour structure) draws a sequence fixed by `seed`.

    OMPL 2.0.1's `RNG.setSeed` re-seeds the process-wide seed generator even after RNGs exist
    (it only logs an error that earlier RNGs keep their streams); `_solve` builds all its OMPL
    objects after this call, so their streams depend on `seed` alone, not on earlier solves.
    The error message is silenced for the call only."""
    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) & 0x7FFFFFFF or 1)
    finally:
        ou.setLogLevel(level)


def _make_planner(oc, si, name: str, space, ob) -> tuple[object, str, object | None]:
    names = [name] if name != "auto" else list(PLANNER_ORDER)
    last = None
    for n in names:
        try:
            planner = getattr(oc, n)(si)
        except Exception as e:  # noqa: BLE001
            last = e
            continue
        proj = None
        if n == "KPIECE1":
            proj = ob.RealVectorOrthogonalProjectionEvaluator(space, [0, 1])
            space.registerDefaultProjection(proj)
        if hasattr(planner, "setGoalBias"):
            planner.setGoalBias(0.2)
        return planner, n, proj
    raise RuntimeError(f"no OMPL control planner among {names} constructs here ({last})")


@dataclass(frozen=True)
class ControlProblem:
    """One kinodynamic segment as OMPL solves it (local frame, SI units).

    Attributes:
        bounds: (lo, hi) of each state coordinate; the state dimension is len(bounds).
        cbounds: (lo, hi) of each control coordinate.
        valid: state (list of floats) -> whether it is a valid state.
        ode: (state, control, h) -> the state after one explicit step of h seconds.
        start: the start state.
        goal_dist: state -> distance to the goal region (the goal tolerance is its threshold).
        goal_sample: numpy Generator -> a goal state, or None when the goal cannot be sampled.
    """

    bounds: list[tuple[float, float]]
    cbounds: list[tuple[float, float]]
    valid: Callable[[list[float]], bool]
    ode: Callable
    start: list[float]
    goal_dist: Callable[[list[float]], float]
    goal_sample: Callable | None = None

    @property
    def dim(self) -> int:
        """State dimension."""
        return len(self.bounds)


def _real_bounds(ob, ranges: list[tuple[float, float]]):
    """OMPL RealVectorBounds of the (lo, hi) ranges."""
    b = ob.RealVectorBounds(len(ranges))
    for i, (lo, hi) in enumerate(ranges):
        b.setLow(i, lo)
        b.setHigh(i, hi)
    return b


def _propagator(problem: ControlProblem, dt: float, count: list[int]) -> Callable:
    """OMPL state propagator: `problem.ode` in steps of about `dt` seconds over the control's
    duration; counts each call in count[0] (the deterministic budget)."""
    dim, nu, ode = problem.dim, len(problem.cbounds), problem.ode

    def propagate(start_s, control, duration, result):
        count[0] += 1
        x = [start_s[i] for i in range(dim)]
        u = [control[i] for i in range(nu)]
        steps = max(1, int(round(duration / dt)))
        h = duration / steps
        for _ in range(steps):
            x = ode(x, u, h)
        for i in range(dim):
            result[i] = float(x[i])

    return propagate


def _goal_region(ob, si, problem: ControlProblem, settings: PlannerSettings, rng: np.random.Generator):
    """OMPL goal region of `problem` (threshold: the goal tolerance), sampled from `rng`."""
    dim, goal_dist, goal_sample = problem.dim, problem.goal_dist, problem.goal_sample

    class _Goal(ob.GoalSampleableRegion):
        def __init__(self, si_):
            super().__init__(si_)
            self.setThreshold(settings.goal_tolerance_m)

        def distanceGoal(self, s):  # noqa: N802 - OMPL's name
            return float(goal_dist([s[i] for i in range(dim)]))

        def sampleGoal(self, s):  # noqa: N802
            for i, v in enumerate(goal_sample(rng)):
                s[i] = float(v)

        def maxSampleCount(self):  # noqa: N802
            return 1 << 30 if goal_sample is not None else 0

        def couldSample(self):  # noqa: N802
            return goal_sample is not None

    return _Goal(si)


def _dense_path(path, problem: ControlProblem, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(states, controls, times) of an OMPL control path, each control expanded into its
    propagation steps of about `dt` seconds, so the trajectory is densely sampled."""
    dim, nu = problem.dim, len(problem.cbounds)
    n = path.getStateCount()
    states = np.array([[path.getState(k)[i] for i in range(dim)] for k in range(n)])
    controls = np.array([[path.getControl(k)[i] for i in range(nu)] for k in range(n - 1)])
    durs = np.array([path.getControlDuration(k) for k in range(n - 1)])
    xs, us, ts = [states[0]], [], [0.0]
    for k in range(n - 1):
        steps = max(1, int(round(durs[k] / dt)))
        h = durs[k] / steps
        x = states[k].copy()
        for _ in range(steps):
            x = np.asarray(problem.ode(x, controls[k], h), dtype=float)
            xs.append(x)
            us.append(controls[k])
            ts.append(ts[-1] + h)
    return np.array(xs), np.array(us), np.array(ts)


def _solve(problem: ControlProblem, settings: PlannerSettings, seed: int = 1) -> Segment:
    """Build an OMPL SimpleSetup for `problem` on a RealVector state space, solve, and copy the
    path out.

    Reproducible: OMPL's generator is reseeded with `seed` before any OMPL object is built and
    the goal sampler draws from its own generator seeded with `seed`; the solve stops after
    PROPAGATIONS_PER_SECOND * time_budget_s propagation steps (wall clock only as a safety net of
    WALL_SAFETY_FACTOR * time_budget_s seconds)."""
    from ompl import base as ob, control as oc, util as ou

    ou.setLogLevel(ou.LOG_WARN)
    reseed_ompl(seed)
    dim = problem.dim
    space = ob.RealVectorStateSpace(dim)
    b = _real_bounds(ob, problem.bounds)
    space.setBounds(b)
    cspace = oc.RealVectorControlSpace(space, len(problem.cbounds))
    cb = _real_bounds(ob, problem.cbounds)
    cspace.setBounds(cb)
    ss = oc.SimpleSetup(cspace)
    valid = problem.valid
    ss.setStateValidityChecker(lambda s: bool(valid([s[i] for i in range(dim)])))
    dt = settings.propagation_step_s
    count = [0]
    ss.setStatePropagator(_propagator(problem, dt, count))
    si = ss.getSpaceInformation()
    si.setPropagationStepSize(dt)
    si.setMinMaxControlDuration(1, settings.max_control_steps)
    goal = _goal_region(ob, si, problem, settings, np.random.default_rng(seed))
    st = space.allocState()
    for i, v in enumerate(problem.start):
        st[i] = float(v)
    ss.setStartState(st)
    ss.setGoal(goal)
    planner, name, proj = _make_planner(oc, si, settings.planner, space, ob)
    ss.setPlanner(planner)
    budget = max(1, int(PROPAGATIONS_PER_SECOND * settings.time_budget_s))
    wall = WALL_SAFETY_FACTOR * settings.time_budget_s
    t0 = time.perf_counter()
    hit_wall = [False]

    def stop() -> bool:
        if count[0] >= budget:
            return True
        if time.perf_counter() - t0 > wall:
            hit_wall[0] = True
            return True
        return False

    status = ss.solve(ob.PlannerTerminationCondition(stop))
    solve_s = time.perf_counter() - t0
    exact = ss.haveExactSolutionPath() and str(status) == "Exact solution"
    why = "solved" if exact else ("wall_clock" if hit_wall[0] else "budget")
    seg = Segment("exact" if exact else "timeout", name, solve_s=solve_s, seed=int(seed), propagations=count[0], stop=why)
    if exact:
        path = ss.getSolutionPath()
        seg.states, seg.controls, seg.times = _dense_path(path, problem, dt)
        del path
    ss.clear()
    del ss, planner, goal, si, cspace, cb, space, b, st, proj
    return seg


# ---- quadruped -----------------------------------------------------------------------------------
def quadruped_ode(limits: QuadrupedMotion) -> Callable:
    """Unicycle x' = v cos(yaw), y' = v sin(yaw), yaw' = omega, v' = a; v clipped to
    [-max_speed / 2, max_speed] (walks backward at half speed). One explicit step of length h."""
    vmax = limits.max_speed_mps

    def step(x, u, h: float) -> list[float]:
        px, py, yaw, v = x
        v_new = min(max(v + u[0] * h, -0.5 * vmax), vmax)
        vm = 0.5 * (v + v_new)
        yaw_m = yaw + 0.5 * u[1] * h
        yaw_new = (yaw + u[1] * h + math.pi) % (2 * math.pi) - math.pi
        return [px + vm * math.cos(yaw_m) * h, py + vm * math.sin(yaw_m) * h, yaw_new, v_new]

    return step


def plan_quadruped_segment(
    patch: LocalPatch, cspace: np.ndarray, limits: QuadrupedMotion, start: tuple[float, float, float], *, seed: int = 1
) -> Segment:
    """Kinodynamic segment A -> B of a quadruped over the patch's footprint C-space (YAW_BINS,
    nx_in, ny_in). Starts at rest at the local pose `start` = (x, y, yaw) (a valid pose near A's
    centre); arrives within the goal tolerance of B's centre at rest, after `dynamics.shortcut`
    has shortened the planner's trajectory. Same `seed`, same segment (see `_solve`)."""
    s = limits.planner
    nx, ny = patch.box
    res = patch.res
    w, h = nx * res, ny * res

    def valid(x) -> bool:
        ix, iy = int(x[0] / res), int(x[1] / res)
        if not (0 <= ix < nx and 0 <= iy < ny):
            return False
        k = int(round((x[2] % math.pi) / (math.pi / YAW_BINS))) % YAW_BINS
        return bool(cspace[k, ix, iy])

    def valid_poses(p: np.ndarray) -> np.ndarray:  # (M, 3) -> (M,) bool, as `valid` for each row
        ix, iy = np.floor(p[:, 0] / res).astype(int), np.floor(p[:, 1] / res).astype(int)
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        k = np.rint((p[:, 2] % math.pi) / (math.pi / YAW_BINS)).astype(int) % YAW_BINS
        return inside & cspace[k, np.clip(ix, 0, nx - 1), np.clip(iy, 0, ny - 1)]

    bx, by = patch.b_xy

    def goal_dist(x) -> float:
        return math.hypot(x[0] - bx, x[1] - by) + 0.5 * max(0.0, abs(x[3]) - 0.2)

    vmax = limits.max_speed_mps
    problem = ControlProblem(
        bounds=[(0.0, w), (0.0, h), (-math.pi, math.pi), (-0.5 * vmax, vmax)],
        cbounds=[(-limits.max_accel_mps2, limits.max_accel_mps2), (-limits.max_yaw_rate_rps, limits.max_yaw_rate_rps)],
        valid=valid,
        ode=quadruped_ode(limits),
        start=[start[0], start[1], start[2], 0.0],
        goal_dist=goal_dist,
        goal_sample=lambda rng: [bx + rng.uniform(-0.1, 0.1), by + rng.uniform(-0.1, 0.1), rng.uniform(-math.pi, math.pi), 0.0],
    )
    seg = _solve(problem, s, seed)
    if seg.status != "exact" or len(seg.states) < 3:
        return seg
    # the RRT's random controls make the trajectory wiggle and spin: shortcut it by forward
    # curves of radius half the body length inside the same C-space, retimed under the same limits
    poses = shortcut(seg.states[:, :3], valid_poses, seed, radius_m=0.5 * limits.body_length_m)
    times, states, controls = retime(poses, limits)
    return dataclasses.replace(seg, times=times, states=states, controls=controls)


def direct_quadruped_segment(patch: LocalPatch, cspace: np.ndarray, limits: QuadrupedMotion,
                             start: tuple[float, float, float]) -> Segment | None:
    """The straight walk A -> B, tried before any search: from the local start pose's position
    along the direction A -> B at exactly that heading, for the distance between the cell centres
    (so it ends as far from B's centre as it started from A's), retimed under the unicycle limits.
    An "exact" Segment (planner "direct") if every pose on it, sampled every half C-space sample,
    is valid, else None."""
    (ax, ay), (bx, by) = patch.a_xy, patch.b_xy
    d = math.hypot(bx - ax, by - ay)
    if d == 0:
        return None
    heading = math.atan2(by - ay, bx - ax)
    nx, ny = patch.box
    res = patch.res
    s = np.linspace(0.0, d, max(2, int(math.ceil(2 * d / res)) + 1))
    x, y = start[0] + s * math.cos(heading), start[1] + s * math.sin(heading)
    ix, iy = np.floor(x / res).astype(int), np.floor(y / res).astype(int)
    k = int(np.rint((heading % math.pi) / (math.pi / YAW_BINS))) % YAW_BINS
    inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    if not inside.all() or not cspace[k, ix, iy].all():
        return None
    times, states, controls = retime(np.column_stack([x, y, np.full(len(s), heading)]), limits)
    return Segment("exact", "direct", times, states, controls, 0.0, 0, 0, "solved")


# ---- UAV -----------------------------------------------------------------------------------------
def uav_ode(limits: UAVMotion) -> Callable:
    """Point mass in velocity-setpoint mode: the control is a velocity setpoint u (m/s), the
    autopilot commands a = gain (u - v) (velocity_gain horizontally, vertical_gain vertically), clipped to the thrust cone (the thrust
    acceleration a + g e_z has a non-negative vertical part, norm <= 4 T_max / m and tilt <=
    max_tilt); speeds are clipped to max_speed (horizontal) and max_climb_rate (vertical); the
    last state entry is time."""
    amax, amin = thrust_band(limits)
    tilt = math.tan(math.radians(limits.max_tilt_deg))
    gain = np.array([limits.velocity_gain_per_s, limits.velocity_gain_per_s, limits.vertical_gain_per_s])
    vh, vz = limits.max_speed_mps, limits.max_climb_rate_mps

    def step(x, u, h: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        a = clip_thrust(gain * (np.asarray(u[:3], dtype=float) - x[3:6]), amax, tilt, amin)
        v = x[3:6] + a * h
        sp = math.hypot(v[0], v[1])
        if sp > vh:
            v[:2] *= vh / sp
        v[2] = min(max(v[2], -vz), vz)
        p = x[:3] + 0.5 * (x[3:6] + v) * h
        return np.array([p[0], p[1], p[2], v[0], v[1], v[2], x[6] + h])

    return step


def uav_accelerations(states: np.ndarray, controls: np.ndarray, limits: UAVMotion) -> np.ndarray:
    """(K-1, 3) accelerations (m/s^2) the velocity-setpoint model applied between states."""
    amax, amin = thrust_band(limits)
    gain = np.array([limits.velocity_gain_per_s, limits.velocity_gain_per_s, limits.vertical_gain_per_s])
    tilt = math.tan(math.radians(limits.max_tilt_deg))
    return np.array([clip_thrust(gain * (u[:3] - x[3:6]), amax, tilt, amin) for x, u in zip(states[:-1], controls)])


def thrust_band(limits: UAVMotion) -> tuple[float, float]:
    """(largest, smallest) thrust acceleration (m/s^2) the planned trajectory may use: the rotors'
    range with `thrust_margin` kept free at both ends for attitude control."""
    a = limits.max_total_accel_mps2
    return (1.0 - limits.thrust_margin) * a, limits.thrust_margin * a


def clip_thrust(a: np.ndarray, amax: float, tilt: float = math.inf, amin: float = 0.0) -> np.ndarray:
    """Commanded acceleration (m/s^2) clipped so that a + g e_z lies in the cone of reachable
    thrust accelerations: vertical part >= amin, horizontal part <= tilt * vertical part (tilt is
    the tangent of the largest tilt) and norm <= amax."""
    f = np.array([a[0], a[1], max(a[2] + G, amin)])
    hz = math.hypot(f[0], f[1])
    if hz > tilt * f[2]:
        f[:2] *= tilt * f[2] / hz if hz > 0 else 0.0
    n = float(np.linalg.norm(f))
    if n > amax:
        f *= amax / n
    return np.array([f[0], f[1], f[2] - G])


def uav_time_budget(limits: UAVMotion, horizontal_m: float, climb_m: float = 0.0) -> float:
    """Seconds a segment may take under the coverage schedule: segment_time_factor times the
    horizontal metres at cruise speed, plus the altitude change |climb_m| at the climb-rate limit."""
    return limits.segment_time_factor * max(horizontal_m, 1e-6) / limits.cruise_speed_mps + abs(climb_m) / limits.max_climb_rate_mps


def plan_uav_segment(
    patch: LocalPatch, zreq: np.ndarray, z_a: float, z_b: float, limits: UAVMotion, *, seed: int = 1
) -> Segment:
    """Kinodynamic segment A -> B of a quadrotor: from rest at (A, z_a) to within the goal
    tolerance of (B, z_b) at no more than the cruise speed, within the time budget, never below `zreq`
    ((nx_in, ny_in) minimum altitude over the A u B box, local metres) nor above the ceiling.
    Same `seed`, same segment (see `_solve`)."""
    s = limits.planner
    nx, ny = patch.box
    res = patch.res
    w, h = nx * res, ny * res
    ceiling = limits.ceiling_m - patch.z0
    v_arrive = limits.cruise_speed_mps
    d = math.hypot(patch.b_xy[0] - patch.a_xy[0], patch.b_xy[1] - patch.a_xy[1])
    budget = uav_time_budget(limits, d, z_b - z_a)

    def valid(x) -> bool:
        ix, iy = int(x[0] / res), int(x[1] / res)
        if not (0 <= ix < nx and 0 <= iy < ny) or x[6] > budget:
            return False
        return bool(zreq[ix, iy] <= x[2] <= ceiling)

    bx, by = patch.b_xy

    def goal_dist(x) -> float:
        speed = math.sqrt(x[3] ** 2 + x[4] ** 2 + x[5] ** 2)
        return math.sqrt((x[0] - bx) ** 2 + (x[1] - by) ** 2 + (x[2] - z_b) ** 2) + max(0.0, speed - v_arrive)

    vh, vz = limits.max_speed_mps, limits.max_climb_rate_mps
    z_lo = max(0.0, min(z_a, z_b, float(zreq.min())) - 1.0)
    z_hi = min(max(ceiling, z_a, z_b), max(z_a, z_b, float(zreq.max())) + 1.5)
    # sampled states span the speeds a segment of this length and budget can use
    v_span = min(vh, 4.0 * d / budget + 0.5)
    vz_span = min(vz, 4.0 * max(abs(z_b - z_a), float(zreq.max()) - min(z_a, z_b), 0.5) / budget + 0.5)

    def goal_sample(rng) -> list[float]:
        r = s.goal_tolerance_m * 0.5
        v = rng.uniform(-0.5, 0.5, 3) * v_arrive
        return [bx + rng.uniform(-r, r), by + rng.uniform(-r, r), z_b + rng.uniform(-r, r), *v, rng.uniform(0.3 * budget, budget)]

    direct = _direct_uav_segment(patch, z_a, z_b, limits, valid, goal_dist, budget)
    if direct is not None:
        return direct
    problem = ControlProblem(
        bounds=[(0.0, w), (0.0, h), (z_lo, z_hi), (-v_span, v_span), (-v_span, v_span), (-vz_span, vz_span), (0.0, budget)],
        cbounds=[(-vh, vh), (-vh, vh), (-vz, vz)],
        valid=valid,
        ode=uav_ode(limits),
        start=[patch.a_xy[0], patch.a_xy[1], z_a, 0.0, 0.0, 0.0, 0.0],
        goal_dist=goal_dist,
        goal_sample=goal_sample,
    )
    return _solve(problem, s, seed)


def _direct_uav_segment(patch: LocalPatch, z_a: float, z_b: float, limits: UAVMotion, valid: Callable, goal_dist: Callable,
                        budget: float) -> Segment | None:
    """The direct flight A -> B, tried before any search: velocity setpoints pointing at (B, z_b)
    (proportional at DIRECT_GAIN_PER_S, capped at the cruise speed and the climb rate), propagated
    by the same reduced-order model in propagation steps; if that leaves the valid states, the
    same flight phased (climb to z_b first, then cross; or cross first, then descend). An "exact"
    Segment (planner "direct") if every state is valid and it arrives within the goal tolerance
    inside the time budget, else None."""
    s = limits.planner
    ode = uav_ode(limits)
    dt = s.propagation_step_s
    bx, by = patch.b_xy
    cruise, climb = limits.cruise_speed_mps, limits.max_climb_rate_mps

    def fly(phased: bool) -> Segment | None:
        x = np.array([patch.a_xy[0], patch.a_xy[1], z_a, 0.0, 0.0, 0.0, 0.0])
        xs: list[np.ndarray] = [x]
        us: list[np.ndarray] = []
        ts = [0.0]
        while x[6] <= budget:
            if goal_dist(x) <= s.goal_tolerance_m:
                return Segment("exact", "direct", np.array(ts), np.array(xs), np.array(us), 0.0, 0, len(us), "solved")
            e = np.array([bx - x[0], by - x[1], z_b - x[2]])
            if phased and z_b > z_a and e[2] > 0.25:
                e[:2] = 0.0  # climb first
            elif phased and z_b < z_a and math.hypot(e[0], e[1]) > s.goal_tolerance_m / 2:
                e[2] = 0.0  # cross first, then descend
            u = DIRECT_GAIN_PER_S * e
            sp = math.hypot(u[0], u[1])
            if sp > cruise:
                u[:2] *= cruise / sp
            u[2] = min(max(u[2], -climb), climb)
            x = np.asarray(ode(x, u, dt), dtype=float)
            if not valid(x):
                return None
            xs.append(x)
            us.append(u)
            ts.append(ts[-1] + dt)
        return None

    return fly(False) or (fly(True) if abs(z_b - z_a) > 0.25 else None)


DIRECT_GAIN_PER_S = 1.5
"""Position gain of the direct flight's velocity setpoints (1/s): with the autopilot's 1.5 / s
velocity loop it reaches a 2 m neighbour well inside the coverage schedule without overshooting
the goal tolerance."""
