"""python -m semcov.bench NAME [options]: dispatch to a registered benchmark.

Exit statuses as for the `semcov` command (semcov/__main__.py): 0 success, 2 bad input (SemcovError),
3 a planner cannot plan an instance the benchmark needs (PlannerFailure), 1 anything else.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from semcov.bench import SUBCOMMANDS
from semcov.core.errors import SemcovError
from semcov.core.plans import PlannerFailure


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m semcov.bench")
    sub = parser.add_subparsers(dest="name", required=True)
    modules = {}
    for name, path in SUBCOMMANDS.items():
        module = importlib.import_module(path)
        modules[name] = module
        module.add_arguments(sub.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0]))
    args = parser.parse_args(argv)
    try:
        return int(modules[args.name].main(args) or 0)
    except PlannerFailure as e:  # before SemcovError: it is one
        print(f"error: {e}", file=sys.stderr)
        return 3
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
