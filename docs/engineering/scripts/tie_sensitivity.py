"""How much MFC's per-instance coverage depends on tie-breaking (issue 13, item 4).

    python docs/engineering/scripts/tie_sensitivity.py [N]

Plans configurations 0..N-1 (default 100) of the Table II sweep and their mirror images (columns
reversed, starts mirrored: the same instance with the ties met in another order) with MFC and
LS-MCPP in both mappings, and prints the per-instance Pearson r of coverage between each
instance and its mirror. Plans are a function of the instance up to ties, so r < 1 measures how much
tie order alone moves the per-instance coverage.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from semcov.bench.configs import NoStartCell, make_config
from semcov.grid import SemanticGrid
from semcov.metrics import evaluate
from semcov.plans import PlannerFailure
from semcov.planners import make_plan


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    out: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for k in range(n):
        try:
            cfg = make_config(k, 0)
        except NoStartCell:
            continue
        team = list(cfg.team)
        cols = cfg.grid.shape[1]
        mgrid = SemanticGrid(np.ascontiguousarray(cfg.grid.classes[:, ::-1]), cell_size_m=cfg.grid.cell_size_m)
        mteam = [replace(r, start=(r.start[0], cols - 1 - r.start[1])) for r in team]
        for name in ("mfc", "lsmcpp"):
            for mapping in ("cell", "subcell"):
                try:
                    a = evaluate(cfg.grid, team, make_plan(cfg.grid, team, name, seed=k, mapping=mapping)).coverage_pct
                    b = evaluate(mgrid, mteam, make_plan(mgrid, mteam, name, seed=k, mapping=mapping)).coverage_pct
                except PlannerFailure:
                    continue
                out.setdefault((name, mapping), []).append((a, b))
    for (name, mapping), pairs in out.items():
        x = np.array(pairs)
        print(f"{name:7s} {mapping:8s} n={len(x)} r(instance, mirror) = {np.corrcoef(x[:, 0], x[:, 1])[0, 1]:.3f}, "
              f"identical {(np.abs(x[:, 0] - x[:, 1]) < 1e-9).sum()}, mean |difference| {np.abs(x[:, 0] - x[:, 1]).mean():.2f} points")


if __name__ == "__main__":
    main()
