"""Out-of-distribution warning: is an image unlike anything the U-Net was trained on?

Two per-image statistics of the `unet` segmenter's calibrated output, over the image's covered
pixels (transparent no-data pixels of an orthomosaic are left out):

- `unknown_share`: share of pixels left unknown at the default confidence threshold
  (`confidence.DEFAULT_MIN_CONFIDENCE`, whatever threshold the run itself uses), or read as
  "no terrain";
- `mean_entropy`: mean normalised predictive entropy of the averaged test-time views' calibrated
  probabilities (0 certain .. 1 uniform over the ten classes and "no terrain";
  `infer.predict_mask(return_entropy=True)`).

An image is out of distribution when either passes its limit (`UNKNOWN_SHARE_LIMIT`,
`ENTROPY_LIMIT`). The limits sit just above the largest value that held-out renders of the six style
families reach with the shipped weights (seeds never trained on, through the camera model, two
test-time views), measured with

    python -m semcov.perception ood --images 24 --size 512 --seed0 4000200 --threads 1

(BENCHMARKS.md, "Out-of-distribution warning", has the table: per family the largest unknown share
and mean entropy, and the same figures for the two real photographs and the low-drone look). The
limits are the shipped weights'; for other weights they are a guide only (`ood --weights W`
measures them again). `segment` and `semcov.run` print `warning_line` once when an image passes,
and plan.json records `verdict` under `perception.out_of_distribution`.
"""

from __future__ import annotations

import numpy as np

from semcov.perception.confidence import DEFAULT_MIN_CONFIDENCE

UNKNOWN_SHARE_LIMIT = 0.25
"""Largest unknown share (0..1, at `DEFAULT_MIN_CONFIDENCE`) of an image still in distribution.
Held-out renders of the six style families reach at most 0.159 (downtown) with the shipped weights
(module docstring command, 144 renders); the two real photographs aero1 / aero3 give 0.44 / 0.35."""

ENTROPY_LIMIT = 0.20
"""Largest mean normalised predictive entropy (0..1) of an image still in distribution. Held-out
renders of the six style families reach at most 0.126 (downtown) with the shipped weights (module
docstring command, 144 renders); aero1 / aero3 give 0.29 / 0.24."""

FINE_TUNE_COMMAND = ("python -m semcov.perception train --data YOUR_LABELLED_DIR --init {weights} "
                     "--steps 300 --lr 1e-3 --augment --out out/perception/unet_yours.pt")
"""The fine-tuning command a warning suggests (README: "Fine-tuning without forgetting")."""


def image_statistics(labels: np.ndarray, confidence: np.ndarray, entropy: np.ndarray,
                     covered: np.ndarray | None = None, min_confidence: float = DEFAULT_MIN_CONFIDENCE) -> dict:
    """The image's out-of-distribution statistics from the segmenter's plain output.

    Args:
        labels: (H, W) class ids of the argmax, -1 where the model sees "no terrain".
        confidence: (H, W) top calibrated softmax probability (0..1).
        entropy: (H, W) normalised predictive entropy (0..1).
        covered: optional (H, W) bool of the pixels the image covers (alpha > 0); others are left out.
        min_confidence: the threshold the unknown share is counted at (default the shipped default).
    Returns {"unknown_share", "mean_entropy", "pixels"} (shares of the covered pixels).
    """
    labels, confidence, entropy = np.asarray(labels), np.asarray(confidence), np.asarray(entropy)
    if not (labels.shape == confidence.shape == entropy.shape):
        raise ValueError(f"ood: labels {labels.shape}, confidence {confidence.shape} and entropy {entropy.shape} differ in shape")
    keep = np.ones(labels.shape, bool) if covered is None else np.asarray(covered, bool)
    n = int(keep.sum())
    if n == 0:
        return {"unknown_share": 0.0, "mean_entropy": 0.0, "pixels": 0}
    unknown = (labels < 0) | (confidence < min_confidence)
    return {"unknown_share": float(unknown[keep].mean()), "mean_entropy": float(entropy[keep].mean()), "pixels": n}


def verdict(stats: dict, unknown_limit: float = UNKNOWN_SHARE_LIMIT, entropy_limit: float = ENTROPY_LIMIT) -> dict:
    """`stats` (from `image_statistics`) judged against the limits: a plain-JSON dict with the
    figures, the limits, `exceeded` (names of the statistics above their limit) and
    `out_of_distribution` (any exceeded). An image with no covered pixel is never out of distribution."""
    exceeded = []
    if stats["pixels"] > 0 and stats["unknown_share"] > unknown_limit:
        exceeded.append("unknown_share")
    if stats["pixels"] > 0 and stats["mean_entropy"] > entropy_limit:
        exceeded.append("mean_entropy")
    return {"unknown_share": stats["unknown_share"], "unknown_share_limit": unknown_limit,
            "mean_entropy": stats["mean_entropy"], "entropy_limit": entropy_limit,
            "counted_at_min_confidence": DEFAULT_MIN_CONFIDENCE, "exceeded": exceeded,
            "out_of_distribution": bool(exceeded)}


def warning_line(v: dict, image: str, weights: str | None = None) -> str:
    """The one warning line for an out-of-distribution verdict `v` of `image`: each figure beside
    its limit, and the fine-tuning command (from `weights`, default the shipped file)."""
    figures = []
    if "unknown_share" in v["exceeded"]:
        figures.append(f"{100 * v['unknown_share']:.1f} % of its pixels unknown (held-out renders stay below "
                       f"{100 * v['unknown_share_limit']:.0f} %)")
    if "mean_entropy" in v["exceeded"]:
        figures.append(f"mean predictive entropy {v['mean_entropy']:.3f} (held-out renders stay below {v['entropy_limit']:.2f})")
    w = weights or "semcov/perception/weights/unet_semcov.pt"
    return (f"warning: {image} looks unlike anything the segmenter was trained on: {'; '.join(figures)}; its map is "
            f"unreliable: label about 30 such images and fine-tune: {FINE_TUNE_COMMAND.format(weights=w)}")


def measure(model, families, seeds, size: int = 512, views: int | None = None) -> dict:
    """Per style family, the statistics of held-out renders `seeds` through the camera model
    (`styles.render_family(camera=True)`): {family: {"unknown_share": [...], "mean_entropy": [...]}}
    with one value per render, in seed order."""
    from semcov.perception.infer import DEFAULT_VIEWS, predict_mask
    from semcov.perception.styles import check_families, render_family

    out: dict = {}
    for family in check_families(families):
        rows: dict = {"unknown_share": [], "mean_entropy": []}
        for s in seeds:
            image, _ = render_family(s, size, family, camera=True)
            labels, conf, ent = predict_mask(model, image, return_confidence=True, return_entropy=True,
                                             views=DEFAULT_VIEWS if views is None else views)
            st = image_statistics(labels, conf, ent)
            rows["unknown_share"].append(st["unknown_share"])
            rows["mean_entropy"].append(st["mean_entropy"])
        out[family] = rows
    return out
