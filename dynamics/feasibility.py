"""Motion-grounding verdicts of cells, 4-neighbour edges and path steps, per robot, cached by local geometry.

A verdict is one of
  accept     the robot can stand / hover there, or make the step;
  refuse     it cannot: a REASONS key, the measured value, the limit it breaks and the world place;
  undecided  the question could not be settled (an OMPL search ran out of its budget): never
             counted as reachable unless the world opts in (`grounding: {undecided: admit}`).

For every robot with a motion model (quadruped or UAV):

  cells        every cell its capability set admits: can the robot stand / hover at the cell's
               waypoint (quadruped: some footprint pose within the goal tolerance of the centre
               touches no hazard, `dynamics.terrain`; UAV: the altitude the geometry needs there
               is under the ceiling);
  edges        a pair of 4-adjacent such cells: quadruped: the footprint C-space of the two cells
               connects them; UAV: the altitude the way needs stays under the ceiling and the climb
               the coverage schedule demands is possible at full rotor thrust;
  transitions  a step of a coverage path: an OMPL kinodynamic segment from one of several start
               poses, then the Drake check (quadruped: footholds, leg clearance, swing, torques;
               UAV: closed-loop tracking with thrust limits).

`GroundingSession` judges a plan: it holds the scene, the cache and one grounder per robot for a
whole run (mission replans included), gives the cells each robot can dynamically reach from its
start (`admitted`) and the verdicts of a plan's steps (`judge_paths`). It plans nothing: the
pipeline (`semcov.pipeline`) re-decomposes with the admitted cells until nothing changes.

Every verdict is cached under (platform, limits signature, hash of the local height patch), so a
recheck of an unchanged plan, or any repeated local situation, costs a dictionary lookup.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import os
import pickle
import time
from collections import Counter, OrderedDict, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import numpy as np
from scipy import ndimage

from dynamics import kinodynamic as kd
from semcov.config.motion import GeometrySpec, QuadrupedMotion, UAVMotion, motion_of
from dynamics.scene3d import Scene3D, build_scene, changed_cells, patch_scene
from dynamics.uav import refly
from dynamics.terrain import (
    FINE_RES_M, HEADING, YAW_BINS, Blocker, FootprintLimits, LocalPatch, connected, disc_mask, explain_blocked,
    extract_patch, quadruped_cspace, support_maps,
)
from semcov.errors import SemcovError
from semcov.frames import centre_m
from semcov.grid import SemanticGrid
from semcov.plans import Plan
from semcov.team import Robot, admitted_masks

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
        """The cached verdict under `key`, or None (counted as a hit or a miss)."""
        v = self.verdicts.get(key)
        if v is None:
            self.misses += 1
        else:
            self.hits += 1
        return v

    def store(self, key: tuple, verdict: Verdict) -> Verdict:
        """Cache `verdict` under `key` and return it."""
        self.verdicts[key] = verdict
        return verdict

    def model(self, kind: str, limits, build):
        """The model of `kind` for these limits, built once by `build()`."""
        key = (kind, limits.signature())
        if key not in self.models:
            self.models[key] = build()
        return self.models[key]

    def save(self, path: str | Path) -> None:
        """Pickle the verdicts to `path` atomically (a temporary file, then a rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_bytes(pickle.dumps(self.verdicts, protocol=pickle.HIGHEST_PROTOCOL))
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | Path) -> "GroundingCache":
        """A cache holding the verdicts pickled at `path` (empty if there is none or it is damaged:
        it is only a cache)."""
        cache = cls()
        p = Path(path)
        if p.exists():
            try:
                cache.verdicts = pickle.loads(p.read_bytes())
            except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError, ValueError):
                cache.verdicts = {}
        return cache


def _where(patch: LocalPatch, local: tuple[float, float] | None) -> tuple[float, float] | None:
    return None if local is None else tuple(float(v) for v in patch.to_world(np.asarray(local)))


