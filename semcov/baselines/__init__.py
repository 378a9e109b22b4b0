"""Capability-blind baseline planners (own implementations): DARP, boustrophedon, MFC, LS-MCPP.

Each module's `plan_<name>` has the planner signature of `semcov.planners.Planner` and is registered
in `semcov.planners.PLANNERS` under the name used by `--planner`.
"""
