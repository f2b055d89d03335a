"""Whether any top-down grasp could hold a body where it lies: the analytic test of
``mvlab.sim.antipodal`` (ray casts on the full collision geometry, which the simulator knows and a
camera never sees) over a grid of top-down grasps on the body's footprint.

Candidates: pads' centres every ``GRID_STEP_M`` over the footprint of the body's collision solids,
closing directions every ``TURN_STEP_DEG``, the pads' centre ``depth_m`` below the body's top or as
low as the fingertips may go (``clearance_m`` above the table), tried nearest the footprint's centre
first in batches of ``BATCH``. A body is holdable when at least one candidate is valid under
``SCREEN``: both jaws touch it, the opening fits the stroke, the fingers sweep in free and on each
side a contact normal lies in the friction cone of the simulated friction (0.6); unlike the labels,
the closing line may pass anywhere relative to the centre of mass (far from it a grasp is likely to
slip, not impossible). A YCB cracker box lying flat (16 x 21 cm) is not holdable with a 14 cm
stroke; standing, it is. Grasp evaluation uses it to report success over what a parallel gripper
could have held at all.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from mvlab.sim.antipodal import AnalyticSettings, analyse_grasps
from mvlab.sim.gripper import GripperGeometry
from mvlab.sim.physics import link_solids

GRID_STEP_M = 0.01
TURN_STEP_DEG = 15.0
BATCH = 96
SCREEN = AnalyticSettings(mu=0.6, max_com_distance_m=10.0)


def body_vertices(client: int, body: int) -> np.ndarray:
    """(N, 3) world-frame vertices (metres) of a loaded body's collision solids, every link
    (pybullet's own AABB of a mesh body is padded by centimetres)."""
    parts = []
    for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
        if link == -1:
            position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
        else:
            position, orientation = p.getLinkState(body, link, physicsClientId=client)[:2]
        rotation = Rotation.from_quat(orientation).as_matrix()
        parts += [np.asarray(s.vertices) @ rotation.T + position
                  for s in link_solids(client, body, link)]
    return np.concatenate(parts)


def top_down_candidates(client: int, body: int, geometry: GripperGeometry, table_z: float,
                        depth_m: float = 0.03, clearance_m: float = 0.005
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Positions (N, 3) metres and rotations (N, 3, 3) of the top-down grid, nearest the
    footprint's centre first (module docstring)."""
    vertices = body_vertices(client, body)
    low, high = vertices.min(axis=0), vertices.max(axis=0)
    xs = np.arange(low[0], high[0] + GRID_STEP_M / 2, GRID_STEP_M)
    ys = np.arange(low[1], high[1] + GRID_STEP_M / 2, GRID_STEP_M)
    z = max(high[2] - depth_m, table_z + clearance_m + geometry.fingertip_z_m)
    turns = np.radians(np.arange(0.0, 180.0, TURN_STEP_DEG))
    closing = np.column_stack([np.cos(turns), np.sin(turns), np.zeros_like(turns)])
    down = np.array([0.0, 0.0, -1.0])
    rotations = np.stack([closing, np.cross(down, closing), np.broadcast_to(down, closing.shape)],
                         axis=2)
    grid = np.array([(x, y, z) for x in xs for y in ys])
    centre = (low[:2] + high[:2]) / 2
    grid = grid[np.argsort(np.linalg.norm(grid[:, :2] - centre, axis=1), kind="stable")]
    return (np.repeat(grid, len(turns), axis=0),
            np.tile(rotations, (len(grid), 1, 1)))


def holdable(client: int, body: int, geometry: GripperGeometry, table_z: float,
             settings: AnalyticSettings = SCREEN) -> bool:
    """Whether some top-down grasp of the grid passes the analytic test on ``body`` as it lies."""
    positions, rotations = top_down_candidates(client, body, geometry, table_z)
    return any(analyse_grasps(client, body, positions[i : i + BATCH], rotations[i : i + BATCH],
                              geometry, settings).valid.any()
               for i in range(0, len(positions), BATCH))
