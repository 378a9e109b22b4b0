"""Per-instance coverage of MFC and LS-MCPP under mapping "cell" and "subcell" (issue 13, item 4).

    python docs/engineering/scripts/subcell_modes.py [N] [SEED]

Configurations 0..N-1 (default 100) of the Table II sweep seeded SEED (default 0), each planner
called as the benchmark calls it (`make_plan(..., seed=index)`), scored with `semcov.metrics.evaluate`.
Prints per-mode means, the per-instance Pearson r between the two mappings, and failures by reason.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from semcov.bench.configs import NoStartCell, make_config
from semcov.metrics import evaluate
from semcov.plans import PlannerFailure
from semcov.planners import make_plan


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0
    rows: dict[tuple[str, str], dict[int, tuple[float, float, int, float]]] = {}
    failures: dict[tuple[str, str], dict[str, int]] = {}
    for k in range(n):
        try:
            cfg = make_config(k, seed)
        except NoStartCell:
            continue
        team = list(cfg.team)
        for name in ("mfc", "lsmcpp"):
            for mapping in ("cell", "subcell"):
                t = time.perf_counter()
                try:
                    plan = make_plan(cfg.grid, team, name, seed=k, mapping=mapping)
                except PlannerFailure as err:
                    failures.setdefault((name, mapping), {}).setdefault(err.reason, 0)
                    failures[(name, mapping)][err.reason] += 1
                    continue
                m = evaluate(cfg.grid, team, plan)
                rows.setdefault((name, mapping), {})[k] = (m.coverage_pct, m.infeasible_allocation_pct, m.makespan,
                                                          time.perf_counter() - t)
    for name in ("mfc", "lsmcpp"):
        cell, sub = rows[(name, "cell")], rows[(name, "subcell")]
        common = sorted(set(cell) & set(sub))
        a = np.array([cell[k] for k in common])
        b = np.array([sub[k] for k in common])
        r = float(np.corrcoef(a[:, 0], b[:, 0])[0, 1])
        print(f"{name}: {len(common)} common configurations; failures cell {failures.get((name, 'cell'), {})}, "
              f"subcell {failures.get((name, 'subcell'), {})}")
        for label, x in (("cell", a), ("subcell", b)):
            print(f"  {label:8s} coverage {x[:, 0].mean():.1f} % / infeasible {x[:, 1].mean():.1f} % / makespan "
                  f"{x[:, 2].mean():.1f} moves / median runtime {1000 * np.median(x[:, 3]):.0f} ms")
        print(f"  per-instance coverage: r(cell, subcell) = {r:.3f}, mean |difference| {np.abs(a[:, 0] - b[:, 0]).mean():.2f} points")


if __name__ == "__main__":
    main()
