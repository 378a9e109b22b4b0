"""The verdict cache: verdicts keyed by (platform, limits signature, hash of the local height patch), kept between runs.

`default_cache_path` names the file: $SEMCOV_GROUNDING_CACHE, else under $XDG_CACHE_HOME/semcov,
with a hash of the dynamics sources and model files in its name.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from collections import defaultdict
from pathlib import Path
from typing import Any, Callable
from dynamics.verdicts import Verdict


class GroundingCache:
    """Verdicts and Drake models, keyed by platform, limits signature and local geometry hash.

    `save`/`load` keep the verdicts (not the models) on disk between runs.
    """

    def __init__(self) -> None:
        self.verdicts: dict[tuple, Verdict] = {}
        self.models: dict[tuple, Any] = {}
        self.hits = 0
        self.misses = 0
        self.seconds: defaultdict[str, float] = defaultdict(float)  # time spent per stage ("ompl", "drake", "geometry")
        self.segments: dict[tuple, Any] = {}  # quadruped OMPL segments by footprint C-space

    def lookup(self, key: tuple) -> Verdict | None:
        """The cached verdict under `key`, or None (counted as a hit or a miss)."""
        v = self.verdicts.get(key)
        if v is None:
            self.misses += 1
        else:
            self.hits += 1
        return v

    def store(self, key: tuple, verdict: Verdict) -> Verdict:
        """Cache `verdict` under `key` and return it."""
        self.verdicts[key] = verdict
        return verdict

    def model(self, kind: str, limits: Any, build: Callable[[], Any]) -> Any:
        """The model of `kind` for these limits, built once by `build()`."""
        key = (kind, limits.signature())
        if key not in self.models:
            self.models[key] = build()
        return self.models[key]

    def save(self, path: str | Path) -> None:
        """Pickle the verdicts to `path` atomically (a temporary file, then a rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_bytes(pickle.dumps(self.verdicts, protocol=pickle.HIGHEST_PROTOCOL))
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | Path) -> "GroundingCache":
        """A cache holding the verdicts pickled at `path` (empty if there is none or it is damaged:
        it is only a cache)."""
        cache = cls()
        p = Path(path)
        if p.exists():
            try:
                cache.verdicts = pickle.loads(p.read_bytes())
            except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError, ValueError):
                cache.verdicts = {}
        return cache


def default_cache_path() -> Path | None:
    """Where a run keeps verdicts between runs: $SEMCOV_GROUNDING_CACHE (a file; "off" disables),
    else $XDG_CACHE_HOME/semcov (or ~/.cache/semcov). The file name carries a hash of the
    dynamics sources and model files, so changed code never reads old verdicts."""
    env = os.environ.get("SEMCOV_GROUNDING_CACHE")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0", "no") else Path(env)
    h = hashlib.sha1()
    here = Path(__file__).parent
    for f in sorted([*here.glob("*.py"), *(here / "models").glob("*")]):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "semcov"
    return root / f"grounding-{h.hexdigest()[:12]}.pkl"
