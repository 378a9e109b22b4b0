"""Per-robot cell and transition verdicts, cached by local geometry, fed back into the decomposition.

For every robot (quadruped or UAV; other platforms are not grounded):

  cells        every cell its capability set admits gets a verdict: can the robot stand / hover at
               the cell's waypoint (quadruped: some footprint pose within the goal tolerance of the
               centre fits the terrain; UAV: the clearance altitude there is under the ceiling);
  edges        every pair of 4-adjacent such cells gets a geometric / analytic verdict: quadruped —
               the footprint C-space of the two cells connects them; UAV — the climb the coverage
               schedule demands is possible at full rotor thrust (a necessary condition);
  transitions  every consecutive pair of the coverage path gets the full verdict: an OMPL
               kinodynamic segment, then the Drake check (quadruped: footholds, leg clearance,
               swing, torques; UAV: closed-loop tracking with thrust limits).

Cells the capability set admits but the robot cannot stand on, or cannot reach from its start over
feasible edges, become inadmissible for it and `plan_capability_aware(..., admitted=...)` reruns, so
another capable robot can take them. A path step over an infeasible edge is replaced by the
shortest detour over feasible edges; transitions found infeasible by the full check are fed back the
same way, until nothing changes. A planner time-out is its own reason, `planner_timeout`, and never
counts as infeasible.

Every verdict is cached under (platform, limits signature, hash of the local height patch), so a
recheck of an unchanged plan, or any repeated local situation, costs a dictionary lookup.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import pickle
import time
from collections import Counter, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from scipy import ndimage

from dynamics import kinodynamic as kd
from dynamics.limits import GeometrySpec, QuadrupedMotion, UAVMotion, geometry_spec, motion_limits
from dynamics.scene3d import Scene3D, build_scene
from dynamics.terrain import HEADING, YAW_BINS, LocalPatch, connected, disc_mask, extract_patch, quadruped_cspace
from semcov.errors import SemcovError
from semcov.grid import SemanticGrid
from semcov.plan import Plan
from semcov.planners import plan_capability_aware
from semcov.team import Robot, admitted_masks

REASONS = {
    "step_height": "a height change under the footprint exceeds the step height the robot climbs",
    "narrow_gap": "the free passage is narrower than the robot's body",
    "slope": "the ground is steeper than the robot's slope limit",
    "foothold": "a foot cannot reach its foothold within the joint limits",
    "leg_collision": "a leg would cut into the ground or debris",
    "swing": "a swinging foot cannot clear the ground under its path",
    "torque": "the stance needs more joint torque than the effort limits",
    "clearance": "the geometry plus clearance rises above the UAV's ceiling",
    "thrust": "the segment needs more rotor thrust than the rotors give",
    "tracking": "the closed-loop flight leaves the trajectory by more than the tolerance",
    "unreachable": "every way there from the robot's start is refused",
    "planner_timeout": "OMPL found no trajectory within its time budget (not counted as infeasible)",
}
NOT_INFEASIBLE = {"", "planner_timeout"}


@dataclass
class Verdict:
    """One cell, edge or transition verdict.

    Attributes:
        ok: reachable (a planner time-out is ok=True with reason "planner_timeout").
        reason: "" when reachable, else a key of REASONS.
        detail: a sentence with the numbers behind the reason.
        planner: OMPL planner that ran (transitions), solve_s its solve time.
        trajectory: for transitions: {"t": (K,), "xyz": (K, 3) relative to the start waypoint,
            metres} (None otherwise or when no trajectory was found).
        check: the Drake check's numbers (torque ratio, tracking error, saturation time).
    """

    ok: bool
    reason: str = ""
    detail: str = ""
    planner: str | None = None
    solve_s: float = 0.0
    trajectory: dict | None = None
    check: dict = field(default_factory=dict)

    @property
    def infeasible(self) -> bool:
        """Refused for a dynamic reason (a time-out is not)."""
        return not self.ok and self.reason not in NOT_INFEASIBLE


class GroundingCache:
    """Verdicts and Drake models, keyed by platform, limits signature and local geometry hash.

    `save`/`load` keep the verdicts (not the models) on disk between runs.
    """

    def __init__(self) -> None:
        self.verdicts: dict[tuple, Verdict] = {}
        self.models: dict[tuple, Any] = {}
        self.hits = 0
        self.misses = 0
        self.seconds: Counter = Counter()  # time spent per stage ("ompl", "drake", "geometry")
        self.segments: dict[tuple, Any] = {}  # quadruped OMPL segments by footprint C-space

    def lookup(self, key: tuple) -> Verdict | None:
        v = self.verdicts.get(key)
        if v is None:
            self.misses += 1
        else:
            self.hits += 1
        return v

    def store(self, key: tuple, verdict: Verdict) -> Verdict:
        self.verdicts[key] = verdict
        return verdict

    def model(self, kind: str, limits, build):
        """The model of `kind` for these limits, built once by `build()`."""
        key = (kind, limits.signature())
        if key not in self.models:
            self.models[key] = build()
        return self.models[key]

    def save(self, path: str | Path) -> None:
        """Pickle the verdicts to `path`."""
        Path(path).write_bytes(pickle.dumps(self.verdicts, protocol=pickle.HIGHEST_PROTOCOL))

    @classmethod
    def load(cls, path: str | Path) -> "GroundingCache":
        """A cache holding the verdicts pickled at `path` (empty if there is none)."""
        cache = cls()
        p = Path(path)
        if p.exists():
            cache.verdicts = pickle.loads(p.read_bytes())
        return cache


# ---- quadruped ------------------------------------------------------------------------------------
class QuadrupedGrounder:
    """Verdicts of one quadruped's limits on one scene."""

    platform = "quadruped"
    symmetric_edges = True  # footprint C-space connectivity does not depend on the direction
    ATTEMPTS = 3  # OMPL trajectories tried before a Drake refusal stands (each is a random tree)

    def __init__(self, scene: Scene3D, limits: QuadrupedMotion, cache: GroundingCache, seed: int = 0):
        from dynamics.quadruped import QuadrupedModel

        self.scene, self.limits, self.cache = scene, limits, cache
        self.seed = int(seed)  # world seed: part of every OMPL segment's seed and transition key
        self.model = cache.model("quadruped", limits, lambda: QuadrupedModel(limits))
        model_limit = cache.model("quadruped-step", limits, lambda: self.model.step_limit())
        self.model_step_limit = float(model_limit)
        self.step_limit = min(limits.max_step_height_m, self.model_step_limit)
        self.pad_m = 0.5 * math.hypot(limits.body_length_m, limits.body_width_m) + scene.res_m
        self.tol = limits.planner.goal_tolerance_m
        self.sig = (self.platform, limits.signature(), round(self.step_limit, 4))
        self._cs: dict[str, np.ndarray] = {}

    def _patch(self, a, b) -> LocalPatch:
        # obstacles (ground above or below the base surface) beyond +-(wall + 0.1 m) are walls or
        # holes whatever their size: clipping them leaves every check unchanged and makes equal
        # local situations hash equal. The base surface itself is not clipped: it carries slopes.
        p = extract_patch(self.scene, a, b, self.pad_m)
        lim = self.limits.wall_height_m + 0.1
        return dataclasses.replace(p, ground=p.base + np.clip(p.ground - p.base, -lim, lim))

    def _cspace(self, patch: LocalPatch, key: str) -> np.ndarray:
        got = self._cs.get(key)
        if got is None:
            t0 = time.perf_counter()
            got = self._cs[key] = quadruped_cspace(patch, self.limits, self.step_limit)
            self.cache.seconds["geometry"] += time.perf_counter() - t0
        return got

    def _explain(self, patch: LocalPatch, start: np.ndarray, goal: np.ndarray) -> tuple[str, str]:
        lim = self.limits

        def joins(**kw) -> bool:
            return connected(quadruped_cspace(patch, lim, kw.pop("step", self.step_limit), **kw), start, goal)

        if joins(slope_limit_deg=90.0):
            return "slope", f"the ground under the footprint is steeper than {lim.max_slope_deg:g} deg"
        if joins(step=lim.wall_height_m):
            obstacles = patch.ground - patch.base
            spread = float(obstacles.max() - obstacles.min())
            return "step_height", f"height changes up to {spread:.2f} m under the footprint; the robot steps {self.step_limit:.2f} m"
        # a point robot that only walks ground within the step limit of the base surface: if it
        # gets through, there is a way the body is too wide (or too long) for
        p, (nx, ny) = patch.pad, patch.box
        low = np.abs(patch.ground - patch.base)[p : p + nx, p : p + ny] <= self.step_limit + 1e-6
        if connected(low[None], start, goal):
            return "narrow_gap", f"the passage is narrower than the {lim.body_width_m:.2f} x {lim.body_length_m:.2f} m body"
        return "step_height", f"obstacles above {lim.wall_height_m:.2f} m block the way"

    def cell(self, rc: tuple[int, int]) -> Verdict:
        """Can the robot stand within the goal tolerance of the cell's centre?"""
        patch = self._patch(rc, rc)
        key = (*self.sig, "cell", patch.key())
        hit = self.cache.lookup(key)
        if hit is not None:
            return hit
        here = disc_mask(patch, patch.a_xy, self.tol)
        cs = self._cspace(patch, key[-1])
        if (cs & here[None]).any():
            return self.cache.store(key, Verdict(True))
        reason, detail = self._explain(patch, here, here)
        return self.cache.store(key, Verdict(False, reason, detail))

    def edge(self, a, b) -> Verdict:
        """Do the two cells' footprint poses connect (geometric, exact on the C-space raster)?"""
        patch = self._patch(a, b)
        key = (*self.sig, "edge", patch.key())
        hit = self.cache.lookup(key)
        if hit is not None:
            return hit
        start, goal = disc_mask(patch, patch.a_xy, self.tol), disc_mask(patch, patch.b_xy, self.tol)
        cs = self._cspace(patch, key[-1])
        if connected(cs, start, goal):
            return self.cache.store(key, Verdict(True))
        reason, detail = self._explain(patch, start, goal)
        return self.cache.store(key, Verdict(False, reason, detail))

    def transition(self, a, b) -> Verdict:
        """Full verdict of the path step a -> b: geometry, OMPL segment, Drake pose checks."""
        geo = self.edge(a, b)
        if not geo.ok:
            return geo
        patch = self._patch(a, b)
        pkey = patch.key()
        key = (*self.sig, "transition", pkey, "seed", self.seed)
        hit = self.cache.lookup(key)
        if hit is not None:
            return hit
        cs = self._cspace(patch, pkey)
        start = _start_pose(cs, patch, HEADING[patch.direction], self.tol)
        if start is None:  # the edge check passed, so this cannot happen; keep the guard honest
            return self.cache.store(key, Verdict(False, "step_height", "no footprint pose fits at the start waypoint"))
        # the OMPL problem depends on the footprint C-space only (not on the heights behind it),
        # so segments are shared between patches with equal C-spaces; the Drake check is not
        cs_key = hashlib.sha1(np.packbits(cs).tobytes()).hexdigest()
        for attempt in range(self.ATTEMPTS):
            seg_key = (*self.sig, "segment", patch.direction, cs.shape, cs_key, start, attempt, "seed", self.seed)
            seg = self.cache.segments.get(seg_key)
            if seg is None:
                t0 = time.perf_counter()
                seg = self.cache.segments[seg_key] = kd.plan_quadruped_segment(
                    patch, cs, self.limits, start, seed=kd.segment_seed(*seg_key))
                self.cache.seconds["ompl"] += time.perf_counter() - t0
            if seg.status != "exact":
                return self.cache.store(key, Verdict(
                    True, "planner_timeout", seg.describe_timeout(self.limits.planner),
                    seg.planner, seg.solve_s))
            poses = _subsample_poses(seg.states[:, :3], 0.2, 0.3)
            t0 = time.perf_counter()
            check = self.model.check_poses(poses, lambda x, y: patch.height_at("ground", x, y))
            self.cache.seconds["drake"] += time.perf_counter() - t0
            traj = _relative_trajectory(seg.times, np.column_stack([seg.states[:, :2], np.zeros(len(seg.states))]), patch,
                                        seg.states[:, 2])
            if check.ok:
                return self.cache.store(key, Verdict(True, "", "", seg.planner, seg.solve_s, traj, {
                    "torque_ratio": check.torque_ratio, "poses": len(poses), "duration_s": float(seg.times[-1]),
                    "attempts": attempt + 1}))
        return self.cache.store(key, Verdict(False, check.reason, check.detail + f" (on each of {self.ATTEMPTS} OMPL trajectories)",
                                             seg.planner, seg.solve_s, traj,
                                             {"torque_ratio": check.torque_ratio, "poses": check.poses, "attempts": self.ATTEMPTS}))


