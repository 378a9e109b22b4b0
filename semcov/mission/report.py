"""The closed-loop part of a run's output: the `mission` section of plan.json, timeline.png and the
summary lines printed by `python -m semcov.run`."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def closed_loop_section(world, plan, out_dir: Path | None, figures: bool = True, session=None,
                        dynamics: bool = True) -> dict[str, Any] | None:
    """Run the closed loop of `world` (if it has a truth) on `plan`; returns {"mission": summary},
    writes wire_log.csv into `out_dir` and timeline.png when `figures`. None if the world has no truth.
    `session`: the grounding session that grounded `plan` (`semcov.pipeline.PlannedWorld.session`);
    `dynamics` False runs the replans with capability constraints only."""
    if world.truth is None:
        return None
    from semcov.mission.loop import run_world_mission

    result = run_world_mission(world, plan, session=session, use_dynamics=dynamics)
    if figures and out_dir is not None:
        from semcov.mission.timeline import plot_timeline

        plot_timeline(result, [r.name for r in world.team], Path(out_dir) / "timeline.png")
    if out_dir is not None:
        write_wire_log(result.wire_log, Path(out_dir) / "wire_log.csv")
    summary = result.summary()
    summary["timeline"] = {
        "times_s": result.times.tolist(),
        "inconsistency_cells": result.inconsistency.tolist(),
        "coverage_pct": result.coverage_curve.tolist(),
    }
    summary["replan_log"] = [
        {"t_s": rp.t, "robot": world.team[rp.robot].name, "kind": rp.kind, "ms": 1e3 * rp.seconds, "trigger": rp.trigger,
         "route": rp.route}
        for rp in result.replans
    ]
    return {"mission": summary}


def write_wire_log(log, path: Path) -> None:
    """One CSV row per message put on the wire: time (s), source, destination, type, bytes, copies
    delivered (0 lost, 2 duplicated) and the message in hex (see docs/wire_format.md)."""
    from semcov.sharing.wire import TYPE_NAMES

    lines = ["t_s,src,dst,type,nbytes,copies,hex"]
    for r in log:
        lines.append(f"{r.t:.3f},{r.src},{r.dst},{TYPE_NAMES.get(r.kind, '?')},{r.nbytes},{r.copies},{r.data.hex()}")
    Path(path).write_text("\n".join(lines) + "\n")


def mission_lines(section: dict[str, Any] | None) -> str:
    """Plain-text summary of the closed loop (empty string without one)."""
    if not section:
        return ""
    m = section["mission"]
    b = m["bytes_per_policy"]
    return "\n".join(
        [
            f"closed loop: {m['duration_s']:.1f} s simulated, converged {m['converged']}, "
            f"conflicts {m['conflicts']} ({m['conflicts_pct_of_assigned']:.1f} % of assigned cells), "
            f"corrections {m['corrections']}, replans {m['replans']} "
            f"(median {m['replan_ms_median']:.2f} ms, total {m['replan_ms_total']:.1f} ms), violations {m['violations']}",
            f"coverage achieved {m['coverage_achieved_pct']:.1f} % (promised {m['coverage_promised_pct']:.1f} %, "
            f"floor after truth {m['coverage_floor_pct']:.1f} %, reachable truth covered {m['coverage_of_reachable_truth_pct']:.1f} % "
            f"of the known cells, {m['coverage_of_all_reachable_truth_pct']:.1f} % of all)",
            f"bytes: raw images {b['raw_image_streaming']:.3g}, periodic full map {b['periodic_full_map']}, "
            f"event-triggered full map {b['event_triggered_full_map']}, delta {b['delta_uplink_on_wire']} "
            f"(all protocol messages {b['all_protocol_messages_on_wire']})",
        ]
        + ([sensor_line(m["sensor"])] if _imperfect(m.get("sensor")) else [])
        + [safety_line(m)]
    )


def safety_line(m: dict[str, Any]) -> str:
    """One line on the entry rule and how the mission ended (`semcov.mission.safety`, `loop._ending`)."""
    s, end = m["safety"], m["end"]
    rule = ("entry rule off" if s["entry_rule"] is None else
            f"entry rule {s['entry_rule']['entry_threshold']:g}: {s['holds']} holds "
            f"({', '.join(f'{k} {v}' for k, v in s['decisions'].items()) or 'none'}), waiting {s['waiting_s']:.0f} s")
    scouting = m.get("scouting")
    if scouting:
        rule += f", scouted {scouting['served_ahead']} ahead / {scouting['served_waiting']} for a waiting robot"
    return f"safety: {rule}; mission {end['status']}" + (f": {'; '.join(end['reasons'])}" if end["reasons"] else "")


def _imperfect(sensor: dict[str, Any] | None) -> bool:
    """Whether a mission's sensing was set away from the perfect default (`SensorModel.perfect`)."""
    return sensor is not None and (sensor["error"] > 0 or sensor["confirmations"] > 1)


def sensor_line(sensor: dict[str, Any]) -> str:
    """One line on imperfect sensing: misreadings, cells falsely corrected, and cells the server's
    final map still holds wrong against the truth."""
    return (f"sensing: error {sensor['error']:g} per reading, {sensor['confirmations']} confirming viewpoint(s): "
            f"{sensor['misreadings']} of {sensor['readings']} readings wrong, {sensor['falsely_corrected_cells']} cells "
            f"falsely corrected, {sensor['server_map_wrong_cells']} cells wrong on the final shared map")
