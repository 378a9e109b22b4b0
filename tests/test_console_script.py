"""The `semcov` console script (semcov/__main__.py): forwarding to the tools and the exit statuses
0 success, 2 bad input, 3 the planner cannot plan this instance, 4 (run) a closed-loop mission that did not
converge, 1 anything else."""

import json
import textwrap
from pathlib import Path

import semcov
from semcov.__main__ import EXIT_BAD_INPUT, EXIT_ERROR, EXIT_OK, EXIT_PLANNER_FAILURE, exit_status, main
from semcov.core.errors import SemcovError
from semcov.core.plans import PlannerFailure

ROOT = Path(__file__).resolve().parents[1]

# two ground robots on a strip cut in two by an unknown cell: DARP needs one connected free space
DISCONNECTED = """\
map: {inline: [[6, 6, -1, 6, 6]]}
robots:
  - {name: a, platform: quadruped, start: [0, 0], capabilities: ground}
  - {name: b, platform: quadruped, start: [0, 4], capabilities: ground}
planner: {name: darp}
"""


def _raise(error):
    def call():
        raise error

    return call


def test_exit_status_mapping(capsys):
    assert EXIT_OK == 0 and EXIT_ERROR == 1 and EXIT_BAD_INPUT == 2 and EXIT_PLANNER_FAILURE == 3
    assert exit_status(lambda: None) == 0 and exit_status(lambda: 4) == 4
    assert exit_status(_raise(PlannerFailure("darp", "no_convergence", "gave up"))) == 3  # a SemcovError, but 3
    assert "error: darp: gave up" in capsys.readouterr().err
    assert exit_status(_raise(SemcovError("robots[0].start: outside the grid"))) == 2
    assert capsys.readouterr().err == "error: robots[0].start: outside the grid\n"
    assert exit_status(_raise(SystemExit(2))) == 2 and exit_status(_raise(SystemExit(0))) == 0
    assert exit_status(_raise(RuntimeError("a bug"))) == 1
    assert "Traceback" in capsys.readouterr().err


def test_version_usage_and_unknown_command(capsys):
    assert main(["--version"]) == 0 and capsys.readouterr().out == f"semcov {semcov.__version__}\n"
    assert main(["--help"]) == 0 and "usage: semcov {run,bench,perception,export}" in capsys.readouterr().out
    assert main([]) == 2 and "usage: semcov" in capsys.readouterr().err
    assert main(["plan"]) == 2 and "unknown command 'plan'" in capsys.readouterr().err


def test_run_forwards_to_semcov_run(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(ROOT / "worlds" / "default.yaml"), "--out", str(out), "--no-dynamics", "--no-figures", "--seed", "3"]) == 0
    assert json.loads((out / "plan.json").read_text())["seed"] == 3
    assert "coverage" in capsys.readouterr().out
    assert main(["run", str(tmp_path / "absent.yaml")]) == 2
    assert "world file not found" in capsys.readouterr().err
    assert main(["run", "--help"]) == 0  # argparse's own help, as for python -m semcov.run
    assert "--no-dynamics" in capsys.readouterr().out


def test_run_exits_3_when_the_planner_cannot_plan(tmp_path, capsys):
    world = tmp_path / "split.yaml"
    world.write_text(DISCONNECTED)
    out = tmp_path / "o"
    assert main(["run", str(world), "--out", str(out), "--no-dynamics", "--no-figures"]) == 3
    err = capsys.readouterr().err
    assert "darp: the known cells form 2 separate components" in err and "Traceback" not in err and not out.exists()


def test_bench_forwards_and_maps_planner_failure(tmp_path, monkeypatch, capsys):
    (tmp_path / "semcov_fake_bench.py").write_text(textwrap.dedent('''\
        """a benchmark that fails the way a planner does"""
        from semcov.core.errors import SemcovError
        from semcov.core.plans import PlannerFailure

        def add_arguments(parser):
            parser.add_argument("--fail", choices=["planner", "input", "none"], default="none")

        def main(args):
            if args.fail == "planner":
                raise PlannerFailure("darp", "disconnected_free_space", "two components")
            if args.fail == "input":
                raise SemcovError("--grid: expected two positive integers")
            return 0
        '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    import semcov.bench.__main__ as bench_main

    monkeypatch.setattr(bench_main, "SUBCOMMANDS", {"fake": "semcov_fake_bench"})
    assert main(["bench", "fake"]) == 0
    assert main(["bench", "fake", "--fail", "planner"]) == 3 and "two components" in capsys.readouterr().err
    assert main(["bench", "fake", "--fail", "input"]) == 2 and "--grid" in capsys.readouterr().err
    assert main(["bench", "nope"]) == 2  # argparse: invalid choice


def test_perception_forwards(tmp_path, capsys):
    assert main(["perception", "render", str(tmp_path / "r"), "--images", "1", "--height", "32", "--width", "32"]) == 0
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["scene_2000000.png", "scene_2000000_mask.png"]
    assert main(["perception", "segment", str(tmp_path / "absent.png"), str(tmp_path / "m.png")]) == 2
    assert "cannot read image file" in capsys.readouterr().err


def test_export_forwards_to_semcov_export(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(ROOT / "worlds" / "default.yaml"), "--out", str(out), "--no-dynamics", "--no-figures"]) == 0
    assert main(["export", "nav2", str(out), "--out", str(tmp_path / "nav2")]) == 0
    assert sorted(p.name for p in (tmp_path / "nav2").iterdir()) == ["hawk.pgm", "hawk.yaml", "spot.pgm", "spot.yaml"]
    assert main(["export", "nav2", str(tmp_path / "missing")]) == 2
