"""The Grounder protocol and its implementations: QuadrupedGrounder (footprint C-space, OMPL, Drake checks) and UAVGrounder (altitude, thrust, closed-loop tracking).

`GROUNDERS` maps a motion-limits type to its grounder; `grounders_for` builds one per robot.
Frames: cells (row, col); metric x east, y north, z up, metres (`semcov.core.frames`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import time
from typing import Any, Callable, Protocol, Sequence

import numpy as np
from scipy import ndimage

from dynamics import kinodynamic as kd
from semcov.config.motion import QuadrupedMotion, UAVMotion, motion_of
from dynamics.scene3d import Scene3D
from dynamics.uav import refly
from dynamics.terrain import (
    FINE_RES_M, HEADING, YAW_BINS, Blocker, FootprintLimits, LocalPatch, RouteMap, connected, disc_mask, explain_blocked,
    extract_patch, patch_window, quadruped_cspace, support_maps, window_of,
)
from semcov.core.errors import SemcovError
from semcov.core.frames import centre_m
from semcov.core.team import Robot
from dynamics.verdicts import Verdict
from dynamics.cache import GroundingCache


def _where(patch: LocalPatch, local: tuple[float, float] | None) -> tuple[float, float] | None:
    """World (x, y) metres of the patch-local point `local` (None stays None)."""
    if local is None:
        return None
    w = patch.to_world(np.asarray(local))
    return float(w[0]), float(w[1])


def _at(place: tuple[float, float] | None) -> str:
    return "" if place is None else f" at ({place[0]:.2f}, {place[1]:.2f}) m"


class Grounder(Protocol):
    """The verdicts of one robot's motion model on one scene, cells (row, col) of the grid.

    `cell` judges standing / hovering at a cell, `edge` the geometric / analytic verdict of a
    4-neighbour step, `transition` the full verdict of a path step (trajectory and Drake checks)."""

    platform: str
    symmetric_edges: bool  # whether edge(a, b) == edge(b, a) (a UAV climbs and descends differently)

    def cell(self, rc: tuple[int, int]) -> Verdict: ...

    def edge(self, a: tuple[int, int], b: tuple[int, int]) -> Verdict: ...

    def transition(self, a: tuple[int, int], b: tuple[int, int]) -> Verdict: ...

    def inherit(self, parent: Any, changed: np.ndarray) -> None: ...


def _as_cell(rc: Sequence[int]) -> tuple[int, int]:
    """A cell (row, col) as a tuple of two ints."""
    return int(rc[0]), int(rc[1])


class _Grounder:
    """What both grounders share: `cell(rc)`, `edge(a, b)` and `transition(a, b)` (cells (row,
    col)) judged once each on this grounder's fixed scene (then looked up), by `_cell`, `_edge`
    and `_transition`; across scenes and runs the GroundingCache shares verdicts by geometry.

    A grounder of a patched scene (`inherit`) takes its parent's verdict wherever the scene a
    verdict reads (the cells, and `reach_cells` cells around them) holds no changed cell: the
    same samples give the same verdict, without extracting and hashing them again."""

    platform: str
    sig: tuple
    seed: int
    symmetric_edges: bool
    _judged: dict
    reach_cells: int  # cells beyond the judged cell(s) whose samples a verdict may read
    _parent: "_Grounder | None" = None
    _changed: np.ndarray | None = None  # (R, C) bool: cells whose samples differ from the parent's scene

    def inherit(self, parent: "_Grounder", changed: np.ndarray) -> None:
        """Judge like `parent` (same limits, cache and seed; scene equal outside the `changed`
        (R, C) cells) and take its verdicts where this scene's reads hold no changed cell."""
        if type(parent) is not type(self) or parent.sig != self.sig or parent.seed != self.seed:
            raise SemcovError("grounder inheritance: the parent judges other limits or another seed")
        self._parent, self._changed = parent, np.asarray(changed, dtype=bool)

    def _unchanged(self, a: tuple[int, int], b: tuple[int, int]) -> "_Grounder | None":
        """The parent whose verdict of a -> b holds here (no changed cell within reach), or None."""
        if self._parent is None or self._changed is None:
            return None
        r = self.reach_cells
        rows, cols = self._changed.shape
        r0, r1 = max(min(a[0], b[0]) - r, 0), min(max(a[0], b[0]) + r + 1, rows)
        c0, c1 = max(min(a[1], b[1]) - r, 0), min(max(a[1], b[1]) + r + 1, cols)
        return None if self._changed[r0:r1, c0:c1].any() else self._parent

    def cell(self, rc: tuple[int, int]) -> Verdict:
        """The verdict of standing / hovering at cell rc."""
        rc = _as_cell(rc)
        parent = self._unchanged(rc, rc)
        if parent is not None:
            return parent.cell(rc)
        return self._memo(("cell", rc), lambda: self._cell(rc))

    def edge(self, a: tuple[int, int], b: tuple[int, int]) -> Verdict:
        """The geometric / analytic verdict of the 4-neighbour step a -> b."""
        a, b = _as_cell(a), _as_cell(b)
        parent = self._unchanged(a, b)
        if parent is not None:
            return parent.edge(a, b)
        return self._memo(("edge", a, b), lambda: self._edge(a, b))

    def transition(self, a: tuple[int, int], b: tuple[int, int]) -> Verdict:
        """The full verdict (trajectory and Drake checks) of the path step a -> b."""
        a, b = _as_cell(a), _as_cell(b)
        parent = self._unchanged(a, b)
        if parent is not None:
            return parent.transition(a, b)
        return self._memo(("transition", a, b), lambda: self._transition(a, b))

    def _cell(self, rc: tuple[int, int]) -> Verdict:
        raise NotImplementedError

    def _edge(self, a: tuple[int, int], b: tuple[int, int]) -> Verdict:
        raise NotImplementedError

    def _transition(self, a: tuple[int, int], b: tuple[int, int]) -> Verdict:
        raise NotImplementedError

    def _memo(self, key: tuple, judge: Callable[[], Verdict]) -> Verdict:
        got = self._judged.get(key)
        if got is None:
            got = self._judged[key] = judge()
        return got


