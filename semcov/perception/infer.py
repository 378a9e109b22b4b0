"""Tiled inference: an RGB image of any size to a pixel label mask.

The image is cut into overlapping tiles no larger than `tile` pixels (each a multiple of the
network's stride), each tile is segmented, and only its centre (the overlap trimmed) is kept, so the
result does not depend on where tiles fall except within `overlap` pixels of a tile edge. Runs on
the CPU by default; `device="auto"` takes a GPU when one is present. Inference runs on
`inference_network(model)`: batch norms folded into their convolutions and tensors in channels-last
memory order, which the CPU's convolution kernels run about twice as fast (measured with
`python -m semcov.perception speed`), with the same outputs up to float rounding.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F
from torch.nn.utils.fusion import fuse_conv_bn_eval

from semcov.core.errors import SemcovError
from semcov.perception.thresholds import DEFAULT_MIN_CONFIDENCE  # the one default, re-exported here
from semcov.perception.model import UNet

__all__ = ["DEFAULT_MIN_CONFIDENCE", "DEFAULT_VIEWS", "VIEW_FLIPS", "Execution", "image_tensor", "inference_network", "predict_mask",
           "resolve_device"]


def inference_network(model: UNet) -> UNet:
    """An eval-mode copy of `model` for inference: every convolution that a batch norm follows in a
    Sequential is folded with it into one convolution, and the weights are in channels-last memory
    order. Outputs equal the model's up to float rounding; `model` itself is not changed."""
    net = copy.deepcopy(model).eval()

    def fold(module: nn.Module) -> None:
        if isinstance(module, nn.Sequential):
            for i in range(len(module) - 1):
                conv, bn = module[i], module[i + 1]
                if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                    module[i], module[i + 1] = fuse_conv_bn_eval(conv, bn), nn.Identity()
        for child in module.children():
            fold(child)

    with torch.no_grad():
        fold(net)
    return net.to(memory_format=torch.channels_last)


def resolve_device(device: str | torch.device = "cpu") -> torch.device:
    """'cpu', 'cuda[:n]' or 'auto' (a GPU when torch sees one, else the CPU)."""
    if str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        return torch.device(device)
    except RuntimeError:
        raise SemcovError(f"segmenter.device: expected 'cpu', 'cuda' or 'auto', got {device!r}") from None


def _spans(length: int, tile: int, overlap: int, stride: int) -> list[tuple[int, int, int, int]]:
    """Tiles along one axis: (tile start, tile end, keep start, keep end) in padded coordinates."""
    n = max(1, math.ceil((length - 2 * overlap) / max(tile - 2 * overlap, 1)))
    size = math.ceil((length + 2 * overlap * (n - 1)) / n / stride) * stride
    size = max(size, stride)
    spans, keep0 = [], 0
    for i in range(n):
        start = min(i * (size - 2 * overlap), max(length - size, 0))
        keep1 = length if i == n - 1 else min(start + size - overlap, length)
        spans.append((start, start + size, keep0, keep1))
        keep0 = keep1  # contiguous: every pixel is kept from exactly one tile
    return spans


VIEW_FLIPS: dict[int, tuple[tuple[int, ...], ...]] = {
    1: ((),),
    2: ((), (2, 3)),
    4: ((), (2, 3), (3,), (2,)),
}
"""Test-time views of `predict_mask(views=N)`: the tensor dimensions (of N, C, H, W) each view flips;
flipping both H and W is the 180-degree turn."""


