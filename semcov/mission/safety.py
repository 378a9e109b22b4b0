"""The closed loop's entry rule: a robot steps onto a cell only when the team believes that the
cell admits it.

The belief about a cell is a distribution over the K classes of the taxonomy:

- a prior from the map: the perceived grid's per-cell class posterior where the segmenter gave one
  (`SemanticGrid.posterior`), else `map_prior` on the mapped class and the rest spread evenly over
  the other K - 1 classes (a cell the map leaves unknown starts uniform); where the robot's map has
  been corrected since (the class it holds now is not the perceived one), `map_prior` on the
  corrected class;
- times the likelihood of each reading from a distinct (robot, viewpoint) pair under the sensing
  model of `semcov.mission.sensing`: right with probability 1 - p, else one of the other K - 1
  classes uniformly. Readings from one viewpoint repeat its mistake, so each pair counts once.

A reading that disagrees with the cell's most probable class restarts the cell's readings from
that one (the prior stays): the world may have changed since the earlier readings (a timed event),
and a single misreading of a cell the map got right is then outweighed by the next agreeing
viewpoint. So the readings kept for a cell are a run of one class. A cell read as unknown (the
truth has no class there) admits nobody.

The admission probability of cell c for robot i is the belief's mass on i's capability set
(`TeamBelief.admission`). Robot i may enter c (`TeamBelief.may_enter`) when that probability
reaches the entry threshold and the run of readings either names the class the robot's map holds
or has `confirmations` viewpoints: a reading that contradicts the map is taken only once enough
viewpoints agree (the same count that lets a reading correct the map), however probable one
surprising reading makes the cell look. With perfect sensing (p = 0, one confirmation) a reading
is the truth and the probability is 1 or (to rounding) 0, so the rule never stops a robot the
truth admits.

In the in-process loop the robots pool their readings in one `TeamBelief` (a robot's reading
reaches its team at once); an agent process of the Zenoh mission keeps its own (its own readings
only: the wire carries corrections, not agreeing readings).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

FLOOR = 1e-6
"""Smallest per-reading error rate the belief assumes: keeps perfect sensing (p = 0) finite in log space."""


@dataclass(frozen=True)
class EntryRule:
    """When a robot may step onto a cell: `entry_threshold` (admission probability 0..1), the
    prior `map_prior` (0..1) on a mapped class where the grid has no posterior, and the agreeing
    viewpoints (`confirmations`, >= 1) a reading that contradicts the map needs."""

    entry_threshold: float = 0.99
    map_prior: float = 0.9
    confirmations: int = 2


@dataclass
class TeamBelief:
    """Per-cell class belief of a team (module docstring).

    Args:
        classes: (R, C) the perceived map the mission starts from (-1 unknown).
        lut: (N, K + 1) capability table (`semcov.mission.robot.capability_lut`).
        error: the per-reading error rate p of the sensing model (0..1).
        rule: the entry rule (threshold and map prior).
        posterior: optional (R, C, K) per-cell class posterior of the segmenter (rows sum to 1).
    """

    classes: np.ndarray
    lut: np.ndarray
    error: float
    rule: EntryRule = EntryRule()
    posterior: np.ndarray | None = None
    _prior: np.ndarray = field(init=False, repr=False)
    _loglik: np.ndarray = field(init=False, repr=False)
    _unknown: np.ndarray = field(init=False, repr=False)
    _run: np.ndarray = field(init=False, repr=False)
    _seen: dict = field(init=False, repr=False)
    gave_up: list = field(init=False, repr=False)

    def __post_init__(self) -> None:
        k = self.lut.shape[1] - 1
        flat = np.asarray(self.classes).reshape(-1).astype(np.int64)
        if self.posterior is not None:
            post = np.asarray(self.posterior, dtype=np.float64).reshape(flat.size, k)
            prior = np.clip(post, FLOOR, None)
        else:
            rest = (1.0 - self.rule.map_prior) / max(1, k - 1)
            prior = np.full((flat.size, k), rest)
            known = flat >= 0
            prior[np.flatnonzero(known), flat[known]] = self.rule.map_prior
            prior[~known] = 1.0 / k
        self._prior = np.log(prior / prior.sum(axis=1, keepdims=True))
        self._perceived = flat
        self._loglik = np.zeros_like(self._prior)
        self._unknown = np.zeros(flat.size, dtype=bool)
        self._run = np.zeros((flat.size, 2), dtype=np.int64)  # (class, viewpoints) of the readings kept
        self._seen = {}  # (cell, robot, viewpoint) -> class last read from there
        self.gave_up = [set() for _ in range(self.lut.shape[0])]  # per robot: flat cells it could not confirm
        p = min(max(self.error, FLOOR), 1.0 - FLOOR)
        self._log_right, self._log_wrong = np.log1p(-p), np.log(p / max(1, k - 1))

    def add(self, robot: int, view: int, cells: np.ndarray, read: np.ndarray) -> None:
        """Take robot `robot`'s readings `read` of the flat `cells` from the flat cell `view`."""
        for c, r in zip(cells.tolist(), read.tolist()):
            key = (c, robot, view)
            if self._seen.get(key) == r:
                continue  # the same viewpoint repeats itself: no news
            self._seen[key] = r
            if r < 0:
                self._unknown[c] = True
                continue
            self._unknown[c] = False
            if int(np.argmax(self._prior[c] + self._loglik[c])) != r or self._run[c, 1] and self._run[c, 0] != r:
                self._loglik[c] = 0.0  # disagrees with what the team believed: start again from this reading
                self._run[c] = (r, 0)
            self._run[c] = (r, self._run[c, 1] + 1)
            self._loglik[c] += self._log_wrong
            self._loglik[c, r] += self._log_right - self._log_wrong

    def _prior_of(self, cells: np.ndarray, mapped: np.ndarray | None) -> np.ndarray:
        """(len(cells), K) log prior of the flat `cells`, for a map holding `mapped` there (None:
        the perceived map)."""
        prior = self._prior[cells]
        if mapped is None:
            return prior
        mapped = np.asarray(mapped, dtype=np.int64).reshape(-1)
        moved = np.flatnonzero((mapped != self._perceived[cells]) & (mapped >= 0))
        if moved.size:
            k = prior.shape[1]
            prior = prior.copy()
            prior[moved] = np.log((1.0 - self.rule.map_prior) / max(1, k - 1))
            prior[moved, mapped[moved]] = np.log(self.rule.map_prior)
        return prior

    def belief(self, cells: np.ndarray, mapped: np.ndarray | None = None) -> np.ndarray:
        """(len(cells), K) class probabilities of the flat `cells` (on a map holding `mapped` there)."""
        log = self._prior_of(cells, mapped) + self._loglik[cells]
        log -= log.max(axis=1, keepdims=True)
        b = np.exp(log)
        return b / b.sum(axis=1, keepdims=True)

    def admission(self, robot: int, cells: np.ndarray, mapped: np.ndarray | None = None) -> np.ndarray:
        """(len(cells),) probability 0..1 that each flat cell admits robot `robot` (0 where read
        unknown), on a map that holds `mapped` at those cells (None: the perceived map)."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        p = self.belief(cells, mapped) @ self.lut[robot, 1:].astype(np.float64)
        return np.where(self._unknown[cells], 0.0, p)

    def may_enter(self, robot: int, cells: np.ndarray, mapped: np.ndarray) -> np.ndarray:
        """(len(cells),) bool: whether robot `robot` may step onto each flat cell, whose class on
        the robot's map is `mapped` (module docstring)."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        run = self._run[cells]
        agrees = (run[:, 1] == 0) | (run[:, 0] == np.asarray(mapped).reshape(-1)) | (run[:, 1] >= self.rule.confirmations)
        return (self.admission(robot, cells, mapped) >= self.rule.entry_threshold) & agrees

    def one_look_enough(self, robot: int, cells: np.ndarray, mapped: np.ndarray) -> np.ndarray:
        """(len(cells),) bool: whether one more reading naming the mapped class would let robot
        `robot` enter each flat cell (False where even an agreeing look leaves it below the entry
        threshold: the map was unsure there, and a second viewpoint is needed)."""
        cells = np.asarray(cells, dtype=np.int64).reshape(-1)
        mapped = np.asarray(mapped, dtype=np.int64).reshape(-1)
        run = self._run[cells]
        keep = (run[:, 1] > 0) & (run[:, 0] == mapped)
        log = self._prior_of(cells, mapped) + np.where(keep[:, None], self._loglik[cells], 0.0) + self._log_wrong
        known = mapped >= 0
        log[np.flatnonzero(known), mapped[known]] += self._log_right - self._log_wrong
        log -= log.max(axis=1, keepdims=True)
        b = np.exp(log)
        p = (b / b.sum(axis=1, keepdims=True)) @ self.lut[robot, 1:].astype(np.float64)
        return known & (p >= self.rule.entry_threshold)

    def reachable_mask(self, dyn_ok: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
        """(N, R, C) cells each robot may be given: `dyn_ok` (None: all) less the cells it gave up
        (None when there are neither)."""
        if not any(self.gave_up):
            return dyn_ok
        ok = np.ones((len(self.gave_up), *shape), dtype=bool) if dyn_ok is None else dyn_ok.copy()
        for i, cells in enumerate(self.gave_up):
            ok[i].reshape(-1)[list(cells)] = False
        return ok

    def read_unknown(self, cell: int) -> bool:
        """Whether the flat `cell`'s latest reading was unknown (the truth has no class there:
        every viewpoint reads it so)."""
        return bool(self._unknown[cell])

    def read_from(self, robot: int, view: int, cell: int) -> bool:
        """Whether robot `robot` has read the flat `cell` from the flat cell `view`."""
        return (cell, robot, view) in self._seen