# ---- quadruped ------------------------------------------------------------------------------------
class QuadrupedGrounder(_Grounder):
    """Verdicts of one quadruped's limits on one scene."""

    platform = "quadruped"
    symmetric_edges = True  # footprint C-space connectivity does not depend on the direction
    ATTEMPTS = 2  # OMPL trajectories tried from each start pose (each is a random tree)
    START_POSES = 4  # distinct start poses (position, heading) tried before a Drake refusal stands
    CLIP_M = 3.0  # obstacles beyond +-3 m of the base ground are clipped: no robot climbs there

    def __init__(self, scene: Scene3D, limits: QuadrupedMotion, cache: GroundingCache, seed: int = 0):
        from dynamics.quadruped import QuadrupedModel

        self.scene, self.limits, self.cache = scene, limits, cache
        self.seed = int(seed)  # world seed: part of every OMPL segment's seed and transition key
        self.model = cache.model("quadruped", limits, lambda: QuadrupedModel(limits))
        # the model's step: what its quasi-static checks climb, and no more than its walk was measured to
        static = float(cache.model("quadruped-step", limits, lambda: self.model.step_limit()))
        walked = self.model.walked_step_limit_m
        self.model_step_limit = static if walked is None else min(static, walked)
        self.step_limit = min(limits.max_step_height_m, self.model_step_limit)
        self.body_top_m = float(self.model.body_top_m)
        self.footprint = FootprintLimits(limits.body_length_m, limits.body_width_m, self.step_limit, limits.max_slope_deg,
                                         self.body_top_m)
        self.pad_m = 0.5 * math.hypot(limits.body_length_m, limits.body_width_m) + scene.res_m
        self.reach_cells = math.ceil(math.ceil(self.pad_m / scene.res_m) / scene.per_cell)  # extract_patch's padding
        self.tol = limits.planner.goal_tolerance_m
        self.sig = (self.platform, limits.signature(), round(self.step_limit, 4), round(self.body_top_m, 4))
        self._cs: dict[str, np.ndarray] = {}
        self._clearance: dict[tuple, Any] = {}
        self._judged = {}

    def _patch(self, a: tuple[int, int], b: tuple[int, int]) -> LocalPatch:
        """The patch of a -> b (cells), obstacles clipped at CLIP_M, with the samples above the
        wall height that the terrain's climbable chains reach (`RouteMap`) as its `grounded` seeds."""
        # obstacles far above or below the base ground are walls or holes whatever their size:
        # clipping them leaves every check unchanged and makes equal local situations hash equal.
        # The base surface itself is not clipped: it carries slopes.
        p = extract_patch(self.scene, a, b, self.pad_m, FINE_RES_M)
        lim = self.CLIP_M
        over = None if p.overhead is None else np.minimum(p.overhead, p.base + 2 * lim)
        p = dataclasses.replace(p, ground=p.base + np.clip(p.ground - p.base, -lim, lim), overhead=over)
        o = (p.ground - p.base).astype(np.float64)
        high = o > self.limits.wall_height_m + 1e-6
        if not high.any():
            return p
        win = patch_window(self.scene, a, b, self.pad_m)
        k = max(1, int(round(self.scene.res_m / p.res)))
        up = lambda f: np.repeat(np.repeat(f, k, axis=0), k, axis=1)  # noqa: E731
        reached = up(self.route.grounded(win)[::-1, :].T)
        same = np.abs(o - up(window_of(self.route.o, win))) < 1e-3  # the same surface as the route map's sample
        seeds = high & reached & same
        return dataclasses.replace(p, grounded=seeds) if seeds.any() else p

    def _climb_needed(self, patch: LocalPatch, place: tuple[float, float]) -> float:
        """The least face (m) a chain from low ground must climb to reach the scene sample under
        the patch-local point `place` (`RouteMap.climb_needed`)."""
        x, y = patch.to_world(np.asarray(place))
        h, w = self.scene.ground.shape
        row = min(max(int(h - y / self.scene.res_m), 0), h - 1)
        col = min(max(int(x / self.scene.res_m), 0), w - 1)
        return self.route.climb_needed(row, col)

    @functools.cached_property
    def route(self) -> RouteMap:
        """The scene's climbable chains (`dynamics.terrain.RouteMap`) for this robot's step limit
        and wall height, on the support clipped as the patches are."""
        o = np.clip(self.scene.ground.astype(np.float64) - self.scene.base, -self.CLIP_M, self.CLIP_M)
        return RouteMap(o, self.step_limit, self.limits.wall_height_m)

    def _unchanged(self, a: tuple[int, int], b: tuple[int, int]) -> "_Grounder | None":
        """The parent's verdict holds when no changed cell is within reach and the terrain's
        climbable chains reach the same samples of the patch in both scenes."""
        parent = super()._unchanged(a, b)
        if parent is None or not isinstance(parent, QuadrupedGrounder):
            return parent
        win = patch_window(self.scene, a, b, self.pad_m)
        return parent if np.array_equal(self.route.grounded(win), parent.route.grounded(win)) else None

    def _key(self, patch: LocalPatch) -> str:
        return patch.key(fields=("ground", "base", "overhead", "grounded"))

    def _maps(self, patch: LocalPatch):
        return support_maps(patch, self.step_limit, self.limits.wall_height_m)

    def _cspace(self, patch: LocalPatch, key: str) -> np.ndarray:
        got = self._cs.get(key)
        if got is None:
            t0 = time.perf_counter()
            got = self._cs[key] = quadruped_cspace(patch, self._maps(patch), self.footprint)
            self.cache.seconds["geometry"] += time.perf_counter() - t0
        return got

    def _refusal(self, patch: LocalPatch, start: np.ndarray, goal: np.ndarray) -> Verdict:
        t0 = time.perf_counter()
        b: Blocker = explain_blocked(patch, self._maps(patch), self.footprint, start, goal)
        self.cache.seconds["geometry"] += time.perf_counter() - t0
        place = _where(patch, b.place)
        at = _at(place)
        lim = self.limits
        if b.reason == "slope":
            detail = f"the ground is {b.value:.1f} deg steep{at}; the robot walks {b.limit:g} deg"
        elif b.reason == "overhead":
            detail = f"{b.value:.2f} m of headroom{at}; the trunk stands {b.limit:.2f} m tall"
        elif b.reason == "narrow_gap":
            detail = f"the passage{at} lets a body {b.value:.2f} m wide through; this one is {b.limit:.2f} m wide"
        else:
            up = ""
            if b.value <= self.step_limit + 1e-9:
                # no face in the window is to blame: the window stands on a wall's top, and the face
                # on the way is where the terrain's chain from low ground breaks
                b = dataclasses.replace(b, value=self._climb_needed(patch, b.place if b.place is not None else patch.a_xy))
                up = " on the way up from the ground"
            wall = f" (a wall: taller than {lim.wall_height_m:g} m)" if b.value > lim.wall_height_m else ""
            # obstacles are clipped at CLIP_M above the base ground: a face reaching the clip is taller
            top = None if b.place is None else float(patch.height_at("ground", *b.place) - patch.height_at("base", *b.place))
            at_least = "at least " if top is not None and top >= self.CLIP_M - 1e-3 else ""
            detail = f"a face of {at_least}{b.value:.2f} m to climb{at}{up}{wall}; the robot steps {b.limit:.2f} m"
        return Verdict.refuse(b.reason, detail, value=b.value, limit=b.limit, place=place)

    def _cell(self, rc: tuple[int, int]) -> Verdict:
        """Can the robot stand within the goal tolerance of the cell's centre?"""
        patch = self._patch(rc, rc)
        pkey = self._key(patch)
        key = (*self.sig, "cell", pkey)
        hit = self.cache.lookup(key)
        if hit is not None:
            return hit
        here = disc_mask(patch, patch.a_xy, self.tol)
        cs = self._cspace(patch, pkey)
        if (cs & here[None]).any():
            return self.cache.store(key, Verdict.accept())
        return self.cache.store(key, self._refusal(patch, here, here))

    def _edge(self, a, b) -> Verdict:
        """Do the two cells' footprint poses connect (geometric, exact on the C-space raster)?"""
        patch = self._patch(a, b)
        pkey = self._key(patch)
        key = (*self.sig, "edge", pkey)
        hit = self.cache.lookup(key)
        if hit is not None:
            return hit
        start, goal = disc_mask(patch, patch.a_xy, self.tol), disc_mask(patch, patch.b_xy, self.tol)
        cs = self._cspace(patch, pkey)
        if connected(cs, start, goal):
            return self.cache.store(key, Verdict.accept())
        return self.cache.store(key, self._refusal(patch, start, goal))

    def _transition(self, a, b) -> Verdict:
        """Full verdict of the path step a -> b: geometry, then from each of up to START_POSES
        start poses the straight walk and ATTEMPTS OMPL segments, each checked in Drake (pose
        checks, then the exact body clearance to the world's boxes); the first that passes is
        accepted. No trajectory at all is undecided (planner_timeout); trajectories that all
        fail the Drake checks are refused for the last failure's reason."""
        geo = self.edge(a, b)
        if not geo.ok:
            return geo
        patch = self._patch(a, b)
        pkey = self._key(patch)
        key = (*self.sig, "transition", pkey, "seed", self.seed)
        hit = self.cache.lookup(key)
        if hit is not None:
            return hit
        cs = self._cspace(patch, pkey)
        starts = _start_poses(cs, patch, HEADING[patch.direction], self.tol, self.START_POSES)
        # the OMPL problem depends on the footprint C-space only (not on the heights behind it),
        # so segments are shared between patches with equal C-spaces; the Drake check is not
        cs_key = hashlib.sha1(np.packbits(cs).tobytes()).hexdigest()
        failed, seg, check, traj, tried = None, None, None, None, 0
        for start in starts:
            for attempt in ("direct", *range(self.ATTEMPTS)):
                seg_key = (*self.sig, "segment", patch.direction, cs.shape, cs_key, start, attempt, "seed", self.seed)
                seg = self.cache.segments.get(seg_key)
                if seg is None:
                    t0 = time.perf_counter()
                    if attempt == "direct":  # the straight walk at the heading of travel, then random trees
                        seg = kd.direct_quadruped_segment(patch, cs, self.limits, start)
                    else:
                        seg = kd.plan_quadruped_segment(patch, cs, self.limits, start, seed=kd.segment_seed(*seg_key))
                    self.cache.segments[seg_key] = seg
                    self.cache.seconds["ompl"] += time.perf_counter() - t0
                if seg is None or seg.status != "exact":
                    continue
                tried += 1
                poses = _subsample_poses(seg.states[:, :3], 0.2, 0.3)
                t0 = time.perf_counter()
                check = self.model.check_poses(poses, lambda x, y: patch.height_at("ground", x, y))
                self.cache.seconds["drake"] += time.perf_counter() - t0
                traj = _relative_trajectory(seg.times, np.column_stack([seg.states[:, :2], np.zeros(len(seg.states))]), patch,
                                            seg.states[:, 2])
                clear = self._box_clearance(patch, seg.states[:, :3]) if check.ok else None
                if clear is not None and clear.min_distance_m < -1e-3:
                    reason = "overhead" if clear.overhang else "narrow_gap"
                    check = dataclasses.replace(check, ok=False, reason=reason, detail=(
                        f"the body would cut {-clear.min_distance_m:.3f} m into a box of the world at state {clear.at_state} "
                        "(exact signed distance, Drake SceneGraph)"))
                if check.ok:
                    numbers = {"torque_ratio": check.torque_ratio, "poses": len(poses), "duration_s": float(seg.times[-1]),
                               "attempts": tried, "start_poses": len(starts)}
                    if clear is not None and math.isfinite(clear.min_distance_m):
                        numbers["box_clearance_m"] = clear.min_distance_m
                    return self.cache.store(key, Verdict.accept(planner=seg.planner, solve_s=seg.solve_s, trajectory=traj,
                                                                check=numbers))
                failed = check
                if attempt != "direct":
                    break  # a Drake refusal of a searched trajectory: try the next start pose
        if failed is None:
            detail = seg.describe_timeout(self.limits.planner) if seg is not None else "no start pose fits"
            return self.cache.store(key, Verdict.undecided_because(
                "planner_timeout", f"{detail} (from each of {len(starts)} start poses)",
                planner=None if seg is None else seg.planner, solve_s=0.0 if seg is None else seg.solve_s))
        assert seg is not None  # a failed Drake check had a trajectory to check
        value, limit = (failed.torque_ratio, 1.0) if failed.reason == "torque" else (None, None)
        return self.cache.store(key, Verdict.refuse(
            failed.reason, failed.detail + f" (on the trajectories from each of {len(starts)} start poses)",
            value=value, limit=limit, planner=seg.planner, solve_s=seg.solve_s, trajectory=traj,
            check={"torque_ratio": failed.torque_ratio, "poses": failed.poses, "attempts": tried, "start_poses": len(starts)}))


    def _box_clearance(self, patch: LocalPatch, states: np.ndarray):
        """Exact clearance (dynamics.clearance) of the body along local (x, y, yaw) states to the
        world's boxes reaching into the patch; None when there are none to keep clear of."""
        lo = np.asarray(patch.origin_m) - patch.pad * patch.res
        hi = lo + np.asarray(patch.ground.shape) * patch.res
        boxes = tuple(b for b in self.scene.boxes if b[0] < hi[0] and b[1] > lo[0] and b[2] < hi[1] and b[3] > lo[1])
        if not boxes:
            return None
        from dynamics.clearance import BoxClearance

        key = ("box-clearance", boxes)
        model = self._clearance.get(key)
        if model is None:
            res = self.scene.res_m
            h, w = self.scene.base.shape

            def base_z(x: float, y: float) -> float:
                return float(self.scene.base[min(max(int(h - y / res), 0), h - 1), min(max(int(x / res), 0), w - 1)])

            model = self._clearance[key] = BoxClearance(boxes, base_z, self.limits.body_length_m, self.limits.body_width_m,
                                                        self.body_top_m, self.step_limit)
        if model.empty:
            return None
        xy = patch.to_world(states[:, :2])
        support = patch.height_at("ground", states[:, 0], states[:, 1]) + patch.z0
        t0 = time.perf_counter()
        out = model.along(np.column_stack([xy, states[:, 2]]), support)
        self.cache.seconds["drake"] += time.perf_counter() - t0
        return out


