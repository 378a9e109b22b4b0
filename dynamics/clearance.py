"""Exact clearance of the quadruped's body against the world's box obstacles (Drake SceneGraph).

The footprint C-space (`dynamics.terrain`) is a raster of poses; a trajectory planned over it is
checked here against the exact box primitives of the world file (`Scene3D.boxes`): the body is a
`length x width` box from the step limit above the support under its centre (anything lower is
stepped over or onto, which the legs' own checks judge) up to its trunk top, every world box is an
anchored box of its true size, and the signed distance between them (Drake's
`QueryObject.ComputeSignedDistancePairwiseClosestPoints`, negative when they overlap) is taken at
every state of the trajectory: a wall beside the body or an overhang above it is found exactly,
whatever the height-field spacing. Frames: world x east, y north, z up, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

@dataclass(frozen=True)
class ClearanceResult:
    """Smallest signed distance (m) between the body box and an obstacle box along a trajectory,
    the state index where it occurs and whether that obstacle is an overhang."""

    min_distance_m: float
    at_state: int
    overhang: bool


class BoxClearance:
    """Signed distances between the quadruped's body box and a set of world boxes.

    Args:
        boxes: (x0, x1, y0, y1, bottom, top) world metres, bottom and top above the base ground.
        base_z: callable (x, y) -> base ground height (m) under a box centre.
        length_m, width_m, body_top_m: the body box (plan size, top above the support).
        step_m: the body box starts this high above the support (what the robot steps over).
    """

    def __init__(self, boxes, base_z, length_m: float, width_m: float, body_top_m: float, step_m: float):
        from pydrake.geometry import Box
        from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, CoulombFriction
        from pydrake.multibody.tree import SpatialInertia, UnitInertia
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.math import RigidTransform

        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        friction = CoulombFriction(1.0, 1.0)
        self.kinds: dict = {}
        for i, (x0, x1, y0, y1, bottom, top) in enumerate(boxes):
            if bottom <= 0 and top <= step_m + 1e-6:
                continue  # stepped onto
            cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            z0 = float(base_z(cx, cy))
            gid = plant.RegisterCollisionGeometry(plant.world_body(), RigidTransform([cx, cy, z0 + 0.5 * (bottom + top)]),
                                                  Box(x1 - x0, y1 - y0, top - bottom), f"box{i}", friction)
            self.kinds[gid] = bottom > 0
        if body_top_m <= step_m:
            raise ValueError(f"the trunk top ({body_top_m} m) must stand above the step limit ({step_m} m)")
        height = body_top_m - step_m
        self.body = plant.AddRigidBody("footprint", SpatialInertia(1.0, np.zeros(3), UnitInertia(0.1, 0.1, 0.1)))
        plant.RegisterCollisionGeometry(self.body, RigidTransform([0.0, 0.0, step_m + 0.5 * height]),
                                        Box(length_m, width_m, height), "footprint", friction)
        plant.Finalize()
        self.plant, self.scene_graph = plant, scene_graph
        self.diagram = builder.Build()
        self.ctx = self.diagram.CreateDefaultContext()
        self.plant_ctx = plant.GetMyMutableContextFromRoot(self.ctx)
        self.sg_ctx = scene_graph.GetMyContextFromRoot(self.ctx)

    @property
    def empty(self) -> bool:
        """No obstacle box to keep clear of."""
        return not self.kinds

    def along(self, xy_yaw: np.ndarray, support_z: np.ndarray, max_distance_m: float = 1.0) -> ClearanceResult:
        """Smallest signed distance over the poses (K, 3) world x, y (m), yaw (rad) with the body
        standing on support heights (K,) (m); distances beyond `max_distance_m` are not resolved."""
        from pydrake.math import RigidTransform, RotationMatrix

        best = ClearanceResult(math.inf, -1, False)
        for k, ((x, y, yaw), z) in enumerate(zip(np.asarray(xy_yaw, dtype=float), np.asarray(support_z, dtype=float))):
            self.plant.SetFreeBodyPose(self.plant_ctx, self.body, RigidTransform(RotationMatrix.MakeZRotation(yaw), [x, y, z]))
            query = self.scene_graph.get_query_output_port().Eval(self.sg_ctx)
            for pair in query.ComputeSignedDistancePairwiseClosestPoints(max_distance_m):
                if pair.distance < best.min_distance_m:
                    other = pair.id_B if pair.id_A not in self.kinds else pair.id_A
                    best = ClearanceResult(float(pair.distance), k, bool(self.kinds.get(other, False)))
        return best
