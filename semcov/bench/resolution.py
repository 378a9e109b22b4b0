"""Grid resolution sweep: fidelity of dominant-class aggregation and planning makespan vs grid size.

Each scene is drawn once as a fixed-size pixel mask (its layout does not depend on the grid size
analysed) and aggregated at every grid size. Per size it reports, averaged over scenes: intra-cell
impurity (share of labelled pixels that differ from their cell's dominant class), the hidden
non-traversable fraction for the ground and the UAV profile (pixels outside the profile concealed in
cells whose dominant class is inside it), the share of highly mixed cells (impurity above
`--mixed-threshold`), and the makespan (longest per-robot path in grid steps) of the proposed planner
for one ground robot and one UAV started on random admitted cells. It runs on the truth masks and on
the masks the shipped U-Net predicts from rendered images of the same scenes.

Scene preset "paper" (default): a scene spans 10 x 10 generator cells with the default densities,
which puts the truth-mask fidelity near the reference paper's regime; preset "grid" spans as many
generator cells as the 20 x 20 benchmark grid (the scene generator's own default scale: one cell
per feature unit), which mixes much more at every size.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import cv2
import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.grid import grid_from_mask
from semcov.planning.registry import plan_capability_aware
from semcov.maps.scenes import SceneParams, generate_mask
from semcov.core.taxonomy import DEFAULT_PROFILES

PRESETS: dict[str, dict] = {
    "paper": {"layout_cells": 10, "params": SceneParams()},
    "grid": {"layout_cells": 20, "params": SceneParams()},
}
PAPER: dict[str, dict[int, float]] = {  # the reference paper's sweep (80 scenes): grid size -> value, percent or steps
    "impurity_pct": {8: 15.2, 20: 6.9, 40: 3.3},
    "hidden_pct": {8: 7.0, 20: 3.1, 40: 1.5},
    "makespan": {8: 59, 40: 1380},
}
CELL_M = 4.0  # metres per generator cell when a scene is rendered for the model


def parse_sizes(text: str) -> list[int]:
    """'8..40' (step 4), '8..40:2' or '8,12,20' -> sorted grid sizes (each >= 2)."""
    try:
        if ".." in text:
            span, _, step = text.partition(":")
            lo, hi = (int(v) for v in span.split(".."))
            sizes = list(range(lo, hi + 1, int(step) if step else 4))
            if sizes and sizes[-1] != hi:
                sizes.append(hi)
        else:
            sizes = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SemcovError(f"--sizes: expected 'LO..HI', 'LO..HI:STEP' or a comma list, got {text!r}") from None
    if not sizes or min(sizes) < 2:
        raise SemcovError(f"--sizes: expected grid sizes >= 2, got {text!r}")
    return sorted(set(sizes))


def _random_team(grid, seed: int):
    from semcov.core.team import Robot

    rng = np.random.default_rng(seed)
    team = []
    for name, profile, platform_ in (("ground", "ground", "quadruped"), ("uav", "uav", "uav")):
        cells = np.argwhere(grid.admitted(DEFAULT_PROFILES[profile]))
        if len(cells) == 0:
            return None
        r, c = cells[rng.integers(len(cells))]
        team.append(Robot(name, platform_, (int(r), int(c)), DEFAULT_PROFILES[profile]))
    return team


def grid_measures(mask: np.ndarray, n: int, seed: int, mixed_threshold: float):
    """(measures dict, grid) of one mask aggregated into an n x n grid: fidelity in percent, makespan in steps."""
    grid = grid_from_mask(mask, n, n)
    imp_map = grid.impurity_map()
    known = grid.known
    out = {
        "impurity_pct": 100 * grid.impurity(),
        "hidden_ground_pct": 100 * grid.hidden_fraction(DEFAULT_PROFILES["ground"]),
        "hidden_uav_pct": 100 * grid.hidden_fraction(DEFAULT_PROFILES["uav"]),
        "mixed_cells_pct": 100 * float((imp_map[known] > mixed_threshold).mean()) if known.any() else 0.0,
    }
    team = _random_team(grid, seed)
    if team is None:
        out["makespan"] = float("nan")
    else:
        plan = plan_capability_aware(grid, team)
        out["makespan"] = float(max(len(p) - 1 for p in plan.paths))
    return out, grid


def predicted_mask(model, mask: np.ndarray, seed: int, layout_cells: int) -> np.ndarray:
    """Render the scene at the model's working GSD, segment it, and resample labels to the mask size."""
    from semcov.perception.infer import predict_mask
    from semcov.perception.render import render_aerial
    from semcov.perception.segmenters import MODEL_GSD_M

    h, w = mask.shape
    side = int(round(layout_cells * CELL_M / MODEL_GSD_M))
    small = cv2.resize(mask.astype(np.int16), (side, side * h // w), interpolation=cv2.INTER_NEAREST)
    image = render_aerial(small, seed=seed + 7919, gsd_m=MODEL_GSD_M)
    pred = predict_mask(model, image)
    return cv2.resize(pred, (w, h), interpolation=cv2.INTER_NEAREST)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenes", type=int, default=80, help="scenes to sweep (default 80)")
    parser.add_argument("--sizes", default="8..40", help="grid sizes: LO..HI[:STEP] or a comma list (default 8..40, step 4)")
    parser.add_argument("--image-px", type=int, default=640, help="mask edge in pixels, fixed for every size (default 640)")
    parser.add_argument("--preset", choices=sorted(PRESETS), default="paper", help="scene preset (see module doc)")
    parser.add_argument("--masks", default="truth,predicted", help="truth, predicted or both (default both)")
    parser.add_argument("--weights", type=Path, default=None, help="U-Net weights (default: shipped)")
    parser.add_argument("--mixed-threshold", type=float, default=0.25, help="impurity above which a cell is highly mixed")
    parser.add_argument("--seed", type=int, default=0, help="first scene seed")
    parser.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    parser.add_argument("--out", type=Path, default=Path("out/bench/resolution"))


def run_sweep(args: argparse.Namespace, progress: bool = True) -> dict:
    """Compute the sweep; returns {"sizes", "rows": [per mask kind and size], "agreement"}."""
    sizes = parse_sizes(args.sizes)
    kinds = [k.strip() for k in args.masks.split(",") if k.strip()]
    if not kinds or set(kinds) - {"truth", "predicted"}:
        raise SemcovError(f"--masks: expected 'truth', 'predicted' or both, got {args.masks!r}")
    if args.scenes < 1:
        raise SemcovError(f"--scenes: expected at least 1, got {args.scenes}")
    preset = PRESETS[args.preset]
    layout = preset["layout_cells"]
    if args.image_px < max(sizes) or args.image_px < layout:
        raise SemcovError(f"--image-px {args.image_px} must be at least the largest grid size {max(sizes)}")
    ppc = max(1, args.image_px // layout)
    model = None
    if "predicted" in kinds:
        import torch

        from semcov.perception.model import load_weights

        torch.set_num_threads(args.threads)
        model = load_weights(args.weights)
    samples: dict[str, dict[int, list[dict[str, float]]]] = {k: {n: [] for n in sizes} for k in kinds}
    agreement: dict[int, list[float]] = {n: [] for n in sizes}
    scenes = range(args.seed, args.seed + args.scenes)
    if progress:
        from tqdm import tqdm

        scenes = tqdm(scenes, desc="resolution", unit="scene")
    seg_s = 0.0
    for s in scenes:
        truth = generate_mask(layout, layout, seed=s, pixels_per_cell=ppc, params=preset["params"])
        masks = {"truth": truth}
        if model is not None:
            t0 = time.perf_counter()
            masks["predicted"] = predicted_mask(model, truth, s, layout)
            seg_s += time.perf_counter() - t0
        for n in sizes:
            grids = {}
            for k in kinds:
                measures, grids[k] = grid_measures(masks[k], n, seed=s, mixed_threshold=args.mixed_threshold)
                samples[k][n].append(measures)
            if "truth" in grids and "predicted" in grids:
                known = grids["truth"].known
                agreement[n].append(float((grids["truth"].classes == grids["predicted"].classes)[known].mean()))
    rows = []
    for k in kinds:
        for n in sizes:
            keys = samples[k][n][0].keys()
            rows.append({"masks": k, "size": n, **{key: float(np.nanmean([m[key] for m in samples[k][n]])) for key in keys}})
    return {
        "sizes": sizes,
        "rows": rows,
        "cell_agreement_pct": {n: 100 * float(np.mean(v)) for n, v in agreement.items() if v},
        "segmentation_s_per_scene": seg_s / max(args.scenes, 1) if model is not None else None,
    }


def format_table(result: dict) -> str:
    """Plain-text table, with the paper's figures where it reports them."""
    head = f"{'masks':<10}{'grid':>6}{'impurity%':>11}{'hidden gnd%':>13}{'hidden uav%':>13}{'mixed%':>9}{'makespan':>10}   paper (imp / hidden / makespan)"
    lines = [head]
    for r in result["rows"]:
        n = r["size"]
        paper = [PAPER["impurity_pct"].get(n), PAPER["hidden_pct"].get(n), PAPER["makespan"].get(n)]
        ptxt = " / ".join("-" if v is None else f"{v:g}" for v in paper) if any(v is not None for v in paper) else ""
        lines.append(
            f"{r['masks']:<10}{f'{n}x{n}':>6}{r['impurity_pct']:>11.1f}{r['hidden_ground_pct']:>13.1f}{r['hidden_uav_pct']:>13.1f}"
            f"{r['mixed_cells_pct']:>9.1f}{r['makespan']:>10.0f}   {ptxt}"
        )
    if result["cell_agreement_pct"]:
        lines.append("cell agreement predicted vs truth grid: " + ", ".join(
            f"{n}x{n} {v:.1f} %" for n, v in result["cell_agreement_pct"].items()))
    return "\n".join(lines)


def plot(result: dict, path: Path) -> None:
    """Two panels: (a) fidelity vs grid size, (b) makespan vs grid size; solid truth, dashed predicted."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    series = (("impurity_pct", "intra-cell impurity", "C0"), ("hidden_ground_pct", "hidden non-traversable (ground)", "C1"),
              ("hidden_uav_pct", "hidden non-traversable (UAV)", "C2"), ("mixed_cells_pct", "highly mixed cells", "C3"))
    for kind, style in (("truth", "-"), ("predicted", "--")):
        rows = [r for r in result["rows"] if r["masks"] == kind]
        if not rows:
            continue
        n = [r["size"] for r in rows]
        for key, label, color in series:
            ax1.plot(n, [r[key] for r in rows], style, color=color, marker="o", ms=3, label=f"{label} ({kind})")
        ax2.plot(n, [r["makespan"] for r in rows], style, color="C4", marker="o", ms=3, label=f"makespan ({kind})")
    ax1.plot(list(PAPER["impurity_pct"]), list(PAPER["impurity_pct"].values()), "kx", ms=8, label="paper: impurity")
    ax1.plot(list(PAPER["hidden_pct"]), list(PAPER["hidden_pct"].values()), "k+", ms=9, label="paper: hidden")
    ax2.plot(list(PAPER["makespan"]), list(PAPER["makespan"].values()), "kx", ms=8, label="paper")
    ax1.set(xlabel="grid size (R = C)", ylabel="percent", title="(a) discretisation fidelity")
    ax2.set(xlabel="grid size (R = C)", ylabel="grid steps", title="(b) planning makespan")
    ax1.legend(fontsize=6.5)
    ax2.legend(fontsize=7)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    result = run_sweep(args)
    machine = f"{platform.machine()}, {os.cpu_count()} cores"
    print(f"{args.scenes} scenes, preset {args.preset!r}, {args.image_px}px masks, machine {machine}")
    print(format_table(result))
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"args": {k: str(v) for k, v in vars(args).items() if k != "func"}, "machine": machine,
           "seconds": time.perf_counter() - t0, "paper": PAPER, **result}
    (args.out / "resolution.json").write_text(json.dumps(doc, indent=1))
    with open(args.out / "resolution.csv", "w") as f:
        keys = list(result["rows"][0])
        f.write(",".join(keys) + "\n")
        for r in result["rows"]:
            f.write(",".join(str(r[k]) for k in keys) + "\n")
    plot(result, args.out / "resolution.png")
    print(f"wrote {args.out}/resolution.json, resolution.csv, resolution.png ({time.perf_counter() - t0:.0f} s)")
    return 0
