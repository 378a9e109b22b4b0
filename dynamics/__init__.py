"""Motion grounding: which capability-admitted cells can a robot's dynamics really reach?

It judges; it never plans. Given a grid, a team and a plan it returns verdicts (accept, refuse with
reason / measured value / limit / place, or undecided) and the cells each robot can dynamically
reach; `semcov.pipeline` re-decomposes with them. Motion limits, model parameters, planner settings,
3D geometry and grounding options are configuration: `semcov.config.motion` (pydantic).

    scene3d       seeded height fields from the semantic grid (ground, overhead, top); exact boxes; GLB export
    terrain       local patches around a grid step; hazards (faces, slopes, overhead, wall tops); footprint C-space
    kinodynamic   the straight walk / direct flight, else OMPL control-space segments (quadruped unicycle, UAV)
    shortcut      Dubins shortcuts and retiming of quadruped trajectories
    quadruped     Drake MultibodyPlant checks: IK footholds, leg clearance, swing, torques; stance sims
    clearance     Drake SceneGraph signed distance of the body box to the world's boxes
    uav           Drake QuadrotorPlant closed-loop tracking with rotor-thrust limits
    gait          the crawl's phases planned on the terrain (GaitConfig, plan_crawl)
    walk          crawl-gait contact simulation: WalkPlant, CrawlController and WalkLog composed (WalkConfig)
    feasibility   GroundingSession (plain values in: grid, team, geometry, seed) and its report; verdicts,
                  cache, grounders and reach hold the Verdict, the cache, the Grounder protocol and the BFS
                  (the World adapter is `semcov.pipeline.grounding`)
    execute       walk / re-fly a grounding's accepted steps (ExecutionOptions -> ExecutionReport; the CLI is
                  `semcov.run.execute`)
    cases         validation worlds with truths from physics (cases_route: stairs, plateaus, walls, debris);
                  validation: judging and running them
    viz           verdict maps

Frames: x east, y north, z up, metres, origin at the grid's bottom-left corner (`semcov.core.frames`). Heavy imports
(pydrake, ompl) happen inside the functions that need them.
"""
