"""The `train` and `calibrate` commands as library functions: `run_train(TrainRequest(...))`
trains the U-Net on rendered scenes or a labelled folder and writes the weights with their
provenance JSON; `run_calibrate(CalibrateRequest(...))` refits a weights file's temperature.
`python -m semcov.perception train | calibrate` parses its arguments into these requests (the
fields are the command's options, documented in its `--help`); notebooks and tests can call them
directly. The optimisation itself is `semcov.perception.train`.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semcov.core.errors import SemcovError
from semcov.perception.runinfo import command_line, load_labels_arg, machine, provenance_of

CALIBRATION_SEED0 = 2_500_000  # rendered calibration images: outside the training and test seed ranges
REHEARSAL_SEED0 = 200_000
"""First seed of `train --data`'s rehearsal renders: the shipped weights' last training run drew
its renders from seeds 200000-200599 (its JSON's data.train_seeds), so rehearsal replays images
the shipped model was trained on."""

DEFAULT_TRAIN_IMAGES = 320
"""Renders to train a fresh model on when `TrainRequest.images` is None."""


@dataclass(frozen=True)
class TrainRequest:
    """The options of `python -m semcov.perception train` (its `--help` documents each)."""

    data: Path | None = None  # labelled dataset folder
    format: str = "semcov"  # what the --data masks' values mean
    labels: Path | None = None  # labels JSON for --data masks: {source id: class id 0..9 or null}
    gsd: float | None = None  # --data images' ground sampling distance in m/px
    eval_data: Path | None = None  # with --data: a held-out labelled folder to score after training
    init: Path | None = None  # start from these weights
    device: str = "cpu"  # cpu | cuda | auto
    augment: bool = False  # photometric augmentation: blur, JPEG, haze, colour, noise
    progress: bool = False  # show a progress bar
    styles: str | None = None  # comma-separated style families
    no_rehearsal: bool = False  # with --data: do not mix rendered scenes into the batches
    rehearsal_ratio: float = 1.0  # with --data: rendered crops per crop of your images in each batch
    rehearsal_images: int = 120  # with --data: rendered scenes to rehearse on
    freeze_norm_stats: bool | None = None  # keep the --init weights' batch-norm running statistics while training
    encoder_lr_scale: float = 1.0  # the encoder's learning rate as a share of --lr
    l2sp: float = 0.0  # L2-SP weight: pulls the weights towards --init
    calibration_share: float = 0.2  # with --data: share of its images held out of training to fit the temperature
    clean_water: float = 0.0  # renders: share of samples with clean blue-green water
    warp_max: float = 0.0  # renders: bend layouts by up to this many metres
    images: int | None = None  # None: DEFAULT_TRAIN_IMAGES renders, or every image of --data
    size: int = 256  # training image edge in pixels
    crop: int = 128  # training crop edge, pixels
    batch: int = 16  # crops per batch
    steps: int = 2500  # optimiser steps
    lr: float = 3e-3  # peak learning rate
    seed: int = 0  # random seed
    threads: int = 2  # CPU threads for torch
    max_minutes: float = 10.0  # stop training after this long
    eval_images: int = 24  # held-out renders scored after training
    eval_size: int = 384  # their edge, pixels
    checkpoint: Path | None = None  # write a resumable checkpoint
    checkpoint_every: int = 200  # optimiser steps between checkpoints
    resume: bool = False  # continue from --checkpoint
    out: Path | None = None  # weights file to write
    overwrite_shipped: bool = False  # allow --out to be the shipped weights file
    argv: list[str] | None = None  # the command line recorded in the provenance (default sys.argv)


@dataclass(frozen=True)
class CalibrateRequest:
    """The options of `python -m semcov.perception calibrate`."""

    weights: Path | None = None  # weights to calibrate
    data: Path | None = None  # held-out labelled folder
    format: str = "semcov"  # what the --data masks' values mean
    labels: Path | None = None  # labels JSON for --data masks
    gsd: float | None = None  # --data images' ground sampling distance in m/px
    styles: str | None = None  # renders: style families
    images: int = 24  # calibration images
    seed: int = 0  # random seed
    threads: int = 2  # CPU threads for torch
    out: Path | None = None  # calibrated weights to write
    overwrite_shipped: bool = False  # allow --out to be the shipped weights file
    argv: list[str] | None = None  # the command line recorded (default sys.argv)


@dataclass
class _TrainingSet:
    """What `run_train` trains on, and what its provenance says about it."""

    images: list
    masks: list
    doc: dict
    unlabelled: str  # TrainConfig.unlabelled
    families: tuple[str, ...] = ()
    rehearsal: tuple[list, list] | None = None
    cal_images: list = field(default_factory=list)
    cal_masks: list = field(default_factory=list)
    cal_pairs: list = field(default_factory=list)
    labels: dict | None = None


def out_path(out: Path | None, tag: str, seed: int, overwrite_shipped: bool) -> Path:
    """The weights path to write: `out`, or a new file under out/perception/ named by `tag` and
    `seed`; never the shipped file unless `overwrite_shipped`."""
    from semcov.perception.model import DEFAULT_WEIGHTS

    if out is None:
        out = Path("out") / "perception" / f"unet_{tag}_seed{seed}_{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}.pt"
    if out.suffix != ".pt":
        raise SemcovError(f"train --out: expected a .pt weights file, got {out}")
    if out.resolve() == DEFAULT_WEIGHTS.resolve() and not overwrite_shipped:
        raise SemcovError(f"train --out: {out} is the shipped weights file; choose another path "
                          "(or pass --overwrite-shipped to replace it on purpose)")
    return out


def run_train(req: TrainRequest) -> int:
    """Train, calibrate, score and write the weights of `req` (module docstring); 0 on success,
    SemcovError on bad options (checked before any work)."""
    import torch

    from semcov.perception.evaluate import PAPER_METRICS, format_metrics
    from semcov.perception.model import load_weights, save_weights
    from semcov.perception.train import TrainConfig, TrainHooks, train_model

    out = out_path(req.out, req.format if req.data is not None else "render", req.seed, req.overwrite_shipped)
    if req.resume and req.checkpoint is None:
        raise SemcovError("train --resume: name the checkpoint to continue from with --checkpoint PATH")
    if req.resume and req.checkpoint is not None and not req.checkpoint.is_file():
        raise SemcovError(f"train --resume: no checkpoint file {req.checkpoint}")
    torch.set_num_threads(req.threads)
    init = load_weights(req.init) if req.init is not None else None
    ts = _user_set(req) if req.data is not None else _rendered_set(req)
    cfg = TrainConfig(steps=req.steps, batch=req.batch, crop=req.crop, lr=req.lr, seed=req.seed,
                      threads=req.threads, max_seconds=60 * req.max_minutes, unlabelled=ts.unlabelled,
                      device=req.device, augment=req.augment, checkpoint_every=req.checkpoint_every,
                      rehearsal_ratio=req.rehearsal_ratio if ts.rehearsal is not None else 0.0,
                      freeze_norm_stats=bool(req.data is not None and req.init is not None) if req.freeze_norm_stats is None
                      else req.freeze_norm_stats, encoder_lr_scale=req.encoder_lr_scale, l2sp=req.l2sp)
    print(f"training {cfg.steps} steps" + (f" from {req.init}" if req.init else "")
          + (" (batch-norm running statistics kept: --no-freeze-norm-stats to let them move)" if cfg.freeze_norm_stats else ""))
    hooks = TrainHooks(report=lambda step, loss: print(f"step {step:5d}  loss {loss:.4f}", flush=True), progress=req.progress,
                       checkpoint=req.checkpoint, resume=req.resume)
    model, losses, summary = train_model(ts.images, ts.masks, cfg, init=init, rehearsal=ts.rehearsal, hooks=hooks)
    print(f"trained {summary['steps_run']} steps in {summary['seconds']:.0f} s")
    if summary["stopped_by_time"]:
        print(f"warning: --max-minutes {req.max_minutes:g} stopped training early: {summary['steps_run']} of "
              f"{summary['steps_planned']} planned steps done (the learning-rate schedule was compressed to fit); "
              "raise --max-minutes, or resume with --checkpoint / --resume", file=sys.stderr)
    calibration = _fit_temperature(req, model, ts)
    metrics, per_image, what = _score_trained(req, model, ts)
    if metrics is not None:
        print(format_metrics(metrics, what or ""))
    else:
        print("no --eval-data given: not evaluated (score the weights with `evaluate --data DIR --format F --weights OUT`)")
    provenance = {
        "command": command_line(req.argv),
        "seed": req.seed,
        "init": str(req.init) if req.init else None,
        "init_provenance": provenance_of(req.init) if req.init else None,
        "data": ts.doc,
        "train": {**cfg.__dict__, **summary, "final_loss_mean_100": float(np.mean(losses[-100:])) if losses else None},
        "metrics_heldout": metrics.as_dict() if metrics is not None else None,
        "calibration": calibration,
        "paper_metrics_real_data": PAPER_METRICS,
        "seconds_per_eval_image": per_image,
        "torch": torch.__version__,
        "machine": machine(),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    save_weights(model, out, provenance)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB) and {out.with_suffix('.json')}")
    return 0


def _user_set(req: TrainRequest) -> _TrainingSet:
    """The labelled folder `req.data` (less the share held out for the temperature), with the
    rendered families to rehearse unless `req.no_rehearsal`."""
    from semcov.perception.datasets import load_dataset
    from semcov.perception.styles import FAMILIES, check_families, render_family_set

    if req.no_rehearsal and req.styles is not None:
        raise SemcovError("train --styles: with --data it picks the rehearsal families; it cannot apply with --no-rehearsal")
    if req.clean_water or req.warp_max:
        raise SemcovError("train: --clean-water and --warp-max restyle grid renders; they cannot apply with --data")
    if not 0.0 <= req.calibration_share < 1.0:
        raise SemcovError(f"train --calibration-share: expected a share of the --data images in [0, 1), got {req.calibration_share}")
    assert req.data is not None
    labels = load_labels_arg(req.labels)
    images, masks, pairs = load_dataset(req.data, req.format, labels, gsd_m=req.gsd, max_images=req.images)
    ts = _TrainingSet(images, masks, {}, "ignore", labels=labels)
    n_cal = int(round(req.calibration_share * len(images)))
    if n_cal >= len(images):
        n_cal = len(images) - 1
    if n_cal > 0:  # held out of training for the temperature fit (seeded pick)
        pick = set(np.random.default_rng([req.seed, 0xCA1]).choice(len(images), n_cal, replace=False).tolist())
        ts.cal_images = [im for i, im in enumerate(images) if i in pick]
        ts.cal_masks = [m for i, m in enumerate(masks) if i in pick]
        ts.cal_pairs = [p for i, p in enumerate(pairs) if i in pick]
        ts.images = [im for i, im in enumerate(images) if i not in pick]
        ts.masks = [m for i, m in enumerate(masks) if i not in pick]
        pairs = [p for i, p in enumerate(pairs) if i not in pick]
    labelled = sum(int((m >= 0).sum()) for m in ts.masks)
    total = sum(m.size for m in ts.masks)
    print(f"read {len(ts.images) + n_cal} labelled images from {req.data} ({req.format}): {len(ts.images)} to train on, "
          f"{n_cal} held out for calibration; {labelled / max(total, 1):.1%} of the training pixels labelled, the rest ignored in the loss")
    ts.doc = {"folder": str(req.data), "format": req.format, "images": len(ts.images),
              "train_images": [str(p.image) for p in pairs],
              "calibration_images": [str(p.image) for p in ts.cal_pairs],
              "labels": str(req.labels) if req.labels else None, "gsd_m": req.gsd,
              "labelled_pixel_share": labelled / max(total, 1)}
    if not req.no_rehearsal:
        from semcov.perception.train import rehearsal_split

        families = check_families(req.styles.split(",")) if req.styles is not None else FAMILIES
        seeds = range(REHEARSAL_SEED0, REHEARSAL_SEED0 + req.rehearsal_images)
        r_images, r_masks, r_names = render_family_set(seeds, req.size, families, progress=True)
        ts.rehearsal, ts.families = (r_images, r_masks), tuple(families)
        user_crops, rendered_crops = rehearsal_split(req.batch, req.rehearsal_ratio)
        print(f"rehearsal: {len(r_images)} renders {req.size}x{req.size} of {', '.join(families)} "
              f"(seeds {seeds.start}-{seeds.stop - 1}, the shipped weights' training seeds); each batch "
              f"{user_crops} crops of your images + {rendered_crops} rendered")
        ts.doc["rehearsal"] = {"style_families": list(families), "seeds": [seeds.start, seeds.stop], "size_px": req.size,
                               "ratio_rendered_per_user_crop": req.rehearsal_ratio,
                               "crops_per_batch": {"user": user_crops, "rendered": rendered_crops},
                               "per_family": {f: r_names.count(f) for f in families}}
    else:
        print("rehearsal off (--no-rehearsal): the model may forget the looks it knew (README: fine-tuning without forgetting)")
        ts.doc["rehearsal"] = None
    return ts


def _rendered_set(req: TrainRequest) -> _TrainingSet:
    """Renders of the `req.styles` families (default grid) to train a model on."""
    from semcov.perception.data import TRAIN_SEED0, SampleRanges, render_set
    from semcov.perception.styles import check_families, render_family_set

    t0 = time.perf_counter()
    n = DEFAULT_TRAIN_IMAGES if req.images is None else req.images
    seeds = range(TRAIN_SEED0 + req.seed * 100_000, TRAIN_SEED0 + req.seed * 100_000 + n)
    families = check_families((req.styles or "grid").split(","))
    if families == ("grid",):
        stacked = render_set(seeds, req.size, progress=True, clean_water_share=req.clean_water, warp_max_m=req.warp_max)
        images, masks, names = list(stacked[0]), list(stacked[1]), ["grid"] * len(seeds)
    elif req.clean_water or req.warp_max:
        raise SemcovError("train: --clean-water and --warp-max restyle the grid family only; "
                          f"they cannot apply with --styles {req.styles}")
    else:
        images, masks, names = render_family_set(seeds, req.size, families, progress=True)
    print(f"rendered {len(images)} images {req.size}x{req.size} in {time.perf_counter() - t0:.0f} s "
          f"({', '.join(f'{f} {names.count(f)}' for f in families)})")
    doc = {
        "generator": "semcov.perception.styles.render_family (semcov.perception.layouts / semcov.maps.scenes + semcov.perception.render)",
        "style_families": list(families),
        "train_seeds": [seeds.start, seeds.stop],
        "train_size_px": req.size,
        "clean_water_share": req.clean_water,
        "warp_max_m": req.warp_max,
        "sample_ranges": {k: list(v) for k, v in SampleRanges().__dict__.items()},
    }
    return _TrainingSet(images, masks, doc, "no_terrain", families=tuple(families))


def _fit_temperature(req: TrainRequest, model, ts: _TrainingSet) -> dict[str, Any]:
    """Refit the trained model's temperature (in place) on what `ts` held out for it, and say what
    it was fitted on (the provenance's "calibration")."""
    from semcov.perception.calibrate import calibrate
    from semcov.perception.styles import render_family_set

    seeds = range(CALIBRATION_SEED0, CALIBRATION_SEED0 + 24)
    if req.data is None:  # calibrate on renders of the training families that neither training nor the test used
        cal_images, cal_masks, _ = render_family_set(seeds, req.size, ts.families, camera=True)
        calibration = calibrate(model, cal_images, cal_masks, unlabelled="no_terrain", seed=req.seed)
        calibration["data"] = f"24 calibration renders of {', '.join(ts.families)} through the camera model (seeds {CALIBRATION_SEED0}-{CALIBRATION_SEED0 + 23})"
    elif ts.cal_images:  # the user's images held out of training
        calibration = calibrate(model, ts.cal_images, ts.cal_masks, unlabelled="ignore", seed=req.seed)
        calibration["data"] = f"{len(ts.cal_images)} images of {req.data} held out of training: {', '.join(p.image.name for p in ts.cal_pairs)}"
    elif ts.rehearsal is not None:  # too few user images to hold any out: the rehearsal families' calibration renders
        cal_images, cal_masks, _ = render_family_set(seeds, req.size, ts.doc["rehearsal"]["style_families"], camera=True)
        calibration = calibrate(model, cal_images, cal_masks, unlabelled="no_terrain", seed=req.seed)
        calibration["data"] = (f"24 calibration renders of the rehearsal families through the camera model (seeds "
                               f"{CALIBRATION_SEED0}-{CALIBRATION_SEED0 + 23}): too few --data images to hold any out")
    else:
        calibration = {"temperature": float(model.temperature), "fitted": False,
                       "data": "not fitted: too few --data images to hold any out and no rehearsal renders; the temperature "
                               + (f"is that of --init {req.init}" if req.init else "is the fresh model's 1.0")
                               + " (calibrate it with `python -m semcov.perception calibrate --weights OUT --data VAL_DIR`)"}
    if calibration.get("fitted", True):
        calibration["fitted"] = True
        print(f"temperature {calibration['temperature']:.3f} (ECE {calibration['ece_before']:.3f} -> {calibration['ece_after']:.3f} "
              f"on {calibration['data']})")
    else:
        print(f"warning: {calibration['data']}", file=sys.stderr)
    return calibration


def _score_trained(req: TrainRequest, model, ts: _TrainingSet):
    """(metrics or None, seconds per image or None, what was scored or None) of the trained model:
    `req.eval_data` with --data, else held-out renders; recorded in `ts.doc`."""
    from semcov.perception.data import TEST_SEED0
    from semcov.perception.scoring import RenderOptions, evaluate_model, score_folder

    if req.data is not None:
        if req.eval_data is None:
            return None, None, None
        from semcov.perception.segmenters import UNetSegmenter
        from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE

        seg = UNetSegmenter.from_model(model, gsd_m=req.gsd, min_confidence=DEFAULT_MIN_CONFIDENCE)
        metrics, per_image, n, _ = score_folder(seg, req.eval_data, req.format, ts.labels, progress=True)
        ts.doc["eval_min_confidence"] = DEFAULT_MIN_CONFIDENCE
        ts.doc["eval_folder"] = str(req.eval_data)
        return metrics, per_image, f"{n} images of {req.eval_data}"
    test_seeds = range(TEST_SEED0, TEST_SEED0 + req.eval_images)
    metrics, per_image = evaluate_model(model, test_seeds, req.eval_size, RenderOptions(), progress=True)
    ts.doc.update({"test_seeds": [test_seeds.start, test_seeds.stop], "test_size_px": req.eval_size})
    return metrics, per_image, "held-out generated images"


def run_calibrate(req: CalibrateRequest) -> int:
    """Fit the temperature of `req.weights` on a labelled folder or renders and write the
    calibrated weights (provenance's "calibration" replaced); 0 on success."""
    import json

    import torch

    from semcov.perception.calibrate import calibrate
    from semcov.perception.model import DEFAULT_WEIGHTS, load_weights, save_weights
    from semcov.perception.styles import FAMILIES, check_families, render_family_set

    out = out_path(req.out, req.format if req.data is not None else "render", req.seed, req.overwrite_shipped)
    torch.set_num_threads(req.threads)
    model = load_weights(req.weights)
    if req.data is not None:
        from semcov.perception.datasets import load_dataset

        if req.styles is not None:
            raise SemcovError("calibrate: --styles chooses rendered calibration images; it cannot apply with --data")
        images, masks, _ = load_dataset(req.data, req.format, load_labels_arg(req.labels), gsd_m=req.gsd,
                                        max_images=req.images)
        unlabelled, what = "ignore", f"{len(images)} images of {req.data}"
    else:
        if req.labels is not None or req.gsd is not None:
            raise SemcovError("calibrate: --labels and --gsd describe a --data folder; they cannot apply to renders")
        families = check_families(req.styles.split(",") if req.styles else FAMILIES)
        images, masks, _ = render_family_set(range(CALIBRATION_SEED0, CALIBRATION_SEED0 + req.images), 256, families, camera=True)
        unlabelled, what = "no_terrain", f"{len(images)} renders of {', '.join(families)} through the camera model"
    result = calibrate(model, images, masks, unlabelled=unlabelled, seed=req.seed)
    print(f"temperature {result['temperature']:.3f} on {what} ({result['pixels']} pixels): "
          f"ECE {result['ece_before']:.3f} -> {result['ece_after']:.3f}, NLL {result['nll_before']:.3f} -> {result['nll_after']:.3f}")
    prov_path = Path(req.weights if req.weights is not None else DEFAULT_WEIGHTS).with_suffix(".json")
    provenance = json.loads(prov_path.read_text()) if prov_path.is_file() else {}
    provenance["calibration"] = {**result, "data": what, "fitted": True, "command": command_line(req.argv)}
    save_weights(model, out, provenance)
    print(f"wrote {out}")
    return 0
