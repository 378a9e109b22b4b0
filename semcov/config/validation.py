"""The one formatter of pydantic validation errors into messages that name the field."""

from __future__ import annotations

from pydantic import ValidationError


def field_errors(err: ValidationError, prefix: str = "") -> list[str]:
    """One line per error of `err`: "<field path>: <what was wrong> (got <value>)".

    The field path is `prefix` followed by the error's location, written as in the world file
    (`robots[1].motion.max_speed_mps`); an empty path is "world". An unknown field reads "unknown
    field"; the offending value is shown unless it is missing, a mapping or None.
    """
    lines = []
    for e in err.errors():
        loc = prefix
        for part in e["loc"]:
            loc += f"[{part}]" if isinstance(part, int) else (f".{part}" if loc else str(part))
        unknown = e["type"] == "extra_forbidden"
        msg = "unknown field" if unknown else e["msg"]
        got = e.get("input")
        shown = e["type"] != "missing" and got is not None and not isinstance(got, dict)
        lines.append(f"{loc or 'world'}: {msg}" + (f" (got {got!r})" if shown else ""))
    return lines
