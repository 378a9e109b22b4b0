"""Out-of-distribution warning: is an image unlike anything the U-Net was trained on?

Two per-image statistics of the `unet` segmenter's calibrated output, over the image's covered
pixels (transparent no-data pixels of an orthomosaic are left out), taken on the *kind* of terrain
(`TERRAIN_KINDS`: water, building, vehicle, road, tree, no terrain; each the summed probability of
its classes) rather than on the ten classes:

- `unknown_kind_share`: share of pixels whose most probable kind has a probability below
  `thresholds.DEFAULT_MIN_CONFIDENCE` (0.6);
- `mean_kind_entropy`: mean entropy of the kinds' probabilities, over log(6) (0 certain .. 1
  uniform), of the averaged test-time views.

An image is out of distribution when either passes its limit (`UNKNOWN_KIND_SHARE_LIMIT`,
`KIND_ENTROPY_LIMIT`). Why kinds: on held-out renders of the dense settlement family a third of the
pixels can fall below 0.6 over the ten classes, as many as on a real photograph, but that doubt is
between the damage grades of a building the model knows is a building; on the real photographs the
model does not know whether it sees water, a building or a forest. The class-level unknown share
is reported beside (`unknown_share`), not judged. The limits sit between the largest value that
held-out renders of the six style families reach with the shipped weights (seeds never trained on,
through the camera model, two test-time views) and the smallest of the two real photographs,
measured with

    python -m semcov.perception ood --images 16 --size 512 --seed0 4000200 --threads 1 \
        tests/data/real_photos/aero1_480.jpg tests/data/real_photos/aero3_480.jpg

(BENCHMARKS.md, "Out-of-distribution warning", has the table). The limits are the shipped
weights'; for other weights they are a guide only (`ood --weights W` measures them again).
`segment` and `semcov.run` print `warning_line` once when an image passes, and plan.json records
`verdict` under `perception.out_of_distribution`.
"""

from __future__ import annotations

import numpy as np

from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE

TERRAIN_KINDS: tuple[tuple[int, ...], ...] = ((0, 9), (1, 2, 3, 4), (5,), (6, 7), (8,), (10,))
"""Output indices of the shipped taxonomy grouped into kinds of terrain: water (water, pool),
building (its four damage grades), vehicle, road (clear, blocked), tree, and the network's extra
"no terrain" output (10)."""

KIND_NAMES = ("water", "building", "vehicle", "road", "tree", "no terrain")

UNKNOWN_KIND_SHARE_LIMIT = 0.19
"""Largest share (0..1) of pixels of no sure kind of terrain (most probable kind below 0.6) of an
image still in distribution. Held-out renders of the six style families reach at most 0.159
(rural), the two real photographs 0.226 (aero3) and 0.300 (aero1) (module docstring command)."""

KIND_ENTROPY_LIMIT = 0.275
"""Largest mean kind entropy (0..1) of an image still in distribution. Held-out renders of the six
style families reach at most 0.258 (rural), the two real photographs 0.296 (aero3) and 0.371
(aero1) (module docstring command)."""

FINE_TUNE_COMMAND = ("python -m semcov.perception train --data YOUR_LABELLED_DIR --init {weights} "
                     "--steps 600 --lr 1e-3 --augment --out out/perception/unet_yours.pt")
"""The fine-tuning command a warning suggests (README: "Fine-tuning without forgetting")."""