def _at(place: tuple[float, float] | None) -> str:
    return "" if place is None else f" at ({place[0]:.2f}, {place[1]:.2f}) m"


class Grounder(Protocol):
    """The verdicts of one robot's motion model on one scene, cells (row, col) of the grid.

    `cell` judges standing / hovering at a cell, `edge` the geometric / analytic verdict of a
    4-neighbour step, `transition` the full verdict of a path step (trajectory and Drake checks)."""

    platform: str

    def cell(self, rc: tuple[int, int]) -> Verdict: ...

    def edge(self, a: tuple[int, int], b: tuple[int, int]) -> Verdict: ...

    def transition(self, a: tuple[int, int], b: tuple[int, int]) -> Verdict: ...


class _Grounder:
    """What both grounders share: `cell(rc)`, `edge(a, b)` and `transition(a, b)` (cells (row,
    col)) judged once each on this grounder's fixed scene (then looked up), by `_cell`, `_edge`
    and `_transition`; across scenes and runs the GroundingCache shares verdicts by geometry.

    A grounder of a patched scene (`inherit`) takes its parent's verdict wherever the scene a
    verdict reads (the cells, and `reach_cells` cells around them) holds no changed cell: the
    same samples give the same verdict, without extracting and hashing them again."""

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

    def _unchanged(self, a: tuple[int, int], b: tuple[int, int]) -> bool:
        if self._parent is None:
            return False
        r = self.reach_cells
        rows, cols = self._changed.shape
        r0, r1 = max(min(a[0], b[0]) - r, 0), min(max(a[0], b[0]) + r + 1, rows)
        c0, c1 = max(min(a[1], b[1]) - r, 0), min(max(a[1], b[1]) + r + 1, cols)
        return not self._changed[r0:r1, c0:c1].any()

    def cell(self, rc: tuple[int, int]) -> Verdict:
        """The verdict of standing / hovering at cell rc."""
        rc = tuple(rc)
        if self._unchanged(rc, rc):
            return self._parent.cell(rc)
        return self._memo(("cell", rc), lambda: self._cell(rc))

    def edge(self, a, b) -> Verdict:
        """The geometric / analytic verdict of the 4-neighbour step a -> b."""
        a, b = tuple(a), tuple(b)
        if self._unchanged(a, b):
            return self._parent.edge(a, b)
        return self._memo(("edge", a, b), lambda: self._edge(a, b))

    def transition(self, a, b) -> Verdict:
        """The full verdict (trajectory and Drake checks) of the path step a -> b."""
        a, b = tuple(a), tuple(b)
        if self._unchanged(a, b):
            return self._parent.transition(a, b)
        return self._memo(("transition", a, b), lambda: self._transition(a, b))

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

    def _patch(self, a, b) -> LocalPatch:
        # obstacles far above or below the base ground are walls or holes whatever their size:
        # clipping them leaves every check unchanged and makes equal local situations hash equal.
        # The base surface itself is not clipped: it carries slopes.
        p = extract_patch(self.scene, a, b, self.pad_m, FINE_RES_M)
        lim = self.CLIP_M
        over = None if p.overhead is None else np.minimum(p.overhead, p.base + 2 * lim)
        return dataclasses.replace(p, ground=p.base + np.clip(p.ground - p.base, -lim, lim), overhead=over)

    def _key(self, patch: LocalPatch) -> str:
        return patch.key(fields=("ground", "base", "overhead"))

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
            wall = f" (a wall: taller than {lim.wall_height_m:g} m)" if b.value > lim.wall_height_m else ""
            # obstacles are clipped at CLIP_M above the base ground: a face reaching the clip is taller
            top = None if b.place is None else float(patch.height_at("ground", *b.place) - patch.height_at("base", *b.place))
            at_least = "at least " if top is not None and top >= self.CLIP_M - 1e-3 else ""
            detail = f"a face of {at_least}{b.value:.2f} m to climb{at}{wall}; the robot steps {b.limit:.2f} m"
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
                place = _where(patch, tuple(local))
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


