"""Pixel-level segmentation metrics: precision, recall, micro-F1 and per-class IoU.

Only pixels with a ground-truth terrain label count (unlabelled truth is ignored, as the source
datasets' background is). A prediction of "no terrain" (-1) on a labelled pixel is a miss: it lowers
recall but is not a false positive for any class, so micro precision and recall can differ.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.taxonomy import DEFAULT_CLASSES

PAPER_METRICS = {"precision": 0.883, "recall": 0.837, "micro_f1": 0.859}
"""The reference paper's pixel metrics on its 523 real test images (for side-by-side reports)."""


def confusion(truth: np.ndarray, pred: np.ndarray, num_classes: int = 10) -> np.ndarray:
    """(K, K + 1) int64 counts: row = true class, column = predicted class, last column = no terrain.

    Truth outside 0..K-1 is ignored; predictions outside 0..K-1 count as no terrain.
    """
    truth, pred = np.asarray(truth), np.asarray(pred)
    if truth.shape != pred.shape:
        raise SemcovError(f"metrics: truth mask {truth.shape} and prediction {pred.shape} differ in shape")
    t = truth.astype(np.int64).ravel()
    p = pred.astype(np.int64).ravel()
    keep = (t >= 0) & (t < num_classes)
    t, p = t[keep], p[keep]
    p = np.where((p >= 0) & (p < num_classes), p, num_classes)
    return np.bincount(t * (num_classes + 1) + p, minlength=num_classes * (num_classes + 1)).reshape(num_classes, num_classes + 1)


@dataclass(frozen=True)
class SegmentationMetrics:
    """Micro-averaged pixel metrics plus per-class IoU (NaN for a class absent from truth and prediction)."""

    precision: float
    recall: float
    micro_f1: float
    pixel_accuracy: float
    iou: dict[str, float]
    support: dict[str, int]
    pixels: int

    def as_dict(self) -> dict:
        """Plain-JSON view."""
        return asdict(self)

    def weak_classes(self, threshold: float = 0.6) -> list[str]:
        """Classes whose IoU is below `threshold` (and that occur in the truth)."""
        return [k for k, v in self.iou.items() if self.support[k] > 0 and not v >= threshold]


def metrics_from_confusion(cm: np.ndarray, class_names: list[str] | None = None) -> SegmentationMetrics:
    """Metrics of a (K, K + 1) confusion matrix from `confusion`."""
    k = cm.shape[0]
    names = class_names or [c.name for c in DEFAULT_CLASSES][:k]
    tp = np.diag(cm[:, :k]).astype(float)
    predicted = cm[:, :k].sum(axis=0).astype(float)  # labelled predictions per class
    actual = cm.sum(axis=1).astype(float)
    tp_all, pred_all, act_all = tp.sum(), predicted.sum(), actual.sum()
    precision = tp_all / pred_all if pred_all else 0.0
    recall = tp_all / act_all if act_all else 0.0
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    union = actual + predicted - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(union > 0, tp / union, np.nan)
    return SegmentationMetrics(
        precision=float(precision),
        recall=float(recall),
        micro_f1=float(f1),
        pixel_accuracy=float(recall),
        iou={n: float(v) for n, v in zip(names, iou)},
        support={n: int(v) for n, v in zip(names, actual)},
        pixels=int(act_all),
    )


def segmentation_metrics(truth: np.ndarray, pred: np.ndarray, num_classes: int = 10) -> SegmentationMetrics:
    """Metrics of one prediction (or a stack of them, same shapes) against its truth mask."""
    return metrics_from_confusion(confusion(truth, pred, num_classes))


def format_metrics(m: SegmentationMetrics, title: str = "held-out generated images") -> str:
    """A plain-text table of the metrics beside the paper's figures."""
    lines = [
        f"{'metric':<12}{title:>28}{'paper (real data)':>20}",
        *(f"{k:<12}{getattr(m, k):>28.3f}{PAPER_METRICS[k]:>20.3f}" for k in ("precision", "recall", "micro_f1")),
        f"per-class IoU ({m.pixels} labelled pixels):",
        *(f"  {name:<28}{('%.3f' % v) if v == v else '  n/a':>8}   share {m.support[name] / max(m.pixels, 1):6.1%}"
          for name, v in m.iou.items()),
    ]
    weak = m.weak_classes()
    lines.append(f"weak classes (IoU < 0.6): {', '.join(weak) if weak else 'none'}")
    return "\n".join(lines)


def unsafe_admissions(cm: np.ndarray, profiles: dict[str, frozenset[int]] | None = None) -> dict[str, float]:
    """Per capability profile, the share (0..1) of labelled pixels the profile may not enter (true
    class outside the set) that were predicted as a class inside it: terrain a robot would be sent
    onto wrongly. `cm` is a (K, K + 1) matrix from `confusion`; unlabelled predictions are never
    admissions. Default profiles: `semcov.core.taxonomy.DEFAULT_PROFILES`."""
    from semcov.core.taxonomy import DEFAULT_PROFILES

    k = cm.shape[0]
    out = {}
    for name, ids in (profiles or DEFAULT_PROFILES).items():
        inside = np.zeros(k, bool)
        inside[[i for i in ids if 0 <= i < k]] = True
        forbidden = cm[~inside]
        total = forbidden.sum()
        out[name] = float(forbidden[:, :k][:, inside].sum() / total) if total else 0.0
    return out
