"""Closed-loop missions: robots execute their coverage paths in a true world that differs from the
perceived map, share corrections through the edge map server and replan locally.

    from semcov.mission import run_world_mission
    result = run_world_mission(world, plan)    # in-process bus, simulated clock

Modules: `truth` (the true world and its timed events), `replan` (local repair of one robot's
path), `robot` (one robot's execution state), `loop` (the simulated closed loop), `report` (the
plan.json section, wire log), `timeline` (figure); the mission's processes over Zenoh: `server`
(the edge map server), `agent` (one robot) and `load` (a load generator of many agents). Repeated
trials are `semcov.bench.closedloop`.
"""

from __future__ import annotations


def __getattr__(name: str):
    """`run_world_mission`, `run_mission`, `MissionConfig`, `MissionResult` from `loop`, on first use."""
    if name in ("run_world_mission", "run_mission", "MissionConfig", "MissionResult"):
        from semcov.mission import loop

        return getattr(loop, name)
    raise AttributeError(name)
