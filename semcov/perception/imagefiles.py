"""The image-file commands as library functions: `render`, `segment` and `convert` of
`python -m semcov.perception`, each `run_<command>(<Command>Request(...))` (fields: the command's
options, documented in its `--help`), and the segmentation figure (`label_shares`, `label_rgb`,
`write_segmentation_figure`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semcov.core.errors import SemcovError


@dataclass(frozen=True)
class RenderRequest:
    """The options of `python -m semcov.perception render`."""

    out: Path  # where to write
    images: int = 4  # how many
    height: int = 512  # image height, pixels
    width: int = 512  # image width, pixels
    seed0: int = 2_000_000  # first seed
    style: str | None = None  # scenes of this style family through the camera model
    look: str | None = None  # a look the shipped weights never saw


@dataclass(frozen=True)
class SegmentRequest:
    """The options of `python -m semcov.perception segment`."""

    image: Path  # the image file
    out: Path  # where to write
    segmenter: str = "unet"  # unet | yolo
    weights: Path | None = None  # U-Net weights (default the shipped ones)
    device: str = "cpu"  # cpu | cuda | auto
    gsd: float | None = None  # unet: the image's ground sampling distance in m/px
    min_confidence: float | None = None  # unet: pixels with top softmax probability below this are unlabelled
    views: int | None = None  # unet: test-time views averaged: 1, 2
    figure: Path | None = None  # also write a PNG of the image beside its classes


@dataclass(frozen=True)
class ConvertRequest:
    """The options of `python -m semcov.perception convert`."""

    dataset: str  # rescuenet | floodnet | satellite
    src: Path  # a label mask image or a folder of them
    out: Path  # output file or folder
    labels: Path | None = None  # labels JSON: {source id: class id 0..9 or null}, e.g. {"0": 6}


UNET_ONLY = (("gsd", "only the unet segmenter resamples by ground sampling distance"),
             ("min_confidence", "only the unet segmenter reports a confidence"),
             ("views", "only the unet segmenter averages test-time views"))
"""`segment` options that only the unet segmenter takes, and why."""


def run_render(req: RenderRequest) -> int:
    """Write rendered images and their label masks (PNG: class id, 255 unlabelled) to `out`; 0."""
    import cv2

    from semcov.perception.data import render_sample
    from semcov.perception.looks import render_look
    from semcov.perception.styles import render_family

    if req.style is not None and req.look is not None:
        raise SemcovError("render: --style and --look each choose what to draw; give one")
    if req.images < 1:
        raise SemcovError(f"render --images: expected at least 1, got {req.images}")
    req.out.mkdir(parents=True, exist_ok=True)
    for s in range(req.seed0, req.seed0 + req.images):
        if req.look is not None:
            image, mask = render_look(s, (req.height, req.width), req.look)
        elif req.style is not None:
            image, mask = render_family(s, (req.height, req.width), req.style, camera=True)
        else:
            image, mask = render_sample(s, (req.height, req.width))
        cv2.imwrite(str(req.out / f"scene_{s}.png"), image[:, :, ::-1])
        cv2.imwrite(str(req.out / f"scene_{s}_mask.png"), np.where(mask < 0, 255, mask).astype(np.uint8))
    print(f"wrote {req.images} image/mask pairs to {req.out} (mask PNG: class id, 255 unlabelled)")
    return 0


def run_segment(req: SegmentRequest) -> int:
    """Segment an image file into a label mask PNG (255 unlabelled), print its class shares and
    out-of-distribution check, optionally write the figure; 0."""
    import cv2

    from semcov.perception.segmenters import UNetSegmenter, get_segmenter, read_aerial, refuse_grey

    image, covered = read_aerial(req.image)
    if req.segmenter == "unet":
        refuse_grey(image, f"segment {req.image}")
    for option, why in UNET_ONLY:
        if getattr(req, option) is not None and req.segmenter != "unet":
            raise SemcovError(f"segment --{option.replace('_', '-')}: {why}")
    seg = get_segmenter(req.segmenter, weights=req.weights, device=req.device, gsd_m=req.gsd, min_confidence=req.min_confidence,
                        views=req.views)
    t0 = time.perf_counter()
    ood_verdict = None
    if isinstance(seg, UNetSegmenter):
        from semcov.perception.ood import verdict

        mask, stats = seg.segment_with_statistics(image, covered)
        ood_verdict = verdict(stats)
    else:
        mask = seg.segment(image)
    dt = time.perf_counter() - t0
    if covered is not None:  # transparent no-data outside the survey
        mask = np.where(covered, mask, -1).astype(mask.dtype)
        print(f"{100 * float((~covered).mean()):.1f} % of the pixels are transparent (no data): left unlabelled")
    req.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(req.out), np.where(mask < 0, 255, mask).astype(np.uint8))
    print(f"segmented {req.image} ({image.shape[1]}x{image.shape[0]}) in {dt:.3f} s -> {req.out}")
    shares = label_shares(mask)
    print("pixels per class (%): " + ", ".join(f"{name} {pct:.1f}" for name, pct in shares.items() if pct > 0))
    if req.figure is not None:
        write_segmentation_figure(image, mask, req.figure, f"{req.image.name}: {seg.name}")
        print(f"figure -> {req.figure}")
    if ood_verdict is not None:
        from semcov.perception.ood import warning_line

        print(f"out-of-distribution check: {100 * ood_verdict['unknown_kind_share']:.1f} % of the pixels of no sure kind of terrain "
              f"(limit {100 * ood_verdict['unknown_kind_share_limit']:.0f} %), mean kind entropy {ood_verdict['mean_kind_entropy']:.3f} "
              f"(limit {ood_verdict['kind_entropy_limit']:.3f})")
        if ood_verdict["out_of_distribution"]:
            print(warning_line(ood_verdict, str(req.image), str(req.weights) if req.weights else None), file=sys.stderr)
    return 0


UNKNOWN_RGB = (0, 0, 0)
"""Colour of unlabelled pixels (below the confidence threshold) in segmentation figures."""


def label_shares(mask: np.ndarray) -> dict[str, float]:
    """Percent of the pixels of a label mask (class ids of the default taxonomy, -1 unlabelled)
    per class name, then "unknown"; the values sum to 100."""
    from semcov.core.taxonomy import DEFAULT_CLASSES

    n = mask.size
    out = {c.name: 100.0 * int((mask == c.id).sum()) / n for c in DEFAULT_CLASSES}
    out["unknown"] = 100.0 * int((mask < 0).sum()) / n
    return out


def label_rgb(mask: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8: each pixel in its class's display colour (`semcov.core.taxonomy`), unlabelled
    pixels UNKNOWN_RGB."""
    from semcov.core.taxonomy import DEFAULT_CLASSES

    lut = np.zeros((256, 3), dtype=np.uint8)
    lut[255] = UNKNOWN_RGB
    for c in DEFAULT_CLASSES:
        lut[c.id] = c.color
    return lut[np.where(mask < 0, 255, mask).astype(np.uint8)]


