"""The core layer: the values every other layer passes around, and the grid kernels.

Modules: `errors` (SemcovError, the one exception a user can cause), `taxonomy` (terrain classes and
capability profiles), `grid` (SemanticGrid: R x C class ids, -1 unknown), `team` (Robot, admitted
masks), `plans` (Plan, PlannerFailure), `frames` (cell (row, col) <-> metres, x east, y north),
`gridsearch` (BFS, A*, greedy coverage kernels). They import nothing of the project above them.
"""
