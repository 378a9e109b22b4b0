"""Exit statuses shared by every command (`semcov`, `python -m semcov.run`, `python -m semcov.export`,
...), and the one mapping of an outcome onto them.

    0  success
    1  anything else (a bug or an environment problem; the traceback is printed)
    2  bad input: one message on stderr names the field and what was expected (SemcovError)
    3  the planner cannot plan this instance (PlannerFailure)
"""

from __future__ import annotations

import sys
import traceback
from collections.abc import Callable

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_BAD_INPUT = 2
EXIT_PLANNER_FAILURE = 3


def exit_status(call: Callable[[], int | None]) -> int:
    """Run `call` and map its outcome onto the documented exit statuses.

    A tool that maps its own errors returns its status; an error that escapes it is mapped here:
    PlannerFailure -> 3 (checked first: it is a SemcovError), SemcovError -> 2 (its message cut to
    2 kB, one line `error: ...` on stderr), SystemExit keeps its code (argparse: 0 for --help, 2 for
    a usage error), KeyboardInterrupt propagates, any other exception -> 1 with its traceback.
    """
    from semcov.config.validation import bounded_message
    from semcov.core.errors import SemcovError
    from semcov.core.plans import PlannerFailure

    try:
        return int(call() or EXIT_OK)
    except PlannerFailure as e:
        print(f"error: {bounded_message(str(e))}", file=sys.stderr)
        return EXIT_PLANNER_FAILURE
    except SemcovError as e:
        print(f"error: {bounded_message(str(e))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SystemExit as e:
        if e.code is None:
            return EXIT_OK
        if isinstance(e.code, int):
            return e.code
        print(e.code, file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        raise
    except Exception:
        traceback.print_exc()
        return EXIT_ERROR