def _start_pose(cs: np.ndarray, patch: LocalPatch, heading: float, tol: float) -> tuple[float, float, float] | None:
    """A valid start pose (x, y, yaw) within `tol` of A's centre: nearest to the centre, then
    closest to the heading of travel; None if the C-space has none there."""
    disc = disc_mask(patch, patch.a_xy, tol)
    k, ix, iy = np.nonzero(cs & disc[None])
    if len(k) == 0:
        return None
    x, y = (ix + 0.5) * patch.res, (iy + 0.5) * patch.res
    yaw = k * math.pi / YAW_BINS
    dev = np.abs((yaw - heading + math.pi / 2) % math.pi - math.pi / 2)
    best = int(np.argmin(np.hypot(x - patch.a_xy[0], y - patch.a_xy[1]) + 0.05 * dev))
    y0 = float(yaw[best])
    # keep the bin's axis, face the way of travel
    y0 = y0 if math.cos(y0 - heading) >= 0 else y0 - math.pi
    return float(x[best]), float(y[best]), y0


def _subsample_poses(states: np.ndarray, step_m: float, step_rad: float) -> np.ndarray:
    keep = [0]
    for k in range(1, len(states)):
        p, q = states[keep[-1]], states[k]
        dyaw = abs((q[2] - p[2] + math.pi) % (2 * math.pi) - math.pi)
        if math.hypot(q[0] - p[0], q[1] - p[1]) >= step_m or dyaw >= step_rad:
            keep.append(k)
    if keep[-1] != len(states) - 1:
        keep.append(len(states) - 1)
    return states[keep]


