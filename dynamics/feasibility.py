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
import time
from collections import Counter, OrderedDict, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from semcov.config.motion import GeometrySpec
from dynamics.scene3d import Scene3D, build_scene, changed_cells, patch_scene
from semcov.core.errors import SemcovError
from semcov.core.frames import centre_m
from semcov.core.grid import SemanticGrid
from semcov.core.plans import Plan
from semcov.core.team import Robot, admitted_masks
from dynamics.verdicts import REASONS, Verdict
from dynamics.cache import GroundingCache
from dynamics.grounders import Grounder, QuadrupedGrounder, grounders_for
from dynamics.reach import bfs_cells, neighbours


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
        self._counts0 = (self.cache.hits, self.cache.misses, dict(self.cache.seconds))
        self.scene = scene if scene is not None else build_scene(grid, self.geometry, seed=seed, taxonomy=taxonomy)
        if self.scene.grid_shape != grid.shape:
            raise SemcovError(f"geometry: scene is {self.scene.grid_shape} cells, the grid {grid.shape}")
        self.grounders = grounders_for(self.team, self.scene, self.cache, self.seed)
        self.base = admitted_masks(grid, self.team)
        self._edges: list[dict] = [dict() for _ in self.team]
        self._cells: list[dict] = [dict() for _ in self.team]
        self._steps: list[dict] = [dict() for _ in self.team]
        self._patched: OrderedDict = OrderedDict()
        self.seconds: defaultdict[str, float] = defaultdict(float, {"models": time.perf_counter() - t0})

    # -- verdicts ------------------------------------------------------------------------------
    def _grounder(self, i: int) -> Grounder:
        """Robot i's grounder (SemcovError for a robot without a motion model)."""
        g = self.grounders[i]
        if g is None:
            raise SemcovError(f"robot {self.team[i].name!r} (platform {self.team[i].platform!r}) has no motion model to ground")
        return g

    def _start(self, i: int) -> tuple[int, int]:
        s = self.team[i].start
        return int(s[0]), int(s[1])

    def cell(self, i: int, rc: tuple[int, int]) -> Verdict:
        """Robot i's verdict of standing / hovering at cell rc (memoised)."""
        got = self._cells[i].get(rc)
        if got is None:
            got = self._cells[i][rc] = self._grounder(i).cell(rc)
        return got

    def edge(self, i: int, u: tuple[int, int], v: tuple[int, int]) -> Verdict:
        """Robot i's verdict of the 4-neighbour pair u, v: a refused or undecided transition
        judged along a path overrides the geometric verdict; a UAV is judged both ways."""
        k = (u, v) if u <= v else (v, u)
        got = self._edges[i].get(k)
        if got is None:
            g = self._grounder(i)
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
        start = self._start(i)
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
                path = [(int(p[0]), int(p[1])) for p in np.asarray(paths[i]).reshape(-1, 2)]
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
            by_class = bfs_cells(self.base[i], lambda u, v: True, self._start(i))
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


def _counts_text(counts: Counter, before: str, after: str) -> str:
    """'before' + "reason n, reason n" + 'after' for a non-empty Counter (most common first), else ''."""
    if not counts:
        return ""
    return before + ", ".join(f"{k} {n}" for k, n in counts.most_common()) + after
