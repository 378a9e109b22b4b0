"""The perception stage's report on a `map.image` world, as typed values.

`semcov.perception.source.load_image_map` builds a `PerceptionInfo`; the world carries it
(`World.perception`), `semcov.run` prints it and writes `to_json()` into plan.json under
"perception". It lives in the core layer, beside `Plan`, because the config layer's `World` holds it
and the run, mission and bench layers read it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from semcov.core.grid import SemanticGrid
from semcov.core.team import ResolvedStart


@dataclass(frozen=True)
class CellAgreement:
    """How well a predicted grid's dominant classes match a truth grid's.

    Attributes:
        cells: cells of the grid.
        known_truth_cells: cells whose truth class is known.
        agreement_known: share (0..1) of the known truth cells whose class the prediction matches
            (nan when no truth cell is known).
        agreement_all: share (0..1) of all cells that match.
    """

    cells: int
    known_truth_cells: int
    agreement_known: float
    agreement_all: float


@dataclass(frozen=True)
class AdmissionFigures:
    """One capability set's admissions on the predicted grid, judged against the truth grid
    (`semcov.perception.source.truth_admission_figures`).

    Attributes:
        forbidden_cells: known truth cells outside the set.
        unsafe_admitted_cells: of those, cells the predicted grid admits.
        unsafe_admitted_share: unsafe / forbidden (0..1; 0 without forbidden cells).
        unsafe_admitted_share_of_cells: unsafe / all cells (0..1).
        reachable_cells: truth cells inside the set.
        reachable_admitted_share: of those, the share the prediction still admits (0..1; nan without any).
    """

    forbidden_cells: int
    unsafe_admitted_cells: int
    unsafe_admitted_share: float
    unsafe_admitted_share_of_cells: float
    reachable_cells: int
    reachable_admitted_share: float

    def to_json(self) -> dict[str, Any]:
        """The plain-JSON item, the fields in order."""
        return asdict(self)


@dataclass(frozen=True)
class RobotTruthFigures:
    """One robot's assigned cells against the truth grid.

    Attributes:
        forbidden_cells: known truth cells the robot may not enter.
        unsafe_assigned_cells: of those, cells the plan assigned to it.
        unsafe_assigned_share: unsafe / forbidden (0..1; 0 without forbidden cells).
    """

    forbidden_cells: int
    unsafe_assigned_cells: int
    unsafe_assigned_share: float


@dataclass(frozen=True)
class PlanTruthFigures:
    """A plan made on the predicted grid, judged against the truth grid
    (`semcov.perception.source.truth_plan_figures`).

    Attributes:
        infeasible_allocation_truth_pct: allocation pairs whose true class is outside the robot's
            set, or unknown in truth, over all pairs (0..100).
        infeasible_pairs_truth: those pairs.
        unsafe_assigned_cells: cells assigned to a robot the truth forbids there (known truth cells).
        robots: per robot name, its figures, in the plan's robot order.
        coverage_truth_reachable_pct: truly reachable cells assigned to a robot the truth admits
            there, over truly reachable cells (0..100).
    """

    infeasible_allocation_truth_pct: float
    infeasible_pairs_truth: int
    unsafe_assigned_cells: int
    robots: dict[str, RobotTruthFigures]
    coverage_truth_reachable_pct: float

    def to_json(self) -> dict[str, Any]:
        """The plain-JSON section, the fields in order."""
        return asdict(self)


@dataclass(frozen=True)
class TruthFigures:
    """The segmentation judged against a world's truth mask (`map.image.truth`).

    Attributes:
        agreement: the cell agreement of the predicted and truth grids.
        pixel_precision, pixel_recall, pixel_micro_f1: pixel metrics (0..1,
            `semcov.perception.evaluate.segmentation_metrics`).
        admission_by_profile: per capability profile, the predicted grid's admissions against the truth.
        plan: the plan's figures against the truth, added once the world is planned
            (`PerceptionInfo.with_plan`); None before.
    """

    agreement: CellAgreement
    pixel_precision: float
    pixel_recall: float
    pixel_micro_f1: float
    admission_by_profile: dict[str, AdmissionFigures]
    plan: PlanTruthFigures | None = None

    def to_json(self) -> dict[str, Any]:
        """The plain-JSON section (plan.json's perception.truth): the agreement's fields, the pixel
        metrics, the admissions, then the plan's figures merged in when there are any."""
        doc: dict[str, Any] = {
            **asdict(self.agreement), "pixel_precision": self.pixel_precision, "pixel_recall": self.pixel_recall,
            "pixel_micro_f1": self.pixel_micro_f1,
            "admission_by_profile": {k: v.to_json() for k, v in self.admission_by_profile.items()},
        }
        doc.update(self.plan.to_json() if self.plan is not None else {})
        return doc


@dataclass(frozen=True)
class PerceptionInfo:
    """What the perception stage reports on a map.image source.

    Attributes:
        segmenter: "unet", "mask" or "yolo".
        image_px: the image's (width, height) in pixels.
        segmentation_s: seconds this load spent segmenting (near 0 from the segmentation cache).
        segmentation_cached: whether the mask came from the segmentation cache.
        starts_resolved: the robots' start cells the segmentation left unknown or inadmissible and
            their resolved class (`semcov.core.team.resolve_start_cells`).
        no_data_pixel_share: share (0..1) of transparent no-data pixels; None for an image without
            an alpha channel.
        min_confidence, unknown_pixel_share, unknown_cells: the unet segmenter's confidence
            threshold (softmax probability), share (0..1) of pixels below it and cells left
            unknown; None for the other segmenters.
        out_of_distribution: the unet's out-of-distribution verdict and warning line
            (`semcov.perception.ood.verdict`, plain JSON); None for the other segmenters.
        truth: the figures against the world's truth mask, or None without one.
        truth_grid: the truth mask's cell grid, for the plan's truth figures; not written to JSON.
    """

    segmenter: str
    image_px: tuple[int, int]
    segmentation_s: float
    segmentation_cached: bool
    starts_resolved: tuple[ResolvedStart, ...] = ()
    no_data_pixel_share: float | None = None
    min_confidence: float | None = None
    unknown_pixel_share: float | None = None
    unknown_cells: int | None = None
    out_of_distribution: dict[str, Any] | None = None
    truth: TruthFigures | None = None
    truth_grid: SemanticGrid | None = field(default=None, repr=False, compare=False)

    def with_plan(self, figures: PlanTruthFigures | None) -> PerceptionInfo:
        """This report with the plan's truth figures (`TruthFigures.plan`) set; itself without a truth."""
        if self.truth is None:
            return self
        return replace(self, truth=replace(self.truth, plan=figures))

    def to_json(self) -> dict[str, Any]:
        """The plain-JSON section plan.json holds under "perception": the fields in order, those
        that are None left out, `truth_grid` never written."""
        doc: dict[str, Any] = {"segmenter": self.segmenter, "image_px": list(self.image_px),
                               "segmentation_s": self.segmentation_s, "segmentation_cached": self.segmentation_cached,
                               "starts_resolved": [r.to_json() for r in self.starts_resolved]}
        optional = {"no_data_pixel_share": self.no_data_pixel_share, "min_confidence": self.min_confidence,
                    "unknown_pixel_share": self.unknown_pixel_share, "unknown_cells": self.unknown_cells,
                    "out_of_distribution": self.out_of_distribution,
                    "truth": self.truth.to_json() if self.truth is not None else None}
        doc.update({k: v for k, v in optional.items() if v is not None})
        return doc
