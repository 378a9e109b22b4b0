"""Mean mission time and planning time of the `balanced` planner with other ordering sets (issue 13).

    .venv/bin/python docs/engineering/scripts/balanced_variants.py FIRST LAST SCORED:WALK [SCORED:WALK ...]

plans Table II configurations FIRST..LAST-1 (`semcov.bench.configs.make_config(i, 0)`) once per
variant. SCORED (the orderings steps 3-4 score partitions with): `lanes2` (the two row-lane
orderings, the default since session 2026-12-17 (2)), `greedy+lanes2` (with the greedy ordering, as
before); WALK (the orderings of steps 5-6): `17` (the default: the greedy ordering in its own frame
only), `24` (all, as before), `9` (row lanes with skip on the 8 frames, and the greedy ordering).
Prints per variant the mean mission time (s), the median planning time and the CPU time per plan.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import semcov.planners_balanced as pb
from semcov.bench.configs import NoStartCell, make_config

G0, L0, LT = ("greedy", False, False, False), ("lanes-skip", False, False, False), ("lanes-skip", True, False, False)
SCORED = {"lanes2": (L0, LT), "greedy+lanes2": (G0, L0, LT)}
WALK = {"24": pb.ORDERINGS, "17": tuple(o for o in pb.ORDERINGS if o[0] != "greedy" or o == G0),
        "9": tuple(o for o in pb.ORDERINGS if o[0] == "lanes-skip" or o == G0)}


def main(argv: list[str]) -> None:
    first, last = int(argv[0]), int(argv[1])
    configs = []
    for i in range(first, last):
        try:
            configs.append(make_config(i, 0))
        except NoStartCell:
            pass
    pb.plan_balanced(configs[0].grid, list(configs[0].team))  # load the compiled kernels
    for spec in argv[2:]:
        scored, walk = spec.split(":")
        pb.SCORED_ORDERINGS, pb.SCORED, pb.WALK_ORDERINGS = SCORED[scored], len(SCORED[scored]), WALK[walk]
        cpu0 = time.process_time()
        missions, runtimes = [], []
        for cfg in configs:
            plan = pb.plan_balanced(cfg.grid, list(cfg.team))
            missions.append(plan.info["mission_time_s"])
            runtimes.append(plan.runtime_s)
        cpu = (time.process_time() - cpu0) / len(configs)
        print(f"{spec:18s} {len(configs)} configs: mean mission time {np.mean(missions):.3f} s, "
              f"median planning {1000 * np.median(runtimes):.1f} ms, CPU {1000 * cpu:.1f} ms/plan", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
