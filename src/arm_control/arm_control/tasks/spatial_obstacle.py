"""Obstacle avoidance for a spatial arm: a barrier on the clearance between every link
capsule and every 3D obstacle (the formulas: :mod:`arm_control.tasks.spatial_obstacle_rows`).

The links are capsules fitted to the URDF's collision geometry
(:attr:`arm_sim.spatial_arm.SpatialArm.link_capsules`); the obstacles are the world's
spheres, capsules, boxes and floor (:mod:`arm_sim.world`).  One row per pair, named
``<link>_<obstacle>`` (``panda_link5_capsule1``): the same second-order barrier as the
planar arm's (:mod:`arm_control.tasks.obstacle`), standing at ``safety_distance +
margin`` of clearance, surface to surface.
"""

from __future__ import annotations

import numpy as np

from arm_control.state import ControlState
from arm_control.tasks.base import CompiledBarrierTask, Reference
from arm_control.tasks.spatial_obstacle_rows import spatial_obstacle_rows
from arm_msgs_py.paramspec import ParamError
from arm_sim.world import Obstacles

__all__ = ["SpatialObstacleTask"]


class SpatialObstacleTask(CompiledBarrierTask):
    """Barrier rows: each link capsule (``whole_arm``: all; else those the last joint
    carries, the hand) against each 3D obstacle."""

    name = "obstacle"
    summary = "obstacle barrier"

    def __init__(self, kp: float, kd: float, world: Obstacles, arm, margin: float,
                 whole_arm: bool = True) -> None:  # fmt: skip
        super().__init__(kp, kd)
        world.check_arm(True, repr(arm))
        if world.solids == 0:
            raise ParamError(
                "task_stack: the obstacle task needs obstacles: a spatial arm's are "
                "obstacles.spheres, capsules, boxes or floor, under /**"
            )
        self.arm = arm
        names, joint, _, _, _ = arm.link_capsules
        keep = np.ones(len(names), dtype=bool) if whole_arm else joint == arm.n - 1
        if not keep.any():
            raise ParamError(f"tasks.obstacle: {arm!r} has no link with collision geometry")
        self._keep = np.flatnonzero(keep)
        self._all = bool(keep.all())
        self.links = tuple(names[i] for i in self._keep)
        self.margin = float(margin)
        self.safety_distance = world.safety_distance
        self.barrier_distance = world.safety_distance + self.margin
        self.spheres = np.ascontiguousarray(world.spheres, dtype=float)
        self.capsules = np.ascontiguousarray(world.capsules, dtype=float)
        self.boxes = np.ascontiguousarray(world.boxes, dtype=float)
        self.floor, self.floor_z = bool(world.floor), float(world.floor_z)
        self.coordinates = tuple(f"{link}_{o}" for link in self.links for o in world.solid_names())
        self.fixed_reference = Reference.at_rest(
            self.coordinates, np.full(len(self.coordinates), self.barrier_distance)
        )

    def fill(self, state: ControlState, ref: Reference, out: np.ndarray) -> None:
        m = self.arm.link_motion(state.q, state.qd)
        k = self._keep
        a, b, radius, joint = (
            (m.a, m.b, m.radius, m.joint)
            if self._all
            else (m.a[k], m.b[k], m.radius[k], m.joint[k])
        )
        spatial_obstacle_rows(
            a, b, radius, joint, m.S, m.dS, self.spheres, self.capsules,
            self.boxes, self.floor,
            self.floor_z, self.barrier_distance, self.kp, self.kd, state.qd, out,
        )  # fmt: skip
