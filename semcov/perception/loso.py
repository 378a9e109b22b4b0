"""Leave-one-style-out evaluation: train on all style families but one, score on the one left out.

For each held-out family F of `styles.FAMILIES`, a fresh U-Net is trained on renders of the other
families (photometric and geometric augmentation on) and scored on held-out seeds of F and, as
the in-style figure, on held-out seeds of its training families, every held-out image through the
seeded camera model (`styles.render_family(camera=True)`). A model that only memorised its
renderer scores well in style and badly on F; the table shows both. Run by
`python -m semcov.perception loso`; training budgets are in steps, so a busy machine changes the
time taken, not the result.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from semcov.perception.styles import FAMILIES, check_families, render_family, render_family_set

TRAIN_SEED0 = 3_000_000
TEST_SEED0 = 4_000_000


@dataclass(frozen=True)
class Scores:
    """Pixel figures of one model on one held-out set."""

    micro_f1: float
    water_iou: float
    blocked_road_iou: float
    ground_unsafe_pct: float  # % of pixels a quadruped may not enter that were predicted enterable
    images: int


def score(model, seeds, size: int, family: str, min_confidence: float = 0.0, views: int = 1) -> tuple[Scores, np.ndarray]:
    """Segment held-out renders `seeds` of `family` (camera model on, `views` test-time views);
    (Scores, (K, K + 1) confusion)."""
    from semcov.perception.evaluate import confusion, metrics_from_confusion, unsafe_admissions
    from semcov.perception.infer import predict_mask

    cm = None
    seeds = list(seeds)
    for s in seeds:
        image, mask = render_family(s, size, family, camera=True)
        pred = predict_mask(model, image, min_confidence=min_confidence, views=views)
        c = confusion(mask, pred)
        cm = c if cm is None else cm + c
    assert cm is not None
    m = metrics_from_confusion(cm)
    unsafe = unsafe_admissions(cm).get("ground", float("nan"))
    return Scores(m.micro_f1, m.iou["water"], m.iou["blocked_road"], 100 * unsafe, len(seeds)), cm


@dataclass(frozen=True)
class LosoPlan:
    """What `run` trains and scores.

    families: the style families (`styles.FAMILIES` names); held_out: those held out, one model
    each (default every family of `families`). images: training renders per model (families mixed
    by seed), `size` pixels square; steps: optimiser steps of batch 16; eval_images: held-out
    renders per family scored, `eval_size` pixels square, each with `views` test-time views;
    seed, threads: of the training. weights_dir: where each model is saved as
    `unet_without_<family>.pt` (with provenance), or None.
    """

    families: tuple[str, ...] = FAMILIES
    images: int = 240
    size: int = 256
    steps: int = 2000
    eval_images: int = 16
    eval_size: int = 384
    seed: int = 0
    threads: int = 2
    weights_dir: Path | None = None
    views: int = 1
    held_out: tuple[str, ...] | None = None


def run(plan: LosoPlan = LosoPlan(), report: Callable[[str], object] = print) -> list[dict]:
    """One row per held-out family of `plan`: its training families, steps run, and Scores held
    out and in style; `report` is called with each row's Markdown line (`format_row`).

    With `plan.weights_dir`, each model is saved there, e.g. to run world files of the family it
    never saw (`python -m semcov.bench perception-worlds --style F --weights ...`).
    """
    import torch

    from semcov.perception.train import TrainConfig, train_model

    families = check_families(plan.families)
    rows = []
    for held in (families if plan.held_out is None else check_families(plan.held_out)):
        train_fams = [f for f in families if f != held]
        if not train_fams:
            raise ValueError("loso: need at least two style families")
        t0 = time.perf_counter()
        ims, masks, _ = render_family_set(range(TRAIN_SEED0, TRAIN_SEED0 + plan.images), plan.size, train_fams)
        torch.manual_seed(plan.seed)
        cfg = TrainConfig(steps=plan.steps, seed=plan.seed, threads=plan.threads, max_seconds=1e9, augment=True)
        model, losses, summary = train_model(ims, masks, cfg)
        test = range(TEST_SEED0, TEST_SEED0 + plan.eval_images)
        held_scores, _ = score(model, test, plan.eval_size, held, views=plan.views)
        in_style = [score(model, test, plan.eval_size, f, views=plan.views)[0] for f in train_fams]
        row = {"held_out": held, "trained_on": train_fams, "steps_run": summary["steps_run"], "views": plan.views,
               "minutes": (time.perf_counter() - t0) / 60, "held_out_scores": held_scores.__dict__,
               "in_style_scores": {f: s.__dict__ for f, s in zip(train_fams, in_style)},
               "in_style_micro_f1_mean": float(np.mean([s.micro_f1 for s in in_style]))}
        if plan.weights_dir is not None:
            from semcov.perception.model import save_weights

            row["weights"] = str(Path(plan.weights_dir) / f"unet_without_{held}.pt")
            save_weights(model, Path(row["weights"]), {"leave_one_style_out": {k: v for k, v in row.items() if k != "weights"},
                                                       "train": {**cfg.__dict__, **summary}})
        report(format_row(row))
        rows.append(row)
    return rows


def format_row(row: dict) -> str:
    """One Markdown table row of `run`'s output (columns of `TABLE_HEADER`)."""
    h = row["held_out_scores"]
    return (f"| {row['held_out']} | {', '.join(row['trained_on'])} | {h['micro_f1']:.3f} | {row['in_style_micro_f1_mean']:.3f} | "
            f"{h['water_iou']:.2f} | {h['blocked_road_iou']:.2f} | {h['ground_unsafe_pct']:.1f} | {row['steps_run']} |")


TABLE_HEADER = ("| held-out family | trained on | held-out micro-F1 | in-style micro-F1 | held-out water IoU | "
                "held-out blocked-road IoU | held-out ground unsafe % | steps |\n|---|---|---:|---:|---:|---:|---:|---:|")
