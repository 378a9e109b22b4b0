"""Figures of motion grounding: per-robot verdict maps and trajectories over the 3D scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np

REASON_COLORS = {
    "": (0.85, 0.93, 0.85), "step_height": (0.85, 0.33, 0.10), "narrow_gap": (0.93, 0.69, 0.13),
    "slope": (0.49, 0.18, 0.56), "foothold": (0.64, 0.08, 0.18), "leg_collision": (0.80, 0.20, 0.45),
    "swing": (0.95, 0.45, 0.60), "torque": (0.40, 0.10, 0.10), "ceiling": (0.30, 0.75, 0.93),
    "overhead": (0.55, 0.35, 0.15), "thrust": (0.00, 0.45, 0.74), "tracking": (0.10, 0.30, 0.55),
    "unreachable": (0.55, 0.55, 0.55), "undecided": (1.00, 1.00, 0.40),
}


def verdict_image(grounding, robot: int) -> tuple[np.ndarray, list[str]]:
    """(R, C, 3) RGB of a robot's cell verdicts (white: not admitted by its class set) and the
    reasons present."""
    vm = grounding.verdict_map(robot)
    img = np.ones((*vm.shape, 3))
    present = []
    for (r, c), v in np.ndenumerate(vm):
        if v is None:
            continue
        img[r, c] = REASON_COLORS.get(v, (0, 0, 0))
        if v not in present:
            present.append(v)
    return img, present


def plot_verdicts(ax, grounding, robot: int, grid=None) -> None:
    """Draw one robot's verdict map (rows down, as the grid; cell indices on the axes) with its
    final path (undecided steps dashed red), the cells it lost marked with the initial of the
    robot that took them over, unassigned cells nobody can reach crossed, and a legend."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    img, present = verdict_image(grounding, robot)
    ax.imshow(img, interpolation="nearest")
    rows, cols = img.shape[:2]
    rg = grounding.robots[robot]
    path = np.asarray(grounding.plan.paths[robot])
    if len(path):
        ax.plot(path[:, 1], path[:, 0], "-", color="k", lw=1)
        ax.plot(path[0, 1], path[0, 0], "o", color="k")
    undecided = [(a, b) for a, b, v in rg.transitions if v.undecided]
    for a, b in undecided:
        ax.plot([a[1], b[1]], [a[0], b[0]], "--", color="red", lw=2)
    owner = grounding.plan.assignment()
    names = [r.name for r in grounding.robots]
    for (r, c) in rg.removed:
        o = int(owner[r, c])
        if o >= 0:
            ax.text(c, r, names[o][0].upper(), ha="center", va="center", fontsize=6, color="k")
    known = np.ones((rows, cols), bool) if grid is None else grid.classes >= 0
    lost = known & (owner < 0)
    rr, cc = np.nonzero(lost)
    ax.plot(cc, rr, "x", color="k", ms=4, lw=0.8, ls="none")
    n_removed = sum(v.infeasible for v in rg.removed.values())
    n_undecided = sum(v.undecided for v in rg.removed.values())
    ax.set_title(f"{rg.name} ({rg.platform}): {n_removed} refused, {n_undecided} undecided", fontsize=9)
    handles = [Patch(color=REASON_COLORS.get(k, (0, 0, 0)), label=k or "reachable") for k in present]
    handles.append(Line2D([], [], color="k", lw=1, label="final path"))
    if undecided:
        handles.append(Line2D([], [], color="red", ls="--", lw=2, label="undecided step"))
    handles.append(Line2D([], [], color="k", marker="$A$", ls="none", label="taken over by (initial)"))
    if lost.any():
        handles.append(Line2D([], [], color="k", marker="x", ls="none", label="unassigned"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    step = max(1, int(np.ceil(max(rows, cols) / 10)))
    ax.set_xticks(range(0, cols, step))
    ax.set_yticks(range(0, rows, step))
    ax.set_xlabel("col", fontsize=8)
    ax.set_ylabel("row", fontsize=8)
    ax.tick_params(labelsize=7)


def save_dynamics_figure(grounding, grid, path: str | Path) -> Path:
    """Write dynamics.png: one verdict map per grounded robot."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = [i for i, rg in enumerate(grounding.robots) if rg.grounded]
    fig, axes = plt.subplots(1, max(1, len(idx)), figsize=(5.5 * max(1, len(idx)), 4.5), squeeze=False)
    for ax, i in zip(axes[0], idx):
        plot_verdicts(ax, grounding, i, grid)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