def neighbours(cell: tuple[int, int], shape: tuple[int, int]) -> list[tuple[int, int]]:
    """The 4-neighbours of `cell` (row, col) on a grid of `shape`, in the order east, south, west, north."""
    r, c = cell
    return [(r + dr, c + dc) for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)) if 0 <= r + dr < shape[0] and 0 <= c + dc < shape[1]]


def bfs_cells(ok_cells: np.ndarray, edge_ok: Callable[[tuple, tuple], bool], start: tuple[int, int], goal: tuple[int, int] | None = None):
    """Breadth-first search over `ok_cells` (R, C) through 4-neighbour steps with edge_ok(u, v):
    the reached (R, C) mask, or with `goal` the shortest cell path start..goal (None if there is
    none). Neighbours are expanded east, south, west, north."""
    seen = np.zeros(ok_cells.shape, dtype=bool)
    prev: dict = {}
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
        for v in neighbours(u, ok_cells.shape):
            if ok_cells[v] and not seen[v] and edge_ok(u, v):
                seen[v] = True
                prev[v] = u
                q.append(v)
    return seen if goal is None else None


@dataclass
class RobotGrounding:
    """Verdicts for one robot.

    Attributes:
        cells: {(r, c): Verdict} for every cell its capability set admits.
        removed: {(r, c): Verdict} cells its class set admits and lets it reach, that grounding
            took away: refused (the cell's own reason, or "unreachable") or undecided.
        transitions: [(a, b, Verdict)] along its final path.
        step_limit_m: for a quadruped, the step height in force (min of world and model limits).
        grounded: False for a robot without a motion model (platform "other").
    """

    name: str
    platform: str
    cells: dict = field(default_factory=dict)
    removed: dict = field(default_factory=dict)
    transitions: list = field(default_factory=list)
    step_limit_m: float | None = None
    model_step_limit_m: float | None = None
    grounded: bool = True


