"""Training of the U-Net on rendered scenes or a user's labelled folder (CPU by default, CUDA with
mixed precision when asked; bounded in steps and minutes).

Unlabelled pixels (mask -1) are handled by `TrainConfig.unlabelled`:
- "no_terrain": taught as the model's extra "no terrain" output (rendered occlusions, which are
  genuinely not terrain);
- "ignore": left out of the loss (`ignore_index`), for datasets whose unlabelled pixels are a
  background of real terrain (RescueNet's grass / sand / soil), so the model never learns to call
  open land "no terrain".
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch.nn import functional as F

from semcov.core.errors import SemcovError
from semcov.perception.data import training_target
from semcov.perception.model import UNet, UNetConfig


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings.

    The learning rate warms up linearly over the first 5 % of training, then follows a cosine to
    1 % of `lr`. Progress is max(step / steps, elapsed / max_seconds), so on a busy machine the
    schedule still anneals fully within `max_seconds` (fewer steps are run; the count is reported).
    Without the time cap binding, training is deterministic for a seed.
    """

    steps: int = 2500
    batch: int = 16
    crop: int = 128
    lr: float = 3e-3
    weight_decay: float = 1e-4
    seed: int = 0
    threads: int = 2
    max_seconds: float = 600.0
    log_every: int = 100
    unlabelled: str = "no_terrain"  # "no_terrain" | "ignore" (module docstring)
    device: str = "cpu"  # "cpu" | "cuda" | "auto"; CUDA runs with float16 autocast
    augment: bool = False  # photometric augmentation (semcov.perception.augment) on every batch
    checkpoint_every: int = 200  # steps between checkpoints, when train_model is given a checkpoint path
    rehearsal_ratio: float = 1.0  # rendered crops per user crop in each batch, when train_model is given rehearsal data
    freeze_norm_stats: bool = False  # keep the batch norms' running statistics of `init` (fine-tuning; see train_model)
    encoder_lr_scale: float = 1.0  # the encoder's (stem and down path) learning rate as a share of `lr` (fine-tuning)
    l2sp: float = 0.0  # weight of 0.5 * ||w - w_init||^2 added to the loss (L2-SP: pulls towards `init`; 0 off)


RESUME_MUST_MATCH = ("steps", "batch", "crop", "lr", "weight_decay", "seed", "unlabelled", "augment", "rehearsal_ratio",
                     "freeze_norm_stats", "encoder_lr_scale", "l2sp")


def rehearsal_split(batch: int, ratio: float) -> tuple[int, int]:
    """(user crops, rendered crops) of a batch of `batch` crops at `ratio` rendered crops per user
    crop (rounded; at least one of each when both sets are used): ratio 1 halves the batch."""
    if not ratio >= 0:
        raise SemcovError(f"train.rehearsal_ratio: expected rendered crops per user crop >= 0, got {ratio}")
    rendered = int(round(batch * ratio / (1.0 + ratio)))
    if ratio > 0:
        rendered = min(max(rendered, 1), batch - 1)
    return batch - rendered, rendered


IGNORE = -100  # torch's cross-entropy ignore_index


def targets_for(mask: np.ndarray, num_classes: int, unlabelled: str) -> np.ndarray:
    """int64 training targets of a mask: class ids, and unlabelled as "no terrain" or IGNORE."""
    if unlabelled == "no_terrain":
        return training_target(mask, num_classes)
    if unlabelled == "ignore":
        m = np.asarray(mask).astype(np.int64)
        return np.where((m >= 0) & (m < num_classes), m, IGNORE)
    raise SemcovError(f"train.unlabelled: expected 'no_terrain' or 'ignore', got {unlabelled!r}")


