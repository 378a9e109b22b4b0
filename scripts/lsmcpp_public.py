"""Driver for the public LS-MCPP code (GPL-3.0), run by `python -m semcov.bench lsmcpp-public` as a separate program.

It runs in the public code's own virtual environment (with the public repository installed there,
e.g. `pip install --no-deps /path/to/LS-MCPP` after its requirements), with the working directory
set to that repository (its instance loader reads data/ from there). It is not part of the semcov
package and semcov never imports it; it talks JSON on stdout:

    python lsmcpp_public.py solve INSTANCE.mcpp --iterations M --seed S
        -> {"costs": [...], "tau": max cost, "wall_s": planning seconds, "paths": [[[row, col], ...], ...]}
           MFC initial solution, then LS-MCPP's local search with the settings of the public demo
           notebook (M iterations, S = M // 20, alpha = exp(ln 0.2 / M), gamma = 0.01, roulette
           wheel, composite heuristic priority, vertex-edgewise pools), costs in its own path cost
           (edge weights plus 0.5 per 90 degree turn, 1 per reversal, from heading N).
    python lsmcpp_public.py score INSTANCE.mcpp TOURS.json
        -> {"costs": [...], "tau": max cost, "covered": bool, "closed": bool}
           the public code's own path cost of each tour in TOURS.json ([[[row, col], ...], ...]:
           map row and column of each cell), whether the tours together visit every vertex of the
           instance's graph and whether each returns to its root.
Cells: map column x and row y of the public code's grid positions, (row, col) = (y, x) here.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time


def _legacy(mcpp, row: int, col: int):
    return ((col - 0.5) / 2, (row - 0.5) / 2)


def _cells(mcpp, path) -> list[list[int]]:
    # legacy (x, y) = ((col - 0.5) / 2, (row - 0.5) / 2)
    return [[int(round(2 * p[1] + 0.5)), int(round(2 * p[0] + 0.5))] for p in path]


def solve(args: argparse.Namespace) -> dict:
    import numpy as np
    from lsmcpp.benchmark.instance import MCPP
    from lsmcpp.local_search import LocalSearchMCPP, PoolType, PrioType, SampleType
    from lsmcpp.planners import MFC_planner

    mcpp = MCPP.read_instance(args.instance)
    np.random.seed(args.seed)
    t0 = time.perf_counter()
    init = MFC_planner(mcpp)
    planner = LocalSearchMCPP(mcpp, init, PrioType.CompositeHeur, PoolType.VertexEdgewise)
    m = int(args.iterations)
    sol, _ = planner.run(M=m, S=max(1, m // 20), alpha=float(np.exp(np.log(0.2) / max(m, 1))), gamma=0.01,
                         sample_type=SampleType.RouletteWheel, seed=args.seed)
    wall = time.perf_counter() - t0
    return {"costs": [float(c) for c in sol.costs], "tau": float(sol.tau), "wall_s": wall,
            "init_tau": float(init.tau), "paths": [_cells(mcpp, p) for p in sol.Pi]}


def score(args: argparse.Namespace) -> dict:
    from lsmcpp.benchmark.instance import MCPP
    from lsmcpp.benchmark.solution import Solution
    from lsmcpp.graph import contract

    mcpp = MCPP.read_instance(args.instance)
    dg = contract(mcpp._G_legacy)
    with open(args.tours) as fh:
        tours = json.load(fh)
    costs, seen, closed = [], set(), True
    for i, tour in enumerate(tours):
        pi = [_legacy(mcpp, r, c) for r, c in tour]
        costs.append(float(Solution.path_cost(pi, dg.D)) if len(pi) > 1 else 0.0)
        seen.update(pi)
        closed = closed and pi[0] == pi[-1] and pi[0] == mcpp.legacy_vertex(mcpp.R[i])
    covered = all(v in seen for v in dg.D.nodes)
    return {"costs": costs, "tau": max(costs, default=0.0), "covered": covered, "closed": closed}


def main() -> int:
    parser = argparse.ArgumentParser(prog="lsmcpp_public.py")
    sub = parser.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("solve")
    p.add_argument("instance")
    p.add_argument("--iterations", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    p = sub.add_parser("score")
    p.add_argument("instance")
    p.add_argument("tours")
    args = parser.parse_args()
    with contextlib.redirect_stdout(sys.stderr):  # the public code prints its progress
        out = solve(args) if args.cmd == "solve" else score(args)
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
