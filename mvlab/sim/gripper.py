"""A floating two-finger parallel gripper with a Robotiq 2F-140-like stroke, built in pybullet.

Frame convention (the grasp frame, also the gripper body's base frame): the origin is midway
between the two finger pads, +Z is the approach direction (palm towards fingertips), +X is the
direction the fingers close along (the fingers move along +-X), Y = Z x X. Orientations are
quaternions [x, y, z, w] (pybullet order). The gripper floats: a fixed constraint with a force
limit drags its base to a target pose, so grasps are not limited by arm kinematics.

The model is a palm box and two prismatic finger links carrying friction pads; both fingers are
commanded to the same opening (and a gear constraint keeps them symmetric), which grasps more
reliably than the linkage of the real gripper, whose mimic joints need a chain of gear constraints.
Default sizes follow the paper's Robotiq 2F-140: 140 mm stroke, pads about 38 x 27 mm, fingers
reaching 75 mm past the palm, a palm wide enough to carry both fingers fully open.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

PAD_FRICTION = 1.0
PALM_MASS_KG = 0.8
FINGER_MASS_KG = 0.05
# a finger speed limit no finger reaches (pybullet's position motor needs one)
UNLIMITED_SPEED_M_S = 1e3


@dataclass(frozen=True)
class GripperGeometry:
    """Finger and palm dimensions in metres, in the grasp frame (see module docstring).

    stroke_m: largest opening between the pads' inner faces.
    pad_length_m: pad extent along Z (approach); the grasp point is the pad's centre.
    pad_width_m: pad extent along Y.
    pad_thickness_m: pad extent along X (closing direction).
    finger_depth_m: distance along Z from the palm's front face to the fingertips.
    palm_size_m: palm box extents along (X, Y, Z).
    """

    stroke_m: float = 0.14
    pad_length_m: float = 0.038
    pad_width_m: float = 0.027
    pad_thickness_m: float = 0.008
    finger_depth_m: float = 0.075
    palm_size_m: tuple[float, float, float] = (0.17, 0.07, 0.07)

    def __post_init__(self) -> None:
        sizes = (self.stroke_m, self.pad_length_m, self.pad_width_m, self.pad_thickness_m,
                 self.finger_depth_m, *self.palm_size_m)
        if not all(np.isfinite(s) and s > 0 for s in sizes):
            raise ValueError(f"GripperGeometry: all sizes must be positive metres, got {self}")
        if self.finger_depth_m < self.pad_length_m:
            raise ValueError(
                f"GripperGeometry: finger_depth_m ({self.finger_depth_m}) must be at least "
                f"pad_length_m ({self.pad_length_m})")

    @property
    def fingertip_z_m(self) -> float:
        """Z of the fingertips in the grasp frame (how far they reach past the grasp point)."""
        return self.pad_length_m / 2

    @property
    def palm_face_z_m(self) -> float:
        """Z of the palm's front face in the grasp frame (negative: behind the grasp point)."""
        return self.fingertip_z_m - self.finger_depth_m

    def clamp_width(self, width_m: float) -> float:
        """Opening in metres limited to the stroke [0, stroke_m]."""
        if not np.isfinite(width_m):
            raise ValueError(f"gripper width must be finite metres, got {width_m}")
        return float(np.clip(width_m, 0.0, self.stroke_m))

    def corners(self, width_m: float) -> np.ndarray:
        """(16, 3) grasp-frame corners (metres) of both fingers opened to width_m and the palm."""
        half = self.clamp_width(width_m) / 2
        xs = (-half - self.pad_thickness_m, half + self.pad_thickness_m)
        ys = (-self.pad_width_m / 2, self.pad_width_m / 2)
        zs = (self.palm_face_z_m, self.fingertip_z_m)
        fingers = [(x, y, z) for x in xs for y in ys for z in zs]
        px, py, pz = (s / 2 for s in self.palm_size_m)
        palm = [(x, y, z) for x in (-px, px) for y in (-py, py)
                for z in (self.palm_face_z_m, self.palm_face_z_m - 2 * pz)]
        return np.array(fingers + palm)