def _relative_trajectory(times: np.ndarray, xyz: np.ndarray, patch: LocalPatch, yaw: np.ndarray | None = None) -> dict:
    rel = xyz.copy()
    rel[:, 0] -= patch.a_xy[0]
    rel[:, 1] -= patch.a_xy[1]
    out = {"t": times.astype(float), "xyz": rel.astype(float)}
    if yaw is not None:
        out["yaw"] = np.asarray(yaw, dtype=float)
    return out


# ---- UAV ------------------------------------------------------------------------------------------
class UAVGrounder:
    """Verdicts of one UAV's limits on one scene."""

    platform = "uav"
    symmetric_edges = False  # climbing and descending differ
    Z_QUANTUM = 0.25

    def __init__(self, scene: Scene3D, limits: UAVMotion, cache: GroundingCache, seed: int = 0):
        from dynamics.uav import UAVModel

        self.scene, self.limits, self.cache = scene, limits, cache
        self.seed = int(seed)  # world seed: part of every OMPL segment's seed and transition key
        self.model = cache.model("uav", limits, lambda: UAVModel(limits))
        self.tol = limits.planner.goal_tolerance_m
        r = int(math.ceil((limits.radius_m + limits.clearance_m) / scene.res_m))
        # minimum flight altitude: geometry within radius + clearance horizontally, plus clearance
        zreq = ndimage.maximum_filter(scene.top, size=2 * r + 1, mode="nearest") + limits.clearance_m
        floor = limits.flight_altitude_m - 1.0
        self.zreq = np.maximum(zreq, floor).astype(np.float32)
        self.zscene = dataclasses.replace(scene, top=self.zreq)
        self.sig = (self.platform, limits.signature())

    def _patch(self, a, b) -> LocalPatch:
        return extract_patch(self.zscene, a, b, 0.0)

    def waypoint_altitude(self, rc: tuple[int, int]) -> float:
        """World altitude (m) of the cell's waypoint: the flight altitude, or higher where the
        geometry within the goal tolerance of the centre needs it (rounded up to 0.25 m)."""
        n, res = self.scene.per_cell, self.scene.res_m
        k = max(1, int(math.ceil(self.tol / res)))
        c = n // 2
        r0, c0 = rc[0] * n + c, rc[1] * n + c
        h, w = self.zreq.shape
        win = self.zreq[max(r0 - k, 0) : min(r0 + k + 1, h), max(c0 - k, 0) : min(c0 + k + 1, w)]
        z = max(self.limits.flight_altitude_m, float(win.max()))
        return math.ceil(z / self.Z_QUANTUM - 1e-9) * self.Z_QUANTUM

    def _key(self, kind: str, patch: LocalPatch, za: float, zb: float) -> tuple:
        return (*self.sig, kind, patch.key(self.Z_QUANTUM, ("top",)), round(za - patch.z0, 2), round(zb - patch.z0, 2))

    def cell(self, rc: tuple[int, int]) -> Verdict:
        """Is the cell's waypoint altitude under the ceiling?"""
        z = self.waypoint_altitude(rc)
        if z > self.limits.ceiling_m + 1e-9:
            return Verdict(False, "clearance", f"needs {z:.2f} m to clear the geometry by {self.limits.clearance_m:g} m; "
                                               f"the UAV flies at most {self.limits.ceiling_m:g} m")
        return Verdict(True)

    def edge(self, a, b) -> Verdict:
        """Necessary condition of the coverage schedule: the climb (and descent) between the
        waypoints fits the time budget at full rotor thrust."""
        patch = self._patch(a, b)
        za, zb = self.waypoint_altitude(a), self.waypoint_altitude(b)
        key = self._key("edge", patch, za, zb)
        hit = self.cache.lookup(key)
        if hit is not None:
            return hit
        from dynamics.uav import climb_time_lower_bound, descent_time_lower_bound

        lim = self.limits
        d = math.hypot(patch.b_xy[0] - patch.a_xy[0], patch.b_xy[1] - patch.a_xy[1])
        budget = kd.uav_time_budget(lim, d, zb - za)
        along = 0 if patch.direction in ("east", "west") else 1
        zmin = patch.top.min(axis=1 - along) + patch.z0  # lowest admissible altitude per station
        stations = (np.arange(len(zmin)) + 0.5) * patch.res
        sign = 1.0 if patch.b_xy[along] > patch.a_xy[along] else -1.0
        s = (stations - patch.a_xy[along]) * sign  # distance travelled towards B
        need, worst = 0.0, None
        for si, zl in zip(s, zmin):
            if si < 0 or si > d:
                continue
            t = climb_time_lower_bound(zl - za, lim) + max(
                max(d - lim.planner.goal_tolerance_m - si, 0.0) / lim.max_speed_mps,
                descent_time_lower_bound(zl - zb - lim.planner.goal_tolerance_m, lim),
            )
            if t > need:
                need, worst = t, (si, zl)
        t_goal = climb_time_lower_bound(zb - za - lim.planner.goal_tolerance_m, lim)
        if t_goal > need:
            need, worst = t_goal, (d, zb)
        if need > budget + 1e-9:
            return self.cache.store(key, Verdict(
                False, "thrust",
                f"climbing {worst[1] - za:.1f} m within {worst[0]:.1f} m takes at least {need:.2f} s at full thrust "
                f"({lim.max_accel_up_mps2:.1f} m/s^2 up); the schedule gives {budget:.2f} s"))
        return self.cache.store(key, Verdict(True))

    def transition(self, a, b) -> Verdict:
        """Full verdict of the path step a -> b: necessary condition, OMPL segment, Drake flight."""
        geo = self.edge(a, b)
        if not geo.ok:
            return geo
        patch = self._patch(a, b)
        za, zb = self.waypoint_altitude(a), self.waypoint_altitude(b)
        key = (*self._key("transition", patch, za, zb), "seed", self.seed)
        hit = self.cache.lookup(key)
        if hit is not None:
            return hit
        zl = patch.top.astype(np.float64)
        t0 = time.perf_counter()
        seg = kd.plan_uav_segment(patch, zl, za - patch.z0, zb - patch.z0, self.limits, seed=kd.segment_seed(*key))
        self.cache.seconds["ompl"] += time.perf_counter() - t0
        if seg.status != "exact":
            return self.cache.store(key, Verdict(
                True, "planner_timeout", seg.describe_timeout(self.limits.planner),
                seg.planner, seg.solve_s))
        acc = kd.uav_accelerations(seg.states, seg.controls, self.limits)
        acc = np.vstack([acc, acc[-1:]]) if len(acc) else np.zeros((len(seg.states), 3))
        t0 = time.perf_counter()
        res = self.model.track(seg.times, seg.states[:, :3], seg.states[:, 3:6], acc)
        self.cache.seconds["drake"] += time.perf_counter() - t0
        traj = _relative_trajectory(seg.times, seg.states[:, :3], patch)
        info = {"max_error_m": res.max_error_m, "saturated_s": res.saturated_s, "peak_thrust_n": res.peak_thrust_n,
                "duration_s": float(seg.times[-1])}
        if not res.ok:
            detail = (f"rotor commands outside [0, {self.limits.max_thrust_per_rotor_n:g}] N for {res.saturated_s:.2f} s"
                      if res.reason == "thrust" else f"tracking error {res.max_error_m:.2f} m > {self.limits.tracking_tolerance_m:g} m")
            return self.cache.store(key, Verdict(False, res.reason, detail, seg.planner, seg.solve_s, traj, info))
        return self.cache.store(key, Verdict(True, "", "", seg.planner, seg.solve_s, traj, info))


