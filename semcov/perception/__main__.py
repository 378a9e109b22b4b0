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
import dataclasses
import sys
from pathlib import Path
from typing import Any, Callable

from semcov.core.errors import SemcovError
from semcov.perception.datasets import FORMATS
from semcov.perception.imagefiles import ConvertRequest, RenderRequest, SegmentRequest, run_convert, run_render, run_segment
from semcov.perception.looks import LOOKS
from semcov.perception.scoring import (
    ConfidenceRequest,
    EvaluateRequest,
    LosoRequest,
    OodRequest,
    SpeedRequest,
    run_confidence,
    run_evaluate,
    run_loso,
    run_ood,
    run_speed,
)
from semcov.perception.styles import FAMILIES
from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE
from semcov.perception.training import CalibrateRequest, TrainRequest, run_calibrate, run_train

COMMANDS: dict[str, tuple[type, Callable[[Any], int]]] = {
    "train": (TrainRequest, run_train),
    "evaluate": (EvaluateRequest, run_evaluate),
    "render": (RenderRequest, run_render),
    "segment": (SegmentRequest, run_segment),
    "speed": (SpeedRequest, run_speed),
    "convert": (ConvertRequest, run_convert),
    "confidence": (ConfidenceRequest, run_confidence),
    "loso": (LosoRequest, run_loso),
    "calibrate": (CalibrateRequest, run_calibrate),
    "ood": (OodRequest, run_ood),
}
"""Subcommand -> (its request dataclass, the library function that runs it)."""


def _confidence_and_views(p: argparse.ArgumentParser, cut: str, prefix: str) -> None:
    """--min-confidence (what falls below it: `cut`) and --views, as evaluate and segment take them."""
    p.add_argument("--min-confidence", type=float, default=None,
                   help=f"{prefix}{cut}; default {DEFAULT_MIN_CONFIDENCE} (thresholds.DEFAULT_MIN_CONFIDENCE, as segment, "
                        "evaluate and world runs); 0 = argmax")
    p.add_argument("--views", type=int, choices=(1, 2, 4), default=None,
                   help=f"{prefix}test-time views averaged: 1, 2 (also turned 180 degrees), 4 (also mirrored); default DEFAULT_VIEWS")


def _train_parser(sub) -> None:
    """The `train` subcommand's options (`train` fields of its request)."""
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
    t.add_argument("--encoder-lr-scale", type=float, default=1.0,
                   help="the encoder's learning rate as a share of --lr (default 1; fine-tuning: 0.1 keeps what it learned "
                        "to see; README: fine-tuning without forgetting)")
    t.add_argument("--l2sp", type=float, default=0.0,
                   help="with --init: weight of 0.5 * ||w - w_init||^2 in the loss (L2-SP, default 0: off)")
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


def _evaluate_parser(sub) -> None:
    """The `evaluate` subcommand's options (`evaluate` fields of its request)."""
    e = sub.add_parser("evaluate", help="score weights on held-out renders or a labelled folder (--data)")
    e.add_argument("--weights", type=Path, default=None)
    e.add_argument("--data", type=Path, default=None, help="labelled dataset folder to score (default: held-out renders)")
    e.add_argument("--format", choices=FORMATS, default="semcov", help="what the --data masks' values mean")
    e.add_argument("--labels", type=Path, default=None, help="labels JSON for --data masks: {source id: class id 0..9 or null}")
    _confidence_and_views(e, "pixels below this calibrated softmax probability count as unlabelled (misses)", "")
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


def _calibrate_parser(sub) -> None:
    """The `calibrate` subcommand's options (`calibrate` fields of its request)."""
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


def _loso_parser(sub) -> None:
    """The `loso` subcommand's options (`loso` fields of its request)."""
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