def _start_poses(cs: np.ndarray, patch: LocalPatch, heading: float, tol: float, count: int) -> list[tuple[float, float, float]]:
    """Up to `count` valid start poses (x, y, yaw) within `tol` of A's centre: the one nearest the
    centre and closest to the heading of travel first, then others at least 0.15 m or two heading
    bins away from every pose taken (a kerb beside the first does not refuse the step)."""
    disc = disc_mask(patch, patch.a_xy, tol)
    k, ix, iy = np.nonzero(cs & disc[None])
    if len(k) == 0:
        return []
    x, y = (ix + 0.5) * patch.res, (iy + 0.5) * patch.res
    yaw = k * math.pi / YAW_BINS
    dev = np.abs((yaw - heading + math.pi / 2) % math.pi - math.pi / 2)
    order = np.argsort(np.hypot(x - patch.a_xy[0], y - patch.a_xy[1]) + 0.05 * dev, kind="stable")
    taken: list[tuple[float, float, float, int]] = []
    for i in order:
        far = all(math.hypot(x[i] - tx, y[i] - ty) >= 0.15 or min(abs(k[i] - tk), YAW_BINS - abs(k[i] - tk)) >= 2
                  for tx, ty, _, tk in taken)
        if far:
            y0 = float(yaw[i])
            y0 = y0 if math.cos(y0 - heading) >= 0 else y0 - math.pi  # keep the bin's axis, face the way of travel
            taken.append((float(x[i]), float(y[i]), y0, int(k[i])))
            if len(taken) == count:
                break
    return [(tx, ty, tyaw) for tx, ty, tyaw, _ in taken]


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
class UAVGrounder(_Grounder):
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
        self.reach_m = limits.radius_m + limits.clearance_m
        # waypoint altitudes read the tops within reach + 1 sample of a cell's centre (the
        # required altitudes of its samples, within reach of each)
        self.reach_cells = math.ceil((math.ceil(self.reach_m / scene.res_m) + 1) / scene.per_cell)
        self.sig = (self.platform, limits.signature())
        self._altitude: dict[tuple[int, int], float] = {}
        self._judged = {}

    @functools.cached_property
    def zscene(self) -> Scene3D:
        """The scene with `top` replaced by the lowest admissible altitude per sample (world m):
        the top of every sample whose square comes within the reach (radius + clearance,
        horizontally) of the sample's centre, plus the clearance, and at least 1 m below the
        flight altitude. A grounder of a patched scene recomputes it only around changed cells."""
        kernel = _reach_kernel(self.reach_m, self.scene.res_m)
        clearance, floor = self.limits.clearance_m, self.limits.flight_altitude_m - 1.0
        if self._parent is None:
            zreq = np.maximum(_max_over(self.scene.top, kernel) + clearance, floor).astype(np.float32)
        else:
            assert isinstance(self._parent, UAVGrounder) and self._changed is not None
            zreq = self._parent.zscene.top.copy()
            k, n = kernel.shape[0] // 2, self.scene.per_cell
            h, w = zreq.shape
            # one window per cluster of changed cells (those closer than two kernel radii): the
            # samples within the kernel of its cells, from the tops within the kernel of those
            near = ndimage.binary_dilation(self._changed, np.ones((3, 3), bool), iterations=math.ceil(2 * k / n))
            clusters, _ = ndimage.label(near)
            for i, box in enumerate(ndimage.find_objects(clusters)):
                cells = np.argwhere(self._changed[box] & (clusters[box] == i + 1)) + (box[0].start, box[1].start)
                (ra, ca), (rb, cb) = cells.min(axis=0), cells.max(axis=0)
                r0, r1, c0, c1 = max(ra * n - k, 0), min((rb + 1) * n + k, h), max(ca * n - k, 0), min((cb + 1) * n + k, w)
                q0, q1, p0, p1 = max(r0 - k, 0), min(r1 + k, h), max(c0 - k, 0), min(c1 + k, w)
                local = _max_over(self.scene.top[q0:q1, p0:p1], kernel)[r0 - q0 : r1 - q0, c0 - p0 : c1 - p0]
                zreq[r0:r1, c0:c1] = np.maximum(local + clearance, floor)
        return dataclasses.replace(self.scene, top=zreq)

    def _patch(self, a, b) -> LocalPatch:
        return extract_patch(self.zscene, a, b, 0.0)

    def waypoint_altitude(self, rc: tuple[int, int]) -> float:
        """World altitude (m) of the cell's waypoint: the flight altitude, or higher where the
        geometry within reach (radius + clearance) of the cell's centre point needs it (its top
        plus the clearance; a sample counts when its square comes within reach), rounded up to
        0.25 m."""
        got = self._altitude.get(rc)
        if got is not None:
            return got
        n, res = self.scene.per_cell, self.scene.res_m
        h, w = self.scene.top.shape
        k = int(math.ceil(self.reach_m / res)) + 1
        r0, c0 = rc[0] * n + n / 2, rc[1] * n + n / 2  # the centre point in sample units (row down, col right)
        rows = np.arange(max(int(r0) - k, 0), min(int(r0) + k + 1, h))
        cols = np.arange(max(int(c0) - k, 0), min(int(c0) + k + 1, w))
        dr = np.maximum(np.abs(rows + 0.5 - r0) - 0.5, 0.0) * res
        dc = np.maximum(np.abs(cols + 0.5 - c0) - 0.5, 0.0) * res
        near = dr[:, None] ** 2 + dc[None, :] ** 2 <= self.reach_m**2 + 1e-9
        top = self.scene.top[np.ix_(rows, cols)]
        z = max(self.limits.flight_altitude_m, float(top[near].max()) + self.limits.clearance_m if near.any() else 0.0)
        got = self._altitude[rc] = math.ceil(z / self.Z_QUANTUM - 1e-9) * self.Z_QUANTUM
        return got

    def _key(self, kind: str, patch: LocalPatch, za: float, zb: float) -> tuple:
        return (*self.sig, kind, patch.key(self.Z_QUANTUM, ("top",)), round(za - patch.z0, 2), round(zb - patch.z0, 2))

    def _cell(self, rc: tuple[int, int]) -> Verdict:
        """Is the altitude the cell's waypoint needs (`waypoint_altitude`) under the ceiling?"""
        z = self.waypoint_altitude(rc)
        lim = self.limits
        if z > lim.ceiling_m + 1e-9:
            place = centre_m(rc[0], rc[1], self.scene.grid_shape[0], self.scene.cell_size_m)
            return Verdict.refuse("ceiling", f"hovering at the cell{_at(place)} needs {z:.2f} m to clear the geometry by "
                                             f"{lim.clearance_m:g} m; the UAV's ceiling is {lim.ceiling_m:g} m",
                                  value=z, limit=lim.ceiling_m, place=place)
        return Verdict.accept()

    def _edge(self, a, b) -> Verdict:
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
        # every way from A to B crosses each station between them, each at least at its lowest
        # admissible altitude: the highest of those is what the way needs at the least
        between = (s >= 0) & (s <= d)
        if between.any():
            k = int(np.argmax(np.where(between, zmin, -np.inf)))
            if zmin[k] > lim.ceiling_m + 1e-9:
                local = [patch.a_xy[0], patch.a_xy[1]]
                local[along] = float(stations[k])
                place = _where(patch, (local[0], local[1]))
                return self.cache.store(key, Verdict.refuse(
                    "ceiling", f"the way{_at(place)} needs {zmin[k]:.2f} m to clear the geometry by {lim.clearance_m:g} m; "
                               f"the UAV's ceiling is {lim.ceiling_m:g} m", value=float(zmin[k]), limit=lim.ceiling_m, place=place))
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
            assert worst is not None
            return self.cache.store(key, Verdict.refuse(
                "thrust",
                f"climbing {worst[1] - za:.1f} m within {worst[0]:.1f} m takes at least {need:.2f} s at full thrust "
                f"({lim.max_accel_up_mps2:.1f} m/s^2 up); the schedule gives {budget:.2f} s", value=need, limit=budget))
        return self.cache.store(key, Verdict.accept())

    def _transition(self, a, b) -> Verdict:
        """Full verdict of the path step a -> b: necessary conditions (ceiling, thrust), the direct
        flight or an OMPL segment, then the Drake closed-loop flight. A flight that leaves the
        tolerance (flown with the planned accelerations, then again from its positions alone) is
        refused only after replanning with 15 % and 30 % of the rotors' thrust kept free (where
        the rotors still hover with that margin); no trajectory is undecided."""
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
        lim = self.limits
        margins = [m for m in (lim.thrust_margin, 0.15, 0.3) if m >= lim.thrust_margin and lim.max_thrust_per_rotor_n * (1 - m) > lim.hover_thrust_n]
        flown = None  # (segment, tracking result, trajectory, numbers) of the last flight
        for k, margin in enumerate(dict.fromkeys(margins)):
            # a refusal of the flown trajectory stands only after planning with more thrust kept free
            plan_lim = lim if margin == lim.thrust_margin else lim.model_copy(update={"thrust_margin": margin})
            t0 = time.perf_counter()
            seg = kd.plan_uav_segment(patch, zl, za - patch.z0, zb - patch.z0, plan_lim, seed=kd.segment_seed(*key, k))
            self.cache.seconds["ompl"] += time.perf_counter() - t0
            if seg.status != "exact":
                if k == 0:
                    return self.cache.store(key, Verdict.undecided_because(
                        "planner_timeout", seg.describe_timeout(lim.planner), planner=seg.planner, solve_s=seg.solve_s))
                break
            acc = kd.uav_accelerations(seg.states, seg.controls, plan_lim)
            acc = np.vstack([acc, acc[-1:]]) if len(acc) else np.zeros((len(seg.states), 3))
            t0 = time.perf_counter()
            res = self.model.track(seg.times, seg.states[:, :3], seg.states[:, 3:6], acc)
            if res.ok:  # and flown again from its positions alone, as `dynamics.execute` re-flies it
                res = refly(self.model, seg.times, seg.states[:, :3])
            self.cache.seconds["drake"] += time.perf_counter() - t0
            traj = _relative_trajectory(seg.times, seg.states[:, :3], patch)
            info = {"max_error_m": res.max_error_m, "saturated_s": res.saturated_s, "peak_thrust_n": res.peak_thrust_n,
                    "duration_s": float(seg.times[-1]), "planned_thrust_margin": margin}
            flown = seg, res, traj, info
            if res.ok:
                break
        assert flown is not None  # the first margin either flew or returned undecided
        seg, res, traj, info = flown
        common = {"planner": seg.planner, "solve_s": seg.solve_s, "trajectory": traj, "check": info}
        if not res.ok:
            if res.reason == "thrust":
                detail = f"rotor commands outside [0, {lim.max_thrust_per_rotor_n:g}] N for {res.saturated_s:.2f} s"
                value, limit = res.saturated_s, lim.saturation_tolerance_s
            else:
                detail = f"tracking error {res.max_error_m:.2f} m > {lim.tracking_tolerance_m:g} m"
                value, limit = res.max_error_m, lim.tracking_tolerance_m
            return self.cache.store(key, Verdict.refuse(res.reason, detail, value=value, limit=limit, **common))
        return self.cache.store(key, Verdict.accept(**common))


