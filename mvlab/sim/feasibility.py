"""Whether a gripper can be placed for a grasp (paper V-D: "kinematically feasible and collision
free"): the approach does not come from below the table; the object's observed cloud has points
between the opened fingers (a grasp closing on empty space is no grasp: the check GPD-style
detectors make on the cloud); the opened gripper touches nothing, the target included, at the
grasp pose and at poses every centimetre back along the approach to the pre-grasp pose (an
open finger or the palm brushing the object on the way in pushes it out of the grasp).

The approach is the gripper's +Z axis; it comes from below the table when its world z component
is above ``max_approach_up`` (0: any rising approach). The collision check teleports the gripper
and runs pybullet's collision detection without stepping, so the world is left as it was; the
gripper is parked afterwards.

Also the geometry of a grasp on the observed cloud that the network methods use to size and
order their grasps: the opening the points between the fingers need (``clearing_width``), the
jaws centred on them (``centred_jaws``), whether the jaws meet their outline inside a friction
cone (``contacts_antipodal``) and gravity's arm about the jaws (``gravity_lever``).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum

import numpy as np
import pybullet as p

from mvlab.sim.grasp_execution import GraspSettings
from mvlab.sim.gripper import Gripper, GripperGeometry

MAX_APPROACH_UP = 0.0
"""Default largest world z component of a feasible approach direction (unit vector)."""


class Infeasible(StrEnum):
    """Why a grasp placement was rejected (recorded reason strings)."""

    FROM_BELOW = "approach_from_below"
    NOTHING_BETWEEN_FINGERS = "nothing_between_fingers"
    BLOCKED_AT_GRASP = "blocked_at_grasp"
    BLOCKED_ON_APPROACH = "blocked_on_approach"


def grasp_axes(orientation: np.ndarray) -> np.ndarray:
    """(3, 3) grasp frame axes in the world (columns: closing X, Y, approach Z) of a quaternion
    [x, y, z, w]."""
    return np.array(p.getMatrixFromQuaternion(list(map(float, orientation)))).reshape(3, 3)


def approach_direction(orientation: np.ndarray) -> np.ndarray:
    """World approach direction (gripper +Z, unit) of a quaternion [x, y, z, w]."""
    return grasp_axes(orientation)[:, 2]


def approach_allowed(cam_to_world: np.ndarray, max_approach_up: float) -> np.ndarray:
    """(V,) whether each view's approach direction (camera +Z, world frame) rises at most
    ``max_approach_up`` (world z component of the unit vector); poses (V, 4, 4)."""
    return np.asarray(cam_to_world)[:, 2, 2] <= max_approach_up


APPROACH_STEP_M = 0.01
"""Spacing of the gripper poses checked along the approach (metres)."""

MIN_POINTS_BETWEEN_FINGERS = 5
"""Observed cloud points a feasible grasp needs between the opened fingers."""


def _in_grasp_frame(points: np.ndarray, position: np.ndarray,
                    orientation: np.ndarray) -> np.ndarray:
    """(N, 3) world points (metres) in the grasp frame of a pose (quaternion [x, y, z, w])."""
    rotation = grasp_axes(orientation)
    return (np.asarray(points, dtype=np.float64) - np.asarray(position, dtype=float)) @ rotation


def _in_finger_slab(local: np.ndarray, geometry: GripperGeometry) -> np.ndarray:
    """Which grasp-frame points lie in the fingers' slab: |y| <= pad width / 2 and palm face <=
    z <= fingertips."""
    return ((np.abs(local[:, 1]) <= geometry.pad_width_m / 2)
            & (local[:, 2] >= geometry.palm_face_z_m) & (local[:, 2] <= geometry.fingertip_z_m))


def points_between_fingers(points: np.ndarray, position: np.ndarray, orientation: np.ndarray,
                           opening_m: float, geometry: GripperGeometry) -> int:
    """Points of an (N, 3) world cloud (metres) between the fingers opened to ``opening_m`` (GPD's
    closing region: |x| <= opening / 2, |y| <= pad width / 2, palm face <= z <= fingertips in
    the grasp frame). A partial view often shows only the top of what the pads will hold, so
    the region spans the fingers' whole depth, not only the pads'."""
    local = _in_grasp_frame(points, position, orientation)
    return int((_in_finger_slab(local, geometry) & (np.abs(local[:, 0]) <= opening_m / 2)).sum())


def clearing_width(points: np.ndarray, position: np.ndarray, orientation: np.ndarray,
                   geometry: GripperGeometry) -> float:
    """Opening (metres) the fingers need to pass the observed points of an (N, 3) world cloud on
    the way in: twice the largest |x| of the points inside the fingers' slab (|y| <= pad width
    / 2, palm face <= z <= fingertips, grasp frame); 0 when none lies there."""
    local = _in_grasp_frame(points, position, orientation)
    slab = _in_finger_slab(local, geometry)
    return float(2 * np.abs(local[slab, 0]).max()) if slab.any() else 0.0


def centred_jaws(points: np.ndarray, position: np.ndarray, orientation: np.ndarray,
                 geometry: GripperGeometry) -> tuple[np.ndarray, float]:
    """The grasp position (3,) moved along its closing axis to the middle of the observed
    points inside the fingers' slab, and the opening (metres) they then need (their extent
    along that axis); the position unchanged and 0 when none lies there.

    Both fingers close symmetrically, so an object held off-centre is pushed across the table
    until the second finger meets it (a tall box topples) or, near the stroke, one finger lands
    on it; centring the jaws on the cloud first keeps the grasp's place along the pads and its
    angle, and closes on the object where it stands."""
    local = _in_grasp_frame(points, position, orientation)
    slab = _in_finger_slab(local, geometry)
    if not slab.any():
        return np.asarray(position, dtype=float), 0.0
    low, high = local[slab, 0].min(), local[slab, 0].max()
    closing = grasp_axes(orientation)[:, 0]
    return np.asarray(position, dtype=float) + (low + high) / 2 * closing, float(high - low)


CONTACT_BINS = 4
"""Strips across the pads' width (``contact_slopes``) or along their length (``contact_flare``)
in which the outline is read at each jaw."""


def contact_slopes(points: np.ndarray, position: np.ndarray, orientation: np.ndarray,
                   geometry: GripperGeometry) -> tuple[float, float] | None:
    """How far the observed outline where each jaw meets it turns from square to the closing
    axis: |dx / dy| of a line through the outermost point of each strip (``CONTACT_BINS``
    across the pads' width) of the points inside the fingers' slab, seen along the approach
    (grasp frame), at the -x and +x jaw; None when fewer than two strips hold points.

    A contact's normal lies in a friction cone of coefficient mu about the closing axis when its
    slope is at most mu: a grasp across a box's corner meets two faces at 45 degrees (slope 1)
    and squeezes the box out; across a cylinder's axis both slopes are near 0, off it they grow.
    """
    local = _in_grasp_frame(points, position, orientation)
    half = geometry.pad_width_m / 2
    slopes = _outline_slopes(local[_in_finger_slab(local, geometry)], 1, -half, 2 * half)
    return None if slopes is None else (abs(slopes[0]), abs(slopes[1]))


def contact_flare(points: np.ndarray, position: np.ndarray, orientation: np.ndarray,
                  geometry: GripperGeometry) -> float | None:
    """How far the observed outline still widens along the approach where the pads hold it:
    dx / dz of a line through the outermost point of each strip (``CONTACT_BINS`` along the
    pads' length, fingertips last) of the points in the pads' reach (|y| <= pad width / 2),
    at each jaw, outward positive; the larger of the two; None when fewer than two strips
    hold points.

    Past its widest section an object narrows towards the palm: the pads then meet surfaces
    facing the palm, and squeezing drives the object out of the fingers along the approach
    (pads above a lying can's axis, on a box's rounded edge). Slopes above mu put the contact
    normal outside the friction cone."""
    local = _in_grasp_frame(points, position, orientation)
    low_z = geometry.fingertip_z_m - geometry.pad_length_m
    reach = local[(np.abs(local[:, 1]) <= geometry.pad_width_m / 2) & (local[:, 2] >= low_z)
                  & (local[:, 2] <= geometry.fingertip_z_m)]
    slopes = _outline_slopes(reach, 2, low_z, geometry.pad_length_m)
    return None if slopes is None else max(slopes[1], -slopes[0])


def _outline_slopes(local: np.ndarray, axis: int, start: float,
                    length: float) -> tuple[float, float] | None:
    """Slopes dx / d(axis) of lines through the -x and the +x outermost of the grasp-frame points
    (N, 3) in each of ``CONTACT_BINS`` strips of [start, start + length] (metres) along grasp
    axis ``axis``; None when fewer than two strips hold points."""
    strip = np.clip(((local[:, axis] - start) / length * CONTACT_BINS).astype(int), 0,
                    CONTACT_BINS - 1)
    used = np.unique(strip)
    if len(used) < 2:
        return None
    along = np.array([local[strip == s, axis].mean() for s in used])
    low = np.array([local[strip == s, 0].min() for s in used])
    high = np.array([local[strip == s, 0].max() for s in used])
    return float(np.polyfit(along, low, 1)[0]), float(np.polyfit(along, high, 1)[0])


def contacts_antipodal(points: np.ndarray, position: np.ndarray, orientation: np.ndarray,
                       geometry: GripperGeometry, mu: float) -> bool:
    """Whether both jaws meet the observed outline within the friction cone of coefficient
    ``mu``: seen along the approach (``contact_slopes``) and along it (``contact_flare``);
    a test that has too few points to tell passes."""
    slopes = contact_slopes(points, position, orientation, geometry)
    if slopes is not None and max(slopes) > mu:
        return False
    flare = contact_flare(points, position, orientation, geometry)
    return flare is None or flare <= mu


def gravity_lever(points: np.ndarray, position: np.ndarray, orientation: np.ndarray) -> float:
    """The arm (metres) with which gravity turns a held object about the jaws' closing axis:
    |(world up x closing axis) . (c - position)|, c the centre of the bounding box of the
    observed (N, 3) world points (a partial cloud's centroid lies towards the camera; its box
    centre less so). 0 for a vertical closing axis; for a horizontal one the horizontal offset
    of c across it. Only the pads' friction resists that torque."""
    pts = np.asarray(points, dtype=np.float64)
    centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
    across = np.cross([0.0, 0.0, 1.0], grasp_axes(orientation)[:, 0])
    return abs(float(across @ (centre - np.asarray(position, dtype=float))))


def gripper_blocked(client: int, gripper: Gripper, poses: Sequence[tuple[np.ndarray, np.ndarray]],
                    opening_m: float, allowed: Sequence[set[int]]) -> int | None:
    """Index of the first pose (position metres, quaternion [x, y, z, w]) at which the gripper,
    opened to ``opening_m``, touches a body not in that pose's ``allowed`` set; None when none
    does. Objects do not move (no simulation step)."""
    try:
        for index, ((position, orientation), ok) in enumerate(zip(poses, allowed, strict=True)):
            gripper.teleport(position, orientation, opening_m)
            p.performCollisionDetection(physicsClientId=client)
            if gripper.bodies_in_contact() - ok:
                return index
        return None
    finally:
        gripper.park()


def placement_check(client: int, gripper: Gripper, position: np.ndarray, orientation: np.ndarray,
                    width_m: float, body: int, settings: GraspSettings | None = None,
                    max_approach_up: float = MAX_APPROACH_UP, cloud: np.ndarray | None = None,
                    min_points: int = MIN_POINTS_BETWEEN_FINGERS) -> Infeasible | None:
    """Why a grasp (grasp-frame pose, requested opening in metres) cannot be placed on ``body``,
    None when it can; the opening and pre-grasp pose are those ``execute_grasp`` uses. ``cloud``
    (N, 3) world metres: the target's observed points (None: no between-fingers test)."""
    settings = settings or GraspSettings()
    approach = approach_direction(orientation)
    if approach[2] > max_approach_up:
        return Infeasible.FROM_BELOW
    opening = gripper.geometry.clamp_width(width_m + settings.width_margin_m)
    position = np.asarray(position, dtype=float)
    if cloud is not None and points_between_fingers(cloud, position, orientation, opening,
                                                    gripper.geometry) < min_points:
        return Infeasible.NOTHING_BETWEEN_FINGERS
    # the grasp pose, then back along the approach to the pre-grasp pose every APPROACH_STEP_M
    steps = np.linspace(0.0, settings.pregrasp_distance_m,
                        int(np.ceil(settings.pregrasp_distance_m / APPROACH_STEP_M)) + 1)
    poses = [(position - d * approach, orientation) for d in steps]
    hit = gripper_blocked(client, gripper, poses, opening, [set()] * len(poses))
    if hit is None:
        return None
    return Infeasible.BLOCKED_AT_GRASP if hit == 0 else Infeasible.BLOCKED_ON_APPROACH
