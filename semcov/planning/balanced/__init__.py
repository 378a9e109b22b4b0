"""The `balanced` planner: capability-aware coverage that minimises mission time in seconds.

Guarantees (the same as the proposed planner, `semcov.planning.registry.plan_capability_aware`):
- a cell is only ever allocated to a robot whose admitted set holds it and which reaches it from its
  start through its own admitted cells (0 % capability-infeasible allocation);
- every cell that some robot reaches that way is allocated to one robot, and covered by its walk;
- each walk only occupies the robot's admitted cells (`admitted=` overrides them, as motion
  grounding does when it re-decomposes, exactly as for the proposed planner).

Cost model (all times in seconds; `step_costs`):
- a move between 4-adjacent cells takes cell_size_m / v, with v the robot's nominal speed from its
  world-file motion limits (`semcov.config.motion.motion_of(robot)`): a quadruped's
  max_speed_mps (default 1.0 m/s), a UAV's cruise_speed_mps (default 2.0 m/s); a robot of platform
  "other" moves at 1.0 m/s;
- a change of heading between two consecutive moves adds a turn cost: a quadruped turns in place at
  max_yaw_rate_rps (default 1.5 rad/s), so pi/2 / yaw rate for a 90 degree turn (1.05 s) and pi / yaw
  rate for a reversal (2.09 s); a UAV does not yaw but stops and accelerates again along the new
  axis, which loses cruise / a seconds against flying on, with a = g tan(max_tilt_deg) its largest
  horizontal acceleration (2.0 / (9.81 tan 20 deg) = 0.56 s with the defaults), for a 90 degree turn
  and a reversal alike; a robot of platform "other" turns for free;
- the first move has no turn cost (the robot may start facing any way); a robot's time is the sum
  over its walk, and the mission time is the longest robot's time.
The UAV's grounded coverage schedule allows segment_time_factor (default 3) times the cruise time
per segment; the planner uses the nominal cruise speed, not that slack. Callers with measured
per-step durations (e.g. from motion grounding) pass their own `StepCost` per robot. With
objective="steps" (the `balanced_steps` planner, `plan_balanced_steps`) every move of every robot
costs 1 and turns nothing, so the same search minimises the makespan in moves instead.

Method:
1. Each robot's reach: BFS from its start through its admitted cells. A cell reached by exactly one
   robot is fixed to it, as is each robot's start cell (unless `admitted=` excludes it); the other
   reached cells are shared.
2. Start from the proposed planner's partition (the geodesic Voronoi: least grid-step distance,
   ties to the robot listed first), which is the additively weighted partition with zero offsets.
3. Offset search: a shared cell goes to the reaching robot with the least d_i + b_i (d_i: grid-step
   distance from robot i's start, b_i: its offset; ties to the robot listed first). Each round raises
   the offset of the robot whose walk takes longest to each of its next breakpoints (the values at
   which some of its shared cells change hands) and keeps the best partition if it lowers the
   objective. Regions of such a partition stay connected to their robot's start along shortest
   paths, so the coverage walks stay short.
4. Boundary editing: the longest robot hands shared cells on the border of another robot's region
   (most distant from its own start relative to the other robot's first) to that robot in chunks
   sized by the time gap, halving the chunk until a transfer lowers the pair's longer time; where
   the longest robot can hand nothing on, the next longest ones try in turn (cells then pass
   along a chain of neighbours).
4b. Seeded partitions (`seeds`): steps 2-4 again, three times, with each robot's distances taken
   from a seed cell of its reach instead of its start (farthest-first seeds, from robots 0, 1 and 2
   in turn, then Lloyd iterations towards the regions' centroids); the best of the four partitions
   goes on. A seeded region may lie beyond cells other robots own: the robot travels through them
   (through its own admitted cells) and covers only its region, so a team started close together
   (one staging area) or behind a narrow corridor no longer leaves robots idle.
5. Ordering: each robot's region is ordered by the fastest, under the cost model, of 17 walks
   (WALK_ORDERINGS): the project's coverage ordering (`semcov.planning.proposed.coverage.coverage_path`) and two
   row-lane orderings (`_lane_walk`, with and without running on through up to 3 non-target cells),
   these two each on the grid and its seven mirror images / transposes (which change their
   tie-breaks), and a run-by-run walk
   (`_segment_walk`: each maximal run of region cells along a row, or a column, walked end to end,
   the runs ordered and oriented by 2-opt on grid-step distances between run ends); the best one's
   first visits are then reordered by 2-opt on grid-step distances (`_tour_walk`) if that is faster.
6. Walk sharing and re-balancing: a shared cell of robot m that another robot's walk already passes
   goes to that robot (its walk is unchanged) when m's walk over the rest is faster; then step 4
   runs again on the walks; repeated until neither helps.
With `tours=True` every walk returns to its start (the walks' way back is a shortest path; the
partitions are scored with it, in seconds without its turns, and the 2-opt tour closes its loop).
Every partition is scored with real walks under the cost model (steps 3-4 and step 6's boundary
edits: the faster of the two row-lane orderings SCORED_ORDERINGS); the objective is the descending
vector of robot times, compared lexicographically (the longest first), and no step accepts a change
that raises the longest time. The proposed partition is the starting point; at the end the plan is
compared with the proposed plan (the proposed partition walked in the proposed ordering) and, if
the search ended above it, the proposed partition with its fastest walks (which the proposed
ordering is among) is returned instead, so the mission time never exceeds the proposed planner's.
Deterministic: `seed` is unused, and the search effort is bounded by a count of grid cells walked
(`walk_budget_cells`), not by the clock.

Modules: `cost` (the cost model), `bound` (lower bounds, for the benchmark),
`walks` (walk kernels), `orderings` (the 17 orderings and the fastest), `seeds` (seeded
partitions), `search` (the partition search).
"""

from __future__ import annotations

from semcov.planning.balanced.bound import lower_bound
from semcov.planning.balanced.cost import StepCost, mission_time_s, step_cost, team_step_costs, walk_time_s
from semcov.planning.balanced.search import plan_balanced, plan_balanced_steps

__all__ = ["StepCost", "lower_bound", "mission_time_s", "plan_balanced", "plan_balanced_steps", "step_cost", "team_step_costs", "walk_time_s"]