class GroundingSession:
    """The grounding of one team on one grid for a whole run: scene, cache and grounders.

    `admitted()` gives the cells each robot can dynamically reach from its start; `judge_paths`
    judges a plan's steps (and remembers refused or undecided steps, so the next `admitted()` and
    `usable()` account for them); `report` gives the `Grounding` of a final plan. Mission replans
    judge corrected maps through `grounders_on(classes)` with the same cache. It plans nothing.

    Args:
        grid, team: the map and the robots (motion limits from `Robot.motion`).
        geometry: per-class geometry parameters (the defaults when None).
        taxonomy: class table (names select the geometry of class ids).
        seed: seed of the scene and of OMPL's sampler.
        cache: verdict cache to reuse (a fresh one when None).
        scene: the 3D world; built from `geometry` and `seed` when None.
        undecided: "exclude" (undecided ways are not taken) or "admit" (the optimistic opt-in).
    """

    MAX_SCENES = 32  # patched scenes of corrected maps kept

    def __init__(self, grid: SemanticGrid, team: Sequence[Robot], *, geometry: GeometrySpec | None = None,
                 taxonomy=None, seed: int = 0, cache: GroundingCache | None = None, scene: Scene3D | None = None,
                 undecided: str = "exclude"):
        t0 = time.perf_counter()
        if undecided not in ("exclude", "admit"):
            raise SemcovError(f"grounding.undecided: expected 'exclude' or 'admit', got {undecided!r}")
        self.grid, self.team, self.taxonomy, self.seed = grid, tuple(team), taxonomy, int(seed)
        self.geometry = geometry if geometry is not None else GeometrySpec()
        self.optimistic = undecided == "admit"
        self.cache = cache if cache is not None else GroundingCache()
        self._counts0 = (self.cache.hits, self.cache.misses, Counter(self.cache.seconds))
        self.scene = scene if scene is not None else build_scene(grid, self.geometry, seed=seed, taxonomy=taxonomy)
        if self.scene.grid_shape != grid.shape:
            raise SemcovError(f"geometry: scene is {self.scene.grid_shape} cells, the grid {grid.shape}")
        self.grounders = grounders_for(self.team, self.scene, self.cache, self.seed)
        self.base = admitted_masks(grid, self.team)
        self._edges: list[dict] = [dict() for _ in self.team]
        self._cells: list[dict] = [dict() for _ in self.team]
        self._steps: list[dict] = [dict() for _ in self.team]
        self._patched: OrderedDict = OrderedDict()
        self.seconds: Counter = Counter({"models": time.perf_counter() - t0})

    @classmethod
    def for_world(cls, world, cache: GroundingCache | None = None) -> "GroundingSession":
        """The session of a loaded world: its grid, team, geometry, taxonomy, seed and `grounding:`."""
        return cls(world.grid, world.team, geometry=world.geometry, taxonomy=world.taxonomy, seed=world.seed, cache=cache,
                   undecided=world.grounding.undecided)

    # -- verdicts ------------------------------------------------------------------------------
    def cell(self, i: int, rc: tuple[int, int]) -> Verdict:
        """Robot i's verdict of standing / hovering at cell rc (memoised)."""
        got = self._cells[i].get(rc)
        if got is None:
            got = self._cells[i][rc] = self.grounders[i].cell(rc)
        return got

    def edge(self, i: int, u: tuple[int, int], v: tuple[int, int]) -> Verdict:
        """Robot i's verdict of the 4-neighbour pair u, v: a refused or undecided transition
        judged along a path overrides the geometric verdict; a UAV is judged both ways."""
        k = (u, v) if u <= v else (v, u)
        got = self._edges[i].get(k)
        if got is None:
            g = self.grounders[i]
            got = g.edge(*k)
            if got.ok and not g.symmetric_edges:
                got = g.edge(k[1], k[0])
            self._edges[i][k] = got
        return got

    def usable(self, i: int, u: tuple[int, int], v: tuple[int, int]) -> bool:
        """Whether robot i may take the step u -> v: accepted, or undecided in an optimistic world."""
        e = self.edge(i, u, v)
        return e.ok or (e.undecided and self.optimistic)

    def _reach(self, i: int, optimistic: bool) -> np.ndarray:
        ok = self.base[i].copy()
        for r, c in np.argwhere(ok):
            if not self.cell(i, (int(r), int(c))).ok:
                ok[r, c] = False
        start = tuple(self.team[i].start)
        ok[start] = True  # the robot stands there

        def step(u, v):
            e = self.edge(i, u, v)
            return e.ok or (e.undecided and optimistic)

        return bfs_cells(ok, step, start)

    def admitted(self) -> np.ndarray:
        """(N, R, C) bool: per robot, the cells its capability set admits that it can stand on and
        reach from its start over usable steps (robots without a motion model: their class set)."""
        out = self.base.copy()
        for i, g in enumerate(self.grounders):
            if g is not None:
                t0 = time.perf_counter()
                out[i] = self.base[i] & self._reach(i, self.optimistic)
                self.seconds["edges"] += time.perf_counter() - t0
        return out

    def judge_paths(self, paths: Sequence[np.ndarray]) -> tuple[list[list], bool]:
        """Full transition verdicts along each robot's path ([(a, b, Verdict)] per robot) and
        whether any step was newly refused or left undecided (those then count as the edge's
        verdict)."""
        t0 = time.perf_counter()
        out, changed = [], False
        for i, g in enumerate(self.grounders):
            steps = []
            if g is not None:
                path = [tuple(map(int, p)) for p in np.asarray(paths[i]).reshape(-1, 2)]
                for u, v in zip(path[:-1], path[1:]):
                    verdict = self._steps[i].get((u, v))
                    if verdict is None:
                        verdict = self._steps[i][(u, v)] = g.transition(u, v)
                    if not verdict.ok:
                        k = (u, v) if u <= v else (v, u)
                        if self._edges[i].get(k) is not verdict:
                            changed = changed or self.usable(i, u, v) != (verdict.undecided and self.optimistic)
                            self._edges[i][k] = verdict
                    steps.append((u, v, verdict))
            out.append(steps)
        self.seconds["transitions"] += time.perf_counter() - t0
        return out, changed

    # -- corrected maps (closed loop) ------------------------------------------------------------
    def grounders_on(self, classes: np.ndarray) -> list[Grounder | None]:
        """The grounders judging the map `classes` (R, C): the session's own where it equals the
        perceived grid, else grounders on the scene patched for the changed cells
        (`dynamics.scene3d.patch_scene`, seeded by cell), memoised by the set of changes; those
        take the session grounders' verdicts wherever a verdict reads no changed cell
        (`_Grounder.inherit`)."""
        classes = np.asarray(classes)
        diff = np.argwhere(classes != self.grid.classes)
        if len(diff) == 0:
            return self.grounders
        key = frozenset((int(r), int(c), int(classes[r, c])) for r, c in diff)
        got = self._patched.get(key)
        if got is None:
            patched = patch_scene(self.scene, classes, diff, self.geometry, self.seed, self.taxonomy)
            got = self._patched[key] = grounders_for(self.team, patched, self.cache, self.seed)
            # box clearance reads the base elevation under whole boxes: inherit only where it is equal
            changed = changed_cells(self.scene, patched) if np.array_equal(self.scene.base, patched.base) else None
            if changed is not None:
                for g, parent in zip(got, self.grounders):
                    if g is not None:
                        g.inherit(parent, changed)
            while len(self._patched) > self.MAX_SCENES:
                self._patched.popitem(last=False)
        self._patched.move_to_end(key)
        return got

    # -- the report ------------------------------------------------------------------------------
    def _why_removed(self, i: int, cell: tuple[int, int], own: Verdict, reached: np.ndarray, hopeful: np.ndarray) -> Verdict:
        """Why robot i lost `cell`: its own refusal; else the refused step into it from a reached
        neighbour (with that step's numbers); else undecided when only undecided steps lead
        there; else unreachable (cut off behind other refused cells)."""
        if not own.ok:
            return own
        if hopeful[cell] and not self.optimistic:
            return Verdict.undecided_because("undecided", "reachable only over steps whose search ran out of budget")
        for n in neighbours(cell, self.grid.shape):
            k = (cell, n) if cell <= n else (n, cell)
            e = self._edges[i].get(k)
            if reached[n] and e is not None and e.infeasible:
                return dataclasses.replace(e, detail=f"the step from {list(n)}: {e.detail}", trajectory=None)
        return Verdict.refuse("unreachable", "cut off from the start behind cells refused for their own reasons")

    def report(self, plan: Plan, transitions: list[list], rounds: int, admitted: np.ndarray, stats: dict | None = None) -> "Grounding":
        """The Grounding of the final `plan` (its steps judged in `transitions`) over `admitted`."""
        results = []
        for i, (robot, g) in enumerate(zip(self.team, self.grounders)):
            rg = RobotGrounding(robot.name, robot.platform, grounded=g is not None)
            results.append(rg)
            if g is None:
                continue
            if isinstance(g, QuadrupedGrounder):
                rg.step_limit_m, rg.model_step_limit_m = g.step_limit, g.model_step_limit
            rg.cells = {(int(r), int(c)): self.cell(i, (int(r), int(c))) for r, c in np.argwhere(self.base[i])}
            rg.transitions = transitions[i]
            by_class = bfs_cells(self.base[i], lambda u, v: True, tuple(robot.start))
            hopeful = self._reach(i, True)
            for r, c in np.argwhere(by_class & ~admitted[i]):
                cell = (int(r), int(c))
                rg.removed[cell] = self._why_removed(i, cell, rg.cells[cell], admitted[i], hopeful)
        planners = Counter(v.planner for rg in results for _, _, v in rg.transitions if v.planner)
        plan.info = {**plan.info, "grounded": True}
        full = {
            **(stats or {}), "cache_hits": self.cache.hits - self._counts0[0], "cache_misses": self.cache.misses - self._counts0[1],
            "planners": dict(planners),
            "scene_seed": self.scene.seed, "undecided_policy": "admit" if self.optimistic else "exclude",
            "refused_steps_left": sum(v.infeasible for rg in results for _, _, v in rg.transitions),
            "undecided_steps_left": sum(v.undecided for rg in results for _, _, v in rg.transitions),
            # settled: no step of the final paths is refused, nor undecided where undecided steps are excluded
            "converged": not any(v.infeasible or (v.undecided and not self.optimistic) for rg in results for _, _, v in rg.transitions),
            **{f"{k}_s": v for k, v in self.seconds.items()},
            **{f"{k}_s": v - self._counts0[2].get(k, 0.0) for k, v in self.cache.seconds.items()},
        }
        return Grounding(plan, admitted, results, rounds, full, self.scene)


