"""The scoring commands as library functions: `evaluate`, `speed`, `confidence`, `ood` and `loso`
of `python -m semcov.perception`, each `run_<command>(<Command>Request(...))` (the request's fields
are the command's options, documented in its `--help`), plus `evaluate_model` (held-out renders)
and `score_folder` (a labelled folder), which the training command uses too.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from semcov.core.errors import SemcovError
from semcov.perception.runinfo import command_line, load_labels_arg, machine
from semcov.perception.styles import FAMILIES


@dataclass(frozen=True)
class RenderOptions:
    """How `evaluate_model` renders its held-out scenes.

    gsd_m: None for the sampled training-style settings, else the scene generator's default
        densities rendered at this ground sampling distance (metres per pixel).
    water_style, warp_m (metres), degrade (blur 0.7 px + JPEG 60): styles the training renders
    never had (`render.render_scene`, `confidence.degrade`).
    """

    gsd_m: float | None = None
    water_style: str = "muddy"
    warp_m: float = 0.0
    degrade: bool = False


@dataclass(frozen=True)
class EvaluateRequest:
    """The options of `python -m semcov.perception evaluate`."""

    weights: Path | None = None  # U-Net weights (default the shipped ones)
    data: Path | None = None  # labelled dataset folder to score
    format: str = "semcov"  # what the --data masks' values mean
    labels: Path | None = None  # labels JSON for --data masks: {source id: class id 0..9 or null}
    min_confidence: float | None = None  # None: thresholds.DEFAULT_MIN_CONFIDENCE
    views: int | None = None  # test-time views averaged: 1, 2
    images: int = 48  # how many
    size: int = 512  # image edge, pixels
    seed0: int | None = None  # first held-out seed
    gsd: float | None = None  # renders: default-density scenes at this m/px
    water: str = "muddy"  # renders: water style
    warp: float = 0.0  # renders: bend the layout by this many metres
    degrade: bool = False  # renders: blur 0.7 px and JPEG quality 60
    style: str | None = None  # renders: held-out scenes of this style family through a seeded camera model
    styles: str | None = None  # renders: comma-separated style families, one row each and the pooled micro-F1
    device: str = "cpu"  # cpu | cuda | auto
    threads: int = 2  # CPU threads for torch
    json: Path | None = None  # also write the figures here


@dataclass(frozen=True)
class SpeedRequest:
    """The options of `python -m semcov.perception speed`."""

    width: int = 1920  # image width, pixels
    height: int = 1080  # image height, pixels
    repeats: int = 5  # timed runs
    seed: int = 5_000_000  # random seed
    weights: Path | None = None  # U-Net weights (default the shipped ones)
    device: str = "cpu"  # cpu | cuda | auto
    threads: int = 2  # CPU threads for torch
    views: int | None = None  # test-time views


@dataclass(frozen=True)
class ConfidenceRequest:
    """The options of `python -m semcov.perception confidence`."""

    weights: Path | None = None  # U-Net weights (default the shipped ones)
    images: int = 12  # how many
    size: int = 384  # image edge, pixels
    seed0: int = 1_000_500  # first held-out seed
    styles: str | None = None  # comma-separated style families to measure on, through the camera model
    threads: int = 2  # CPU threads for torch
    views: int | None = None  # test-time views
    json: Path | None = None  # also write the figures here


@dataclass(frozen=True)
class OodRequest:
    """The options of `python -m semcov.perception ood`."""

    files: list[Path] = field(default_factory=list)  # image files to score too
    weights: Path | None = None  # U-Net weights (default the shipped ones)
    styles: str | None = None  # comma-separated style families
    images: int = 24  # held-out renders per family
    size: int = 512  # image edge, pixels
    seed0: int = 4_000_200  # first held-out seed
    views: int | None = None  # test-time views
    threads: int = 2  # CPU threads for torch
    json: Path | None = None  # also write the figures here
    argv: list[str] | None = None  # the command line recorded (default sys.argv)


@dataclass(frozen=True)
class LosoRequest:
    """The options of `python -m semcov.perception loso`."""

    families: str = ",".join(FAMILIES)  # comma-separated style families
    held: str | None = None  # comma-separated families to hold out, one model each
    images: int = 240  # training renders per model
    steps: int = 2000  # optimiser steps per model
    eval_images: int = 16  # held-out renders scored per family
    seed: int = 0  # random seed
    threads: int = 2  # CPU threads for torch
    views: int = 1  # test-time views of the held-out scoring
    out: Path | None = None  # write the rows as JSON here, and each model beside it as unet_without_<family>.pt
    argv: list[str] | None = None  # the command line recorded (default sys.argv)


def evaluate_model(model, seeds, size: int = 384, render: RenderOptions = RenderOptions(), *, device: str = "cpu",
                   progress: bool = False, views: int = 1, min_confidence: float = 0.0):
    """Render the held-out samples `seeds` (`size` pixels square, as `render` says), segment each,
    and return (SegmentationMetrics, seconds per image).

    `views` test-time views (`infer.predict_mask`); pixels below `min_confidence` (0..1) are
    unlabelled, so misses.
    """
    from semcov.perception.confidence import degrade as camera
    from semcov.perception.data import render_sample
    from semcov.perception.render import render_scene
    from semcov.perception.evaluate import confusion, metrics_from_confusion
    from semcov.perception.infer import Execution, predict_mask

    seeds = list(seeds)
    it = seeds
    if progress:
        from tqdm import tqdm

        it = tqdm(seeds, desc="evaluate", unit="img")
    cm, elapsed = None, 0.0
    for s in it:
        if render.gsd_m is None:
            image, mask = render_sample(s, size, water_style=render.water_style, warp_m=render.warp_m)
        else:
            image, mask = render_scene(size, size, seed=s, gsd_m=render.gsd_m, water_style=render.water_style, warp_m=render.warp_m)
        if render.degrade:
            image = camera(image, s)
        t0 = time.perf_counter()
        pred = predict_mask(model, image, views=views, min_confidence=min_confidence, run=Execution(device=device))
        elapsed += time.perf_counter() - t0
        c = confusion(mask, pred)
        cm = c if cm is None else cm + c
    if cm is None:
        raise SemcovError("evaluate: no held-out images (--images must be at least 1)")
    return metrics_from_confusion(cm), elapsed / len(seeds)


def score_folder(segmenter, folder: Path, fmt: str, labels: dict | None = None, progress: bool = False):
    """Segment every labelled image of a dataset folder.

    Returns (SegmentationMetrics, seconds per image, number of images, (K, K + 1) confusion matrix).

    The images are segmented at their own size (a segmenter with `gsd_m` resamples internally) and
    scored against their masks (unlabelled truth pixels are not counted).
    """
    from semcov.perception.datasets import load_dataset
    from semcov.perception.evaluate import confusion, metrics_from_confusion
    from semcov.perception.segmenters import UNetSegmenter, refuse_grey

    images, masks, pairs = load_dataset(folder, fmt, labels)
    if isinstance(segmenter, UNetSegmenter):
        for image, pair in zip(images, pairs):
            refuse_grey(image, f"evaluate --data {pair.image}")
    it = list(zip(images, masks))
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="evaluate", unit="img")
    cm, elapsed = None, 0.0
    for image, mask in it:
        t0 = time.perf_counter()
        pred = segmenter.segment(image)
        elapsed += time.perf_counter() - t0
        c = confusion(mask, pred)
        cm = c if cm is None else cm + c
    if cm is None:
        raise SemcovError(f"evaluate --data: no labelled images in {folder}")
    return metrics_from_confusion(cm), elapsed / len(images), len(images), cm


def run_evaluate(req: EvaluateRequest) -> int:
    """Score weights on held-out renders (`--style` / `--styles`: style families through the
    camera model) or a labelled folder (`data`), at `min_confidence`; 0 on success."""
    import torch

    from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE
    from semcov.perception.data import TEST_SEED0
    from semcov.perception.evaluate import format_metrics, unsafe_admissions
    from semcov.perception.infer import DEFAULT_VIEWS
    from semcov.perception.model import load_weights

    torch.set_num_threads(req.threads)
    min_conf = DEFAULT_MIN_CONFIDENCE if req.min_confidence is None else req.min_confidence
    req = replace(req, min_confidence=min_conf)
    if not 0.0 <= min_conf <= 1.0:
        raise SemcovError(f"evaluate --min-confidence: expected a softmax probability in 0..1, got {min_conf}")
    print(f"scoring at confidence threshold {min_conf:g} (pixels below it are unlabelled and count as misses; "
          "--min-confidence 0 for the plain argmax)")
    if req.data is not None:
        from semcov.perception.segmenters import UNetSegmenter

        seg = UNetSegmenter(req.weights, device=req.device, gsd_m=req.gsd, min_confidence=min_conf, views=req.views)
        metrics, per_image, n, cm = score_folder(seg, req.data, req.format, load_labels_arg(req.labels), progress=True)
        unsafe = unsafe_admissions(cm)
        print(format_metrics(metrics, f"{n} images of {req.data.name}"))
        print("unsafe admissions (pixels a profile may not enter, predicted enterable): "
              + ", ".join(f"{k} {v:.1%}" for k, v in unsafe.items()))
        print(f"inference {per_image:.3f} s per image ({machine()}, {req.threads} threads)")
        if req.json:
            req.json.write_text(json.dumps({"data": str(req.data), "format": req.format, "images": n,
                                             "min_confidence": seg.min_confidence, "metrics": metrics.as_dict(),
                                             "unsafe_admissions": unsafe, "seconds_per_image": per_image}, indent=1))
        return 0
    model = load_weights(req.weights)
    if req.styles is not None:
        return evaluate_styles(req, model)
    if req.style is not None:
        from semcov.perception.loso import TEST_SEED0 as STYLE_SEED0
        from semcov.perception.loso import score

        if req.gsd or req.water != "muddy" or req.warp or req.degrade:
            raise SemcovError("evaluate --style: --gsd, --water, --warp and --degrade restyle grid renders; "
                              "a style family draws its own settings and camera model")
        seed0 = STYLE_SEED0 if req.seed0 is None else req.seed0
        scores, cm = score(model, range(seed0, seed0 + req.images), req.size, req.style, min_conf,
                           views=DEFAULT_VIEWS if req.views is None else req.views)
        from semcov.perception.evaluate import metrics_from_confusion

        print(format_metrics(metrics_from_confusion(cm), f"{req.images} {req.style} renders {req.size}px through the camera model"))
        print(f"ground robot: {scores.ground_unsafe_pct:.2f} % of the pixels it may not enter predicted enterable")
        if req.json:
            req.json.write_text(json.dumps({"style": req.style, "min_confidence": min_conf, "scores": scores.__dict__,
                                             "metrics": metrics_from_confusion(cm).as_dict()}, indent=1))
        return 0
    seed0 = TEST_SEED0 if req.seed0 is None else req.seed0
    seeds = range(seed0, seed0 + req.images)
    render = RenderOptions(gsd_m=req.gsd, water_style=req.water, warp_m=req.warp, degrade=req.degrade)
    metrics, per_image = evaluate_model(model, seeds, req.size, render, device=req.device, progress=True,
                                        views=DEFAULT_VIEWS if req.views is None else req.views, min_confidence=min_conf)
    what = f"{req.images} renders {req.size}px" + (f" @{req.gsd} m/px" if req.gsd else "")
    what += (f", {req.water} water" if req.water != "muddy" else "") + (f", warp {req.warp} m" if req.warp else "")
    what += ", blur+JPEG" if req.degrade else ""
    print(format_metrics(metrics, what))
    print(f"inference {per_image:.3f} s per {req.size}x{req.size} image ({machine()}, {req.threads} threads)")
    if req.json:
        req.json.write_text(json.dumps({"min_confidence": min_conf, "metrics": metrics.as_dict(),
                                         "seconds_per_image": per_image}, indent=1))
    return 0


def evaluate_styles(req: EvaluateRequest, model) -> int:
    """`evaluate --styles A,B,...`: one row per family and the pooled micro-F1 over all their
    held-out renders (through the camera model), at `req.min_confidence`."""
    from semcov.perception.evaluate import metrics_from_confusion
    from semcov.perception.infer import DEFAULT_VIEWS
    from semcov.perception.loso import TEST_SEED0 as STYLE_SEED0
    from semcov.perception.loso import score
    from semcov.perception.styles import check_families

    if req.style is not None or req.gsd or req.water != "muddy" or req.warp or req.degrade:
        raise SemcovError("evaluate --styles: --style, --gsd, --water, --warp and --degrade cannot apply; "
                          "each style family draws its own settings and camera model")
    assert req.styles is not None and req.min_confidence is not None  # run_evaluate's caller sets both
    families = check_families(req.styles.split(","))
    seed0 = STYLE_SEED0 if req.seed0 is None else req.seed0
    views = DEFAULT_VIEWS if req.views is None else req.views
    total, rows = None, {}
    print(f"{'family':<12}{'micro-F1':>9}{'ground unsafe %':>17}   ({req.images} renders {req.size}px each, seeds {seed0}-{seed0 + req.images - 1})")
    for family in families:
        scores, cm = score(model, range(seed0, seed0 + req.images), req.size, family, req.min_confidence, views=views)
        total = cm if total is None else total + cm
        rows[family] = scores.__dict__
        print(f"{family:<12}{scores.micro_f1:>9.3f}{scores.ground_unsafe_pct:>17.2f}", flush=True)
    assert total is not None
    pooled = metrics_from_confusion(total)
    print(f"{'pooled':<12}{pooled.micro_f1:>9.3f}   (micro-F1 over all {len(families) * req.images} renders)")
    if req.json:
        req.json.write_text(json.dumps({"styles": list(families), "min_confidence": req.min_confidence, "views": views,
                                         "images_per_family": req.images, "size_px": req.size, "seed0": seed0,
                                         "families": rows, "pooled_micro_f1": pooled.micro_f1,
                                         "pooled_metrics": pooled.as_dict()}, indent=1))
    return 0


def run_speed(req: SpeedRequest) -> int:
    """Median inference time of weights on a rendered frame (`width` x `height`); 0."""
    import statistics

    import torch

    from semcov.perception.evaluate import segmentation_metrics
    from semcov.perception.infer import DEFAULT_VIEWS, Execution, predict_mask
    from semcov.perception.model import load_weights
    from semcov.perception.render import render_scene

    torch.set_num_threads(req.threads)
    model = load_weights(req.weights)
    image, mask = render_scene(req.height, req.width, seed=req.seed, gsd_m=0.25)
    views = DEFAULT_VIEWS if req.views is None else req.views
    pred = predict_mask(model, image, views=views, run=Execution(device=req.device))  # warm-up (kernel selection for this shape)
    times = []
    for _ in range(req.repeats):
        t0 = time.perf_counter()
        pred = predict_mask(model, image, views=views, run=Execution(device=req.device))
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    print(f"{req.width}x{req.height} on {req.device} ({req.threads} threads, {views} view(s), {machine()}): median {med:.3f} s, "
          f"min {min(times):.3f} s, max {max(times):.3f} s over {req.repeats} runs; target < 1.5 s: {'yes' if med < 1.5 else 'NO'}")
    print(f"micro-F1 on this frame: {segmentation_metrics(mask, pred).micro_f1:.3f}")
    return 0


def run_confidence(req: ConfidenceRequest) -> int:
    """Per confidence threshold: unknown share, unsafe pixels and cells, ECE on held-out renders; 0."""
    import torch

    from semcov.perception.confidence import format_table, measure
    from semcov.perception.infer import DEFAULT_VIEWS
    from semcov.perception.model import load_weights

    torch.set_num_threads(req.threads)
    model = load_weights(req.weights)
    seeds = range(req.seed0, req.seed0 + req.images)
    views = DEFAULT_VIEWS if req.views is None else req.views
    doc = {}
    if req.styles is not None:
        from semcov.perception.styles import check_families

        for family in check_families(req.styles.split(",")):
            r = measure(model, seeds, req.size, style=family, views=views)
            print(format_table(r, f"{req.images} held-out {family} renders {req.size}px through the camera model"))
            doc[family] = r
    else:
        for degraded in (False, True):
            r = measure(model, seeds, req.size, degraded=degraded, views=views)
            title = f"{req.images} held-out renders {req.size}px" + (" blurred 0.7 px + JPEG 60" if degraded else " (clean)")
            print(format_table(r, title))
            doc["degraded" if degraded else "clean"] = r
    if req.json:
        req.json.write_text(json.dumps(doc, indent=1))
    return 0


def run_ood(req: OodRequest) -> int:
    """`ood`: the out-of-distribution statistics of held-out renders per style family (what sets
    `ood.UNKNOWN_KIND_SHARE_LIMIT` and `ood.KIND_ENTROPY_LIMIT`) and of any image files given."""
    import torch

    from semcov.perception.model import load_weights
    from semcov.perception.ood import KIND_ENTROPY_LIMIT, UNKNOWN_KIND_SHARE_LIMIT, measure, verdict
    from semcov.perception.segmenters import UNetSegmenter, read_aerial
    from semcov.perception.styles import FAMILIES, check_families

    torch.set_num_threads(req.threads)
    if req.images < 0:
        raise SemcovError(f"ood --images: expected 0 or more renders per family, got {req.images}")
    families = check_families(req.styles.split(",")) if req.styles else FAMILIES
    model = load_weights(req.weights)
    doc: dict = {"command": command_line(req.argv), "machine": machine(),
                 "limits": {"unknown_kind_share": UNKNOWN_KIND_SHARE_LIMIT, "mean_kind_entropy": KIND_ENTROPY_LIMIT}}
    print(f"limits: unknown kind share {UNKNOWN_KIND_SHARE_LIMIT}, mean kind entropy {KIND_ENTROPY_LIMIT} "
          "(largest and p95 per set; the class-level unknown share for comparison)")
    print(f"{'images':<34}{'n':>4}{'unknown kind max':>18}{'p95':>7}{'kind entropy max':>18}{'p95':>7}"
          f"{'unknown (classes) max':>23}{'flagged':>9}")

    def row(name: str, vals: dict) -> str:
        u, e, c = (np.asarray(vals[k], float) for k in ("unknown_kind_share", "mean_kind_entropy", "unknown_share"))
        flagged = sum(verdict({"unknown_kind_share": a, "mean_kind_entropy": b, "unknown_share": 0.0, "pixels": 1})["out_of_distribution"]
                      for a, b in zip(u, e))
        return (f"{name:<34}{len(u):>4}{u.max():>18.3f}{np.percentile(u, 95):>7.3f}{e.max():>18.3f}{np.percentile(e, 95):>7.3f}"
                f"{c.max():>23.3f}{flagged:>9}")

    if req.images > 0:
        seeds = range(req.seed0, req.seed0 + req.images)
        rows = measure(model, families, seeds, req.size, views=req.views)
        doc["families"] = {"seeds": [seeds.start, seeds.stop], "size_px": req.size, "values": rows}
        for family, r in rows.items():
            print(row(f"{family} (held-out renders)", r), flush=True)
        print(row("all families", {k: np.concatenate([r[k] for r in rows.values()]) for k in next(iter(rows.values()))}))
    seg = UNetSegmenter.from_model(model, views=2 if req.views is None else req.views) if req.files else None
    doc["files"] = {}
    for f in req.files:
        image, covered = read_aerial(f)
        assert seg is not None
        _, stats = seg.segment_with_statistics(image, covered)
        doc["files"][str(f)] = verdict(stats)
        print(row(f.name, {k: [stats[k]] for k in ("unknown_kind_share", "mean_kind_entropy", "unknown_share")}), flush=True)
    if req.json:
        req.json.write_text(json.dumps(doc, indent=1))
    return 0


def run_loso(req: LosoRequest) -> int:
    """Leave-one-style-out: one model per held-out family, its rows printed (and written to `out`); 0."""
    from semcov.perception.loso import TABLE_HEADER, LosoPlan, run
    from semcov.perception.styles import check_families

    families = check_families(req.families.split(","))
    if len(families) < 2:
        raise SemcovError(f"loso: need at least two style families, got {list(families)}")
    held = families if req.held is None else check_families(req.held.split(","))
    if not set(held) <= set(families):
        raise SemcovError(f"loso --held: {sorted(set(held) - set(families))} not among --families {list(families)}")
    if req.out is not None and req.out.suffix != ".json":
        raise SemcovError(f"loso --out: expected a .json file, got {req.out}")
    print(f"leave-one-style-out over {', '.join(families)}: {req.images} training renders and {req.steps} steps per model "
          f"({machine()}, {req.threads} threads)")
    print(TABLE_HEADER, flush=True)
    plan = LosoPlan(families=families, images=req.images, steps=req.steps, eval_images=req.eval_images, seed=req.seed,
                    threads=req.threads, weights_dir=req.out.parent if req.out is not None else None, views=req.views,
                    held_out=tuple(held))
    rows = run(plan, report=lambda line: print(line, flush=True))
    if req.out is not None:
        req.out.parent.mkdir(parents=True, exist_ok=True)
        req.out.write_text(json.dumps({"command": command_line(req.argv), "machine": machine(), "rows": rows}, indent=1))
        print(f"wrote {req.out}")
    return 0