def class_weights(masks, num_outputs: int) -> torch.Tensor:
    """Inverse square-root frequency weights per output (rare classes count more), mean 1.

    `masks` are training targets (or raw masks, whose unlabelled pixels count as "no terrain");
    IGNORE pixels are not counted.
    """
    counts = np.zeros(num_outputs)
    for m in (masks if isinstance(masks, list) else [masks]):
        t = np.asarray(m)
        t = training_target(t, num_outputs - 1) if t.min(initial=0) > IGNORE else t
        t = t[t >= 0]
        counts += np.bincount(t.ravel(), minlength=num_outputs)[:num_outputs]
    w = 1.0 / np.sqrt(np.maximum(counts, 1.0) / max(counts.sum(), 1.0))
    w = np.minimum(w, 10 * np.median(w))
    return torch.tensor(w / w.mean(), dtype=torch.float32)


def _learning_rate(peak: float, progress: float) -> float:
    """Warm-up then cosine schedule over progress in [0, 1]."""
    if progress < 0.05:
        return peak * (0.1 + 0.9 * progress / 0.05)
    t = (progress - 0.05) / 0.95
    return peak * (0.01 + 0.99 * 0.5 * (1 + np.cos(np.pi * t)))


def _batch(images, targets, rng: np.random.Generator, batch: int, crop: int, augment: bool = False, idx=None):
    """A random batch of crops: x (B, 3, crop, crop) float in [0, 1], y (B, crop, crop) int64, of the
    images `idx` (default `batch` drawn uniformly)."""
    if idx is None:
        idx = rng.integers(0, len(targets), batch)
    shapes = np.array([targets[i].shape for i in idx])
    if (shapes == shapes[0]).all():  # the same draws as for a stacked set (reproduces earlier runs)
        h, w = shapes[0]
        ys, xs = rng.integers(0, h - crop + 1, batch), rng.integers(0, w - crop + 1, batch)
    else:
        ys = (rng.random(batch) * (shapes[:, 0] - crop + 1)).astype(int)
        xs = (rng.random(batch) * (shapes[:, 1] - crop + 1)).astype(int)
    xb = np.stack([images[i][y : y + crop, x : x + crop] for i, y, x in zip(idx, ys, xs)])
    yb = np.stack([targets[i][y : y + crop, x : x + crop] for i, y, x in zip(idx, ys, xs)])
    if augment:
        from semcov.perception.augment import photometric, rotate

        xb = np.stack([photometric(im, rng) for im in xb])
        for j in range(batch):  # arbitrary-angle rotation of some crops; new border pixels are ignored
            if rng.random() < 0.3:
                im, lab = rotate(xb[j], yb[j].astype(np.int16), float(rng.uniform(0, 360)), border_label=IGNORE)
                xb[j], yb[j] = im, lab
    k = int(rng.integers(4))  # one rotation / flip per batch keeps the arrays contiguous and fast
    xb, yb = np.rot90(xb, k, axes=(1, 2)), np.rot90(yb, k, axes=(1, 2))
    if rng.random() < 0.5:
        xb, yb = xb[:, :, ::-1], yb[:, :, ::-1]
    x = torch.from_numpy(np.ascontiguousarray(xb)).permute(0, 3, 1, 2).float().div_(255.0)
    x = x * torch.from_numpy(rng.uniform(0.9, 1.1, (batch, 1, 1, 1)).astype(np.float32))
    return x.clamp_(0, 1), torch.from_numpy(np.ascontiguousarray(yb))


@dataclass(frozen=True)
class TrainHooks:
    """What `train_model` reports and keeps while it runs (none of it changes the result).

    report: `report(step, mean loss)` is called every `TrainConfig.log_every` steps when given.
    progress: show a tqdm progress bar.
    checkpoint: write the model, optimiser, step, losses and random state here every
        `TrainConfig.checkpoint_every` steps (atomically: a temporary file, then a rename).
    resume: continue from `checkpoint` (which must exist, and have been written with the same
        data and the settings of `RESUME_MUST_MATCH`): the run then goes on exactly where it
        stopped, with the same batches as an uninterrupted run.
    """

    report: Callable[[int, float], object] | None = None
    progress: bool = False
    checkpoint: Path | None = None
    resume: bool = False