def write_segmentation_figure(image: np.ndarray, mask: np.ndarray, path: Path, title: str) -> None:
    """PNG at `path`: the image beside its label mask in class colours (unknown black), with a
    legend of the classes present and their pixel shares."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from semcov.core.taxonomy import DEFAULT_CLASSES

    shares = label_shares(mask)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2 * image.shape[0] / image.shape[1] + 1.2))
    axes[0].imshow(image)
    axes[1].imshow(label_rgb(mask), interpolation="nearest")
    for a, t in zip(axes, ("image", "predicted classes")):
        a.set_title(t, fontsize=9)
        a.axis("off")
    handles = [Patch(color=np.array(c.color) / 255, label=f"{c.name} {shares[c.name]:.1f} %") for c in DEFAULT_CLASSES if shares[c.name] > 0]
    if shares["unknown"] > 0:
        handles.append(Patch(color=np.array(UNKNOWN_RGB) / 255, label=f"unknown {shares['unknown']:.1f} %"))
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run_convert(req: ConvertRequest) -> int:
    """Map a dataset's label mask(s) onto the taxonomy and print the class histogram; 0."""
    from semcov.perception.convert import convert_file

    from semcov.perception.convert import format_histogram

    n, hist = convert_file(req.dataset, req.src, req.out, labels=req.labels)
    print(f"converted {n} mask(s) from {req.dataset} into {req.out}; class histogram:")
    print(format_histogram(hist))
    return 0
