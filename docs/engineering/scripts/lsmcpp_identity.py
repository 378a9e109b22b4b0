"""Record or compare LS-MCPP / MFC plans on seeded Table II configurations (issue 11/13 refactor).

    python docs/engineering/scripts/lsmcpp_identity.py record OUT.pkl [N]   # at the old commit
    python docs/engineering/scripts/lsmcpp_identity.py compare OUT.pkl      # at the new one

Configurations 0..N-1 of sweep seed 0 (default N = 50), each planner called as the benchmark calls
it (`make_plan(grid, team, name, seed=index, **params)`); `compare` fails on the first plan whose
paths, allocation or search statistics differ.
"""

from __future__ import annotations

import pickle
import sys

import numpy as np

from semcov.bench.configs import NoStartCell, make_config
from semcov.planners import make_plan

VARIANTS = [
    ("lsmcpp", {}),
    ("lsmcpp", {"granularity": "cell"}),
    ("lsmcpp", {"granularity": "half", "operator_priority": "random", "pool_sampling": "random", "iterations": 500}),
    ("lsmcpp", {"granularity": "cell", "operator_priority": "random", "pool_sampling": "random", "iterations": 500}),
    ("mfc", {}),
    ("mfc", {"spanning_tree": "kruskal"}),
]
KEYS = ("iterations", "accepted", "refused_removals", "initial_makespan", "best_makespan", "subcell_tour_moves",
        "split_cells", "bound", "tree_weights")


def run(n: int) -> dict:
    out = {}
    for k in range(n):
        try:
            cfg = make_config(k, 0)
        except NoStartCell:
            continue
        for v, (name, params) in enumerate(VARIANTS):
            plan = make_plan(cfg.grid, list(cfg.team), name, seed=k, **params)
            out[(k, v)] = {"paths": [np.asarray(p).copy() for p in plan.paths], "allocation": plan.allocation.copy(),
                           "info": {key: plan.info[key] for key in KEYS if key in plan.info}}
    return out


def main() -> None:
    mode, path = sys.argv[1], sys.argv[2]
    if mode == "record":
        n = int(sys.argv[3]) if len(sys.argv) > 3 else 50
        with open(path, "wb") as f:
            pickle.dump({"n": n, "plans": run(n)}, f)
        return
    with open(path, "rb") as f:
        ref = pickle.load(f)
    new = run(ref["n"])
    assert new.keys() == ref["plans"].keys()
    for key, a in ref["plans"].items():
        b = new[key]
        assert len(a["paths"]) == len(b["paths"]) and all(np.array_equal(p, q) for p, q in zip(a["paths"], b["paths"])), key
        assert np.array_equal(a["allocation"], b["allocation"]), key
        assert a["info"] == b["info"], (key, a["info"], b["info"])
    print(f"identical: {len(ref['plans'])} plans on {len({k for k, _ in ref['plans']})} configurations")


if __name__ == "__main__":
    main()
