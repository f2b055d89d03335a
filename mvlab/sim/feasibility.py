"""Whether a gripper can be placed for a grasp (paper V-D: "kinematically feasible and collision
free"): the approach does not come from below the table, and the opened gripper at the pre-grasp
and grasp poses touches nothing but the target (table, baskets, other objects).

The approach is the gripper's +Z axis; it comes from below the table when its world z component
is above ``max_approach_up`` (0: any rising approach). The collision check teleports the gripper
and runs pybullet's collision detection without stepping, so the world is left as it was; the
gripper is parked afterwards.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum

import numpy as np
import pybullet as p

from mvlab.sim.grasp_execution import GraspSettings
from mvlab.sim.gripper import Gripper

MAX_APPROACH_UP = 0.0
"""Default largest world z component of a feasible approach direction (unit vector)."""


class Infeasible(StrEnum):
    """Why a grasp placement was rejected (recorded reason strings)."""

    FROM_BELOW = "approach_from_below"
    BLOCKED_AT_GRASP = "blocked_at_grasp"
    BLOCKED_AT_PREGRASP = "blocked_at_pregrasp"


def approach_direction(orientation: np.ndarray) -> np.ndarray:
    """World approach direction (gripper +Z, unit) of a quaternion [x, y, z, w]."""
    return np.array(p.getMatrixFromQuaternion(list(map(float, orientation)))).reshape(3, 3)[:, 2]


def approach_allowed(cam_to_world: np.ndarray, max_approach_up: float) -> np.ndarray:
    """(V,) whether each view's approach direction (camera +Z, world frame) rises at most
    ``max_approach_up`` (world z component of the unit vector); poses (V, 4, 4)."""
    return np.asarray(cam_to_world)[:, 2, 2] <= max_approach_up


def gripper_blocked(client: int, gripper: Gripper, poses: Sequence[tuple[np.ndarray, np.ndarray]],
                    opening_m: float, body: int) -> int | None:
    """Index of the first pose (position metres, quaternion [x, y, z, w]) at which the gripper,
    opened to ``opening_m``, touches anything but ``body``; None when it touches nothing else.
    Objects do not move (no simulation step)."""
    try:
        for index, (position, orientation) in enumerate(poses):
            gripper.teleport(position, orientation, opening_m)
            p.performCollisionDetection(physicsClientId=client)
            if gripper.bodies_in_contact() - {body}:
                return index
        return None
    finally:
        gripper.park()


def placement_check(client: int, gripper: Gripper, position: np.ndarray, orientation: np.ndarray,
                    width_m: float, body: int, settings: GraspSettings | None = None,
                    max_approach_up: float = MAX_APPROACH_UP) -> Infeasible | None:
    """Why a grasp (grasp-frame pose, requested opening in metres) cannot be placed on ``body``,
    None when it can; the opening and pre-grasp pose are those ``execute_grasp`` uses."""
    settings = settings or GraspSettings()
    approach = approach_direction(orientation)
    if approach[2] > max_approach_up:
        return Infeasible.FROM_BELOW
    opening = gripper.geometry.clamp_width(width_m + settings.width_margin_m)
    position = np.asarray(position, dtype=float)
    pregrasp = position - settings.pregrasp_distance_m * approach
    hit = gripper_blocked(client, gripper, [(position, orientation), (pregrasp, orientation)],
                          opening, body)
    if hit is None:
        return None
    return (Infeasible.BLOCKED_AT_GRASP, Infeasible.BLOCKED_AT_PREGRASP)[hit]
