"""The true world of a mission: the perceived grid with its hidden content, misclassifications and
explicit differences applied (or, for a map.image with a truth mask, the mask's cell grid with the
explicit differences), plus timed events (a road becoming blocked, a flood receding)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.config.mission import TruthSpec


@dataclass(frozen=True)
class TruthEvent:
    """At time t_s (seconds from mission start) the flat `cells` take class `cls`."""

    t_s: float
    cells: np.ndarray
    cls: int
    label: str = ""


@dataclass
class Truth:
    """The true class map over time.

    Attributes:
        initial: (R, C) int16 true classes at t = 0.
        events: timed changes, sorted by time.
        sources: (R, C) int8 why a cell differs at t = 0 (0 same, 1 hidden content, 2 misclassified,
            3 explicit), for reports.
    """

    initial: np.ndarray
    events: tuple[TruthEvent, ...] = ()
    sources: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.events = tuple(sorted(self.events, key=lambda e: e.t_s))
        self.classes = self.initial.copy()
        self._next = 0

    def reset(self) -> None:
        """Back to t = 0."""
        self.classes = self.initial.copy()
        self._next = 0

    def advance(self, t_s: float) -> list[TruthEvent]:
        """Apply the events due by t_s to `classes`; returns them."""
        fired = []
        while self._next < len(self.events) and self.events[self._next].t_s <= t_s:
            e = self.events[self._next]
            self.classes.reshape(-1)[e.cells] = e.cls
            fired.append(e)
            self._next += 1
        return fired

    def final(self) -> np.ndarray:
        """The true map after every event."""
        out = self.initial.copy()
        for e in self.events:
            out.reshape(-1)[e.cells] = e.cls
        return out


def build_truth(
    spec: TruthSpec | None, grid: SemanticGrid, capabilities: list[frozenset[int]], seed: int = 0, profiles=None,
    labelled: np.ndarray | None = None,
) -> Truth:
    """Build the true world for a perceived `grid`.

    Without `labelled`, the truth starts as the perceived classes. Hidden content (needs the grid's
    pixel counts): a cell whose dominant class a capability set admits but whose share of pixels
    outside that set exceeds `hidden.threshold` truly holds the most frequent of those outside
    classes. Misclassification relabels a random share of known cells to another class of the table
    (seeded).

    With `labelled` ((R, C) class ids of a labelled truth, -1 where it has no label; e.g. the cell
    grid of a map.image truth mask), the truth starts as those classes (source 2, "misclassified",
    where they differ from the perceived grid); hidden content and misclassification, which invent
    a truth from the perceived map, are then refused. A cell the labels leave unknown stays unknown
    in the truth: a robot that sees it marks it unknown, entering it is a violation, and it never
    counts as covered.

    Explicit cells come last. Events are kept as timed.
    """
    true = grid.classes.copy()
    sources = np.zeros(grid.shape, dtype=np.int8)
    if labelled is not None:
        labelled = np.asarray(labelled)
        if labelled.shape != grid.shape:
            raise SemcovError(f"truth: the labelled truth has shape {labelled.shape}, the map {grid.shape}")
        true = labelled.astype(true.dtype)
        sources[true != grid.classes] = 2
        if spec is not None and (spec.hidden is not None or spec.misclassified is not None):
            raise SemcovError("truth: hidden content and misclassification cannot apply to a labelled truth")
    if spec is None:
        return Truth(true, (), sources)
    flat = true.reshape(-1)
    if spec.hidden is not None:
        if grid.pixel_counts is None:
            raise SemcovError("truth.hidden: needs a map built from pixels (map.scene or map.mask)")
        sets = capabilities
        if spec.hidden.profiles is not None:
            if profiles is None or any(p not in profiles for p in spec.hidden.profiles):
                raise SemcovError(f"truth.hidden.profiles: unknown profile in {spec.hidden.profiles}")
            sets = [profiles[p] for p in spec.hidden.profiles]
        counts = grid.pixel_counts
        k = counts.shape[2]
        total = counts.sum(axis=2)
        for cap in dict.fromkeys(sets):
            inside = np.array([c in cap for c in range(k)])
            outside_counts = np.where(inside[None, None, :], 0, counts)
            share = np.divide(outside_counts.sum(axis=2), total, out=np.zeros(grid.shape), where=total > 0)
            hit = grid.admitted(cap) & (share > spec.hidden.threshold) & (sources == 0)
            true[hit] = outside_counts.argmax(axis=2)[hit]
            sources[hit] = 1
    if spec.misclassified is not None and spec.misclassified.share > 0:
        rng = np.random.default_rng(seed if spec.misclassified.seed is None else spec.misclassified.seed)
        known = np.flatnonzero((grid.classes.reshape(-1) >= 0) & (sources.reshape(-1) == 0))
        n = int(round(spec.misclassified.share * known.size))
        picked = rng.choice(known, size=n, replace=False) if n else np.zeros(0, dtype=np.int64)
        ids = np.unique(grid.classes[grid.classes >= 0]) if grid.pixel_counts is None else np.arange(grid.pixel_counts.shape[2])
        for cell in picked:
            others = ids[ids != flat[cell]]
            flat[cell] = int(rng.choice(others))
        sources.reshape(-1)[picked] = 2
    n_cols = grid.shape[1]
    for c in spec.cells:
        true[c.cell[0], c.cell[1]] = c.cls
        sources[c.cell[0], c.cell[1]] = 3
    events = []
    for e in spec.events:
        if e.cells is not None:
            cells = np.array([r * n_cols + c for r, c in e.cells], dtype=np.int64)
        elif e.region is not None:
            r0, c0, r1, c1 = e.region
            rr, cc = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
            cells = (rr * n_cols + cc).ravel().astype(np.int64)
        else:
            raise SemcovError("truth.events: an event needs `cells` or `region`")
        events.append(TruthEvent(float(e.t), cells, int(e.cls), e.label))
    return Truth(true, tuple(events), sources)


def world_truth(world) -> Truth:
    """The true world of a loaded world's mission (`semcov.config.world.World`): its `truth` section over
    the cell grid of its map.image truth mask where it has one (`World.perception.truth_grid`),
    else over the perceived grid; seeded with the world's seed."""
    truth_grid = world.perception.truth_grid if world.perception is not None else None
    return build_truth(world.truth, world.grid, [r.capabilities for r in world.team], world.seed,
                       world.taxonomy.profiles, labelled=None if truth_grid is None else truth_grid.classes)