def _render_parser(sub) -> None:
    """The `render` subcommand's options (`render` fields of its request)."""
    r = sub.add_parser("render", help="write rendered images and label masks")
    r.add_argument("out", type=Path)
    r.add_argument("--images", type=int, default=4)
    r.add_argument("--height", type=int, default=512)
    r.add_argument("--width", type=int, default=512)
    r.add_argument("--seed0", type=int, default=2_000_000)
    r.add_argument("--style", choices=FAMILIES, default=None, help="scenes of this style family through the camera model")
    r.add_argument("--look", choices=LOOKS, default=None,
                   help="a look the shipped weights never saw (semcov.perception.looks), e.g. to measure fine-tuning")


def _segment_parser(sub) -> None:
    """The `segment` subcommand's options (`segment` fields of its request)."""
    s = sub.add_parser("segment", help="segment an image into a label mask PNG")
    s.add_argument("image", type=Path)
    s.add_argument("out", type=Path)
    s.add_argument("--segmenter", default="unet", help="unet | yolo")
    s.add_argument("--weights", type=Path, default=None)
    s.add_argument("--device", default="cpu")
    s.add_argument("--gsd", type=float, default=None, help="unet: the image's ground sampling distance in m/px (resampled to 0.25)")
    _confidence_and_views(s, "pixels with top softmax probability below this are unlabelled (255)", "unet: ")
    s.add_argument("--figure", type=Path, default=None, help="also write a PNG of the image beside its classes")


def _speed_parser(sub) -> None:
    """The `speed` subcommand's options (`speed` fields of its request)."""
    v = sub.add_parser("speed", help="time inference on a 1920x1080 frame")
    v.add_argument("--width", type=int, default=1920)
    v.add_argument("--height", type=int, default=1080)
    v.add_argument("--repeats", type=int, default=5)
    v.add_argument("--seed", type=int, default=5_000_000)
    v.add_argument("--weights", type=Path, default=None)
    v.add_argument("--device", default="cpu")
    v.add_argument("--threads", type=int, default=2)
    v.add_argument("--views", type=int, choices=(1, 2, 4), default=None, help="test-time views (default DEFAULT_VIEWS)")


def _confidence_parser(sub) -> None:
    """The `confidence` subcommand's options (`confidence` fields of its request)."""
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


def _ood_parser(sub) -> None:
    """The `ood` subcommand's options (`ood` fields of its request)."""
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


def _convert_parser(sub) -> None:
    """The `convert` subcommand's options (`convert` fields of its request)."""
    c = sub.add_parser("convert", help="map a source dataset's label masks onto the taxonomy")
    c.add_argument("dataset", help="rescuenet | floodnet | satellite")
    c.add_argument("src", type=Path, help="a label mask image or a folder of them")
    c.add_argument("out", type=Path, help="output file or folder (PNG: class id, 255 ignored)")
    c.add_argument("--labels", type=Path, default=None,
                   help='labels JSON: {source id: class id 0..9 or null}, e.g. {"0": 6} (background as open land); '
                        "or the long form with labels / names / palette sections (semcov.perception.convert)")


def build_parser() -> argparse.ArgumentParser:
    """The `python -m semcov.perception` argument parser (one subparser per COMMANDS entry)."""
    p = argparse.ArgumentParser(prog="python -m semcov.perception", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    _train_parser(sub)
    _evaluate_parser(sub)
    _calibrate_parser(sub)
    _loso_parser(sub)
    _render_parser(sub)
    _segment_parser(sub)
    _speed_parser(sub)
    _confidence_parser(sub)
    _ood_parser(sub)
    _convert_parser(sub)
    return p


def request_of(args: argparse.Namespace, argv: list[str] | None = None):
    """The request dataclass of parsed arguments (`COMMANDS`); `argv` is recorded where the
    request keeps the command line."""
    make, _ = COMMANDS[args.cmd]
    fields = {k: v for k, v in vars(args).items() if k != "cmd"}
    if "argv" in {f.name for f in dataclasses.fields(make)}:
        fields["argv"] = argv
    return make(**fields)


def main(argv: list[str] | None = None) -> int:
    """Parse `argv` (default sys.argv) and run the subcommand; its exit status (module docstring)."""
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.cmd][1](request_of(args, argv))
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
