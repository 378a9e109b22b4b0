"""Capability-blind baseline planners (own implementations): DARP, boustrophedon, MFC, LS-MCPP.

Each module's `plan_<name>` has the planner signature of `semcov.planning.registry.Planner` and is registered
in `semcov.planning.registry.PLANNERS` under the name used by `--planner`.
"""
