"""What a robot's on-board sensing tells it about the cells around it, in the closed loop.

A robot reads the class of every cell within `radius` cells (Chebyshev) of its own. With
`error` p > 0 each reading of a cell whose true class is known is wrong with probability p, the
wrong class drawn uniformly from the other classes of the taxonomy. A reading depends on where
the robot looks from: the same robot in the same cell reads a cell the same way every time (a
viewpoint repeats its mistake), and another cell gives an independent reading; the draws are seeded
by (seed, robot, viewpoint), so a mission is reproducible. Cells whose truth is unknown read as
unknown.

A robot takes a reading as a correction of its map only once `confirmations` consecutive readings
from distinct viewpoints agree on a class its map does not hold. With p = 0 and one confirmation
the robot sees the truth and corrects at once (the earlier perfect-sensing model); with p > 0 a
single confirmation lets misreadings into the shared map, and more confirmations keep them out at
the price of stepping onto a wrongly mapped cell before the correction is confirmed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semcov.core.errors import SemcovError


@dataclass(frozen=True)
class SensorModel:
    """radius (cells), error (probability per reading, 0..1), confirmations (readings, >= 1), seed."""

    radius: int = 1
    error: float = 0.0
    confirmations: int = 1
    seed: int = 0

    def __post_init__(self) -> None:
        if self.radius < 1:
            raise SemcovError(f"sharing.sensor_radius: expected at least 1 cell, got {self.radius}")
        if not 0.0 <= self.error <= 1.0:
            raise SemcovError(f"sharing.sensor_error: expected a probability 0..1, got {self.error}")
        if self.confirmations < 1:
            raise SemcovError(f"sharing.sensor_confirmations: expected at least 1 reading, got {self.confirmations}")

    @property
    def perfect(self) -> bool:
        """True when every reading is the truth and is taken at once."""
        return self.error == 0.0 and self.confirmations == 1


@dataclass
class CellReader:
    """One robot's readings (module docstring): `contradictions` returns the cells whose confirmed
    reading differs from the robot's map."""

    model: SensorModel
    robot: int
    shape: tuple[int, int]
    num_classes: int
    readings: int = field(default=0, init=False)  # first looks at cells with a known truth
    misreadings: int = field(default=0, init=False)  # of those, wrong ones
    _last: np.ndarray = field(init=False, repr=False)
    _view: np.ndarray = field(init=False, repr=False)
    _agree: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = self.shape[0] * self.shape[1]
        self._last = np.full(n, -2, dtype=np.int64)  # last class read per cell (-2: never read)
        self._view = np.full(n, -1, dtype=np.int64)  # flat cell it was read from
        self._agree = np.zeros(n, dtype=np.int64)  # consecutive viewpoints agreeing on it

    def window(self, pos: tuple[int, int]) -> np.ndarray:
        """Flat indices of the cells within `radius` of `pos` (row-major)."""
        (rows, cols), r, c, k = self.shape, pos[0], pos[1], self.model.radius
        rr, cc = np.mgrid[max(0, r - k) : min(rows, r + k + 1), max(0, c - k) : min(cols, c + k + 1)]
        return (rr * cols + cc).ravel()

    def read(self, truth_classes: np.ndarray, pos: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """(cells, classes read) from `pos`; the first look from a viewpoint is counted in
        `readings` / `misreadings`."""
        cells = self.window(pos)
        true = truth_classes.reshape(-1)[cells].astype(np.int64)
        if self.model.error == 0.0:
            return cells, true
        view = pos[0] * self.shape[1] + pos[1]
        rng = np.random.default_rng([self.model.seed, self.robot, view])
        wrong = (rng.random(cells.size) < self.model.error) & (true >= 0)
        shift = rng.integers(1, self.num_classes, cells.size)
        read = np.where(wrong, (true + shift) % self.num_classes, true)
        first = self._view[cells] != view
        self.readings += int((first & (true >= 0)).sum())
        self.misreadings += int((first & wrong).sum())
        return cells, read

    def contradictions(self, truth_classes: np.ndarray, pos: tuple[int, int], local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cells, classes) whose reading from `pos`, confirmed by `confirmations` consecutive
        viewpoints, differs from the map `local` (R, C)."""
        cells, read = self.read(truth_classes, pos)
        return self.confirmed(cells, read, pos, local)

    def confirmed(self, cells: np.ndarray, read: np.ndarray, pos: tuple[int, int], local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(cells, classes) of the readings `read` of flat `cells` from `pos` (as `read` returned
        them) that, confirmed by `confirmations` consecutive viewpoints, differ from the map `local`."""
        if self.model.perfect:
            wrong = read != local.reshape(-1)[cells]
            return cells[wrong], read[wrong]
        view = pos[0] * self.shape[1] + pos[1]
        same = read == self._last[cells]
        new_view = self._view[cells] != view
        self._agree[cells] = np.where(same, self._agree[cells] + new_view, 1)
        self._last[cells], self._view[cells] = read, view
        wrong = (read != local.reshape(-1)[cells]) & (self._agree[cells] >= self.model.confirmations)
        return cells[wrong], read[wrong]
