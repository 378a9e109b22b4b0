"""Adapter for ultralytics YOLO segmentation models (the reference paper's model family).

Optional extra, outside the default install: `ultralytics` pulls its own torch / torchvision build,
so it lives in a separate virtual environment (`make test-yolo` builds `.venv-yolo` from
`requirements-yolo.txt`). Offline it needs YOLO_OFFLINE=1, YOLO_AUTOINSTALL=0 and a TTF font at
$YOLO_CONFIG_DIR/Ultralytics/Arial.ttf; a `yolo11n-seg.yaml` model trains from scratch without
downloading weights.

- `YoloSegmenter(weights)`: a user's YOLO-seg `.pt` weights -> label mask. Instances are painted
  in increasing confidence (the most confident instance wins where they overlap); pixels no
  instance covers are unlabelled (-1). `class_map` maps the model's class indices to taxonomy ids
  (default: identity, indices outside the taxonomy are dropped).
- `mask_to_instances` / `export_dataset`: rendered scenes as a YOLO segmentation dataset
  (one polygon per connected region of a class), for training such a model on project data.
- `python -m semcov.perception.yolo selftest --out DIR`: export, train one short epoch on the CPU,
  segment a held-out render through the adapter and aggregate it into a grid; and convert an
  ultralytics `Results` holding the truth regions through the same code (`mask_from_result`), which
  must reproduce the truth grid (exit 1 otherwise) whatever the briefly trained model finds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.taxonomy import DEFAULT_CLASSES

INSTALL_HINT = (
    "segmenter 'yolo' needs the optional ultralytics extra in its own environment: "
    "python3.11 -m venv .venv-yolo && .venv-yolo/bin/pip install -r requirements-yolo.txt (see `make test-yolo`)"
)


def compose_instances(
    masks: np.ndarray, classes: np.ndarray, confidences: np.ndarray, class_map: dict[int, int] | None = None,
    num_classes: int = 10,
) -> np.ndarray:
    """Paint instance masks (N, H, W) into one (H, W) int16 label mask, least confident first.

    Args:
        masks: (N, H, W) bool or float (> 0.5 is inside) instance masks at image resolution.
        classes: (N,) model class indices; confidences: (N,) scores.
        class_map: model class index -> taxonomy class id (identity when None); unmapped indices,
            and ids outside 0..num_classes-1, are dropped.
    """
    masks = np.asarray(masks)
    if masks.ndim != 3:
        raise SemcovError(f"yolo: expected (N, H, W) instance masks, got shape {masks.shape}")
    out = np.full(masks.shape[1:], -1, dtype=np.int16)
    for i in np.argsort(np.asarray(confidences), kind="stable"):
        k = int(classes[i])
        cls = class_map.get(k) if class_map is not None else k
        if cls is None or not 0 <= cls < num_classes:
            continue
        out[masks[i] > 0.5] = cls
    return out


class YoloSegmenter:
    """A user's ultralytics YOLO segmentation weights as a semcov segmenter."""

    name = "yolo"

    def __init__(self, weights: str | Path, device: str = "cpu", class_map: dict[int, int] | None = None,
                 conf: float = 0.25, imgsz: int | None = None):
        try:
            from ultralytics import YOLO
        except ImportError:
            raise SemcovError(INSTALL_HINT) from None
        if not Path(weights).is_file():
            raise SemcovError(f"segmenter.weights: YOLO weights file {weights} not found")
        self.model = YOLO(str(weights))
        self.device = "cpu" if device == "auto" else device
        self.class_map = {int(k): int(v) for k, v in class_map.items()} if class_map else None
        self.conf, self.imgsz = conf, imgsz

    def segment(self, image: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 RGB -> (H, W) int16 class ids, -1 where no instance was found."""
        kw = {"imgsz": self.imgsz} if self.imgsz else {}
        result = self.model.predict(np.ascontiguousarray(image[:, :, ::-1]), conf=self.conf, device=self.device,
                                    retina_masks=True, verbose=False, **kw)[0]
        return mask_from_result(result, image.shape[:2], self.class_map)


def mask_from_result(result, shape: tuple[int, int], class_map: dict[int, int] | None = None) -> np.ndarray:
    """An ultralytics `Results` (one image) -> (H, W) int16 label mask of size `shape`."""
    if result.masks is None or len(result.masks) == 0:
        return np.full(shape, -1, dtype=np.int16)
    masks = result.masks.data.cpu().numpy().astype(np.float32)
    if masks.shape[1:] != tuple(shape):
        masks = np.stack([cv2.resize(m, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR) for m in masks])
    return compose_instances(masks, result.boxes.cls.cpu().numpy(), result.boxes.conf.cpu().numpy(), class_map)


def results_from_mask(image: np.ndarray, mask: np.ndarray):
    """Build an ultralytics `Results` holding the mask's regions as instances (confidence 1), as a
    trained model would return them; used to check the adapter's conversion independently of how
    well a briefly trained model segments."""
    import torch
    from ultralytics.engine.results import Results

    inst_masks, boxes = [], []
    for cls, poly in mask_to_instances(mask):
        canvas = np.zeros(mask.shape, np.uint8)
        cv2.fillPoly(canvas, [np.round(poly * [mask.shape[1], mask.shape[0]]).astype(np.int32)], 1)
        ys, xs = np.nonzero(canvas)
        if len(ys) == 0:
            continue
        area = len(ys)
        inst_masks.append(canvas)
        boxes.append([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1, 1.0 - 1e-7 * area, cls])  # small regions on top
    names = {c.id: c.name for c in DEFAULT_CLASSES}
    return Results(image[:, :, ::-1].copy(), path="roundtrip", names=names,
                   boxes=torch.tensor(boxes, dtype=torch.float32), masks=torch.tensor(np.stack(inst_masks), dtype=torch.float32))


def mask_to_instances(mask: np.ndarray, min_area_px: int = 6) -> list[tuple[int, np.ndarray]]:
    """One (class id, (P, 2) polygon in normalised x, y) per connected region of each class.

    Outer contours only (holes are filled), simplified to within one pixel; regions smaller than
    `min_area_px` are dropped.
    """
    h, w = mask.shape
    out = []
    for cls in np.unique(mask):
        if cls < 0:
            continue
        contours, _ = cv2.findContours((mask == cls).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        for c in contours:
            if cv2.contourArea(c) < min_area_px:
                continue
            poly = cv2.approxPolyDP(c, 1.0, True).reshape(-1, 2).astype(np.float64)
            if len(poly) < 3:
                continue
            out.append((int(cls), poly / np.array([w, h], dtype=np.float64)))
    return out


def export_dataset(root: Path, n_train: int = 32, n_val: int = 8, size: int = 256, seed0: int = 4_000_000) -> Path:
    """Render a YOLO segmentation dataset under `root`; returns the data.yaml path."""
    from semcov.perception.data import render_sample

    for split, seeds in (("train", range(seed0, seed0 + n_train)), ("val", range(seed0 + n_train, seed0 + n_train + n_val))):
        (root / "images" / split).mkdir(parents=True, exist_ok=True)
        (root / "labels" / split).mkdir(parents=True, exist_ok=True)
        for s in seeds:
            image, mask = render_sample(s, size)
            cv2.imwrite(str(root / "images" / split / f"{s}.png"), image[:, :, ::-1])
            lines = [f"{c} " + " ".join(f"{v:.5f}" for v in poly.ravel()) for c, poly in mask_to_instances(mask)]
            (root / "labels" / split / f"{s}.txt").write_text("\n".join(lines) + ("\n" if lines else ""))
    names = "\n".join(f"  {c.id}: {c.name}" for c in DEFAULT_CLASSES)
    data = root / "data.yaml"
    data.write_text(f"path: {root.resolve()}\ntrain: images/train\nval: images/val\nnames:\n{names}\n")
    return data


def selftest(out: Path, epochs: int = 1, n_train: int = 32, size: int = 256, threads: int = 2) -> dict:
    """Export rendered data, train yolo11n-seg from scratch briefly, segment through the adapter."""
    import torch
    from ultralytics import YOLO

    from semcov.core.grid import grid_from_mask
    from semcov.perception.data import TEST_SEED0, render_sample
    from semcov.perception.evaluate import segmentation_metrics

    torch.set_num_threads(threads)
    t0 = time.perf_counter()
    data = export_dataset(out / "data", n_train=n_train, n_val=max(2, n_train // 4), size=size)
    model = YOLO("yolo11n-seg.yaml")
    model.train(data=str(data), epochs=epochs, imgsz=size, batch=8, workers=0, device="cpu", project=str(out.resolve()),
                name="train", exist_ok=True, plots=False, amp=False, pretrained=False, verbose=False, seed=0)
    train_s = time.perf_counter() - t0
    weights = out / "train" / "weights" / "last.pt"
    seg = YoloSegmenter(weights, conf=0.001)
    image, truth = render_sample(TEST_SEED0 + 900, size)
    t1 = time.perf_counter()
    pred = seg.segment(image)
    seg_s = time.perf_counter() - t1
    grid, truth_grid = grid_from_mask(pred, 16, 16), grid_from_mask(truth, 16, 16)
    known = truth_grid.known
    # the conversion itself, on a Results object holding the truth regions as instances
    round_trip = mask_from_result(results_from_mask(image, truth), truth.shape)
    rt_grid = grid_from_mask(round_trip, 16, 16)
    report = {
        "ultralytics_weights": str(weights),
        "epochs": epochs,
        "train_images": n_train,
        "train_seconds": train_s,
        "segment_seconds": seg_s,
        "trained_model": {
            "labelled_pixel_share": float((pred >= 0).mean()),
            "grid_known_cells": int(grid.known.sum()),
            "cell_agreement_known": float((grid.classes == truth_grid.classes)[known].mean()),
            "pixel_micro_f1": segmentation_metrics(truth, pred).micro_f1,
        },
        "results_round_trip": {
            "pixel_micro_f1": segmentation_metrics(truth, round_trip).micro_f1,
            "cell_agreement_known": float((rt_grid.classes == truth_grid.classes)[known].mean()),
        },
        "grid_shape": list(grid.shape),
        "torch": torch.__version__,
    }
    (out / "selftest.json").write_text(json.dumps(report, indent=1))
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m semcov.perception.yolo")
    sub = parser.add_subparsers(dest="cmd", required=True)
    st = sub.add_parser("selftest", help="short YOLO training on rendered data, then segment through the adapter")
    st.add_argument("--out", type=Path, default=Path("out/yolo"))
    st.add_argument("--epochs", type=int, default=1)
    st.add_argument("--images", type=int, default=32)
    st.add_argument("--size", type=int, default=256)
    ex = sub.add_parser("export", help="write rendered scenes as a YOLO segmentation dataset")
    ex.add_argument("out", type=Path)
    ex.add_argument("--images", type=int, default=200)
    ex.add_argument("--val", type=int, default=40)
    ex.add_argument("--size", type=int, default=512)
    args = parser.parse_args(argv)
    try:
        if args.cmd == "export":
            print(f"wrote {export_dataset(args.out, args.images, args.val, args.size)}")
            return 0
        try:
            import ultralytics  # noqa: F401
        except ImportError:
            raise SemcovError(INSTALL_HINT) from None
        report = selftest(args.out, args.epochs, args.images, args.size)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(report, indent=1))
    rt, tm = report["results_round_trip"], report["trained_model"]
    ok = rt["cell_agreement_known"] >= 0.9
    print(f"YOLO adapter self-test {'passed' if ok else 'FAILED'}: Results -> grid round trip agrees on "
          f"{100 * rt['cell_agreement_known']:.1f} % of cells (pixel micro-F1 {rt['pixel_micro_f1']:.3f}); the "
          f"{report['epochs']}-epoch model labelled {100 * tm['labelled_pixel_share']:.1f} % of pixels "
          f"({tm['grid_known_cells']} known cells in a {report['grid_shape'][0]}x{report['grid_shape'][1]} grid)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