@dataclass
class _TrainState:
    """The objects a training step changes (and a checkpoint keeps)."""

    model: UNet
    opt: torch.optim.Optimizer
    scaler: torch.amp.GradScaler
    rng: np.random.Generator
    anchor: list[tuple[torch.Tensor, torch.Tensor]] = field(default_factory=list)  # (parameter, its initial value) for L2-SP
    l2sp: float = 0.0


def train_model(
    images,
    masks,
    config: TrainConfig = TrainConfig(),
    model_config: UNetConfig = UNetConfig(),
    *,
    init: UNet | None = None,
    rehearsal: tuple[list, list] | None = None,
    hooks: TrainHooks = TrainHooks(),
) -> tuple[UNet, list[float], dict]:
    """Train a UNet on RGB images and label masks (-1 unlabelled, see `TrainConfig.unlabelled`).

    Args:
        images: (N, H, W, 3) uint8 array, or a list of (H_i, W_i, 3) uint8 arrays of any sizes.
        masks: (N, H, W) int array, or a list of (H_i, W_i) arrays matching the images.
        config: optimisation settings; model_config: architecture of a fresh model.
        init: start from this model (fine-tuning; its architecture wins over `model_config`).
        rehearsal: (images, masks) of rendered scenes (-1 taught as "no terrain") mixed into every
            batch at `config.rehearsal_ratio` rendered crops per crop of `images`
            (`rehearsal_split`), so fine-tuning on a user's folder keeps what the model knew.
            With `config.freeze_norm_stats` the batch norms keep their running statistics (they
            normalise as `init` did; their scale and shift still learn), so batches of a new look
            do not shift how every image is normalised.
        hooks: progress reports and checkpoints (`TrainHooks`).
    Returns (model in eval mode on the CPU, per-step losses, summary dict: `steps_run` (optimiser
    steps, all runs of a resumed training), `steps_planned`, `stopped_by_time` (the
    `max_seconds` cap ended training before `steps`), `seconds`).
    """
    from semcov.perception.infer import resolve_device

    images, masks, n_user, split = _training_data(images, masks, rehearsal, config)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    old_threads = torch.get_num_threads()
    torch.set_num_threads(config.threads)
    dev = resolve_device(config.device)
    model = UNet(model_config) if init is None else init
    k = model.config.num_classes
    model.to(dev).train()
    if config.freeze_norm_stats:
        for module in model.modules():
            if isinstance(module, torch.nn.modules.batchnorm._BatchNorm):
                module.eval()
    targets = [targets_for(m, k, config.unlabelled if i < n_user else "no_terrain") for i, m in enumerate(masks)]
    weights = class_weights(targets, k + 1).to(dev)
    opt = _optimizer(model, config)
    state = _TrainState(model, opt, torch.amp.GradScaler("cuda", enabled=dev.type == "cuda"), rng)
    if config.l2sp > 0 and init is not None:  # L2-SP: the starting point of fine-tuning anchors the weights
        state.anchor, state.l2sp = [(q, q.detach().clone()) for q in model.parameters()], config.l2sp
    losses: list[float] = []
    first, elapsed0 = 0, 0.0
    data_key = _data_fingerprint(masks) if hooks.checkpoint is not None else ""  # only checkpoints use it
    if hooks.resume:
        if hooks.checkpoint is None or not Path(hooks.checkpoint).is_file():
            raise SemcovError(f"train --resume: no checkpoint file {hooks.checkpoint}")
        first, losses, elapsed0 = _load_checkpoint(Path(hooks.checkpoint), state, config, data_key)
    bar = None
    if hooks.progress:
        from tqdm import tqdm

        bar = tqdm(total=config.steps, initial=first, desc="train", unit="step")
    t0 = time.perf_counter() - elapsed0
    stopped_by_time = False
    try:
        for step in range(first, config.steps):
            progress_ = max(step / config.steps, (time.perf_counter() - t0) / max(config.max_seconds, 1e-9))
            if progress_ >= 1.0:
                stopped_by_time = True
                break
            idx = None
            if split is not None:
                idx = np.concatenate([rng.integers(0, n_user, split[0]), n_user + rng.integers(0, len(targets) - n_user, split[1])])
            x, y = _batch(images, targets, rng, config.batch, config.crop, config.augment, idx=idx)
            if not _step(state, x.to(dev), y.to(dev), weights, _learning_rate(config.lr, progress_), losses):
                continue  # a batch of unlabelled crops teaches nothing
            if hooks.checkpoint is not None and (step + 1) % max(config.checkpoint_every, 1) == 0:
                _save_checkpoint(Path(hooks.checkpoint), step + 1, state, losses, config, data_key, time.perf_counter() - t0)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{losses[-1]:.3f}")
            if hooks.report and (step + 1) % config.log_every == 0:
                hooks.report(step + 1, float(np.mean(losses[-config.log_every :])))
    finally:
        torch.set_num_threads(old_threads)
        if bar is not None:
            bar.close()
    model.to("cpu").eval()
    return model, losses, {"steps_run": len(losses), "steps_planned": config.steps, "stopped_by_time": stopped_by_time,
                           "seconds": time.perf_counter() - t0}


