"""Timeline figure of a closed-loop mission: corrections, replans and the entry rule's holds per
robot, truth events, map inconsistency against the server, coverage and bytes on the wire over
time, and how the mission ended."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def plot_timeline(result, names: list[str], path: Path | None = None):
    """Draw the timeline of `result` (a MissionResult); save to `path` if given; returns the Figure."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, gridspec_kw={"height_ratios": [1.2, 1, 1]})
    ax = axes[0]
    for k, (t, label) in enumerate(result.events):
        for a in axes:
            a.axvline(t, color="0.6", lw=0.8, ls=":")
        ax.annotate(label, (t, len(names) - 0.35 - 0.2 * (k % 3)), fontsize=7, color="0.3")
    for i, name in enumerate(names):
        ct = [t for t, r, _ in result.corrections if r == i]
        ax.scatter(ct, np.full(len(ct), i + 0.12), marker="v", s=18, color="tab:red", label="delta sent" if i == 0 else None)
        rt = [rp.t for rp in result.replans if rp.robot == i]
        ax.scatter(rt, np.full(len(rt), i - 0.12), marker="o", s=14, color="tab:blue", label="local replan" if i == 0 else None)
        ht = [h.t for h in result.holds if h.robot == i]
        ax.scatter(ht, np.full(len(ht), i), marker="x", s=18, color="tab:orange", label="held (entry rule)" if i == 0 else None)
    ax.set_yticks(range(len(names)), names)
    ax.set_ylim(-0.6, len(names) - 0.2)
    ax.legend(fontsize=7, loc="lower right")
    end = result.figures.get("end", {})
    ax.set_title(f"closed loop: corrections, replans and holds; mission {end.get('status', '?')}"
                 + (f" ({len(end['reasons'])} reason(s) in plan.json)" if end.get("reasons") else ""), fontsize=9)
    ax = axes[1]
    for i, name in enumerate(names):
        ax.step(result.times, result.inconsistency[:, i], where="post", label=name)
    ax.set_ylabel("cells differing\nfrom server map")
    ax.legend(fontsize=7)
    ax = axes[2]
    ax.plot(result.times, result.coverage_curve, color="tab:green")
    ax.set_ylabel("coverage (%)", color="tab:green")
    ax.set_xlabel("mission time (s)")
    twin = ax.twinx()
    log = sorted(result.wire_log, key=lambda r: r.t)
    if log:
        twin.step([r.t for r in log], np.cumsum([r.nbytes for r in log]), where="post", color="tab:purple")
    twin.set_ylabel("bytes on wire (cum.)", color="tab:purple")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig
