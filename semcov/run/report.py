"""Run outputs: plan.json and the figures, written atomically into one directory."""

from __future__ import annotations

import json
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from semcov import __version__
from semcov.core.errors import SemcovError
from semcov.planning.metrics import Metrics
from semcov.core.plans import Plan
from semcov.config.world import World


def plan_document(world: World, plan: Plan, metrics: Metrics, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON-ready content of plan.json."""
    return {
        "semcov_version": __version__,
        "world": {"name": world.name, "source": str(world.source) if world.source else None, "spec": world.spec},
        "seed": world.seed,
        "planner": plan.planner,
        "grid": {"shape": list(world.grid.shape), "cell_size_m": world.grid.cell_size_m, "classes": world.grid.classes.tolist()},
        "robots": [
            {
                "name": r.name,
                "platform": r.platform,
                "start": list(r.start),
                "capabilities": sorted(r.capabilities),
                "path": np.asarray(p).tolist(),
            }
            for r, p in zip(world.team, plan.paths)
        ],
        "assignment": plan.assignment().tolist(),
        "metrics": metrics.as_dict(),
        "info": _jsonable(plan.info),
        **(extra or {}),
    }


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


@contextmanager
def staged_directory(target: Path) -> Iterator[Path]:
    """Yield a fresh staging directory beside `target`; on success it replaces `target`, on any
    error it is removed and `target` is left as it was."""
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise SemcovError(f"--out: {target} exists and is not a directory")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    except OSError as e:
        raise SemcovError(f"--out: cannot create an output directory beside {target} ({e.strerror})") from None
    try:
        yield stage
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    old = None
    if target.exists():  # swap in the new output first, then drop the old one
        old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
        target.rename(old / target.name)
    stage.rename(target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_json(path: Path, document: dict[str, Any]) -> None:
    """Write `document` as indented JSON."""
    path.write_text(json.dumps(document, indent=1))