# ---- the grounding loop ---------------------------------------------------------------------------
@dataclass
class RobotGrounding:
    """Verdicts for one robot.

    Attributes:
        cells: {(r, c): Verdict} for every cell its capability set admits.
        removed: {(r, c): Verdict} admitted cells made inadmissible (with the reason).
        transitions: [(a, b, Verdict)] along its final path.
        step_limit_m: for a quadruped, the step height in force (min of world and model limits).
    """

    name: str
    platform: str
    cells: dict = field(default_factory=dict)
    removed: dict = field(default_factory=dict)
    transitions: list = field(default_factory=list)
    step_limit_m: float | None = None
    model_step_limit_m: float | None = None


@dataclass
class Grounding:
    """Result of `ground`: the final plan, the dynamically admitted cells and every verdict."""

    plan: Plan
    admitted: np.ndarray
    robots: list[RobotGrounding]
    rounds: int
    stats: dict
    scene: Scene3D | None = None

    def save_figure(self, path) -> Path:
        """Write the per-robot verdict maps as a PNG (dynamics.viz.save_dynamics_figure)."""
        from dynamics.viz import save_dynamics_figure

        return save_dynamics_figure(self, None, path)

    def world_trajectory(self, robot: int, step: int) -> np.ndarray | None:
        """(K, 3) world x, y, z (metres) of the trajectory of transition `step` of `robot`'s
        final path (z: height above ground for a quadruped's body path, altitude for a UAV);
        None when that transition has no trajectory."""
        a, _, v = self.robots[robot].transitions[step]
        if v.trajectory is None:
            return None
        n, res = self.scene.per_cell, self.scene.res_m
        rows = self.scene.grid_shape[0]
        centre = np.array([(a[1] + 0.5) * n * res, (rows - a[0] - 0.5) * n * res])
        z0 = float(self.scene.base[a[0] * n + n // 2, a[1] * n + n // 2])
        xyz = v.trajectory["xyz"].copy()
        xyz[:, :2] += centre
        xyz[:, 2] += z0
        return xyz

    def removed_cells(self) -> list[dict]:
        """Each admitted-but-unreachable cell: robot, cell, reason, detail, new owner (or None)."""
        owner = self.plan.assignment()
        names = [r.name for r in self.robots]
        out = []
        for rg in self.robots:
            for (r, c), v in sorted(rg.removed.items()):
                o = int(owner[r, c])
                out.append({"robot": rg.name, "cell": [r, c], "reason": v.reason, "detail": v.detail,
                            "now_covered_by": names[o] if o >= 0 else None})
        return out

    def verdict_map(self, robot: int) -> np.ndarray:
        """(R, C) object array: reason per admitted cell ("" ok, a REASONS key when refused), None
        where the capability set does not admit the cell."""
        rg = self.robots[robot]
        shape = self.admitted.shape[1:]
        out = np.full(shape, None, dtype=object)
        for (r, c), v in rg.cells.items():
            out[r, c] = "" if v.ok else v.reason
        for (r, c), v in rg.removed.items():
            out[r, c] = v.reason
        return out

    def summary(self) -> str:
        """Plain-text lines: per robot the refused cells by reason and the transitions checked."""
        s = self.stats
        lines = [f"dynamics: grounded in {s['total_s']:.1f} s over {self.rounds} round(s); cache {s['cache_hits']} hits, "
                 f"{s['cache_misses']} misses; planners {s['planners'] or 'none'}"]
        for rg in self.robots:
            refused = Counter(v.reason for v in rg.removed.values())
            trans = Counter(v.reason or "ok" for _, _, v in rg.transitions)
            extra = f", step limit {rg.step_limit_m:.2f} m (model {rg.model_step_limit_m:.2f} m)" if rg.step_limit_m is not None else ""
            lines.append(f"  {rg.name:<12} {rg.platform:<10} refused {sum(refused.values())} of {len(rg.cells)} admitted cells "
                         f"{dict(refused) or ''}; transitions {dict(trans)}{extra}")
        moved = sum(1 for c in self.removed_cells() if c["now_covered_by"])
        lines.append(f"  {moved} refused cells were taken over by another robot")
        return "\n".join(lines)

    def _trajectory_json(self, robot: int, step: int, every_s: float = 0.2) -> dict:
        """{"trajectory": {"t": s, "xyz": world metres, ["yaw": rad]}} sampled every `every_s`
        (and at the end), or {} when the step has no trajectory."""
        if self.scene is None:
            return {}
        xyz = self.world_trajectory(robot, step)
        if xyz is None:
            return {}
        v = self.robots[robot].transitions[step][2]
        t = v.trajectory["t"]
        keep = np.unique(np.append(np.searchsorted(t, np.arange(0.0, t[-1], every_s)), len(t) - 1))
        out = {"t": np.round(t[keep], 3).tolist(), "xyz": np.round(xyz[keep], 3).tolist()}
        if "yaw" in v.trajectory:
            out["yaw"] = np.round(v.trajectory["yaw"][keep], 3).tolist()
        return {"trajectory": out}

    def to_json(self) -> dict:
        """The `dynamics` section of plan.json: rounds, refused cells (robot, cell, reason,
        detail, new owner), per robot the verdict counts and every path step's verdict with its
        planner, Drake-check numbers and time-parametrised trajectory in world metres (x east,
        y north, z up; the quadruped's z is the ground plane under it, its heading in `yaw`)."""
        robots = []
        for i_robot, rg in enumerate(self.robots):
            trans = []
            for step, (a, b, v) in enumerate(rg.transitions):
                trans.append({"from": list(a), "to": list(b), "ok": v.ok, "reason": v.reason, "planner": v.planner,
                              **({"detail": v.detail} if v.detail else {}),
                              **({name: round(float(x), 4) for name, x in v.check.items()}),
                              **self._trajectory_json(i_robot, step)})
            counts = Counter(v.reason or "ok" for _, _, v in rg.transitions)
            robots.append({
                "name": rg.name, "platform": rg.platform,
                "cells_checked": len(rg.cells),
                "cells_refused": {k: int(n) for k, n in Counter(v.reason for v in rg.removed.values()).items()},
                "transition_reasons": dict(counts),
                "step_limit_m": rg.step_limit_m, "model_step_limit_m": rg.model_step_limit_m,
                # per cell: "ok", a refusal reason, or null where the capability set does not admit it
                "cell_verdicts": [[None if v is None else (v or "ok") for v in row] for row in self.verdict_map(i_robot)],
                "transitions": trans,
            })
        return {"rounds": self.rounds, "removed_cells": self.removed_cells(), "robots": robots,
                "reasons": REASONS, "stats": self.stats}


def grounders_for(team: Sequence[Robot], scene: Scene3D, cache: GroundingCache, seed: int = 0) -> list:
    """One grounder per robot (None for platform "other"); motion limits validated here. `seed`
    (the world seed) enters every OMPL segment's seed, so equal seeds give equal trajectories."""
    out = []
    for i, robot in enumerate(team):
        lim = motion_limits(robot.platform, dict(robot.motion), f"robots[{i}].motion")
        if lim is None:
            out.append(None)
        elif isinstance(lim, QuadrupedMotion):
            out.append(QuadrupedGrounder(scene, lim, cache, seed))
        else:
            out.append(UAVGrounder(scene, lim, cache, seed))
    return out


def check_motion(team: Sequence[Robot], geometry: dict | None = None) -> None:
    """Validate every robot's motion limits and the geometry section; SemcovError names the field."""
    for i, robot in enumerate(team):
        motion_limits(robot.platform, dict(robot.motion), f"robots[{i}].motion")
    geometry_spec(geometry)


def _neighbours(r: int, c: int, shape) -> list[tuple[int, int]]:
    out = []
    for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        rr, cc = r + dr, c + dc
        if 0 <= rr < shape[0] and 0 <= cc < shape[1]:
            out.append((rr, cc))
    return out


def _bfs(ok_cells: np.ndarray, edge_ok, start, goal=None):
    """BFS over cells with feasible edges; returns the reached mask, or the path to `goal`."""
    shape = ok_cells.shape
    seen = np.zeros(shape, dtype=bool)
    prev = {}
    if not ok_cells[start]:
        return seen if goal is None else None
    seen[start] = True
    q = deque([start])
    while q:
        u = q.popleft()
        if goal is not None and u == goal:
            path = [u]
            while path[-1] != start:
                path.append(prev[path[-1]])
            return path[::-1]
        for v in _neighbours(*u, shape):
            if ok_cells[v] and not seen[v] and edge_ok(u, v):
                seen[v] = True
                prev[v] = u
                q.append(v)
    return seen if goal is None else None


def ground(
    grid: SemanticGrid,
    team: Sequence[Robot],
    *,
    scene: Scene3D | None = None,
    geometry: GeometrySpec | dict | None = None,
    taxonomy=None,
    seed: int = 0,
    cache: GroundingCache | None = None,
    max_rounds: int = 6,
) -> Grounding:
    """Ground the proposed planner's plan in the robots' dynamics (see the module docstring).

    Args:
        grid, team: the map and the robots (motion limits from `Robot.motion`).
        scene: the 3D world; built from `geometry` and `seed` when None.
        geometry: per-class geometry parameters (a GeometrySpec or the world's raw mapping).
        taxonomy: class table (names select the geometry of class ids).
        seed: seed of the scene and of OMPL's sampler.
        cache: verdict cache to reuse (a fresh one when None).
        max_rounds: most decomposition reruns.
    """
    t0 = time.perf_counter()
    cache = cache or GroundingCache()
    hits0, misses0, sec0 = cache.hits, cache.misses, Counter(cache.seconds)
    if scene is None:
        geo = geometry if isinstance(geometry, GeometrySpec) else geometry_spec(geometry)
        scene = build_scene(grid, geo, seed=seed, taxonomy=taxonomy)
    if scene.grid_shape != grid.shape:
        raise SemcovError(f"geometry: scene is {scene.grid_shape} cells, the grid {grid.shape}")
    grounders = grounders_for(team, scene, cache, seed)
    t_models = time.perf_counter() - t0
    base = admitted_masks(grid, team)
    shape = grid.shape
    results = [RobotGrounding(r.name, r.platform) for r in team]
    cell_ok = base.copy()
    edge_verdict: list[dict] = [dict() for _ in team]

    def edge(i, u, v) -> Verdict:
        k = (u, v) if u <= v else (v, u)
        got = edge_verdict[i].get(k)
        if got is None:
            g = grounders[i]
            got = g.edge(*k)
            if not got.infeasible and not g.symmetric_edges:
                got = g.edge(k[1], k[0])
            edge_verdict[i][k] = got
        return got

    # cells
    for i, g in enumerate(grounders):
        if g is None:
            continue
        if isinstance(g, QuadrupedGrounder):
            results[i].step_limit_m, results[i].model_step_limit_m = g.step_limit, g.model_step_limit
        for r, c in np.argwhere(base[i]):
            v = g.cell((int(r), int(c)))
            results[i].cells[(int(r), int(c))] = v
            if v.infeasible:
                cell_ok[i, r, c] = False
    t_cells = time.perf_counter() - t0 - t_models

    admitted = base.copy()
    plan = None
    rounds = 0
    t_edges = t_trans = 0.0
    while rounds < max_rounds:
        rounds += 1
        te = time.perf_counter()
        new_admitted = base.copy()
        for i, g in enumerate(grounders):
            if g is None:
                continue
            ok_i = cell_ok[i].copy()
            ok_i[team[i].start] = True
            reach = _bfs(ok_i, lambda u, v, i=i: not edge(i, u, v).infeasible, tuple(team[i].start))
            new_admitted[i] = base[i] & reach
        t_edges += time.perf_counter() - te
        if plan is None or (new_admitted != admitted).any():
            admitted = new_admitted
            plan = plan_capability_aware(grid, team, admitted=admitted)
        tt = time.perf_counter()
        changed = False
        for i, g in enumerate(grounders):
            if g is None:
                continue
            path = [tuple(map(int, p)) for p in plan.paths[i]]
            repaired = [path[0]] if path else []
            for u, v in zip(path[:-1], path[1:]):
                if edge(i, u, v).infeasible:
                    detour = _bfs(admitted[i], lambda a, b, i=i: not edge(i, a, b).infeasible, u, v)
                    repaired.extend(detour[1:] if detour else [v])
                else:
                    repaired.append(v)
            trans = []
            for u, v in zip(repaired[:-1], repaired[1:]):
                verdict = g.transition(u, v)
                if verdict.infeasible:
                    k = (u, v) if u <= v else (v, u)
                    edge_verdict[i][k] = verdict
                    changed = True
                trans.append((u, v, verdict))
            plan.paths[i] = np.array(repaired, dtype=np.int64).reshape(-1, 2)
            results[i].transitions = trans
        t_trans += time.perf_counter() - tt
        if not changed:
            break

    # reasons of the cells that became inadmissible (cells the capability set alone already cuts
    # off from the start are not the dynamics' doing and are left out)
    for i, g in enumerate(grounders):
        if g is None:
            continue
        by_class = _bfs(base[i], lambda u, v: True, tuple(team[i].start))
        for r, c in np.argwhere(by_class & ~admitted[i]):
            cell = (int(r), int(c))
            own = results[i].cells.get(cell)
            if own is not None and own.infeasible:
                results[i].removed[cell] = own
                continue
            reasons = [edge_verdict[i][k] for k in ((cell, n) if cell <= n else (n, cell) for n in _neighbours(*cell, shape))
                       if k in edge_verdict[i] and edge_verdict[i][k].infeasible]
            if reasons:
                top = Counter(v.reason for v in reasons).most_common(1)[0][0]
                pick = next(v for v in reasons if v.reason == top)
                results[i].removed[cell] = Verdict(False, top, pick.detail)
            else:
                results[i].removed[cell] = Verdict(False, "unreachable", "")
        cut = Counter(v.reason for v in results[i].removed.values() if v.reason != "unreachable")
        why = ", ".join(f"{k} ({n})" for k, n in cut.most_common()) or "refused steps"
        for cell, v in results[i].removed.items():
            if v.reason == "unreachable":
                v.detail = f"cut off from the start behind cells refused for {why}"
    planners = Counter(v.planner for rg in results for _, _, v in rg.transitions if v.planner)
    plan.info = {**plan.info, "grounded": True}
    stats = {
        "total_s": time.perf_counter() - t0, "models_s": t_models, "cells_s": t_cells, "edges_s": t_edges,
        "transitions_s": t_trans, "cache_hits": cache.hits - hits0, "cache_misses": cache.misses - misses0,
        "planners": dict(planners), "scene_seed": scene.seed,
        # > 0 only if max_rounds ran out before the feedback settled
        "infeasible_steps_left": sum(v.infeasible for rg in results for _, _, v in rg.transitions),
        **{f"{k}_s": v - sec0.get(k, 0.0) for k, v in cache.seconds.items()},
    }
    return Grounding(plan, admitted, results, rounds, stats, scene)


def default_cache_path() -> Path | None:
    """Where `ground_world` keeps verdicts between runs: $SEMCOV_GROUNDING_CACHE (a file; "off"
    disables), else $XDG_CACHE_HOME/semcov (or ~/.cache/semcov). The file name carries a hash of
    the dynamics sources and model files, so changed code never reads old verdicts."""
    env = os.environ.get("SEMCOV_GROUNDING_CACHE")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "no") else Path(env)
    h = hashlib.sha1()
    here = Path(__file__).parent
    for f in sorted([*here.glob("*.py"), *(here / "models").glob("*")]):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "semcov"
    return root / f"grounding-{h.hexdigest()[:12]}.pkl"


def ground_world(world, plan: Plan | None = None, cache: GroundingCache | None = None) -> Grounding | None:
    """Ground a loaded world's plan (what `python -m semcov.run` does by default).

    Only the proposed planner takes the `admitted=` override that re-decomposition needs; for any
    other planner this returns None (its plan is left as it is). Geometry comes from the world's
    `geometry:` section, the scene seed from the world's seed. Without a `cache`, verdicts are
    read from and written back to `default_cache_path()` (atomically), so rerunning an unchanged
    world is nearly free.
    """
    if plan is not None and plan.planner != "proposed":
        return None
    path = default_cache_path() if cache is None else None
    if cache is None:
        try:
            cache = GroundingCache.load(path) if path is not None else GroundingCache()
        except Exception:  # noqa: BLE001 - a damaged cache file is only a cache: start afresh
            cache = GroundingCache()
    result = ground(world.grid, world.team, geometry=getattr(world, "geometry", None), taxonomy=world.taxonomy,
                    seed=world.seed, cache=cache)
    if path is not None and result.stats["cache_misses"]:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.{os.getpid()}")
            cache.save(tmp)
            os.replace(tmp, path)
        except OSError:
            pass  # an unwritable cache directory costs speed, not correctness
    result.stats["cache_file"] = str(path) if path is not None else None
    return result