DEFAULT_VIEWS = 2
"""Test-time views the U-Net segmenter (`UNetSegmenter`, `segment`, `evaluate`, `confidence`, world
files) averages by default: the image and the image turned 180 degrees. On the leave-one-style-out
models of the three first families (`python -m semcov.perception evaluate --style F --weights
unet_without_F.pt --images 12 --size 384 --views N`, held-out renders through the camera model;
docs/adr/0010-uncertain-pixels-become-unknown.md) micro-F1 went 0.721 -> 0.738 (grid), 0.842 -> 0.850 (organic),
0.908 -> 0.911 (riverside) with 2 views, and 0.742 / 0.850 / 0.916 with 4. A 1920 x 1080 frame
on two cores (`python -m semcov.perception speed [--views 1]`, 2026-12-18, load 0.7-1.2): 1.03 and
1.26 s median in two runs with 2 views, 0.36 s with 1 (one view needs only the argmax of the
logits, more views a softmax per view)."""


def _calibrated_softmax(logits: torch.Tensor, temperature: float) -> torch.Tensor:
    """softmax(logits / temperature) over dim 1 of (N, C, h, w) logits, as a new tensor: the
    max-shifted exponential and one division, in place (fewer passes over the network's
    channels-last output than `torch.softmax`, to which it is equal up to float rounding)."""
    e = logits.sub(logits.amax(1, keepdim=True)).mul_(1.0 / temperature).exp_()
    return e.div_(e.sum(1, keepdim=True))


def _view_top(net: UNet, crop: torch.Tensor, flips,
              kinds=None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, torch.Tensor]:
    """(top, labels, kind, mean), top and labels (h, w): the largest mean calibrated softmax
    probability (logits / `net.temperature`) over the flipped views of `crop` (1, 3, h, w), each
    turned back before averaging, and its class index; with `kinds` (groups of output indices that
    together cover every output) `kind` is (2, h, w): the largest summed probability of a group,
    and the entropy of the groups' probabilities divided by log(number of groups) (0 certain .. 1
    uniform); None otherwise. `mean` is the (K + 1, h, w) mean calibrated probability itself."""
    total = None
    with torch.inference_mode():
        for dims in flips:
            view = crop.flip(dims) if dims else crop
            probs = _calibrated_softmax(net(view.contiguous(memory_format=torch.channels_last)).float(), net.temperature)
            probs = probs.flip(dims) if dims else probs
            total = probs if total is None else total.add_(probs)
        assert total is not None
        mean = total[0].div_(len(flips))
        kind = None
        if kinds is not None:
            g = torch.stack([mean[list(ids)].sum(0) for ids in kinds])
            h = -(g * g.clamp_min(1e-12).log()).sum(0) / math.log(len(kinds))
            kind = torch.stack([g.max(0).values, h])
        top, labels = mean.max(0)
        return top, labels, kind, mean


