"""python -m semcov.run world.yaml [--out DIR] [--planner NAME] [--seed N] [--no-figures] [--no-dynamics] [--mcap] [--replay]
                                  [--max-cells N] [--max-pixels N] [--max-file-mb N] [--max-mission-ticks N]

Loads the world, plans coverage, grounds it in the robots' dynamics (semcov.pipeline), evaluates it
and writes plan.json plus PNG figures into the output directory (default: the world's output.dir,
else out/<world file stem>). Exit statuses: 0 success; 2 bad input (the message names the field);
3 the planner cannot plan this instance; 4 the world's closed-loop mission ended unconverged
(everything is written); 1 anything else. On failure the output directory is left untouched.

The world and every file it names are read under size budgets (`semcov.config.loading.Limits`:
grid cells, image pixels, file bytes, closed-loop ticks); the --max-* flags raise them for a
machine that has the memory and the time.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from dynamics.feasibility import Grounding
from semcov.pipeline.api import evaluate
from semcov.config.cli import exit_status
from semcov.config.loading import DEFAULT_LIMITS, Limits, native_stderr
from semcov.config.validation import bounded_message
from semcov.core.errors import SemcovError
from semcov.core.perception_report import PerceptionInfo
from semcov.mission.report import closed_loop_section, mission_lines
from semcov.pipeline import PlannedWorld, plan_world, resolve_world
from semcov.planning.metrics import Metrics
from semcov.planning.registry import get_planner
from semcov.core.plans import Plan
from semcov.run.deconfliction import with_deconfliction
from semcov.run.report import plan_document, staged_directory, write_json
from semcov.core.taxonomy import Taxonomy
from semcov.config.world import World, check_height_field, read_world


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m semcov.run", description=__doc__.split("\n\n")[1])
    parser.add_argument("world", type=Path, help="world file (YAML)")
    parser.add_argument("--out", type=Path, help="output directory (replaced on success)")
    parser.add_argument("--planner", help="planner name (default: the world's planner)")
    parser.add_argument("--seed", type=int, help="override the world's seed")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-dynamics", action="store_true", help="skip motion grounding (OMPL + Drake verdicts)")
    parser.add_argument("--mcap", action="store_true", help="also write mission.mcap (ROS 2 messages for Foxglove and ros2 bag)")
    parser.add_argument("--replay", action="store_true", help="also write replay.html (3D replay of the grounded run, Drake's Meshcat)")
    d = DEFAULT_LIMITS
    parser.add_argument("--max-cells", type=int, default=d.cells, metavar="N",
                        help=f"most grid cells of the map source (default {d.cells})")
    parser.add_argument("--max-pixels", type=int, default=d.pixels, metavar="N",
                        help=f"most pixels of a label mask, aerial image, rendered scene or height field (default {d.pixels})")
    parser.add_argument("--max-file-mb", type=float, default=d.file_bytes / 2**20, metavar="MB",
                        help=f"largest data file read (.npy, image, .map, weights), MiB (default {d.file_bytes >> 20})")
    parser.add_argument("--max-mission-ticks", type=int, default=d.mission_ticks, metavar="N",
                        help=f"most ticks (1 / sharing.f_hz) a closed-loop mission may run (default {d.mission_ticks})")
    return parser


def limits_from_args(args: argparse.Namespace) -> Limits:
    """The size budgets of a run: `DEFAULT_LIMITS` with the --max-* flags applied; SemcovError for
    a flag that is not positive."""
    for flag, value in (("--max-cells", args.max_cells), ("--max-pixels", args.max_pixels),
                        ("--max-file-mb", args.max_file_mb), ("--max-mission-ticks", args.max_mission_ticks)):
        if not value > 0 or value != value or value == float("inf"):
            raise SemcovError(f"{flag}: expected a positive finite number, got {value}")
    return replace(DEFAULT_LIMITS, cells=args.max_cells, pixels=args.max_pixels,
                   file_bytes=int(args.max_file_mb * 2**20), mission_ticks=args.max_mission_ticks)


def load_checked(path: Path, seed: int | None, planner: str | None, limits: Limits) -> World:
    """Read, validate and resolve the world in `path` under `limits`, and check the planner that
    will run (`planner`, else the world's) and the world's `planner.params` against its declared
    parameters. What native image libraries print meanwhile is kept off stderr and, when loading
    fails, folded into the one SemcovError message."""
    with native_stderr() as said:
        try:
            world = resolve_world(read_world(path, seed=seed, limits=limits))
            name = planner or world.planner
            entry = get_planner(name)
            entry.check_params(world.planner_params if name == world.planner else {}, code=False)
        except SemcovError as e:
            failure: SemcovError | None = e
        else:
            failure = None
    if failure is not None:
        raise SemcovError(bounded_message(str(failure) + said.note())) from None
    leftover = said.other_lines()
    if leftover:  # not image-library noise: pass it on
        sys.stderr.write(leftover)
    return world


def summary_table(world, result, metrics) -> str:
    """A short plain-text summary of a plan."""
    lines = [
        f"world {world.name!r}: grid {world.grid.shape[0]}x{world.grid.shape[1]}, planner {result.planner}",
        f"coverage {metrics.coverage_pct:.1f} %  infeasible allocation {metrics.infeasible_allocation_pct:.1f} %  "
        f"assigned {metrics.assigned_cells}/{metrics.known_cells} known cells  makespan {metrics.makespan} steps  "
        f"planning {1e3 * metrics.runtime_s:.2f} ms",
        f"{'robot':<14}{'platform':<11}{'start':<11}{'cells':>7}{'path':>7}{'revisits':>10}",
    ]
    for i, robot in enumerate(world.team):
        start = f"{robot.start[0]},{robot.start[1]}"
        lines.append(
            f"{robot.name:<14}{robot.platform:<11}{start:<11}{int(result.allocation[i].sum()):>7}"
            f"{metrics.path_lengths[i]:>7}{metrics.revisits[i]:>10}"
        )
    return "\n".join(lines)


def perception_line(info: PerceptionInfo, taxonomy: Taxonomy | None = None) -> str:
    """One line on the map.image segmentation: segmenter, time, start cells it resolved (classes
    named from `taxonomy` when given) and, with a truth mask, cell agreement."""
    names = {c.id: c.name for c in taxonomy.classes} if taxonomy is not None else {}

    def cls(i: int) -> str:
        return f"class {i} ({names[i]})" if i in names else f"class {i}"

    w, h = info.image_px
    line = f"segmentation: {info.segmenter} on a {w}x{h} image in {info.segmentation_s:.2f} s"
    for r in info.starts_resolved:
        was = "unknown" if r.segmented_class < 0 else f"{cls(r.segmented_class)}, which {', '.join(r.robots)} may not occupy"
        line += (f"; start cell {list(r.cell)} of {', '.join(r.robots)} was {was}: taken as {cls(r.class_id)} "
                 f"({r.pixels} of its {r.labelled_pixels} labelled pixels)")
    truth = info.truth
    if truth is not None:
        line += (
            f"; vs truth: cell agreement {100 * truth.agreement.agreement_known:.1f} % of {truth.agreement.known_truth_cells} "
            f"known cells, pixel micro-F1 {truth.pixel_micro_f1:.3f}"
        )
        if truth.plan is not None:
            line += (f"; against the truth: infeasible allocation {truth.plan.infeasible_allocation_truth_pct:.1f} %, "
                     f"{truth.plan.unsafe_assigned_cells} cells assigned to a robot that may not enter them")
    return line


EXIT_UNCONVERGED = 4
"""Exit status of a run whose closed-loop mission ended before it converged (everything is written)."""


@dataclass(frozen=True)
class RunOptions:
    """What `run_world` does beside planning: `out` the output directory (None: the world's
    output.dir, else out/<world file stem>), `planner`/`seed` overrides of the world's, `figures`
    the PNG figures (and scene.glb), `dynamics` motion grounding, `mcap`/`replay` the extra exports,
    `limits` the size budgets the world and its files are read under."""

    out: Path | None = None
    planner: str | None = None
    seed: int | None = None
    figures: bool = True
    dynamics: bool = True
    mcap: bool = False
    replay: bool = False
    limits: Limits = DEFAULT_LIMITS


@dataclass(frozen=True)
class RunResult:
    """What one `run_world` wrote and measured: the world, the final plan and its metrics, the
    grounding (None when not grounded; `note` says why), the closed loop's section of plan.json
    (None for a world without a truth) and the output directory it wrote."""

    world: World
    plan: Plan
    metrics: Metrics
    grounding: Grounding | None
    note: str
    mission: dict[str, Any] | None
    out: Path

    @property
    def converged(self) -> bool:
        """False only for a closed-loop mission that ended before it converged."""
        return not self.mission or bool(self.mission["mission"]["converged"])

    def report_lines(self) -> list[str]:
        """The run's summary for stdout: plan table, grounding, segmentation, mission, where it wrote."""
        world = self.world
        lines = [summary_table(world, self.plan, self.metrics)]
        lines.append(self.grounding.summary() if self.grounding is not None else f"dynamics: not grounded ({self.note})")
        if world.perception:
            lines.append(perception_line(world.perception, world.taxonomy))
        if self.mission:
            lines.append(mission_lines(self.mission))
        lines.append(f"wrote {self.out}/plan.json")
        return lines

    def warnings(self) -> list[str]:
        """Lines for stderr: the segmented image is unlike the training data."""
        perception = self.world.perception
        ood = (perception.out_of_distribution if perception is not None else None) or {}
        return [ood["warning"]] if ood.get("warning") else []

    def unconverged_message(self) -> str:
        """The stderr line of a mission that did not converge ('' when it did)."""
        if self.converged:
            return ""
        assert self.mission is not None
        m = self.mission["mission"]
        return (f"error: the closed loop did not converge: stopped at {m['duration_s']:.0f} s simulated with "
                f"{m['coverage_of_all_reachable_truth_pct']:.1f} % of the truly reachable cells covered: "
                f"{'; '.join(m['end']['reasons'])} (plan.json has the mission's figures)")


def options_from_args(args: argparse.Namespace) -> RunOptions:
    """The `RunOptions` of parsed command-line arguments; SemcovError for a bad flag."""
    if "\x00" in str(args.world) or (args.out is not None and "\x00" in str(args.out)):
        raise SemcovError("world/--out: a path contains a NUL byte")
    return RunOptions(out=args.out, planner=args.planner, seed=args.seed, figures=not args.no_figures,
                      dynamics=not args.no_dynamics, mcap=args.mcap, replay=args.replay, limits=limits_from_args(args))


def run_world(path: Path, options: RunOptions = RunOptions()) -> RunResult:
    """Load the world file `path`, plan and ground it, evaluate it, run its closed loop (with a
    `truth:` section) and write plan.json, figures and the requested exports into one directory,
    renamed into place only when everything was written. SemcovError for bad input,
    PlannerFailure when the planner cannot plan the instance; on failure nothing is written."""
    world = load_checked(path, options.seed, options.planner, options.limits)
    if options.dynamics:
        check_height_field(world, options.limits)
    figures = options.figures and world.figures
    out = options.out or world.output_dir or Path("out") / path.stem
    planned = plan_world(world, planner=options.planner, dynamics=options.dynamics)
    result, grounding = planned.plan, planned.grounding  # re-decomposed without dynamically unreachable cells
    metrics = evaluate(world, result)
    if world.perception is not None and world.perception.truth is not None:  # the plan judged on the truth grid too
        from semcov.pipeline.perception import plan_truth_figures

        world = replace(world, perception=world.perception.with_plan(plan_truth_figures(world, result)))
    with staged_directory(out) as stage:
        mission = _write_outputs(stage, world, planned, metrics, figures, options)
    return RunResult(world, result, metrics, grounding, planned.note, mission, out)


def _write_outputs(stage: Path, world: World, planned: PlannedWorld, metrics: Metrics, figures: bool,
                   options: RunOptions) -> dict[str, Any] | None:
    """Everything a run writes, into the staging directory `stage`; returns the mission section."""
    result, grounding = planned.plan, planned.grounding
    extra: dict[str, Any] = {}
    if world.perception:
        extra["perception"] = world.perception.to_json()
    if grounding is not None:
        extra["dynamics"] = grounding.to_json()
    mission = closed_loop_section(world, result, stage, figures, session=planned.session, dynamics=options.dynamics)
    extra.update(mission or {})
    write_json(stage / "plan.json", with_deconfliction(world, plan_document(world, result, metrics, extra=extra)))
    if options.mcap:
        from semcov.export.mcap_io import export_run

        export_run(stage, stage / "mission.mcap")
    if options.replay:
        from semcov.export.replay import write_replay

        write_replay(stage, stage / "replay.html", scene=grounding.scene if grounding is not None else None)
    if figures:
        from semcov.planning.viz import save_figures  # matplotlib: imported only when figures are drawn

        save_figures(world.grid, world.taxonomy, result, world.team, stage)
        if grounding is not None:
            grounding.save_figure(stage / "dynamics.png", world.grid)
            if grounding.scene is not None:
                grounding.scene.export_glb(stage / "scene.glb", taxonomy=world.taxonomy)
    return mission


def main(argv: list[str] | None = None) -> int:
    """`python -m semcov.run`: parse the arguments, `run_world`, print its report; the exit status."""
    args = build_parser().parse_args(argv)

    def call() -> int:
        done = run_world(args.world, options_from_args(args))
        print("\n".join(done.report_lines()))
        for line in done.warnings():
            print(line, file=sys.stderr)
        if not done.converged:
            print(done.unconverged_message(), file=sys.stderr)
            return EXIT_UNCONVERGED
        return 0

    return exit_status(call)