def image_statistics(labels: np.ndarray, confidence: np.ndarray, kind: np.ndarray,
                     covered: np.ndarray | None = None) -> dict:
    """The image's out-of-distribution statistics from the segmenter's plain output.

    Args:
        labels: (H, W) class ids of the argmax, -1 where the model sees "no terrain".
        confidence: (H, W) top calibrated softmax probability over the classes (0..1).
        kind: (2, H, W) per pixel the probability of the most probable kind and the normalised kind
            entropy (`infer.predict_mask(kinds=TERRAIN_KINDS)`).
        covered: optional (H, W) bool of the pixels the image covers (alpha > 0); others are left out.
    Returns {"unknown_kind_share", "mean_kind_entropy", "unknown_share" (class level, at
    `DEFAULT_MIN_CONFIDENCE`, with "no terrain"), "pixels"} (shares of the covered pixels).
    """
    labels, confidence, kind = np.asarray(labels), np.asarray(confidence), np.asarray(kind)
    if not (labels.shape == confidence.shape == kind.shape[1:]) or kind.shape[0] != 2:
        raise ValueError(f"ood: labels {labels.shape}, confidence {confidence.shape} and kind {kind.shape} do not agree")
    keep = np.ones(labels.shape, bool) if covered is None else np.asarray(covered, bool)
    n = int(keep.sum())
    if n == 0:
        return {"unknown_kind_share": 0.0, "mean_kind_entropy": 0.0, "unknown_share": 0.0, "pixels": 0}
    unknown = (labels < 0) | (confidence < DEFAULT_MIN_CONFIDENCE)
    return {"unknown_kind_share": float((kind[0][keep] < DEFAULT_MIN_CONFIDENCE).mean()),
            "mean_kind_entropy": float(kind[1][keep].mean()),
            "unknown_share": float(unknown[keep].mean()), "pixels": n}


def verdict(stats: dict, unknown_limit: float = UNKNOWN_KIND_SHARE_LIMIT, entropy_limit: float = KIND_ENTROPY_LIMIT) -> dict:
    """`stats` (from `image_statistics`) judged against the limits: a plain-JSON dict with the
    figures, the limits, `exceeded` (names of the statistics above their limit) and
    `out_of_distribution` (any exceeded). An image with no covered pixel is never out of distribution."""
    exceeded = []
    if stats["pixels"] > 0 and stats["unknown_kind_share"] > unknown_limit:
        exceeded.append("unknown_kind_share")
    if stats["pixels"] > 0 and stats["mean_kind_entropy"] > entropy_limit:
        exceeded.append("mean_kind_entropy")
    return {"unknown_kind_share": stats["unknown_kind_share"], "unknown_kind_share_limit": unknown_limit,
            "mean_kind_entropy": stats["mean_kind_entropy"], "kind_entropy_limit": entropy_limit,
            "unknown_share": stats["unknown_share"], "counted_at_min_confidence": DEFAULT_MIN_CONFIDENCE,
            "exceeded": exceeded, "out_of_distribution": bool(exceeded)}


def warning_line(v: dict, image: str, weights: str | None = None) -> str:
    """The one warning line for an out-of-distribution verdict `v` of `image`: each figure beside
    its limit, and the fine-tuning command (from `weights`, default the shipped file)."""
    figures = []
    if "unknown_kind_share" in v["exceeded"]:
        figures.append(f"{100 * v['unknown_kind_share']:.1f} % of its pixels of no sure kind of terrain "
                       f"(held-out renders stay below {100 * v['unknown_kind_share_limit']:.0f} %)")
    if "mean_kind_entropy" in v["exceeded"]:
        figures.append(f"mean predictive entropy over kinds of terrain {v['mean_kind_entropy']:.3f} "
                       f"(held-out renders stay below {v['kind_entropy_limit']:.3f})")
    w = weights or "semcov/perception/weights/unet_semcov.pt"
    return (f"warning: {image} looks unlike anything the segmenter was trained on: {'; '.join(figures)}; "
            f"{100 * v['unknown_share']:.0f} % of its pixels are unknown and its map is unreliable: label about 30 such "
            f"images and fine-tune: {FINE_TUNE_COMMAND.format(weights=w)}")


def measure(model, families, seeds, size: int = 512, views: int | None = None) -> dict:
    """Per style family, the statistics of held-out renders `seeds` through the camera model
    (`styles.render_family(camera=True)`): {family: {statistic: [one value per render, in seed
    order]}} for the statistics of `image_statistics`."""
    from semcov.perception.infer import DEFAULT_VIEWS, predict_mask
    from semcov.perception.styles import check_families, render_family

    out: dict = {}
    for family in check_families(families):
        rows: dict = {"unknown_kind_share": [], "mean_kind_entropy": [], "unknown_share": []}
        for s in seeds:
            image, _ = render_family(s, size, family, camera=True)
            labels, conf, kind = predict_mask(model, image, return_confidence=True, kinds=TERRAIN_KINDS,
                                              views=DEFAULT_VIEWS if views is None else views)
            st = image_statistics(labels, conf, kind)
            for k in rows:
                rows[k].append(st[k])
        out[family] = rows
    return out