def image_tensor(image: np.ndarray) -> torch.Tensor:
    """(H, W, 3) uint8 RGB -> (3, H, W) float32 in [0, 1]."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise SemcovError(f"image: expected an (H, W, 3) RGB array, got shape {image.shape}")
    if image.dtype != np.uint8:
        raise SemcovError(f"image: expected 8-bit RGB (uint8), got dtype {image.dtype}")
    return torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1).float().div_(255.0)


class _CellSums:
    """Per-cell sums of per-pixel probability maps, tile by tile (`predict_mask(cell_of=...)`)."""

    def __init__(self, cell_of: np.ndarray, hw: tuple[int, int], outputs: int) -> None:
        cell_of = np.asarray(cell_of)
        if cell_of.shape != hw or not np.issubdtype(cell_of.dtype, np.integer):
            raise SemcovError(f"segmenter.cell_of: expected an integer (H, W) = {hw} map of cell indices, got "
                              f"{cell_of.shape} {cell_of.dtype}")
        self.cell_of = torch.from_numpy(cell_of.astype(np.int64))
        self.m = int(cell_of.max(initial=-1)) + 1
        self.sums = torch.zeros((outputs, self.m + 1), dtype=torch.float64)  # the last column takes the pixels left out
        self.counts = torch.zeros(self.m + 1, dtype=torch.float64)

    def add(self, probs: torch.Tensor, window: tuple[int, int, int, int]) -> None:
        """Add (C, h, w) probabilities of the image window (row0, row1, col0, col1)."""
        r0, r1, c0, c1 = window
        idx = self.cell_of[r0:r1, c0:c1].reshape(-1)
        idx = torch.where(idx < 0, self.m, idx)
        self.sums.index_add_(1, idx, probs.reshape(probs.shape[0], -1).to("cpu", torch.float64))
        self.counts.index_add_(0, idx, torch.ones(idx.numel(), dtype=torch.float64))

    def means(self) -> np.ndarray:
        """(M, C) mean probability per cell (NaN where no pixel was counted)."""
        counts = self.counts[: self.m].numpy()
        with np.errstate(invalid="ignore", divide="ignore"):
            return (self.sums[:, : self.m].numpy() / counts).T


@dataclass(frozen=True)
class Execution:
    """Where and how `predict_mask` runs the network (none of it changes the labels beyond float
    rounding, except `overlap` near tile seams).

    tile: largest tile edge in pixels; memory grows with its square.
    overlap: context pixels trimmed from each inner tile edge.
    device: 'cpu', 'cuda' or 'auto'.
    num_threads: CPU threads for torch during the call (default: leave torch's setting).
    """

    tile: int = 2048
    overlap: int = 64
    device: str | torch.device = "cpu"
    num_threads: int | None = None


@torch.inference_mode()
def predict_mask(
    model: UNet,
    image: np.ndarray,
    *,
    min_confidence: float = 0.0,
    return_confidence: bool = False,
    views: int = 1,
    kinds=None,
    cell_of: np.ndarray | None = None,
    run: Execution = Execution(),
) -> np.ndarray | tuple[np.ndarray, ...]:
    """Segment an RGB image.

    Args:
        model: a trained UNet (not modified: a folded copy, `inference_network`, runs on `run.device`).
        image: (H, W, 3) uint8 RGB, any size of at least 8 x 8 pixels.
        run: tiles, device and threads (`Execution`).
        min_confidence: pixels whose top softmax probability (over the K classes and "no terrain",
            0..1) is below this become unlabelled (-1); 0 keeps every argmax. See
            `DEFAULT_MIN_CONFIDENCE` for the measured default segmenters use.
        return_confidence: also return the (H, W) float32 top softmax probability (of the logits
            divided by the model's calibrated `temperature`, `semcov.perception.calibrate`).
        views: test-time augmentation: 1 (the image as it is), 2 (also turned 180 degrees) or 4
            (also mirrored left-right and top-bottom); the calibrated softmax probabilities of the
            views, each turned back, are averaged before the argmax and the confidence. Each view
            is one more network pass plus a softmax (`DEFAULT_VIEWS` has the times).
        kinds: groups of output indices (0..K, K = "no terrain") that together cover every
            output, e.g. `ood.TERRAIN_KINDS`: also return a (2, H, W) float32 map of, per pixel, the
            largest summed mean calibrated probability of a group and the entropy of the groups'
            probabilities over log(number of groups) (0 certain .. 1 uniform): the statistics of
            `semcov.perception.ood`.
        cell_of: optional (H, W) integer map of each pixel's cell index 0..M-1 (-1: a pixel left
            out): also return the (M, K + 1) float64 mean, over each cell's pixels, of the same
            calibrated probabilities the labels come from (every output, "no terrain" included;
            pixels below `min_confidence` included too: the cell's posterior keeps their
            uncertainty); M is the largest index given + 1, and a cell without a counted pixel
            has a row of NaN.
    Returns:
        (H, W) int16 class ids; -1 where the model sees no terrain (occlusion / background) or is
        less confident than `min_confidence`; with `return_confidence`, (labels, confidence); with
        `kinds` that map is appended: (labels, kind) or (labels, confidence, kind); with `cell_of`
        the cells' mean probabilities come last.
    """
    if not 0.0 <= min_confidence <= 1.0:
        raise SemcovError(f"segmenter.min_confidence: expected a softmax probability in 0..1, got {min_confidence}")
    if views not in VIEW_FLIPS:
        raise SemcovError(f"segmenter.views: expected 1, 2 or 4 test-time views, got {views!r}")
    x = image_tensor(image)
    _, h, w = x.shape
    if h < 8 or w < 8:
        raise SemcovError(f"image: expected at least 8x8 pixels, got {h}x{w}")
    tile, overlap = run.tile, run.overlap
    if tile < 64 or overlap < 0 or 2 * overlap >= tile:
        raise SemcovError(f"segmenter: need tile >= 64 and 0 <= 2*overlap < tile, got tile={tile} overlap={overlap}")
    dev = resolve_device(run.device)
    net = inference_network(model).to(dev)
    old_threads = torch.get_num_threads()
    if run.num_threads:
        torch.set_num_threads(run.num_threads)
    try:
        stride = net.stride
        ph, pw = max(h, stride), max(w, stride)
        rows, cols = _spans(ph, tile, overlap, stride), _spans(pw, tile, overlap, stride)
        th, tw = rows[0][1] - rows[0][0], cols[0][1] - cols[0][0]
        pad_h, pad_w = max(th - h, 0), max(tw - w, 0)
        if pad_h or pad_w:
            mode = "reflect" if pad_h < h and pad_w < w else "replicate"
            x = F.pad(x[None], (0, pad_w, 0, pad_h), mode=mode)[0]
        out = torch.empty((h, w), dtype=torch.int16)
        want_conf = min_confidence > 0 or return_confidence
        conf = torch.empty((h, w) if want_conf else (0, 0), dtype=torch.float32)
        if kinds is not None:
            covered_outputs = sorted(i for ids in kinds for i in ids)
            if covered_outputs != list(range(net.config.num_classes + 1)):
                raise SemcovError(f"segmenter: kinds must split the outputs 0..{net.config.num_classes} once each, got {kinds}")
        ent = torch.empty((2, h, w) if kinds is not None else (0, 0), dtype=torch.float32)
        no_terrain = net.config.num_classes
        cells = _CellSums(cell_of, (h, w), no_terrain + 1) if cell_of is not None else None
        for r0, r1, k0, k1 in rows:
            for c0, c1, q0, q1 in cols:
                crop = x[None, :, r0:r1, c0:c1].to(dev)
                e = None
                if views == 1 and not want_conf and kinds is None and cells is None:  # the argmax of the logits is the argmax of the softmax
                    with torch.inference_mode():
                        labels, p = net(crop.contiguous(memory_format=torch.channels_last))[0].argmax(0), None
                else:
                    top, labels, e, mean = _view_top(net, crop, VIEW_FLIPS[views], kinds=kinds)
                    p = top.to("cpu") if want_conf else None
                labels = labels.to("cpu", torch.int16)
                k1c, q1c = min(k1, h), min(q1, w)
                if k1c > k0 and q1c > q0:
                    out[k0:k1c, q0:q1c] = labels[k0 - r0 : k1c - r0, q0 - c0 : q1c - c0]
                    if p is not None:
                        conf[k0:k1c, q0:q1c] = p[k0 - r0 : k1c - r0, q0 - c0 : q1c - c0]
                    if e is not None:
                        ent[:, k0:k1c, q0:q1c] = e.to("cpu")[:, k0 - r0 : k1c - r0, q0 - c0 : q1c - c0]
                    if cells is not None:
                        cells.add(mean[:, k0 - r0 : k1c - r0, q0 - c0 : q1c - c0], (k0, k1c, q0, q1c))
        out[out == no_terrain] = -1
        if min_confidence > 0:
            out[conf < min_confidence] = -1
        result = (out.numpy(),) + ((conf.numpy(),) if return_confidence else ()) + ((ent.numpy(),) if kinds is not None else ())
        result += (cells.means(),) if cells is not None else ()
        return result if len(result) > 1 else result[0]
    finally:
        torch.set_num_threads(old_threads)