@dataclass
class Grounding:
    """What grounding found for a final plan: the plan, the dynamically admitted cells and every verdict."""

    plan: Plan
    admitted: np.ndarray
    robots: list[RobotGrounding]
    rounds: int
    stats: dict
    scene: Scene3D | None = None

    def save_figure(self, path, grid=None) -> Path:
        """Write the per-robot verdict maps as a PNG (dynamics.viz.save_dynamics_figure)."""
        from dynamics.viz import save_dynamics_figure

        return save_dynamics_figure(self, grid, path)

    def world_trajectory(self, robot: int, step: int) -> np.ndarray | None:
        """(K, 3) world x, y, z (metres) of the trajectory of transition `step` of `robot`'s
        final path (z: height above ground for a quadruped's body path, altitude for a UAV);
        None when that transition has no trajectory."""
        a, _, v = self.robots[robot].transitions[step]
        if v.trajectory is None or self.scene is None:
            return None
        n, res = self.scene.per_cell, self.scene.res_m
        centre = np.array(centre_m(a[0], a[1], self.scene.grid_shape[0], n * res))
        z0 = float(self.scene.base[a[0] * n + n // 2, a[1] * n + n // 2])
        xyz = v.trajectory["xyz"].copy()
        xyz[:, :2] += centre
        xyz[:, 2] += z0
        return xyz

    def removed_cells(self) -> list[dict]:
        """Each cell grounding took from a robot: robot, cell, status, reason, detail, measured
        value and limit where known, and its owner now (or None)."""
        owner = self.plan.assignment()
        names = [r.name for r in self.robots]
        out = []
        for rg in self.robots:
            for (r, c), v in sorted(rg.removed.items()):
                o = int(owner[r, c])
                out.append({"robot": rg.name, "cell": [r, c], **v.to_json(), "now_covered_by": names[o] if o >= 0 else None})
        return out

    def verdict_map(self, robot: int) -> np.ndarray:
        """(R, C) object array: per admitted cell "" (reachable), a REASONS key (refused) or
        "undecided"; None where the capability set does not admit the cell."""
        rg = self.robots[robot]
        out = np.full(self.admitted.shape[1:], None, dtype=object)
        for (r, c), v in rg.cells.items():
            out[r, c] = "" if v.ok else ("undecided" if v.undecided else v.reason)
        for (r, c), v in rg.removed.items():
            out[r, c] = "undecided" if v.undecided else v.reason
        return out

    def summary(self) -> str:
        """Plain-text lines: per robot the refused and undecided cells by reason and the steps checked."""
        s = self.stats
        lines = [f"dynamics: grounded in {s.get('total_s', 0.0):.1f} s over {self.rounds} round(s); cache {s['cache_hits']} hits, "
                 f"{s['cache_misses']} misses; planners{_counts_text(Counter(s['planners']), ' ', '') or ' none'}; "
                 f"undecided steps {s['undecided_policy']}d"]
        for rg in self.robots:
            if not rg.grounded:
                lines.append(f"  {rg.name:<12} {rg.platform:<10} not grounded: platform {rg.platform!r} has no motion model")
                continue
            refused = Counter(v.reason for v in rg.removed.values() if v.infeasible)
            undecided = sum(v.undecided for v in rg.removed.values())
            trans = Counter(v.reason or "ok" for _, _, v in rg.transitions)
            extra = f", step limit {rg.step_limit_m:.2f} m (model {rg.model_step_limit_m:.2f} m)" if rg.step_limit_m is not None else ""
            lines.append(f"  {rg.name:<12} {rg.platform:<10} refused {sum(refused.values())} of {len(rg.cells)} admitted cells"
                         f"{_counts_text(refused, ' (', ')')}, undecided {undecided}; steps{_counts_text(trans, ' ', '') or ' none'}{extra}")
        moved = sum(1 for c in self.removed_cells() if c["now_covered_by"])
        lines.append(f"  {moved} refused or undecided cells were taken over by another robot")
        if not s.get("converged", True):
            lines.append(f"  NOT SETTLED after {self.rounds} rounds: {s['refused_steps_left']} refused and "
                         f"{s['undecided_steps_left']} undecided steps remain on the final paths")
        return "\n".join(lines)

    def _trajectory_json(self, robot: int, step: int, every_s: float = 0.2) -> dict:
        """{"trajectory": {"t": s, "xyz": world metres, ["yaw": rad]}} sampled every `every_s`
        (and at the end), or {} when the step has no trajectory."""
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
        """The `dynamics` section of plan.json: rounds, removed cells (robot, cell, status, reason,
        detail, value, limit, place, new owner), per robot the verdict counts and every path
        step's verdict with its planner, Drake-check numbers and time-parametrised trajectory in
        world metres (x east, y north, z up; the quadruped's z is the ground plane under it, its
        heading in `yaw`)."""
        robots = []
        for i_robot, rg in enumerate(self.robots):
            trans = []
            for step, (a, b, v) in enumerate(rg.transitions):
                trans.append({"from": list(a), "to": list(b), **v.to_json(), "planner": v.planner,
                              **({name: round(float(x), 4) for name, x in v.check.items()}),
                              **self._trajectory_json(i_robot, step)})
            robots.append({
                "name": rg.name, "platform": rg.platform, "grounded": rg.grounded,
                "cells_checked": len(rg.cells),
                "cells_refused": dict(Counter(v.reason for v in rg.removed.values() if v.infeasible)),
                "cells_undecided": int(sum(v.undecided for v in rg.removed.values())),
                "transition_reasons": dict(Counter(v.reason or "ok" for _, _, v in rg.transitions)),
                "step_limit_m": rg.step_limit_m, "model_step_limit_m": rg.model_step_limit_m,
                # per cell: "ok", a refusal reason, "undecided", or null where the class set does not admit it
                "cell_verdicts": [[None if v is None else (v or "ok") for v in row] for row in self.verdict_map(i_robot)],
                "transitions": trans,
            })
        return {"rounds": self.rounds, "removed_cells": self.removed_cells(), "robots": robots,
                "reasons": REASONS, "stats": self.stats}


def default_cache_path() -> Path | None:
    """Where a run keeps verdicts between runs: $SEMCOV_GROUNDING_CACHE (a file; "off" disables),
    else $XDG_CACHE_HOME/semcov (or ~/.cache/semcov). The file name carries a hash of the
    dynamics sources and model files, so changed code never reads old verdicts."""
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


def _counts_text(counts: Counter, before: str, after: str) -> str:
    """'before' + "reason n, reason n" + 'after' for a non-empty Counter (most common first), else ''."""
    if not counts:
        return ""
    return before + ", ".join(f"{k} {n}" for k, n in counts.most_common()) + after
