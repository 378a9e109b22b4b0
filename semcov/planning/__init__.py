"""The planning stage: coverage planners that turn a grid and a team into a Plan.

Modules: `registry` (the Planner protocol, PLANNERS, make_plan, planner_names), `proposed`
(capability-constrained Voronoi decomposition and coverage ordering), `balanced` (the
mission-time planner: cost model, lower bound, walks, partition search), `baselines` (DARP,
boustrophedon, MFC, LS-MCPP, ...), `metrics` (coverage, infeasible allocation, makespan) and `viz`
(partition and path figures). Planning knows nothing of dynamics, perception or sharing.
"""
