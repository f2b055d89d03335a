"""Pushing an object across the table with the gripper's palm (a pre-grasp motion).

The palm leads: the gripper is turned with its approach (+Z) pointing up and its closing axis
(+X) across the push, so the palm box (17 cm across, ``GripperGeometry.palm_size_m``) stands on
the table as a flat fence with the closed fingers above it. A fence wider than the object's face
turns the face flush with it as it pushes (two open fingertips would let a box's corner nest
between them). The motion: placed ``standoff_m`` behind the start point, at ``clearance_m`` above
the table, driven along the push at ``speed_m_s``, drawn back and lifted clear, then parked. It
draws no random numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from mvlab.bounds import require_positive
from mvlab.sim.grasp_execution import Clock, min_jerk_path
from mvlab.sim.gripper import Gripper


@dataclass(frozen=True)
class PushSettings:
    """Metres and metres per second: the palm's height above the table, the run-up behind the
    start point, the push speed, the draw-back after it and the lift before parking."""

    clearance_m: float = 0.004
    standoff_m: float = 0.05
    speed_m_s: float = 0.1
    draw_back_m: float = 0.03
    lift_m: float = 0.2

    def __post_init__(self) -> None:
        require_positive(self, "clearance_m", "standoff_m", "speed_m_s", "draw_back_m", "lift_m")


def palm_orientation(direction_xy: np.ndarray) -> np.ndarray:
    """Quaternion [x, y, z, w] of a palm-first push along a horizontal direction (2,): approach
    +Z up, closing +X horizontal across the push, so the palm's face looks along it."""
    d = np.asarray(direction_xy, dtype=np.float64)
    d = np.array([d[0], d[1], 0.0]) / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    x = np.cross(z, d)
    return Rotation.from_matrix(np.column_stack([x, np.cross(z, x), z])).as_quat()


def palm_push(gripper: Gripper, start_xy: np.ndarray, direction_xy: np.ndarray,
              distance_m: float, table_z: float, settings: PushSettings | None = None) -> float:
    """Push with the palm's face from ``start_xy`` (world metres, where the face begins) along
    ``direction_xy`` by ``distance_m``; returns the simulated seconds it took."""
    settings = settings or PushSettings()
    if not np.isfinite(distance_m) or distance_m < 0:
        raise ValueError(f"push distance must be finite metres >= 0, got {distance_m}")
    g = gripper.geometry
    d = np.asarray(direction_xy, dtype=np.float64)
    d = np.array([d[0], d[1], 0.0]) / np.linalg.norm(d)
    orientation = palm_orientation(d[:2])
    # the grasp frame sits above the palm: palm spans z in [face - depth, face] of the frame
    height = table_z + settings.clearance_m - (g.palm_face_z_m - g.palm_size_m[2])
    face_to_frame = g.palm_size_m[1] / 2  # the palm's face lies half its depth ahead
    start = np.array([start_xy[0], start_xy[1], height]) - face_to_frame * d
    behind = start - settings.standoff_m * d
    end = start + distance_m * d
    back = end - settings.draw_back_m * d
    up = back + np.array([0.0, 0.0, settings.lift_m])
    clock = Clock(gripper.client)
    try:
        gripper.teleport(behind, orientation, 0.0)
        for a, b, speed in ((behind, end, settings.speed_m_s), (end, back, settings.speed_m_s),
                            (back, up, 2 * settings.speed_m_s)):
            for target in min_jerk_path(a, b, speed, clock):
                gripper.move_to(target, orientation)
                clock.step()
    finally:
        gripper.park()
    return clock.steps * clock.dt
