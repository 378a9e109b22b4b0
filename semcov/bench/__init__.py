"""Benchmarks, run as `python -m semcov.bench NAME ...`.

Each benchmark is a module with `add_arguments(parser)` and `main(args) -> int`, registered in
`SUBCOMMANDS` by name.
"""

SUBCOMMANDS: dict[str, str] = {
    "core": "semcov.bench.core",
    "table2": "semcov.bench.table2",
    "resolution": "semcov.bench.resolution",
    "payload": "semcov.bench.payload",
    "faults": "semcov.bench.faults",
    "closedloop": "semcov.bench.closedloop",
    "load": "semcov.mission.load",
    "grounding": "semcov.bench.grounding",
    "execution": "semcov.bench.execution",
    "walkable-step": "semcov.bench.walkable",
    "warm": "semcov.bench.warm",
    "city": "semcov.bench.city",
    "perception-worlds": "semcov.bench.perception_worlds",
    "safety": "semcov.bench.safety",
    "planning-threshold": "semcov.bench.planning_threshold",
    "optimality": "semcov.bench.optimality",
    "speed": "semcov.bench.speed",
    "staging": "semcov.bench.staging",
    "lsmcpp-public": "semcov.bench.lsmcpp_public",
    "deconfliction": "semcov.bench.deconfliction",
    "dropout": "semcov.bench.dropout",
}
