"""python -m semcov.perception {train, evaluate, render, segment, convert} ...

  train     render a training set, train the U-Net on the CPU, evaluate it on held-out renders and
            write the weights with a provenance JSON (command, seed, data, metrics)
  evaluate  pixel precision / recall / micro-F1 / per-class IoU of weights on held-out renders
  render    write rendered images and their label masks (PNG) to a folder
  segment   segment an image file into a label mask PNG
  speed     median inference time of the shipped U-Net on a rendered 1920 x 1080 frame
  convert   map a RescueNet / FloodNet / satellite label mask onto the 10-class taxonomy

Exit statuses as for the `semcov` command (semcov/cli.py): 0 success, 2 bad input (SemcovError),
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

from semcov.errors import SemcovError


def _machine() -> str:
    return f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}"


def evaluate_model(model, seeds, size: int = 384, device: str = "cpu", progress: bool = False, gsd_m: float | None = None):
    """Render the held-out samples `seeds`, segment each, and return (SegmentationMetrics, seconds per image).

    With `gsd_m` the scenes use the scene generator's default densities rendered at that ground
    sampling distance (metres per pixel) instead of the sampled training-style settings.
    """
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
        image, mask = render_sample(s, size) if gsd_m is None else render_scene(size, size, seed=s, gsd_m=gsd_m)
        t0 = time.perf_counter()
        pred = predict_mask(model, image, device=device)
        elapsed += time.perf_counter() - t0
        c = confusion(mask, pred)
        cm = c if cm is None else cm + c
    if cm is None:
        raise SemcovError("evaluate: no held-out images (--images must be at least 1)")
    return metrics_from_confusion(cm), elapsed / len(seeds)


def _train(args: argparse.Namespace) -> int:
    import torch

    from semcov.perception.data import TEST_SEED0, TRAIN_SEED0, SampleRanges, render_set
    from semcov.perception.evaluate import PAPER_METRICS, format_metrics
    from semcov.perception.model import save_weights
    from semcov.perception.train import TrainConfig, train_model

    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    seeds = range(TRAIN_SEED0 + args.seed * 100_000, TRAIN_SEED0 + args.seed * 100_000 + args.images)
    images, masks = render_set(seeds, args.size, progress=True)
    render_s = time.perf_counter() - t0
    cfg = TrainConfig(steps=args.steps, batch=args.batch, crop=args.crop, lr=args.lr, seed=args.seed,
                      threads=args.threads, max_seconds=60 * args.max_minutes)
    print(f"rendered {len(images)} images {args.size}x{args.size} in {render_s:.0f} s; training {cfg.steps} steps")
    model, losses, summary = train_model(images, masks, cfg, report=lambda step, loss: print(f"step {step:5d}  loss {loss:.4f}", flush=True))
    print(f"trained {summary['steps_run']} steps in {summary['seconds']:.0f} s")
    test_seeds = range(TEST_SEED0, TEST_SEED0 + args.eval_images)
    metrics, per_image = evaluate_model(model, test_seeds, args.eval_size, progress=True)
    print(format_metrics(metrics))
    provenance = {
        "command": "python -m semcov.perception " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if args.argv is None
        else "python -m semcov.perception " + " ".join(shlex.quote(a) for a in args.argv),
        "seed": args.seed,
        "data": {
            "generator": "semcov.perception.data.render_sample (semcov.scenes.generate_mask + semcov.perception.render)",
            "train_seeds": [seeds.start, seeds.stop],
            "train_size_px": args.size,
            "test_seeds": [test_seeds.start, test_seeds.stop],
            "test_size_px": args.eval_size,
            "sample_ranges": {k: list(v) for k, v in SampleRanges().__dict__.items()},
        },
        "train": {**cfg.__dict__, **summary, "final_loss_mean_100": float(np.mean(losses[-100:]))},
        "metrics_heldout": metrics.as_dict(),
        "paper_metrics_real_data": PAPER_METRICS,
        "seconds_per_eval_image": per_image,
        "torch": torch.__version__,
        "machine": _machine(),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    save_weights(model, args.out, provenance)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.2f} MB) and {args.out.with_suffix('.json')}")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    import torch

    from semcov.perception.data import TEST_SEED0
    from semcov.perception.evaluate import format_metrics
    from semcov.perception.model import load_weights

    torch.set_num_threads(args.threads)
    model = load_weights(args.weights)
    seed0 = TEST_SEED0 if args.seed0 is None else args.seed0
    seeds = range(seed0, seed0 + args.images)
    metrics, per_image = evaluate_model(model, seeds, args.size, device=args.device, progress=True, gsd_m=args.gsd)
    what = f"{args.images} renders {args.size}px" + (f" @{args.gsd} m/px" if args.gsd else "")
    print(format_metrics(metrics, what))
    print(f"inference {per_image:.3f} s per {args.size}x{args.size} image ({_machine()}, {args.threads} threads)")
    if args.json:
        args.json.write_text(json.dumps({"metrics": metrics.as_dict(), "seconds_per_image": per_image}, indent=1))
    return 0


def _render(args: argparse.Namespace) -> int:
    import cv2

    from semcov.perception.data import render_sample

    args.out.mkdir(parents=True, exist_ok=True)
    for s in range(args.seed0, args.seed0 + args.images):
        image, mask = render_sample(s, (args.height, args.width))
        cv2.imwrite(str(args.out / f"scene_{s}.png"), image[:, :, ::-1])
        cv2.imwrite(str(args.out / f"scene_{s}_mask.png"), np.where(mask < 0, 255, mask).astype(np.uint8))
    print(f"wrote {args.images} image/mask pairs to {args.out} (mask PNG: class id, 255 unlabelled)")
    return 0


def _segment(args: argparse.Namespace) -> int:
    import cv2

    from semcov.perception.segmenters import get_segmenter, read_image

    image = read_image(args.image)
    seg = get_segmenter(args.segmenter, weights=args.weights, device=args.device)
    t0 = time.perf_counter()
    mask = seg.segment(image)
    dt = time.perf_counter() - t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), np.where(mask < 0, 255, mask).astype(np.uint8))
    print(f"segmented {args.image} ({image.shape[1]}x{image.shape[0]}) in {dt:.3f} s -> {args.out}")
    return 0


def _speed(args: argparse.Namespace) -> int:
    import statistics

    import torch

    from semcov.perception.evaluate import segmentation_metrics
    from semcov.perception.infer import predict_mask
    from semcov.perception.model import load_weights
    from semcov.perception.render import render_scene

    torch.set_num_threads(args.threads)
    model = load_weights(args.weights)
    image, mask = render_scene(args.height, args.width, seed=args.seed, gsd_m=0.25)
    pred = predict_mask(model, image, device=args.device)  # warm-up (kernel selection for this shape)
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        pred = predict_mask(model, image, device=args.device)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    print(f"{args.width}x{args.height} on {args.device} ({args.threads} threads, {_machine()}): median {med:.3f} s, "
          f"min {min(times):.3f} s, max {max(times):.3f} s over {args.repeats} runs; target < 2 s: {'yes' if med < 2 else 'NO'}")
    print(f"micro-F1 on this frame: {segmentation_metrics(mask, pred).micro_f1:.3f}")
    return 0


def _convert(args: argparse.Namespace) -> int:
    from semcov.perception.convert import convert_file

    n = convert_file(args.dataset, args.src, args.out, labels=args.labels)
    print(f"converted {n} mask(s) from {args.dataset} into {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from semcov.perception.model import DEFAULT_WEIGHTS

    p = argparse.ArgumentParser(prog="python -m semcov.perception", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train", help="train the U-Net on rendered scenes")
    t.add_argument("--images", type=int, default=320, help="training images to render (default 320)")
    t.add_argument("--size", type=int, default=256, help="training image edge in pixels (default 256)")
    t.add_argument("--crop", type=int, default=128)
    t.add_argument("--batch", type=int, default=16)
    t.add_argument("--steps", type=int, default=2500)
    t.add_argument("--lr", type=float, default=3e-3)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--threads", type=int, default=2)
    t.add_argument("--max-minutes", type=float, default=10.0, help="stop training after this long")
    t.add_argument("--eval-images", type=int, default=24)
    t.add_argument("--eval-size", type=int, default=384)
    t.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS)
    e = sub.add_parser("evaluate", help="score weights on held-out renders")
    e.add_argument("--weights", type=Path, default=None)
    e.add_argument("--images", type=int, default=48)
    e.add_argument("--size", type=int, default=512)
    e.add_argument("--seed0", type=int, default=None, help="first held-out seed (default the test range)")
    e.add_argument("--gsd", type=float, default=None, help="default-density scenes at this m/px (default: sampled settings)")
    e.add_argument("--device", default="cpu")
    e.add_argument("--threads", type=int, default=2)
    e.add_argument("--json", type=Path, default=None)
    r = sub.add_parser("render", help="write rendered images and label masks")
    r.add_argument("out", type=Path)
    r.add_argument("--images", type=int, default=4)
    r.add_argument("--height", type=int, default=512)
    r.add_argument("--width", type=int, default=512)
    r.add_argument("--seed0", type=int, default=2_000_000)
    s = sub.add_parser("segment", help="segment an image into a label mask PNG")
    s.add_argument("image", type=Path)
    s.add_argument("out", type=Path)
    s.add_argument("--segmenter", default="unet", help="unet | yolo")
    s.add_argument("--weights", type=Path, default=None)
    s.add_argument("--device", default="cpu")
    v = sub.add_parser("speed", help="time inference on a 1920x1080 frame")
    v.add_argument("--width", type=int, default=1920)
    v.add_argument("--height", type=int, default=1080)
    v.add_argument("--repeats", type=int, default=5)
    v.add_argument("--seed", type=int, default=5_000_000)
    v.add_argument("--weights", type=Path, default=None)
    v.add_argument("--device", default="cpu")
    v.add_argument("--threads", type=int, default=2)
    c = sub.add_parser("convert", help="map a source dataset's label masks onto the taxonomy")
    c.add_argument("dataset", help="rescuenet | floodnet | satellite")
    c.add_argument("src", type=Path, help="a label mask image or a folder of them")
    c.add_argument("out", type=Path, help="output file or folder (PNG: class id, 255 ignored)")
    c.add_argument("--labels", type=Path, default=None, help="JSON {source label name or id: class id or null}")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        return {"train": _train, "evaluate": _evaluate, "render": _render, "segment": _segment, "speed": _speed, "convert": _convert}[args.cmd](args)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