def _training_data(images, masks, rehearsal: tuple[list, list] | None,
                   config: TrainConfig) -> tuple[list, list, int, tuple[int, int] | None]:
    """Checked training lists: (images, masks with the rehearsal renders appended, number of the
    caller's images, (user, rendered) crops per batch or None without rehearsal)."""
    if isinstance(images, np.ndarray) and isinstance(masks, np.ndarray):
        if images.ndim != 4 or images.shape[:3] != masks.shape or images.shape[3] != 3:
            raise SemcovError(f"train: expected images (N,H,W,3) and masks (N,H,W), got {images.shape} and {masks.shape}")
    images, masks = list(images), list(masks)
    if not images or len(images) != len(masks):
        raise SemcovError(f"train: expected as many masks as images (at least one), got {len(images)} and {len(masks)}")
    n_user = len(images)
    split = None
    if rehearsal is not None:
        r_images, r_masks = list(rehearsal[0]), list(rehearsal[1])
        if not r_images or len(r_images) != len(r_masks):
            raise SemcovError(f"train: expected as many rehearsal masks as images (at least one), got {len(r_images)} and {len(r_masks)}")
        split = rehearsal_split(config.batch, config.rehearsal_ratio)
        if split[1] == 0:
            split = None
        else:
            images, masks = images + r_images, masks + r_masks
    for i, (im, m) in enumerate(zip(images, masks)):
        if im.ndim != 3 or im.shape[2] != 3 or im.shape[:2] != m.shape:
            raise SemcovError(f"train: image {i} is {im.shape} but its mask is {m.shape}; expected (H, W, 3) and (H, W)")
        if min(m.shape) < config.crop:
            raise SemcovError(f"train: crop {config.crop} exceeds the image size {m.shape} of image {i}")
    return images, masks, n_user, split


ENCODER_PREFIXES = ("stem.", "enc.")
"""Parameter names of the U-Net's encoder (`model.UNet`: the stem and the down path)."""


def _optimizer(model: UNet, config: TrainConfig) -> torch.optim.Optimizer:
    """AdamW over the model's parameters; with `config.encoder_lr_scale` != 1 the encoder's
    (`ENCODER_PREFIXES`) are a group of their own, its learning rate that share of the rest's."""
    if config.encoder_lr_scale == 1.0:
        return torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    if not config.encoder_lr_scale >= 0:
        raise SemcovError(f"train.encoder_lr_scale: expected a share of the learning rate >= 0, got {config.encoder_lr_scale}")
    named = list(model.named_parameters())
    enc = [q for n, q in named if n.startswith(ENCODER_PREFIXES)]
    rest = [q for n, q in named if not n.startswith(ENCODER_PREFIXES)]
    return torch.optim.AdamW([{"params": enc, "lr_scale": config.encoder_lr_scale}, {"params": rest, "lr_scale": 1.0}],
                             lr=config.lr, weight_decay=config.weight_decay)


