"""Rewrite the mypy baseline: the modules of pyproject.toml's BASELINE block, whose errors mypy does
not report (`ignore_errors`), each with its error count and kinds.

    .venv/bin/python .ci/mypy_baseline.py          # from the repository root

Runs mypy once without the block and writes the block anew. Review the diff before committing: a
module should only ever leave the list (its errors fixed); a module that joins it needs a reason
in the commit message.
"""

from __future__ import annotations

import collections
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
START, END = "# BASELINE-START", "# BASELINE-END"


def module_name(path: str) -> str:
    parts = Path(path).with_suffix("").parts
    if parts[0] == "tests":  # tests/ has no __init__.py: its files are top-level modules
        parts = parts[1:]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def main() -> int:
    pyproject = ROOT / "pyproject.toml"
    text = pyproject.read_text()
    a = text.index("\n", text.index(START)) + 1
    b = text.index(END)
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as tmp:
        tmp.write(text[:a] + text[b:])
    res = subprocess.run([sys.executable, "-m", "mypy", "--config-file", tmp.name], cwd=ROOT, capture_output=True, text=True)
    Path(tmp.name).unlink()
    errors: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for line in res.stdout.splitlines():
        m = re.match(r"^(\S+?\.py):\d+: error: .*\[([a-z-]+)\]\s*$", line)
        if m:
            errors[m.group(1)][m.group(2)] += 1
    if res.returncode not in (0, 1) or (res.returncode == 1 and not errors):
        print(res.stdout + res.stderr, file=sys.stderr)
        return 1
    old = set(re.findall(r'^\s+"([\w.]+)",', text[a:b], re.M))
    lines = []
    if errors:
        lines += ["[[tool.mypy.overrides]]", "module = ["]
        for path in sorted(errors, key=module_name):
            c = errors[path]
            kinds = ", ".join(f"{k} {n}" for k, n in c.most_common())
            lines.append(f'    "{module_name(path)}",  # {sum(c.values())}: {kinds}')
        lines += ["]", "ignore_errors = true"]
    pyproject.write_text(text[:a] + "".join(line + "\n" for line in lines) + text[b:])
    new = {module_name(p) for p in errors}
    print(f"{len(new)} modules with {sum(sum(c.values()) for c in errors.values())} errors; "
          f"left the list: {sorted(old - new) or 'none'}; joined it: {sorted(new - old) or 'none'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
