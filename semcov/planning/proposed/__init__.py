"""The proposed planner's two steps: `decompose` (capability-constrained geodesic Voronoi: per-robot
BFS over admitted cells, argmin, unassigned) and `coverage` (nearest uncovered cell, capability-
constrained A*, implicit stitching). The planner itself is `plan_capability_aware` in
`semcov.planning.registry`.
"""