def clear_of_floor(positions: np.ndarray, rotations: np.ndarray, geometry: GripperGeometry,
                   floor_z: float, clearance_m: float = 0.005,
                   min_descent: float = 0.3, opening_m: float | None = None) -> np.ndarray:
    """Grasp positions (N, 3) moved back along their approach until the gripper's lowest corner,
    opened to ``opening_m`` (None: the full stroke), is clearance_m above floor_z (world metres;
    the table top). On a tilted approach the lower finger of a wide-open gripper reaches lower
    (half the opening x the sine of the tilt), so the opening the grasp will use backs it off
    less than the full stroke would.

    rotations (N, 3, 3): grasp frame to world. Only poses whose approach descends (world z of
    +Z at most -min_descent) move: backing off a near-horizontal approach barely rises.
    """
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    rotations = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    corners = geometry.corners(geometry.stroke_m if opening_m is None else opening_m)
    lowest = positions[:, 2] + np.einsum("nj,kj->nk", rotations[:, 2], corners).min(axis=1)
    approach_z = rotations[:, 2, 2]
    need = np.maximum(floor_z + clearance_m - lowest, 0.0)
    shift = np.where(approach_z <= -min_descent, need / np.maximum(-approach_z, 1e-9), 0.0)
    return positions - shift[:, None] * rotations[:, :, 2]