# ---- one grounding per run ------------------------------------------------------------------------
def _reach_kernel(reach_m: float, res: float) -> np.ndarray:
    """(2k+1, 2k+1) bool: sample offsets whose square (side `res`) comes within `reach_m` metres
    of the centre sample's centre (Euclidean point-to-square distance)."""
    k = int(math.ceil(reach_m / res))
    off = np.arange(-k, k + 1)
    d = np.maximum(np.abs(off) - 0.5, 0.0) * res
    return d[:, None] ** 2 + d[None, :] ** 2 <= reach_m**2 + 1e-9


def _max_over(field: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """`ndimage.maximum_filter(field, footprint=kernel, mode="nearest")` for a kernel whose rows
    are centred runs (a disc): one running 1-D maximum per distinct run length, then a maximum
    over the row shifts, so the cost grows with the kernel's radius, not its area."""
    k = kernel.shape[0] // 2
    rows = np.arange(field.shape[0])
    out = np.full(field.shape, -np.inf, dtype=np.float64)
    runs: dict[int, np.ndarray] = {}
    for i in range(-k, k + 1):
        width = int(kernel[i + k].sum())
        if width == 0:
            continue
        if width not in runs:
            runs[width] = ndimage.maximum_filter1d(field, size=width, axis=1, mode="nearest")
        np.maximum(out, runs[width][np.clip(rows + i, 0, field.shape[0] - 1)], out=out)
    return out


GROUNDERS: dict[type, Callable[..., Grounder]] = {QuadrupedMotion: QuadrupedGrounder, UAVMotion: UAVGrounder}
"""The grounder of each kind of motion limits: built as GROUNDERS[type(limits)](scene, limits, cache, seed)."""


def grounders_for(team: Sequence[Robot], scene: Scene3D, cache: GroundingCache, seed: int = 0) -> list[Grounder | None]:
    """One grounder per robot (None for platform "other", which has no motion model), with the
    robot's motion limits (`semcov.config.motion.motion_of`). `seed` (the world seed) enters every
    OMPL segment's seed, so equal seeds give equal trajectories."""
    out: list[Grounder | None] = []
    for robot in team:
        lim = motion_of(robot)
        out.append(None if lim is None else GROUNDERS[type(lim)](scene, lim, cache, seed))
    return out
