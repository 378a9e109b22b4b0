"""Measuring the confidence threshold: how many pixels a softmax-confidence cut turns unknown, and
how many unsafe predictions it removes, on held-out renders (clean and camera-degraded).

    python -m semcov.perception confidence --images 12 --size 384

A pixel is an *unsafe admission* for a robot when its true class is outside the robot's capability
set but the predicted class is inside it (the robot would be sent onto terrain it cannot enter). The
figures are shares of labelled truth pixels, for the default "ground" profile (classes 6, 7, 8) and
the "uav" profile. The expected calibration error (ECE, 15 equal-width confidence bins) is reported
for the unthresholded prediction.
"""

from __future__ import annotations

import numpy as np

from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE  # the one default, measured by this module
from semcov.core.taxonomy import DEFAULT_PROFILES

THRESHOLDS = (0.0, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)

__all__ = ["DEFAULT_MIN_CONFIDENCE", "THRESHOLDS", "degrade", "expected_calibration_error", "format_table", "measure"]


def degrade(image: np.ndarray, seed: int) -> np.ndarray:
    """A camera-degraded copy of a render: Gaussian blur 0.7 px, then JPEG quality 60 (deterministic)."""
    import cv2

    out = cv2.GaussianBlur(image, (0, 0), 0.7)
    ok, buf = cv2.imencode(".jpg", out[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 60])
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1].copy() if ok else out


def expected_calibration_error(correct: np.ndarray, confidence: np.ndarray, bins: int = 15) -> float:
    """ECE: mean |accuracy - confidence| over equal-width confidence bins, weighted by pixel count."""
    edges = np.linspace(0, 1, bins + 1)
    idx = np.clip(np.digitize(confidence, edges) - 1, 0, bins - 1)
    total, ece = len(confidence), 0.0
    for b in range(bins):
        sel = idx == b
        if sel.any():
            ece += sel.sum() / total * abs(correct[sel].mean() - confidence[sel].mean())
    return float(ece)


def _cell_figures(cells, thr: float, cell_px: int) -> dict:
    """Cell-level figures for the ground profile: unsafe cells (admitted by the prediction, not by the
    truth) over known truth cells, and truly reachable cells still admitted over truly reachable cells."""
    from semcov.core.grid import grid_from_mask
    from semcov.perception.source import confident_grid

    ground = DEFAULT_PROFILES["ground"]
    unsafe = known = reach = reach_kept = 0
    for mask, pred, conf in cells:
        q = np.where(conf < thr, -1, pred).astype(np.int16)
        r, c = max(1, mask.shape[0] // cell_px), max(1, mask.shape[1] // cell_px)
        truth = grid_from_mask(mask, r, c)
        g = confident_grid(q, r, c, 10, 1.0) if thr > 0 else grid_from_mask(q, r, c)
        ta, pa = truth.admitted(ground), g.admitted(ground)
        unsafe += int((pa & truth.known & ~ta).sum())
        known += int(truth.known.sum())
        reach += int(ta.sum())
        reach_kept += int((ta & pa).sum())
    return {"unsafe_ground_cells": unsafe / max(known, 1), "reachable_ground_cells_kept": reach_kept / max(reach, 1)}


def measure(model, seeds, size: int = 384, degraded: bool = False, thresholds=THRESHOLDS, cell_px: int = 16,
            style: str | None = None, views: int = 1) -> dict:
    """Per threshold: unknown share, accuracy of the kept pixels, and unsafe admissions per profile.

    Returns {"ece": float, "rows": [{threshold, unknown_share, kept_accuracy, correct_lost_share,
    unsafe_ground_share, unsafe_uav_share, unsafe_ground_cells, reachable_ground_cells_kept}, ...]};
    pixel shares are of labelled truth pixels (0..1); cell figures use `cell_px`-pixel cells (16 px
    = 4 m at the renders' typical 0.25 m/px), the cell rule of `source.confident_grid` above 0.
    With `style` the images are renders of that style family through its camera model
    (`styles.render_family(camera=True)`) instead of grid renders (clean, or `degraded`); `views`
    test-time views averaged (`infer.predict_mask`).
    """
    from semcov.perception.data import render_sample
    from semcov.perception.infer import predict_mask

    truths, preds, confs, cells = [], [], [], []
    if style is not None and degraded:
        raise ValueError("confidence.measure: a style family brings its own camera model; degraded cannot apply")
    from semcov.perception.styles import render_family

    for s in seeds:
        if style is not None:
            image, mask = render_family(s, size, style, camera=True)
        else:
            image, mask = render_sample(s, size)
        if degraded:
            image = degrade(image, s)
        pred, conf = predict_mask(model, image, return_confidence=True, views=views)
        cells.append((mask, pred, conf))
        keep = mask >= 0
        truths.append(mask[keep])
        preds.append(pred[keep])
        confs.append(conf[keep])
    t, p, c = np.concatenate(truths), np.concatenate(preds), np.concatenate(confs)
    rows = []
    for thr in thresholds:
        q = np.where(c < thr, -1, p)
        known = q >= 0
        row = {"threshold": thr, "unknown_share": float(1 - known.mean()),
               "kept_accuracy": float((q[known] == t[known]).mean()) if known.any() else float("nan"),
               "correct_lost_share": float(((p == t) & ~known).mean())}
        for name, members in DEFAULT_PROFILES.items():
            allowed = np.isin(t, list(members))
            admitted = np.isin(q, list(members))
            row[f"unsafe_{name}_share"] = float((admitted & ~allowed).mean())
        row.update(_cell_figures(cells, thr, cell_px))
        rows.append(row)
    return {"ece": expected_calibration_error(p == t, c), "pixels": int(len(t)), "rows": rows}


def format_table(result: dict, title: str) -> str:
    """A plain-text table of `measure`'s result."""
    lines = [f"{title}: {result['pixels']} labelled pixels, ECE {result['ece']:.3f}",
             "pixels: unknown, accuracy of the kept, correct ones lost, unsafe (ground / uav); ground robot's cells: "
             "unsafe of known, truly reachable kept",
             f"{'threshold':>9} {'unknown':>8} {'kept acc':>9} {'correct lost':>13} {'unsafe ground':>14} {'unsafe uav':>11} "
             f"{'cells unsafe':>13} {'cells kept':>11}"]
    for r in result["rows"]:
        lines.append(f"{r['threshold']:>9.2f} {r['unknown_share']:>8.1%} {r['kept_accuracy']:>9.3f} {r['correct_lost_share']:>13.1%} "
                     f"{r['unsafe_ground_share']:>14.2%} {r['unsafe_uav_share']:>11.2%} "
                     f"{r['unsafe_ground_cells']:>13.2%} {r['reachable_ground_cells_kept']:>11.1%}")
    return "\n".join(lines)
