"""python -m semcov.perception {train, evaluate, render, segment, speed, confidence, calibrate, loso, ood, convert} ...

  train     train the U-Net on rendered scenes (--styles: style families), or with --data DIR
            --format F on a labelled folder (optionally from --init WEIGHTS; --checkpoint /
            --resume), and write the weights with a provenance JSON (command, seed, data, metrics,
            calibration) to --out (default a new file under out/perception/; the shipped weights
            only with --overwrite-shipped). With --data, rendered scenes of every style family are
            mixed into each batch (rehearsal: one rendered crop per crop of your images; --styles
            picks the families, --no-rehearsal turns it off), a share of the folder is held out to
            re-fit the temperature, and the JSON records what the temperature was fitted on.
            Fine-tuning 30 images: --init semcov/perception/weights/unet_semcov.pt --steps 600 --lr 1e-3
  evaluate  pixel precision / recall / micro-F1 / per-class IoU of weights on held-out renders
            (--style F: a style family through the camera model), or with --data DIR --format F
            on a labelled folder, at the confidence threshold of segment and world runs (0.6;
            --min-confidence 0 for the argmax)
  render    write rendered images and their label masks (PNG) to a folder
  segment   segment an image file into a label mask PNG (--gsd m/px; --min-confidence, default 0.6:
            less confident pixels are unlabelled, 255)
  speed     median inference time of the shipped U-Net on a rendered 1920 x 1080 frame
  confidence  per softmax-confidence threshold: unknown share, unsafe pixels and cells, ECE, on
            held-out renders (how DEFAULT_MIN_CONFIDENCE was chosen; --styles for style families)
  calibrate fit the softmax temperature of weights on held-out renders or a labelled folder
  loso      leave-one-style-out: per style family, train without it and score on it
  ood       out-of-distribution statistics (share of pixels of no sure kind of terrain, mean kind
            entropy: semcov.perception.ood) of held-out renders per style family, which set the
            warning limits, and of image files
  convert   map a RescueNet / FloodNet / satellite label mask onto the 10-class taxonomy and print
            the class histogram (--labels: {source id: class id or null})

Exit statuses as for the `semcov` command (semcov/__main__.py): 0 success, 2 bad input (SemcovError),
1 anything else. No perception command plans, so none exits 3.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from semcov.core.errors import SemcovError


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}"


def evaluate_model(model, seeds, size: int = 384, device: str = "cpu", progress: bool = False, gsd_m: float | None = None,
                   water_style: str = "muddy", warp_m: float = 0.0, degrade: bool = False, views: int = 1,
                   min_confidence: float = 0.0):
    """Render the held-out samples `seeds`, segment each, and return (SegmentationMetrics, seconds per image).

    With `gsd_m` the scenes use the scene generator's default densities rendered at that ground
    sampling distance (metres per pixel) instead of the sampled training-style settings.
    `water_style`, `warp_m` (metres) and `degrade` (blur 0.7 px + JPEG 60) render styles the
    training renders never had (`render.render_scene`, `confidence.degrade`); `views` test-time
    views (`infer.predict_mask`); pixels below `min_confidence` (0..1) are unlabelled, so misses.
    """
    from semcov.perception.confidence import degrade as camera
    from semcov.perception.data import render_sample
    from semcov.perception.render import render_scene
    from semcov.perception.evaluate import confusion, metrics_from_confusion
    from semcov.perception.infer import predict_mask

    seeds = list(seeds)
    it = seeds
    if progress:
        from tqdm import tqdm

        it = tqdm(seeds, desc="evaluate", unit="img")
    cm, elapsed = None, 0.0
    for s in it:
        if gsd_m is None:
            image, mask = render_sample(s, size, water_style=water_style, warp_m=warp_m)
        else:
            image, mask = render_scene(size, size, seed=s, gsd_m=gsd_m, water_style=water_style, warp_m=warp_m)
        if degrade:
            image = camera(image, s)
        t0 = time.perf_counter()
        pred = predict_mask(model, image, device=device, views=views, min_confidence=min_confidence)
        elapsed += time.perf_counter() - t0
        c = confusion(mask, pred)
        cm = c if cm is None else cm + c
    if cm is None:
        raise SemcovError("evaluate: no held-out images (--images must be at least 1)")
    return metrics_from_confusion(cm), elapsed / len(seeds)


def _out_path(args: argparse.Namespace) -> Path:
    """The weights path to write: --out, or a new file under out/perception/; never the shipped file unasked."""
    from semcov.perception.model import DEFAULT_WEIGHTS

    out = args.out
    if out is None:
        tag = args.format if args.data is not None else "render"
        out = Path("out") / "perception" / f"unet_{tag}_seed{args.seed}_{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}.pt"
    if out.suffix != ".pt":
        raise SemcovError(f"train --out: expected a .pt weights file, got {out}")
    if out.resolve() == DEFAULT_WEIGHTS.resolve() and not args.overwrite_shipped:
        raise SemcovError(f"train --out: {out} is the shipped weights file; choose another path "
                          "(or pass --overwrite-shipped to replace it on purpose)")
    return out


def _load_labels_arg(path: Path | None):
    from semcov.perception.convert import load_labels

    return load_labels(path) if path is not None else None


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


def _command(args: argparse.Namespace) -> str:
    argv = sys.argv[1:] if args.argv is None else args.argv
    return "python -m semcov.perception " + " ".join(shlex.quote(a) for a in argv)


def _provenance_of(weights: Path) -> dict | None:
    """The provenance JSON beside a weights file (how it was made), or None when there is none."""
    path = Path(weights).with_suffix(".json")
    return json.loads(path.read_text()) if path.is_file() else None


def _train(args: argparse.Namespace) -> int:
    import torch

    from semcov.perception.data import TEST_SEED0, TRAIN_SEED0, SampleRanges, render_set
    from semcov.perception.evaluate import PAPER_METRICS, format_metrics
    from semcov.perception.styles import check_families, render_family_set
    from semcov.perception.model import load_weights, save_weights
    from semcov.perception.train import TrainConfig, train_model

    out = _out_path(args)  # checked before any work
    if args.resume and args.checkpoint is None:
        raise SemcovError("train --resume: name the checkpoint to continue from with --checkpoint PATH")
    if args.resume and not args.checkpoint.is_file():
        raise SemcovError(f"train --resume: no checkpoint file {args.checkpoint}")
    torch.set_num_threads(args.threads)
    init = load_weights(args.init) if args.init is not None else None
    t0 = time.perf_counter()
    rehearsal = None
    cal_images: list = []
    cal_masks: list = []
    cal_pairs: list = []
    if args.data is not None:
        from semcov.perception.datasets import load_dataset
        from semcov.perception.styles import FAMILIES

        if args.no_rehearsal and args.styles is not None:
            raise SemcovError("train --styles: with --data it picks the rehearsal families; it cannot apply with --no-rehearsal")
        if args.clean_water or args.warp_max:
            raise SemcovError("train: --clean-water and --warp-max restyle grid renders; they cannot apply with --data")
        if not 0.0 <= args.calibration_share < 1.0:
            raise SemcovError(f"train --calibration-share: expected a share of the --data images in [0, 1), got {args.calibration_share}")
        labels = _load_labels_arg(args.labels)
        images, masks, pairs = load_dataset(args.data, args.format, labels, gsd_m=args.gsd, max_images=args.images if args.images_given else None)
        n_cal = int(round(args.calibration_share * len(images)))
        if n_cal >= len(images):
            n_cal = len(images) - 1
        if n_cal > 0:  # held out of training for the temperature fit (seeded pick)
            pick = set(np.random.default_rng([args.seed, 0xCA1]).choice(len(images), n_cal, replace=False).tolist())
            cal_images = [im for i, im in enumerate(images) if i in pick]
            cal_masks = [m for i, m in enumerate(masks) if i in pick]
            cal_pairs = [p for i, p in enumerate(pairs) if i in pick]
            images = [im for i, im in enumerate(images) if i not in pick]
            masks = [m for i, m in enumerate(masks) if i not in pick]
            pairs = [p for i, p in enumerate(pairs) if i not in pick]
        labelled = sum(int((m >= 0).sum()) for m in masks)
        total = sum(m.size for m in masks)
        print(f"read {len(images) + n_cal} labelled images from {args.data} ({args.format}): {len(images)} to train on, "
              f"{n_cal} held out for calibration; {labelled / max(total, 1):.1%} of the training pixels labelled, the rest ignored in the loss")
        data_doc: dict = {"folder": str(args.data), "format": args.format, "images": len(images),
                          "train_images": [str(p.image) for p in pairs],
                          "calibration_images": [str(p.image) for p in cal_pairs],
                          "labels": str(args.labels) if args.labels else None, "gsd_m": args.gsd,
                          "labelled_pixel_share": labelled / max(total, 1)}
        unlabelled = "ignore"
        if not args.no_rehearsal:
            families = check_families(args.styles.split(",")) if args.styles is not None else FAMILIES
            seeds = range(REHEARSAL_SEED0, REHEARSAL_SEED0 + args.rehearsal_images)
            r_images, r_masks, r_names = render_family_set(seeds, args.size, families, progress=True)
            rehearsal = (r_images, r_masks)
            from semcov.perception.train import rehearsal_split

            user_crops, rendered_crops = rehearsal_split(args.batch, args.rehearsal_ratio)
            print(f"rehearsal: {len(r_images)} renders {args.size}x{args.size} of {', '.join(families)} "
                  f"(seeds {seeds.start}-{seeds.stop - 1}, the shipped weights' training seeds); each batch "
                  f"{user_crops} crops of your images + {rendered_crops} rendered")
            data_doc["rehearsal"] = {"style_families": list(families), "seeds": [seeds.start, seeds.stop], "size_px": args.size,
                                     "ratio_rendered_per_user_crop": args.rehearsal_ratio,
                                     "crops_per_batch": {"user": user_crops, "rendered": rendered_crops},
                                     "per_family": {f: r_names.count(f) for f in families}}
        else:
            print("rehearsal off (--no-rehearsal): the model may forget the looks it knew (README: fine-tuning without forgetting)")
            data_doc["rehearsal"] = None
    else:
        seeds = range(TRAIN_SEED0 + args.seed * 100_000, TRAIN_SEED0 + args.seed * 100_000 + args.images)
        families = check_families((args.styles or "grid").split(","))
        if families == ("grid",):
            stacked = render_set(seeds, args.size, progress=True, clean_water_share=args.clean_water, warp_max_m=args.warp_max)
            images, masks, names = list(stacked[0]), list(stacked[1]), ["grid"] * len(seeds)
        elif args.clean_water or args.warp_max:
            raise SemcovError("train: --clean-water and --warp-max restyle the grid family only; "
                              f"they cannot apply with --styles {args.styles}")
        else:
            images, masks, names = render_family_set(seeds, args.size, families, progress=True)
        print(f"rendered {len(images)} images {args.size}x{args.size} in {time.perf_counter() - t0:.0f} s "
              f"({', '.join(f'{f} {names.count(f)}' for f in families)})")
        data_doc = {
            "generator": "semcov.perception.styles.render_family (semcov.perception.layouts / semcov.maps.scenes + semcov.perception.render)",
            "style_families": list(families),
            "train_seeds": [seeds.start, seeds.stop],
            "train_size_px": args.size,
            "clean_water_share": args.clean_water,
            "warp_max_m": args.warp_max,
            "sample_ranges": {k: list(v) for k, v in SampleRanges().__dict__.items()},
        }
        unlabelled = "no_terrain"
    cfg = TrainConfig(steps=args.steps, batch=args.batch, crop=args.crop, lr=args.lr, seed=args.seed,
                      threads=args.threads, max_seconds=60 * args.max_minutes, unlabelled=unlabelled,
                      device=args.device, augment=args.augment, checkpoint_every=args.checkpoint_every,
                      rehearsal_ratio=args.rehearsal_ratio if rehearsal is not None else 0.0,
                      freeze_norm_stats=bool(args.data is not None and args.init is not None) if args.freeze_norm_stats is None
                      else args.freeze_norm_stats)
    print(f"training {cfg.steps} steps" + (f" from {args.init}" if args.init else "")
          + (" (batch-norm running statistics kept: --no-freeze-norm-stats to let them move)" if cfg.freeze_norm_stats else ""))
    model, losses, summary = train_model(images, masks, cfg, report=lambda step, loss: print(f"step {step:5d}  loss {loss:.4f}", flush=True),
                                         init=init, progress=args.progress, checkpoint=args.checkpoint, resume=args.resume,
                                         rehearsal=rehearsal)
    print(f"trained {summary['steps_run']} steps in {summary['seconds']:.0f} s")
    if summary["stopped_by_time"]:
        print(f"warning: --max-minutes {args.max_minutes:g} stopped training early: {summary['steps_run']} of "
              f"{summary['steps_planned']} planned steps done (the learning-rate schedule was compressed to fit); "
              "raise --max-minutes, or resume with --checkpoint / --resume", file=sys.stderr)
    from semcov.perception.calibrate import calibrate

    if args.data is None:  # calibrate on renders of the training families that neither training nor the test used
        cal_images, cal_masks, _ = render_family_set(range(CALIBRATION_SEED0, CALIBRATION_SEED0 + 24), args.size, families, camera=True)
        calibration = calibrate(model, cal_images, cal_masks, unlabelled="no_terrain", seed=args.seed)
        calibration["data"] = f"24 calibration renders of {', '.join(families)} through the camera model (seeds {CALIBRATION_SEED0}-{CALIBRATION_SEED0 + 23})"
    elif cal_images:  # the user's images held out of training
        calibration = calibrate(model, cal_images, cal_masks, unlabelled="ignore", seed=args.seed)
        calibration["data"] = f"{len(cal_images)} images of {args.data} held out of training: {', '.join(p.image.name for p in cal_pairs)}"
    elif rehearsal is not None:  # too few user images to hold any out: the rehearsal families' calibration renders
        cal_images, cal_masks, _ = render_family_set(range(CALIBRATION_SEED0, CALIBRATION_SEED0 + 24), args.size,
                                                     data_doc["rehearsal"]["style_families"], camera=True)
        calibration = calibrate(model, cal_images, cal_masks, unlabelled="no_terrain", seed=args.seed)
        calibration["data"] = (f"24 calibration renders of the rehearsal families through the camera model (seeds "
                               f"{CALIBRATION_SEED0}-{CALIBRATION_SEED0 + 23}): too few --data images to hold any out")
    else:
        calibration = {"temperature": float(model.temperature), "fitted": False,
                       "data": "not fitted: too few --data images to hold any out and no rehearsal renders; the temperature "
                               + (f"is that of --init {args.init}" if args.init else "is the fresh model's 1.0")
                               + " (calibrate it with `python -m semcov.perception calibrate --weights OUT --data VAL_DIR`)"}
    if calibration.get("fitted", True):
        calibration["fitted"] = True
        print(f"temperature {calibration['temperature']:.3f} (ECE {calibration['ece_before']:.3f} -> {calibration['ece_after']:.3f} "
              f"on {calibration['data']})")
    else:
        print(f"warning: {calibration['data']}", file=sys.stderr)
    if args.data is not None:
        if args.eval_data is not None:
            from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE
            from semcov.perception.segmenters import UNetSegmenter

            seg = UNetSegmenter.from_model(model, gsd_m=args.gsd, min_confidence=DEFAULT_MIN_CONFIDENCE)
            metrics, per_image, n, _ = score_folder(seg, args.eval_data, args.format, labels, progress=True)
            data_doc["eval_min_confidence"] = DEFAULT_MIN_CONFIDENCE
            what = f"{n} images of {args.eval_data}"
            data_doc["eval_folder"] = str(args.eval_data)
        else:
            metrics, per_image, what = None, None, None
    else:
        test_seeds = range(TEST_SEED0, TEST_SEED0 + args.eval_images)
        metrics, per_image = evaluate_model(model, test_seeds, args.eval_size, progress=True)
        what = "held-out generated images"
        data_doc.update({"test_seeds": [test_seeds.start, test_seeds.stop], "test_size_px": args.eval_size})
    if metrics is not None:
        print(format_metrics(metrics, what or ""))
    else:
        print("no --eval-data given: not evaluated (score the weights with `evaluate --data DIR --format F --weights OUT`)")
    provenance = {
        "command": _command(args),
        "seed": args.seed,
        "init": str(args.init) if args.init else None,
        "init_provenance": _provenance_of(args.init) if args.init else None,
        "data": data_doc,
        "train": {**cfg.__dict__, **summary, "final_loss_mean_100": float(np.mean(losses[-100:])) if losses else None},
        "metrics_heldout": metrics.as_dict() if metrics is not None else None,
        "calibration": calibration,
        "paper_metrics_real_data": PAPER_METRICS,
        "seconds_per_eval_image": per_image,
        "torch": torch.__version__,
        "machine": _machine(),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    save_weights(model, out, provenance)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB) and {out.with_suffix('.json')}")
    return 0


CALIBRATION_SEED0 = 2_500_000  # rendered calibration images: outside the training and test seed ranges
REHEARSAL_SEED0 = 200_000
"""First seed of `train --data`'s rehearsal renders: the shipped weights' last training run drew
its renders from seeds 200000-200599 (its JSON's data.train_seeds), so rehearsal replays images
the shipped model was trained on."""


def _calibrate(args: argparse.Namespace) -> int:
    import torch

    from semcov.perception.calibrate import calibrate
    from semcov.perception.model import DEFAULT_WEIGHTS, load_weights, save_weights
    from semcov.perception.styles import FAMILIES, check_families, render_family_set

    out = _out_path(args)
    torch.set_num_threads(args.threads)
    model = load_weights(args.weights)
    if args.data is not None:
        from semcov.perception.datasets import load_dataset

        if args.styles is not None:
            raise SemcovError("calibrate: --styles chooses rendered calibration images; it cannot apply with --data")
        images, masks, _ = load_dataset(args.data, args.format, _load_labels_arg(args.labels), gsd_m=args.gsd,
                                        max_images=args.images)
        unlabelled, what = "ignore", f"{len(images)} images of {args.data}"
    else:
        if args.labels is not None or args.gsd is not None:
            raise SemcovError("calibrate: --labels and --gsd describe a --data folder; they cannot apply to renders")
        families = check_families(args.styles.split(",") if args.styles else FAMILIES)
        images, masks, _ = render_family_set(range(CALIBRATION_SEED0, CALIBRATION_SEED0 + args.images), 256, families, camera=True)
        unlabelled, what = "no_terrain", f"{len(images)} renders of {', '.join(families)} through the camera model"
    result = calibrate(model, images, masks, unlabelled=unlabelled, seed=args.seed)
    print(f"temperature {result['temperature']:.3f} on {what} ({result['pixels']} pixels): "
          f"ECE {result['ece_before']:.3f} -> {result['ece_after']:.3f}, NLL {result['nll_before']:.3f} -> {result['nll_after']:.3f}")
    prov_path = Path(args.weights if args.weights is not None else DEFAULT_WEIGHTS).with_suffix(".json")
    provenance = json.loads(prov_path.read_text()) if prov_path.is_file() else {}
    provenance["calibration"] = {**result, "data": what, "fitted": True, "command": _command(args)}
    save_weights(model, out, provenance)
    print(f"wrote {out}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import torch

    from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE
    from semcov.perception.data import TEST_SEED0
    from semcov.perception.evaluate import format_metrics, unsafe_admissions
    from semcov.perception.infer import DEFAULT_VIEWS
    from semcov.perception.model import load_weights

    torch.set_num_threads(args.threads)
    if args.min_confidence is None:
        args.min_confidence = DEFAULT_MIN_CONFIDENCE
    if not 0.0 <= args.min_confidence <= 1.0:
        raise SemcovError(f"evaluate --min-confidence: expected a softmax probability in 0..1, got {args.min_confidence}")
    print(f"scoring at confidence threshold {args.min_confidence:g} (pixels below it are unlabelled and count as misses; "
          "--min-confidence 0 for the plain argmax)")
    if args.data is not None:
        from semcov.perception.segmenters import UNetSegmenter

        seg = UNetSegmenter(args.weights, device=args.device, gsd_m=args.gsd, min_confidence=args.min_confidence, views=args.views)
        metrics, per_image, n, cm = score_folder(seg, args.data, args.format, _load_labels_arg(args.labels), progress=True)
        unsafe = unsafe_admissions(cm)
        print(format_metrics(metrics, f"{n} images of {args.data.name}"))
        print("unsafe admissions (pixels a profile may not enter, predicted enterable): "
              + ", ".join(f"{k} {v:.1%}" for k, v in unsafe.items()))
        print(f"inference {per_image:.3f} s per image ({_machine()}, {args.threads} threads)")
        if args.json:
            args.json.write_text(json.dumps({"data": str(args.data), "format": args.format, "images": n,
                                             "min_confidence": seg.min_confidence, "metrics": metrics.as_dict(),
                                             "unsafe_admissions": unsafe, "seconds_per_image": per_image}, indent=1))
        return 0
    model = load_weights(args.weights)
    if args.styles is not None:
        return _evaluate_styles(args, model)
    if args.style is not None:
        from semcov.perception.loso import TEST_SEED0 as STYLE_SEED0
        from semcov.perception.loso import score

        if args.gsd or args.water != "muddy" or args.warp or args.degrade:
            raise SemcovError("evaluate --style: --gsd, --water, --warp and --degrade restyle grid renders; "
                              "a style family draws its own settings and camera model")
        seed0 = STYLE_SEED0 if args.seed0 is None else args.seed0
        scores, cm = score(model, range(seed0, seed0 + args.images), args.size, args.style, args.min_confidence,
                           views=DEFAULT_VIEWS if args.views is None else args.views)
        from semcov.perception.evaluate import metrics_from_confusion

        print(format_metrics(metrics_from_confusion(cm), f"{args.images} {args.style} renders {args.size}px through the camera model"))
        print(f"ground robot: {scores.ground_unsafe_pct:.2f} % of the pixels it may not enter predicted enterable")
        if args.json:
            args.json.write_text(json.dumps({"style": args.style, "min_confidence": args.min_confidence, "scores": scores.__dict__,
                                             "metrics": metrics_from_confusion(cm).as_dict()}, indent=1))
        return 0
    seed0 = TEST_SEED0 if args.seed0 is None else args.seed0
    seeds = range(seed0, seed0 + args.images)
    metrics, per_image = evaluate_model(model, seeds, args.size, device=args.device, progress=True, gsd_m=args.gsd,
                                        water_style=args.water, warp_m=args.warp, degrade=args.degrade,
                                        views=DEFAULT_VIEWS if args.views is None else args.views, min_confidence=args.min_confidence)
    what = f"{args.images} renders {args.size}px" + (f" @{args.gsd} m/px" if args.gsd else "")
    what += (f", {args.water} water" if args.water != "muddy" else "") + (f", warp {args.warp} m" if args.warp else "")
    what += ", blur+JPEG" if args.degrade else ""
    print(format_metrics(metrics, what))
    print(f"inference {per_image:.3f} s per {args.size}x{args.size} image ({_machine()}, {args.threads} threads)")
    if args.json:
        args.json.write_text(json.dumps({"min_confidence": args.min_confidence, "metrics": metrics.as_dict(),
                                         "seconds_per_image": per_image}, indent=1))
    return 0


def _evaluate_styles(args: argparse.Namespace, model) -> int:
    """`evaluate --styles A,B,...`: one row per family and the pooled micro-F1 over all their
    held-out renders (through the camera model), at `args.min_confidence`."""
    from semcov.perception.evaluate import metrics_from_confusion
    from semcov.perception.infer import DEFAULT_VIEWS
    from semcov.perception.loso import TEST_SEED0 as STYLE_SEED0
    from semcov.perception.loso import score
    from semcov.perception.styles import check_families

    if args.style is not None or args.gsd or args.water != "muddy" or args.warp or args.degrade:
        raise SemcovError("evaluate --styles: --style, --gsd, --water, --warp and --degrade cannot apply; "
                          "each style family draws its own settings and camera model")
    families = check_families(args.styles.split(","))
    seed0 = STYLE_SEED0 if args.seed0 is None else args.seed0
    views = DEFAULT_VIEWS if args.views is None else args.views
    total, rows = None, {}
    print(f"{'family':<12}{'micro-F1':>9}{'ground unsafe %':>17}   ({args.images} renders {args.size}px each, seeds {seed0}-{seed0 + args.images - 1})")
    for family in families:
        scores, cm = score(model, range(seed0, seed0 + args.images), args.size, family, args.min_confidence, views=views)
        total = cm if total is None else total + cm
        rows[family] = scores.__dict__
        print(f"{family:<12}{scores.micro_f1:>9.3f}{scores.ground_unsafe_pct:>17.2f}", flush=True)
    assert total is not None
    pooled = metrics_from_confusion(total)
    print(f"{'pooled':<12}{pooled.micro_f1:>9.3f}   (micro-F1 over all {len(families) * args.images} renders)")
    if args.json:
        args.json.write_text(json.dumps({"styles": list(families), "min_confidence": args.min_confidence, "views": views,
                                         "images_per_family": args.images, "size_px": args.size, "seed0": seed0,
                                         "families": rows, "pooled_micro_f1": pooled.micro_f1,
                                         "pooled_metrics": pooled.as_dict()}, indent=1))
    return 0


def _render(args: argparse.Namespace) -> int:
    import cv2

    from semcov.perception.data import render_sample
    from semcov.perception.looks import render_look
    from semcov.perception.styles import render_family

    if args.style is not None and args.look is not None:
        raise SemcovError("render: --style and --look each choose what to draw; give one")
    if args.images < 1:
        raise SemcovError(f"render --images: expected at least 1, got {args.images}")
    args.out.mkdir(parents=True, exist_ok=True)
    for s in range(args.seed0, args.seed0 + args.images):
        if args.look is not None:
            image, mask = render_look(s, (args.height, args.width), args.look)
        elif args.style is not None:
            image, mask = render_family(s, (args.height, args.width), args.style, camera=True)
        else:
            image, mask = render_sample(s, (args.height, args.width))
        cv2.imwrite(str(args.out / f"scene_{s}.png"), image[:, :, ::-1])
        cv2.imwrite(str(args.out / f"scene_{s}_mask.png"), np.where(mask < 0, 255, mask).astype(np.uint8))
    print(f"wrote {args.images} image/mask pairs to {args.out} (mask PNG: class id, 255 unlabelled)")
    return 0


def _segment(args: argparse.Namespace) -> int:
    import cv2

    from semcov.perception.segmenters import UNetSegmenter, get_segmenter, read_aerial, refuse_grey

    image, covered = read_aerial(args.image)
    if args.segmenter == "unet":
        refuse_grey(image, f"segment {args.image}")
    if args.gsd is not None and args.segmenter != "unet":
        raise SemcovError("segment --gsd: only the unet segmenter resamples by ground sampling distance")
    if args.min_confidence is not None and args.segmenter != "unet":
        raise SemcovError("segment --min-confidence: only the unet segmenter reports a confidence")
    if args.views is not None and args.segmenter != "unet":
        raise SemcovError("segment --views: only the unet segmenter averages test-time views")
    seg = get_segmenter(args.segmenter, weights=args.weights, device=args.device, gsd_m=args.gsd, min_confidence=args.min_confidence,
                        views=args.views)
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
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), np.where(mask < 0, 255, mask).astype(np.uint8))
    print(f"segmented {args.image} ({image.shape[1]}x{image.shape[0]}) in {dt:.3f} s -> {args.out}")
    shares = label_shares(mask)
    print("pixels per class (%): " + ", ".join(f"{name} {pct:.1f}" for name, pct in shares.items() if pct > 0))
    if args.figure is not None:
        write_segmentation_figure(image, mask, args.figure, f"{args.image.name}: {seg.name}")
        print(f"figure -> {args.figure}")
    if ood_verdict is not None:
        from semcov.perception.ood import warning_line

        print(f"out-of-distribution check: {100 * ood_verdict['unknown_kind_share']:.1f} % of the pixels of no sure kind of terrain "
              f"(limit {100 * ood_verdict['unknown_kind_share_limit']:.0f} %), mean kind entropy {ood_verdict['mean_kind_entropy']:.3f} "
              f"(limit {ood_verdict['kind_entropy_limit']:.3f})")
        if ood_verdict["out_of_distribution"]:
            print(warning_line(ood_verdict, str(args.image), str(args.weights) if args.weights else None), file=sys.stderr)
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


def _speed(args: argparse.Namespace) -> int:
    import statistics

    import torch

    from semcov.perception.evaluate import segmentation_metrics
    from semcov.perception.infer import DEFAULT_VIEWS, predict_mask
    from semcov.perception.model import load_weights
    from semcov.perception.render import render_scene

    torch.set_num_threads(args.threads)
    model = load_weights(args.weights)
    image, mask = render_scene(args.height, args.width, seed=args.seed, gsd_m=0.25)
    views = DEFAULT_VIEWS if args.views is None else args.views
    pred = predict_mask(model, image, device=args.device, views=views)  # warm-up (kernel selection for this shape)
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        pred = predict_mask(model, image, device=args.device, views=views)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    print(f"{args.width}x{args.height} on {args.device} ({args.threads} threads, {views} view(s), {_machine()}): median {med:.3f} s, "
          f"min {min(times):.3f} s, max {max(times):.3f} s over {args.repeats} runs; target < 1.5 s: {'yes' if med < 1.5 else 'NO'}")
    print(f"micro-F1 on this frame: {segmentation_metrics(mask, pred).micro_f1:.3f}")
    return 0


def _confidence(args: argparse.Namespace) -> int:
    import torch

    from semcov.perception.confidence import format_table, measure
    from semcov.perception.infer import DEFAULT_VIEWS
    from semcov.perception.model import load_weights

    torch.set_num_threads(args.threads)
    model = load_weights(args.weights)
    seeds = range(args.seed0, args.seed0 + args.images)
    views = DEFAULT_VIEWS if args.views is None else args.views
    doc = {}
    if args.styles is not None:
        from semcov.perception.styles import check_families

        for family in check_families(args.styles.split(",")):
            r = measure(model, seeds, args.size, style=family, views=views)
            print(format_table(r, f"{args.images} held-out {family} renders {args.size}px through the camera model"))
            doc[family] = r
    else:
        for degraded in (False, True):
            r = measure(model, seeds, args.size, degraded=degraded, views=views)
            title = f"{args.images} held-out renders {args.size}px" + (" blurred 0.7 px + JPEG 60" if degraded else " (clean)")
            print(format_table(r, title))
            doc["degraded" if degraded else "clean"] = r
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1))
    return 0


def _ood(args: argparse.Namespace) -> int:
    """`ood`: the out-of-distribution statistics of held-out renders per style family (what sets
    `ood.UNKNOWN_KIND_SHARE_LIMIT` and `ood.KIND_ENTROPY_LIMIT`) and of any image files given."""
    import torch

    from semcov.perception.model import load_weights
    from semcov.perception.ood import KIND_ENTROPY_LIMIT, UNKNOWN_KIND_SHARE_LIMIT, measure, verdict
    from semcov.perception.segmenters import UNetSegmenter, read_aerial
    from semcov.perception.styles import FAMILIES, check_families

    torch.set_num_threads(args.threads)
    if args.images < 0:
        raise SemcovError(f"ood --images: expected 0 or more renders per family, got {args.images}")
    families = check_families(args.styles.split(",")) if args.styles else FAMILIES
    model = load_weights(args.weights)
    doc: dict = {"command": _command(args), "machine": _machine(),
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

    if args.images > 0:
        seeds = range(args.seed0, args.seed0 + args.images)
        rows = measure(model, families, seeds, args.size, views=args.views)
        doc["families"] = {"seeds": [seeds.start, seeds.stop], "size_px": args.size, "values": rows}
        for family, r in rows.items():
            print(row(f"{family} (held-out renders)", r), flush=True)
        print(row("all families", {k: np.concatenate([r[k] for r in rows.values()]) for k in next(iter(rows.values()))}))
    seg = UNetSegmenter.from_model(model, views=2 if args.views is None else args.views) if args.files else None
    doc["files"] = {}
    for f in args.files:
        image, covered = read_aerial(f)
        assert seg is not None
        _, stats = seg.segment_with_statistics(image, covered)
        doc["files"][str(f)] = verdict(stats)
        print(row(f.name, {k: [stats[k]] for k in ("unknown_kind_share", "mean_kind_entropy", "unknown_share")}), flush=True)
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1))
    return 0


def _convert(args: argparse.Namespace) -> int:
    from semcov.perception.convert import convert_file

    from semcov.perception.convert import format_histogram

    n, hist = convert_file(args.dataset, args.src, args.out, labels=args.labels)
    print(f"converted {n} mask(s) from {args.dataset} into {args.out}; class histogram:")
    print(format_histogram(hist))
    return 0


def _loso(args: argparse.Namespace) -> int:
    from semcov.perception.loso import TABLE_HEADER, run
    from semcov.perception.styles import check_families

    families = check_families(args.families.split(","))
    if len(families) < 2:
        raise SemcovError(f"loso: need at least two style families, got {list(families)}")
    held = families if args.held is None else check_families(args.held.split(","))
    if not set(held) <= set(families):
        raise SemcovError(f"loso --held: {sorted(set(held) - set(families))} not among --families {list(families)}")
    if args.out is not None and args.out.suffix != ".json":
        raise SemcovError(f"loso --out: expected a .json file, got {args.out}")
    print(f"leave-one-style-out over {', '.join(families)}: {args.images} training renders and {args.steps} steps per model "
          f"({_machine()}, {args.threads} threads)")
    print(TABLE_HEADER, flush=True)
    rows = run(families, images=args.images, steps=args.steps, eval_images=args.eval_images, seed=args.seed,
               threads=args.threads, report=lambda line: print(line, flush=True),
               weights_dir=args.out.parent if args.out is not None else None, views=args.views, held_out=held)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"command": _command(args), "machine": _machine(), "rows": rows}, indent=1))
        print(f"wrote {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE
    from semcov.perception.datasets import FORMATS
    from semcov.perception.looks import LOOKS
    from semcov.perception.styles import FAMILIES

    p = argparse.ArgumentParser(prog="python -m semcov.perception", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train the U-Net on rendered scenes or a labelled folder (--data)")
    t.add_argument("--data", type=Path, default=None, help="labelled dataset folder (semcov.perception.datasets); default: render scenes")
    t.add_argument("--format", choices=FORMATS, default="semcov", help="what the --data masks' values mean (default semcov: class ids, 255 unlabelled)")
    t.add_argument("--labels", type=Path, default=None, help="labels JSON for --data masks: {source id: class id 0..9 or null}")
    t.add_argument("--gsd", type=float, default=None, help="--data images' ground sampling distance in m/px (resampled to 0.25)")
    t.add_argument("--eval-data", type=Path, default=None, help="with --data: a held-out labelled folder to score after training")
    t.add_argument("--init", type=Path, default=None, help="start from these weights (fine-tuning); default a fresh model")
    t.add_argument("--device", default="cpu", help="cpu | cuda | auto (CUDA trains with float16 mixed precision)")
    t.add_argument("--augment", action="store_true", help="photometric augmentation: blur, JPEG, haze, colour, noise")
    t.add_argument("--progress", action="store_true", help="show a progress bar")
    t.add_argument("--styles", default=None,
                   help="comma-separated style families (" + ", ".join(FAMILIES) + "): renders to train on (default grid), "
                        "or with --data the rehearsal families mixed in (default all)")
    t.add_argument("--no-rehearsal", action="store_true",
                   help="with --data: do not mix rendered scenes into the batches (the model may forget the looks it knew)")
    t.add_argument("--rehearsal-ratio", type=float, default=1.0,
                   help="with --data: rendered crops per crop of your images in each batch (default 1: half of every batch)")
    t.add_argument("--rehearsal-images", type=int, default=120,
                   help="with --data: rendered scenes to rehearse on (default 120, drawn evenly from the --styles families)")
    t.add_argument("--freeze-norm-stats", action=argparse.BooleanOptionalAction, default=None,
                   help="keep the --init weights' batch-norm running statistics while training (default: on when "
                        "fine-tuning, --data with --init; off otherwise)")
    t.add_argument("--calibration-share", type=float, default=0.2,
                   help="with --data: share of its images held out of training to fit the temperature (default 0.2, seeded)")
    t.add_argument("--clean-water", type=float, default=0.0, help="renders: share of samples with clean blue-green water (default 0)")
    t.add_argument("--warp-max", type=float, default=0.0, help="renders: bend layouts by up to this many metres (curved roads; default 0)")
    t.add_argument("--images", type=int, default=None, help="training images to render (default 320); with --data: read at most this many")
    t.add_argument("--size", type=int, default=256, help="training image edge in pixels (default 256)")
    t.add_argument("--crop", type=int, default=128)
    t.add_argument("--batch", type=int, default=16)
    t.add_argument("--steps", type=int, default=2500,
                   help="optimiser steps (default 2500, for a fresh model); fine-tuning from --init on about 30 images: "
                        "600 (README: fine-tuning without forgetting)")
    t.add_argument("--lr", type=float, default=3e-3,
                   help="peak learning rate (default 3e-3, for a fresh model); fine-tuning from --init: 1e-3")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2)
    t.add_argument("--max-minutes", type=float, default=10.0,
                   help="stop training after this long (default 10; a warning says how many of the planned steps ran)")
    t.add_argument("--eval-images", type=int, default=24)
    t.add_argument("--eval-size", type=int, default=384)
    t.add_argument("--checkpoint", type=Path, default=None,
                   help="write a resumable checkpoint (model, optimiser, step, random state) here every --checkpoint-every steps")
    t.add_argument("--checkpoint-every", type=int, default=200)
    t.add_argument("--resume", action="store_true", help="continue from --checkpoint (same data and settings), exactly where it stopped")
    t.add_argument("--out", type=Path, default=None, help="weights file to write (default a new out/perception/unet_*.pt)")
    t.add_argument("--overwrite-shipped", action="store_true", help="allow --out to be the shipped weights file")
    e = sub.add_parser("evaluate", help="score weights on held-out renders or a labelled folder (--data)")
    e.add_argument("--weights", type=Path, default=None)
    e.add_argument("--data", type=Path, default=None, help="labelled dataset folder to score (default: held-out renders)")
    e.add_argument("--format", choices=FORMATS, default="semcov", help="what the --data masks' values mean")
    e.add_argument("--labels", type=Path, default=None, help="labels JSON for --data masks: {source id: class id 0..9 or null}")
    e.add_argument("--min-confidence", type=float, default=None,
                   help="pixels below this calibrated softmax probability count as unlabelled (misses); default "
                        f"{DEFAULT_MIN_CONFIDENCE} (confidence.DEFAULT_MIN_CONFIDENCE, as segment and world runs); 0 = argmax")
    e.add_argument("--views", type=int, choices=(1, 2, 4), default=None,
                   help="test-time views averaged: 1, 2 (also turned 180 degrees), 4 (also mirrored); default DEFAULT_VIEWS")
    e.add_argument("--images", type=int, default=48)
    e.add_argument("--size", type=int, default=512)
    e.add_argument("--seed0", type=int, default=None, help="first held-out seed (default the test range)")
    e.add_argument("--gsd", type=float, default=None,
                   help="renders: default-density scenes at this m/px (default sampled settings); --data: the images' m/px")
    e.add_argument("--water", choices=("muddy", "clean"), default="muddy", help="renders: water style (clean is out of training style)")
    e.add_argument("--warp", type=float, default=0.0, help="renders: bend the layout by this many metres (curved roads)")
    e.add_argument("--degrade", action="store_true", help="renders: blur 0.7 px and JPEG quality 60")
    e.add_argument("--style", choices=FAMILIES, default=None,
                   help="renders: held-out scenes of this style family through a seeded camera model (semcov.perception.styles)")
    e.add_argument("--styles", default=None,
                   help="renders: comma-separated style families, one row each and the pooled micro-F1 (e.g. to see forgetting)")
    e.add_argument("--device", default="cpu")
    e.add_argument("--threads", type=int, default=2)
    e.add_argument("--json", type=Path, default=None)
    cal = sub.add_parser("calibrate", help="fit the softmax temperature on held-out images (semcov.perception.calibrate)")
    cal.add_argument("--weights", type=Path, default=None, help="weights to calibrate (default the shipped file)")
    cal.add_argument("--data", type=Path, default=None, help="held-out labelled folder (default: renders of --styles)")
    cal.add_argument("--format", choices=FORMATS, default="semcov", help="what the --data masks' values mean")
    cal.add_argument("--labels", type=Path, default=None, help="labels JSON for --data masks")
    cal.add_argument("--gsd", type=float, default=None, help="--data images' ground sampling distance in m/px")
    cal.add_argument("--styles", default=None, help="renders: style families (default all)")
    cal.add_argument("--images", type=int, default=24, help="calibration images (default 24)")
    cal.add_argument("--seed", type=int, default=0)
    cal.add_argument("--threads", type=int, default=2)
    cal.add_argument("--out", type=Path, default=None, help="calibrated weights to write (default a new out/perception/unet_*.pt)")
    cal.add_argument("--overwrite-shipped", action="store_true", help="allow --out to be the shipped weights file")
    o = sub.add_parser("loso", help="leave-one-style-out: train without each style family, score on it (semcov.perception.loso)")
    o.add_argument("--families", default=",".join(FAMILIES), help="comma-separated style families (default all)")
    o.add_argument("--held", default=None, help="comma-separated families to hold out, one model each (default every family)")
    o.add_argument("--images", type=int, default=240, help="training renders per model (default 240)")
    o.add_argument("--steps", type=int, default=2000, help="optimiser steps per model (default 2000)")
    o.add_argument("--eval-images", type=int, default=16, help="held-out renders scored per family (default 16)")
    o.add_argument("--seed", type=int, default=0)
    o.add_argument("--threads", type=int, default=2)
    o.add_argument("--views", type=int, choices=(1, 2, 4), default=1, help="test-time views of the held-out scoring (default 1)")
    o.add_argument("--out", type=Path, default=None,
                   help="write the rows as JSON here, and each model beside it as unet_without_<family>.pt")
    r = sub.add_parser("render", help="write rendered images and label masks")
    r.add_argument("out", type=Path)
    r.add_argument("--images", type=int, default=4)
    r.add_argument("--height", type=int, default=512)
    r.add_argument("--width", type=int, default=512)
    r.add_argument("--seed0", type=int, default=2_000_000)
    r.add_argument("--style", choices=FAMILIES, default=None, help="scenes of this style family through the camera model")
    r.add_argument("--look", choices=LOOKS, default=None,
                   help="a look the shipped weights never saw (semcov.perception.looks), e.g. to measure fine-tuning")
    s = sub.add_parser("segment", help="segment an image into a label mask PNG")
    s.add_argument("image", type=Path)
    s.add_argument("out", type=Path)
    s.add_argument("--segmenter", default="unet", help="unet | yolo")
    s.add_argument("--weights", type=Path, default=None)
    s.add_argument("--device", default="cpu")
    s.add_argument("--gsd", type=float, default=None, help="unet: the image's ground sampling distance in m/px (resampled to 0.25)")
    s.add_argument("--min-confidence", type=float, default=None,
                   help="unet: pixels with top softmax probability below this are unlabelled (255); default "
                        f"{DEFAULT_MIN_CONFIDENCE} (confidence.DEFAULT_MIN_CONFIDENCE), 0 = argmax")
    s.add_argument("--views", type=int, choices=(1, 2, 4), default=None,
                   help="unet: test-time views averaged: 1, 2 (also turned 180 degrees), 4 (also mirrored); default DEFAULT_VIEWS")
    s.add_argument("--figure", type=Path, default=None, help="also write a PNG of the image beside its classes")
    v = sub.add_parser("speed", help="time inference on a 1920x1080 frame")
    v.add_argument("--width", type=int, default=1920)
    v.add_argument("--height", type=int, default=1080)
    v.add_argument("--repeats", type=int, default=5)
    v.add_argument("--seed", type=int, default=5_000_000)
    v.add_argument("--weights", type=Path, default=None)
    v.add_argument("--device", default="cpu")
    v.add_argument("--threads", type=int, default=2)
    v.add_argument("--views", type=int, choices=(1, 2, 4), default=None, help="test-time views (default DEFAULT_VIEWS)")
    k = sub.add_parser("confidence", help="measure the confidence threshold on held-out renders (unknown share vs unsafe pixels)")
    k.add_argument("--weights", type=Path, default=None)
    k.add_argument("--images", type=int, default=12)
    k.add_argument("--size", type=int, default=384)
    k.add_argument("--seed0", type=int, default=1_000_500, help="first held-out seed (default inside the test range)")
    k.add_argument("--styles", default=None,
                   help="comma-separated style families to measure on, through the camera model (default: grid renders clean and degraded)")
    k.add_argument("--threads", type=int, default=2)
    k.add_argument("--views", type=int, choices=(1, 2, 4), default=None, help="test-time views (default DEFAULT_VIEWS)")
    k.add_argument("--json", type=Path, default=None)
    d = sub.add_parser("ood", help="out-of-distribution statistics of held-out renders and image files (semcov.perception.ood)")
    d.add_argument("files", type=Path, nargs="*", help="image files to score too (e.g. real photographs)")
    d.add_argument("--weights", type=Path, default=None)
    d.add_argument("--styles", default=None, help="comma-separated style families (default all)")
    d.add_argument("--images", type=int, default=24, help="held-out renders per family (default 24; 0: only the files)")
    d.add_argument("--size", type=int, default=512)
    d.add_argument("--seed0", type=int, default=4_000_200, help="first held-out seed (default inside the style test range)")
    d.add_argument("--views", type=int, choices=(1, 2, 4), default=None, help="test-time views (default DEFAULT_VIEWS)")
    d.add_argument("--threads", type=int, default=2)
    d.add_argument("--json", type=Path, default=None)
    c = sub.add_parser("convert", help="map a source dataset's label masks onto the taxonomy")
    c.add_argument("dataset", help="rescuenet | floodnet | satellite")
    c.add_argument("src", type=Path, help="a label mask image or a folder of them")
    c.add_argument("out", type=Path, help="output file or folder (PNG: class id, 255 ignored)")
    c.add_argument("--labels", type=Path, default=None,
                   help='labels JSON: {source id: class id 0..9 or null}, e.g. {"0": 6} (background as open land); '
                        "or the long form with labels / names / palette sections (semcov.perception.convert)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = argv
    if args.cmd == "train":
        args.images_given = args.images is not None
        args.images = 320 if args.images is None else args.images
    try:
        return {"train": _train, "evaluate": _evaluate, "render": _render, "segment": _segment, "speed": _speed, "convert": _convert,
                "confidence": _confidence, "loso": _loso, "calibrate": _calibrate, "ood": _ood}[args.cmd](args)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
