"""Figures: semantic map with class legend, partition, coverage paths. Matplotlib, headless-safe."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from semcov.core.grid import SemanticGrid  # noqa: E402
from semcov.core.plans import Plan  # noqa: E402
from semcov.core.taxonomy import Taxonomy  # noqa: E402
from semcov.core.team import Robot  # noqa: E402

UNKNOWN_RGB = (0.1, 0.1, 0.1)
ROBOT_COLORS = plt.get_cmap("tab10").colors


def _semantic_rgb(grid: SemanticGrid, taxonomy: Taxonomy) -> np.ndarray:
    lut = np.tile(np.array(UNKNOWN_RGB), (taxonomy.num_classes + 1, 1))
    for c in taxonomy.classes:
        lut[c.id + 1] = np.array(c.color) / 255.0
    return lut[grid.classes + 1]


def plot_semantic(grid: SemanticGrid, taxonomy: Taxonomy, ax=None, title: str = "semantic map"):
    """Draw the class map with a legend of the classes present; returns the Axes."""
    ax = ax or plt.subplots(figsize=(6, 6))[1]
    ax.imshow(_semantic_rgb(grid, taxonomy), interpolation="nearest")
    present = set(np.unique(grid.classes).tolist())
    handles = [Patch(color=np.array(c.color) / 255.0, label=f"{c.id} {c.name}") for c in taxonomy.classes if c.id in present]
    if -1 in present:
        handles.append(Patch(color=UNKNOWN_RGB, label="-1 unknown"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=7, frameon=False)
    ax.set_title(title)
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def plot_partition(grid: SemanticGrid, plan: Plan, team: Sequence[Robot], ax=None, title: str | None = None):
    """Draw each robot's allocated cells in its colour (unassigned grey, unknown dark); returns the Axes."""
    ax = ax or plt.subplots(figsize=(6, 6))[1]
    owner = plan.assignment()
    colors = [(0.85, 0.85, 0.85)] + [ROBOT_COLORS[i % 10] for i in range(len(team))]
    image = np.array(colors)[owner + 1]
    image[~grid.known] = UNKNOWN_RGB
    ax.imshow(image, interpolation="nearest")
    _mark_starts(ax, team)
    handles = [Patch(color=ROBOT_COLORS[i % 10], label=f"{r.name} ({r.platform})") for i, r in enumerate(team)]
    handles.append(Patch(color=(0.85, 0.85, 0.85), label="unassigned"))
    if not grid.known.all():
        handles.append(Patch(color=UNKNOWN_RGB, label="unknown"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=7, frameon=False)
    ax.set_title(title or f"partition ({plan.planner})")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def plot_paths(grid: SemanticGrid, taxonomy: Taxonomy, plan: Plan, team: Sequence[Robot], ax=None):
    """Draw each robot's coverage walk over a faded semantic map; returns the Axes."""
    ax = ax or plt.subplots(figsize=(6, 6))[1]
    ax.imshow(0.35 + 0.4 * _semantic_rgb(grid, taxonomy), interpolation="nearest")  # faded map
    for i, (robot, path) in enumerate(zip(team, plan.paths)):
        offset = 0.12 * (i - (len(team) - 1) / 2)
        ax.plot(path[:, 1] + offset, path[:, 0] + offset, "-", lw=1.2, color=ROBOT_COLORS[i % 10], label=robot.name)
    _mark_starts(ax, team)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize=7, frameon=False)
    ax.set_title(f"coverage paths ({plan.planner})")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def _mark_starts(ax, team: Sequence[Robot]) -> None:
    for robot in team:
        ax.plot(robot.start[1], robot.start[0], marker="*", ms=13, mec="k", color="white")
        ax.annotate(robot.name, (robot.start[1], robot.start[0]), xytext=(5, 5), textcoords="offset points", fontsize=7)


def save_figures(grid: SemanticGrid, taxonomy: Taxonomy, plan: Plan, team: Sequence[Robot], out_dir: Path) -> list[Path]:
    """Write semantic_map.png, partition.png and paths.png into out_dir; returns their paths."""
    written = []
    for name, draw in (
        ("semantic_map.png", lambda ax: plot_semantic(grid, taxonomy, ax)),
        ("partition.png", lambda ax: plot_partition(grid, plan, team, ax)),
        ("paths.png", lambda ax: plot_paths(grid, taxonomy, plan, team, ax)),
    ):
        fig, ax = plt.subplots(figsize=(7.5, 6))
        draw(ax)
        fig.tight_layout()
        fig.savefig(out_dir / name, dpi=110)
        plt.close(fig)
        written.append(out_dir / name)
    return written