class Gripper:
    """The gripper body in one pybullet client, its pose constraint and finger motors.

    Every pybullet call passes the client id. Joint i (0: finger at -X, 1: finger at +X) has
    position q_i in metres, the distance of that pad's inner face from the grasp frame's YZ plane,
    so the opening is q_0 + q_1. park_position (metres) is where the gripper waits between
    attempts, out of the workspace; max_force_n bounds the pose constraint and the gear coupling.
    """

    def __init__(self, client: int, geometry: GripperGeometry | None = None,
                 park_position: tuple[float, float, float] = (0.0, 0.0, 5.0),
                 max_force_n: float = 400.0) -> None:
        self.client = client
        self.geometry = geometry or GripperGeometry()
        self.park_position = tuple(float(v) for v in park_position)
        self.max_force_n = float(max_force_n)
        self.body_id = self._create_body()
        self.finger_links = (0, 1)
        self._limit_fingers()
        self.constraint_id = p.createConstraint(
            self.body_id, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], self.park_position,
            physicsClientId=client)
        self._gear_id = p.createConstraint(
            self.body_id, 0, self.body_id, 1, p.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0],
            physicsClientId=client)
        p.changeConstraint(self._gear_id, gearRatio=-1.0, maxForce=self.max_force_n,
                           erp=0.8, physicsClientId=client)
        self.park()

    def _create_body(self) -> int:
        g = self.geometry
        c = self.client
        palm_half = np.asarray(g.palm_size_m) / 2
        palm_center = [0.0, 0.0, g.palm_face_z_m - palm_half[2]]
        palm_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=palm_half.tolist(),
                                          collisionFramePosition=palm_center, physicsClientId=c)
        palm_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=palm_half.tolist(),
                                       visualFramePosition=palm_center,
                                       rgbaColor=[0.3, 0.3, 0.35, 1], physicsClientId=c)
        finger_half = [g.pad_thickness_m / 2, g.pad_width_m / 2, g.finger_depth_m / 2]
        finger_center_z = g.fingertip_z_m - g.finger_depth_m / 2
        cols, viss = [], []
        for side in (-1.0, 1.0):
            center = [side * g.pad_thickness_m / 2, 0.0, finger_center_z]
            cols.append(p.createCollisionShape(p.GEOM_BOX, halfExtents=finger_half,
                                               collisionFramePosition=center,
                                               physicsClientId=c))
            viss.append(p.createVisualShape(p.GEOM_BOX, halfExtents=finger_half,
                                            visualFramePosition=center,
                                            rgbaColor=[0.1, 0.1, 0.1, 1], physicsClientId=c))
        return p.createMultiBody(
            baseMass=PALM_MASS_KG, baseCollisionShapeIndex=palm_col,
            baseVisualShapeIndex=palm_vis, basePosition=self.park_position,
            linkMasses=[FINGER_MASS_KG, FINGER_MASS_KG],
            linkCollisionShapeIndices=cols, linkVisualShapeIndices=viss,
            linkPositions=[[0, 0, 0], [0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
            linkInertialFramePositions=[[-g.pad_thickness_m / 2, 0, finger_center_z],
                                        [g.pad_thickness_m / 2, 0, finger_center_z]],
            linkInertialFrameOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
            linkParentIndices=[0, 0],
            linkJointTypes=[p.JOINT_PRISMATIC, p.JOINT_PRISMATIC],
            linkJointAxis=[[-1, 0, 0], [1, 0, 0]],
            physicsClientId=c)

    def _limit_fingers(self) -> None:
        half_stroke = self.geometry.stroke_m / 2
        for link in self.finger_links:
            p.changeDynamics(self.body_id, link, jointLowerLimit=0.0,
                             jointUpperLimit=half_stroke, lateralFriction=PAD_FRICTION,
                             spinningFriction=0.002, frictionAnchor=True,
                             physicsClientId=self.client)

    def exists(self) -> bool:
        """Whether this gripper's body and pose constraint are still in the client.

        pybullet.resetSimulation removes them (and may hand their ids to new bodies), so a
        world reset needs a new Gripper.
        """
        try:
            info = p.getConstraintInfo(self.constraint_id, physicsClientId=self.client)
        except p.error:
            return False
        return info[0] == self.body_id and p.getNumJoints(
            self.body_id, physicsClientId=self.client) == len(self.finger_links)

    def teleport(self, position: np.ndarray, orientation: np.ndarray, width_m: float) -> None:
        """Place the gripper at a pose (metres, quaternion) opened to width_m, at rest."""
        half = self.geometry.clamp_width(width_m) / 2
        pos, orn = list(map(float, position)), list(map(float, orientation))
        p.resetBasePositionAndOrientation(self.body_id, pos, orn, physicsClientId=self.client)
        p.resetBaseVelocity(self.body_id, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        for link in self.finger_links:
            p.resetJointState(self.body_id, link, half, 0.0, physicsClientId=self.client)
        self.move_to(pos, orn)
        self.command_width(2 * half, force_n=self.max_force_n)

    def move_to(self, position: np.ndarray, orientation: np.ndarray) -> None:
        """Set the pose (metres, quaternion) the constraint drags the grasp frame towards."""
        p.changeConstraint(self.constraint_id, jointChildPivot=list(map(float, position)),
                           jointChildFrameOrientation=list(map(float, orientation)),
                           maxForce=self.max_force_n, physicsClientId=self.client)

    def command_width(self, width_m: float, force_n: float,
                      speed_m_s: float | None = None) -> None:
        """Drive both fingers towards an opening (metres), each pushing with at most force_n and,
        where speed_m_s is given, moving at most that fast (metres per second; None: as fast
        as the force drives the finger's mass, about 1.7 m/s at 40 N)."""
        half = self.geometry.clamp_width(width_m) / 2
        for link in self.finger_links:
            p.setJointMotorControl2(self.body_id, link, p.POSITION_CONTROL, targetPosition=half,
                                    force=force_n, maxVelocity=speed_m_s or UNLIMITED_SPEED_M_S,
                                    physicsClientId=self.client)

    def width(self) -> float:
        """Current opening between the pads' inner faces in metres."""
        states = p.getJointStates(self.body_id, list(self.finger_links),
                                  physicsClientId=self.client)
        return float(states[0][0] + states[1][0])

    def finger_speed(self) -> float:
        """Largest finger joint speed in metres per second."""
        states = p.getJointStates(self.body_id, list(self.finger_links),
                                  physicsClientId=self.client)
        return float(max(abs(states[0][1]), abs(states[1][1])))

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Grasp frame position (metres) and orientation [x, y, z, w] in the world."""
        pos, orn = p.getBasePositionAndOrientation(self.body_id, physicsClientId=self.client)
        return np.array(pos), np.array(orn)

    def fingers_touching(self, body_id: int) -> tuple[bool, bool]:
        """Whether each finger (-X, +X) is in contact with body_id after the last step."""
        return tuple(
            len(p.getContactPoints(self.body_id, body_id, link, -1,
                                   physicsClientId=self.client)) > 0
            for link in self.finger_links)

    def touching(self, body_id: int) -> bool:
        """Whether any part of the gripper is in contact with body_id after the last step."""
        return len(p.getContactPoints(self.body_id, body_id,
                                      physicsClientId=self.client)) > 0

    def bodies_in_contact(self) -> set[int]:
        """Ids of all bodies the gripper is in contact with after the last step."""
        contacts = p.getContactPoints(bodyA=self.body_id, physicsClientId=self.client)
        return {c[2] for c in contacts if c[2] != self.body_id}

    def lowest_point_z(self) -> float:
        """Lowest world Z in metres of the gripper's axis-aligned bounding boxes."""
        return min(p.getAABB(self.body_id, link, physicsClientId=self.client)[0][2]
                   for link in (-1, *self.finger_links))

    def park(self) -> None:
        """Move the gripper out of the workspace, open, so attempts do not affect each other."""
        self.teleport(np.array(self.park_position), np.array([0.0, 0.0, 0.0, 1.0]),
                      self.geometry.stroke_m)

    def remove(self) -> None:
        """Delete the gripper body and its constraints from the client."""
        p.removeConstraint(self._gear_id, physicsClientId=self.client)
        p.removeConstraint(self.constraint_id, physicsClientId=self.client)
        p.removeBody(self.body_id, physicsClientId=self.client)
