"""The `deconfliction` section of plan.json: a run's executed timeline made free of robot-robot
conflicts (`semcov.mission.deconflict`), and the delay that costs.

Which timeline. With a closed loop (plan.json has a `mission` section) it is the executed timeline
on the mission clock, replayed from the plan and the mission's replan log
(`semcov.export.timeline.executed_moves`); without one, each robot's planned path, one cell per
move period of the same clock (`sharing.f_hz`, `sharing.speed_cells_per_s`). One step of the
deconfliction is one move period, P / f_hz seconds. A replan that found the robot elsewhere than
the replay put it (`Timeline.mismatches`) places it on the replan's cell in that step.

The section: the separations (cells, Chebyshev: ground robots, UAVs), whether every robot could be
placed (`resolved`), conflicts before (also by layer) and after, each robot's end and delay (s), the
cells it backs off along its own way once done (`retreat_cells`) and the cells at its track's end it
leaves to another robot standing on them (`trimmed_cells`), its waits
([t_s, row, col, wait_s]: where and when it waits) and its deconflicted timeline (`schedule`:
[t_s, row, col] each time it enters a cell, its start at t = 0 first), the mission's end before and
after (the last robot's end) and the mean delay per robot.
"""

from __future__ import annotations

from typing import Any

from semcov.core.errors import SemcovError
from semcov.export.timeline import executed_moves, mission_clock
from semcov.mission.deconflict import Deconfliction, Separation, Track, count_conflicts, deconflict


def executed_tracks(doc: dict[str, Any]) -> tuple[list[Track], float, str]:
    """(one `Track` per robot of plan.json `doc`: its cell at every step, the step in seconds,
    "mission" or "plan": which timeline; see the module docstring)."""
    f_hz, period = mission_clock(doc)
    step_s = period / f_hz
    timelines = executed_moves(doc)
    tracks = []
    for i, robot in enumerate(doc["robots"]):
        start = (int(robot["start"][0]), int(robot["start"][1]))
        cells = [start]
        if timelines:
            for mv in timelines[robot["name"]].moves:
                k = int(round(mv.t_s / step_s)) if mv.duration_s > 0 else int(mv.t_s / step_s + 1e-9)
                while len(cells) < k + 1:
                    cells.append(cells[-1])
                if mv.duration_s > 0:
                    cells.append((int(mv.b[0]), int(mv.b[1])))
                else:  # placed on a replan's cell: it stands there from this step on
                    cells[k] = (int(mv.b[0]), int(mv.b[1]))
        else:
            path = [(int(c[0]), int(c[1])) for c in robot.get("path", [])]
            cells += path[1:] if path and path[0] == start else path
        tracks.append(Track(str(robot["name"]), cells, air=robot.get("platform") == "uav"))
    return tracks, step_s, "mission" if timelines else "plan"


def deconfliction_section(doc: dict[str, Any], separation: Separation = Separation(), orders: int = 8,
                          seed: int | None = None) -> dict[str, Any]:
    """The `deconfliction` section for plan.json `doc` (module docstring); `orders` priority orders
    tried, shuffled with `seed` (default: the run's seed)."""
    tracks, step_s, clock = executed_tracks(doc)
    if not tracks:
        raise SemcovError("deconfliction: plan.json has no robots")
    shape = (len(doc["grid"]["classes"]), len(doc["grid"]["classes"][0]))
    result = deconflict(tracks, separation, orders=orders, seed=int(doc.get("seed", 0)) if seed is None else seed, shape=shape)
    return section(tracks, result, step_s, clock, separation)


def section(tracks: list[Track], result: Deconfliction, step_s: float, clock: str, separation: Separation) -> dict[str, Any]:
    """JSON-ready figures of `result` for `tracks` on a clock of `step_s` seconds per step."""
    delays = result.delays(tracks)
    ends_before = [step_s * (len(t.cells) - 1) for t in tracks]
    robots: list[dict[str, Any]] = []
    for k, (t, cells, waits, delay) in enumerate(zip(tracks, result.cells, result.waits, delays)):
        schedule = [[0.0, *cells[0]]] + [[round(step_s * k, 6), *cells[k]] for k in range(1, len(cells)) if cells[k] != cells[k - 1]]
        starts = _wait_starts(waits)
        robots.append({"name": t.name, "layer": "air" if t.air else "ground", "end_s": round(step_s * (len(cells) - 1), 6),
                       "delay_s": round(step_s * delay, 6), "retreat_cells": result.retreats[k], "trimmed_cells": result.trimmed[k],
                       "waits": [[round(step_s * k0, 6), *cells[k0], round(step_s * w, 6)] for (_, w), k0 in zip(waits, starts)],
                       "schedule": schedule})
    end_before = max(ends_before)
    end_after = step_s * (max(len(c) for c in result.cells) - 1)
    return {
        "method": "prioritised safe-interval planning (reservation table of cells over steps): waits, and backing off once done",
        "timeline": clock, "step_s": step_s,
        "separation_cells": {"ground": separation.ground_cells, "uav": separation.air_cells},
        "resolved": result.resolved, "unplaced": [tracks[i].name for i in result.unplaced],
        "priority": [tracks[i].name for i in result.priority], "orders_tried": result.orders_tried,
        "conflicts_before": result.conflicts_before, "conflicts_after": result.conflicts_after,
        "conflicts_before_by_layer": {name: count_conflicts([list(t.cells) for t in tracks], [t.air for t in tracks], separation, fly)
                                      for name, fly in (("ground", False), ("air", True))},
        "end_before_s": end_before, "end_after_s": end_after, "delay_s": round(end_after - end_before, 6),
        "mean_robot_delay_s": round(step_s * sum(delays) / len(delays), 6),
        "robots": robots,
    }


def _wait_starts(waits: list[tuple[int, int]]) -> list[int]:
    """The step at which each wait of `waits` ((index along the track, steps)) begins in the deconflicted timeline."""
    out = []
    shift = 0
    for k, w in waits:
        out.append(k + shift)
        shift += w
    return out


def with_deconfliction(world, document: dict[str, Any]) -> dict[str, Any]:
    """plan.json `document` of `world` with its `deconfliction` section added when the world's
    `operations.deconfliction.enabled` (the default); the world's separations and orders, its seed."""
    spec = world.operations.deconfliction
    if not spec.enabled:
        return document
    separation = Separation(spec.ground_separation_cells, spec.uav_separation_cells)
    return {**document, "deconfliction": deconfliction_section(document, separation, orders=spec.orders, seed=world.seed)}

