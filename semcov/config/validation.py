"""The one formatter of pydantic validation errors into messages that name the field, and the
strict field types every section of a world file uses.

Types (pydantic `Annotated` aliases): a boolean is never a number and a number never a boolean or a
string (`Int`, `Float`, `Bool`), floats are finite (`Float`; NaN and infinities are refused), seeds
are 0 <= seed < 2**63 (`Seed`), shares lie in [0, 1] (`Share`) and colour channels in 0..255
(`Channel`).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AllowInfNan, Field, StrictBool, Strict, ValidationError

from semcov.config.loading import abbreviate, shorten

Int = Annotated[int, Strict()]
"""An integer; booleans, floats and strings are refused."""
Float = Annotated[float, Strict(), AllowInfNan(False)]
"""A finite number (an integer is accepted); booleans, strings, NaN and infinities are refused."""
Bool = StrictBool
"""true or false; numbers and strings are refused."""
Seed = Annotated[int, Strict(), Field(ge=0, le=2**63 - 1)]
"""A random seed: an integer 0 <= seed < 2**63 (what numpy's generators accept)."""
Share = Annotated[float, Strict(), AllowInfNan(False), Field(ge=0, le=1)]
"""A share or probability in [0, 1]."""
Channel = Annotated[int, Strict(), Field(ge=0, le=255)]
"""One 8-bit colour channel, 0..255."""

MAX_LINES = 6
"""At most this many field errors are listed in one message (the rest are counted)."""
MAX_MESSAGE = 2000
"""Longest user-facing message, characters (`bounded_message`)."""


def field_errors(err: ValidationError, prefix: str = "") -> list[str]:
    """One line per error of `err`: "<field path>: <what was wrong> (got <value>)".

    The field path is `prefix` followed by the error's location, written as in the world file
    (`robots[1].motion.max_speed_mps`); an empty path is "world". An unknown field reads "unknown
    field"; the offending value is shown, abbreviated (`abbreviate`), unless it is missing, a
    mapping or None. At most `MAX_LINES` lines: a last line counts the errors left out.
    """
    lines = []
    errors = err.errors(include_url=False)
    for e in errors[:MAX_LINES]:
        loc = prefix
        for part in e["loc"]:
            loc += f"[{part}]" if isinstance(part, int) else (f".{part}" if loc else str(part))
        unknown = e["type"] == "extra_forbidden"
        msg = "unknown field" if unknown else shorten(str(e["msg"]), 300)
        got = e.get("input")
        shown = e["type"] != "missing" and got is not None and not isinstance(got, dict)
        lines.append(f"{shorten(loc, 120) or 'world'}: {msg}"
                     + (f" (got {abbreviate(got, 80)})" if shown else ""))
    if len(errors) > MAX_LINES:
        lines.append(f"... and {len(errors) - MAX_LINES} more errors")
    return lines


def bounded_message(text: str, limit: int = MAX_MESSAGE) -> str:
    """`text` cut to at most `limit` characters (the cut marked), for one line of stderr."""
    return text if len(text) <= limit else text[: limit - 40] + f" ... ({len(text) - limit + 40} more characters)"
