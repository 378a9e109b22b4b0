"""What the perception commands record about a run: the machine, the command line, a weights
file's provenance, a labels file. Small helpers of `training`, `scoring` and `imagefiles`."""

from __future__ import annotations

import json
import os
import platform
import shlex
import sys
from pathlib import Path


def machine() -> str:
    """One line naming this machine: architecture, CPU cores, processor."""
    return f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}"


def command_line(argv: list[str] | None) -> str:
    """The `python -m semcov.perception ...` command of `argv` (default this process's arguments)."""
    argv = sys.argv[1:] if argv is None else argv
    return "python -m semcov.perception " + " ".join(shlex.quote(a) for a in argv)


def provenance_of(weights: Path) -> dict | None:
    """The provenance JSON beside a weights file (how it was made), or None when there is none."""
    path = Path(weights).with_suffix(".json")
    return json.loads(path.read_text()) if path.is_file() else None


def load_labels_arg(path: Path | None) -> dict | None:
    """The labels JSON at `path` (`convert.load_labels`: {source id: class id or None}), or None."""
    from semcov.perception.convert import load_labels

    return load_labels(path) if path is not None else None