def _step(state: _TrainState, x: torch.Tensor, y: torch.Tensor, weights: torch.Tensor, lr: float, losses: list[float]) -> bool:
    """One optimiser step at learning rate `lr` on the batch (x, y); its loss appended to `losses`.
    False (and nothing changed) when every target pixel is IGNORE."""
    for group in state.opt.param_groups:
        group["lr"] = lr * group.get("lr_scale", 1.0)
    if (y == IGNORE).all():
        return False
    amp = x.device.type == "cuda"
    with torch.autocast(x.device.type, dtype=torch.float16, enabled=amp):
        loss = F.cross_entropy(state.model(x), y, weight=weights, ignore_index=IGNORE)
    if state.anchor:
        loss = loss + 0.5 * state.l2sp * sum(((q - q0) ** 2).sum() for q, q0 in state.anchor)
    state.opt.zero_grad(set_to_none=True)
    state.scaler.scale(loss).backward()
    state.scaler.step(state.opt)
    state.scaler.update()
    losses.append(loss.item())
    return True


def _data_fingerprint(masks) -> str:
    """A short hash of the training masks (shapes and values), so a resume on other data is refused."""
    h = hashlib.sha256()
    for m in masks:
        a = np.ascontiguousarray(m)
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _save_checkpoint(path: Path, step: int, state: _TrainState, losses: list[float], config: TrainConfig, data_key: str,
                     elapsed: float) -> None:
    """Write a resumable checkpoint atomically (temporary file, then rename)."""
    model, opt, scaler, rng = state.model, state.opt, state.scaler, state.rng
    blob = {"step": step, "model_config": asdict(model.config), "model": model.state_dict(), "optimizer": opt.state_dict(),
            "scaler": scaler.state_dict(), "numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
            "losses": losses, "train_config": asdict(config), "data": data_key, "elapsed_s": elapsed}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(blob, tmp)
    tmp.replace(path)


def _load_checkpoint(path: Path, state: _TrainState, config: TrainConfig, data_key: str) -> tuple[int, list[float], float]:
    """Restore a checkpoint into the training state; (next step, losses so far, elapsed seconds)."""
    model, opt, scaler, rng = state.model, state.opt, state.scaler, state.rng
    try:
        blob = torch.load(path, map_location="cpu", weights_only=False)
        saved = blob["train_config"]
    except Exception as e:  # a corrupt or foreign file
        raise SemcovError(f"train --resume: cannot read {path} as a training checkpoint ({type(e).__name__})") from None
    differ = [k for k in RESUME_MUST_MATCH if saved.get(k) != getattr(config, k)]
    if differ:
        raise SemcovError("train --resume: the checkpoint was written with other settings: "
                          + ", ".join(f"{k} {saved.get(k)!r} (now {getattr(config, k)!r})" for k in differ))
    if blob["data"] != data_key:
        raise SemcovError("train --resume: the checkpoint was written for other training data")
    if blob["model_config"] != asdict(model.config):
        raise SemcovError(f"train --resume: the checkpoint's network {blob['model_config']} differs from {asdict(model.config)}")
    model.load_state_dict(blob["model"])
    opt.load_state_dict(blob["optimizer"])
    scaler.load_state_dict(blob["scaler"])
    rng.bit_generator.state = blob["numpy_rng"]
    torch.set_rng_state(blob["torch_rng"])
    return int(blob["step"]), list(blob["losses"]), float(blob["elapsed_s"])
