"""ROS 2 message definitions as MCAP schemas (encoding `ros2msg`).

The `.msg` files under `semcov/export/msg/<package>/<Type>.msg` are the ROS 2 Jazzy interface
definitions, copied unchanged from upstream (`msg/SOURCES.md` names repository, branch and commit
of each). An MCAP `ros2msg` schema is the message's own definition followed by the definition of
every message type it uses, directly or not, each introduced by a line of 80 `=` and a line
`MSG: <package>/<Type>` (the concatenated form rosbag2 writes and Foxglove reads).
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

from semcov.core.errors import SemcovError

MSG_DIR = Path(__file__).with_name("msg")
SEPARATOR = "=" * 80

PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 string wstring".split()
)


def short_name(datatype: str) -> str:
    """`pkg/msg/Type` or `pkg/Type` -> `pkg/Type`."""
    parts = datatype.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return f"{parts[0]}/{parts[2]}"
    if len(parts) == 2:
        return datatype
    raise SemcovError(f"export: {datatype!r} is not a ROS 2 message type name (pkg/msg/Type)")


def schema_name(datatype: str) -> str:
    """`pkg/Type` or `pkg/msg/Type` -> `pkg/msg/Type` (the schema name rosbag2 writes into MCAP)."""
    pkg, name = short_name(datatype).split("/")
    return f"{pkg}/msg/{name}"


@lru_cache(maxsize=None)
def definition(datatype: str) -> str:
    """The `.msg` text of one message type, as shipped (comments and constants included)."""
    pkg, name = short_name(datatype).split("/")
    path = MSG_DIR / pkg / f"{name}.msg"
    if not path.is_file():
        raise SemcovError(f"export: no message definition for {pkg}/{name} (expected {path})")
    return path.read_text()


def dependencies(datatype: str) -> list[str]:
    """The message types `datatype`'s fields use, as `pkg/Type`, in order of first use."""
    pkg = short_name(datatype).split("/")[0]
    found: list[str] = []
    for line in definition(datatype).splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ftype = line.split()[0]
        ftype = re.sub(r"\[[^\]]*\]$", "", ftype)  # arrays: T[], T[3], T[<=3]
        base = re.sub(r"<=\d+$", "", ftype)  # bounded strings: string<=10
        if base in PRIMITIVES or "=" in line.split()[0]:
            continue
        full = base if "/" in base else f"{pkg}/{base}"
        full = short_name(full)
        if full not in found:
            found.append(full)
    return found


@lru_cache(maxsize=None)
def concatenated(datatype: str) -> str:
    """The full `ros2msg` schema text of `datatype`: its definition, then every type it depends on
    (depth first, each once), each after a separator line and a `MSG: pkg/Type` line."""
    root = short_name(datatype)
    order: list[str] = []

    def visit(t: str) -> None:
        for dep in dependencies(t):
            if dep != root and dep not in order:
                order.append(dep)
                visit(dep)

    visit(root)
    parts = [definition(root).rstrip("\n")]
    for dep in order:
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{definition(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"
