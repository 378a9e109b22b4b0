"""The `semcov` command: one entry point for the tools that also run as `python -m ...`.

    semcov run WORLD [--out DIR] [--planner NAME] [--seed N] [--no-figures] [--no-dynamics]
                                          same as python -m semcov.run WORLD ...
    semcov bench NAME [options]           same as python -m semcov.bench NAME ...
    semcov perception COMMAND [options]   same as python -m semcov.perception COMMAND ...
    semcov --version

Everything after the subcommand goes unchanged to that tool, so `semcov run --help` prints the
planner's own options.

Exit statuses (the same for every subcommand and for its `python -m` form):

    0  success
    2  bad input: a world file, argument or data file that is wrong; one message on stderr names the
       field and what was expected (SemcovError), or argparse's usage error
    3  the planner cannot plan this instance (PlannerFailure, e.g. DARP on disconnected free space);
       the message gives the planner and why
    1  anything else (a bug or an environment problem; the traceback is printed)

Other tools document their own: `python -m dynamics.execute` exits 1 when an executed step left its
tolerance; the sharing server and agents use 3 for a mission that ended before every robot was done.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

from semcov.config.cli import EXIT_BAD_INPUT, EXIT_ERROR, EXIT_OK, EXIT_PLANNER_FAILURE, exit_status

__all__ = ["EXIT_BAD_INPUT", "EXIT_ERROR", "EXIT_OK", "EXIT_PLANNER_FAILURE", "SUBCOMMANDS", "exit_status", "main"]

# subcommand -> (module whose main(argv) -> int it forwards to, one line of help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "run": ("semcov.run", "plan a world file: plan.json, figures, summary (python -m semcov.run)"),
    "bench": ("semcov.bench.__main__", "run a registered benchmark (python -m semcov.bench)"),
    "perception": ("semcov.perception.__main__", "render, train, evaluate, segment, speed, convert (python -m semcov.perception)"),
    "export": ("semcov.export.__main__", "a run for robotics tools: mcap, replay, live, nav2, layout (python -m semcov.export)"),
}


def _usage() -> str:
    width = max(map(len, SUBCOMMANDS))
    lines = ["usage: semcov {" + ",".join(SUBCOMMANDS) + "} ... | semcov --version", ""]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, help_) in SUBCOMMANDS.items()]
    lines += ["", "`semcov COMMAND --help` lists a command's options. Exit statuses: 0 success, 2 bad input,",
              "3 the planner cannot plan this instance, 4 (run) a closed-loop mission that did not converge,",
              "1 anything else."]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage(), file=sys.stdout if args else sys.stderr)
        return EXIT_OK if args else EXIT_BAD_INPUT
    if args[0] == "--version":
        from semcov import __version__

        print(f"semcov {__version__}")
        return EXIT_OK
    name, rest = args[0], args[1:]
    if name not in SUBCOMMANDS:
        print(f"semcov: unknown command {name!r} (choose from {', '.join(SUBCOMMANDS)})\n\n{_usage()}", file=sys.stderr)
        return EXIT_BAD_INPUT
    module_name = SUBCOMMANDS[name][0]

    def call() -> int | None:
        module = importlib.import_module(module_name)
        return module.main(rest)

    return exit_status(call)


if __name__ == "__main__":
    sys.exit(main())
