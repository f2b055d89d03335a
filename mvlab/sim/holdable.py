"""Whether any top-down grasp could hold a body where it lies: the analytic test of
``mvlab.sim.antipodal`` (ray casts on the full collision geometry, which the simulator knows and a
camera never sees) over a grid of top-down grasps on the body's footprint.

Candidates: pads' centres on a grid through the middle of the footprint, every ``GRID_STEP_M`` (at
most ``MAX_GRID`` a side), over the footprint of the body's collision solids, closing directions
along and across the footprint's principal axes and every ``TURN_STEP_DEG``, the pads' centre
``depth_m`` below the body's top or as low as the fingertips may go (``clearance_m`` above the
table), tried nearest the footprint's centre first in batches of ``BATCH``. A body is holdable when
at least one candidate is valid under ``SCREEN`` (``NEAR_STROKE`` where the opening fits only with a
smaller margin): both jaws touch it (closing with the pads' lowest ``SCREEN_PAD_M``), the opening
fits the stroke, the fingers sweep in free and on each side a contact normal lies in the friction
cone of the simulated friction (0.6); unlike the labels, the closing line may pass anywhere relative
to the centre of mass (far from it a grasp is likely to slip, not impossible). A YCB cracker box
lying flat (16 x 21 cm) is not holdable with a 14 cm stroke; standing, it is. Grasp evaluation uses
it to report success over what a parallel gripper could have held at all.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from mvlab.sim.antipodal import AnalyticSettings, analyse_grasps
from mvlab.sim.gripper import GripperGeometry
from mvlab.sim.physics import link_solids

GRID_STEP_M = 0.01
TURN_STEP_DEG = 20.0
BATCH = 96
SCREEN = AnalyticSettings(mu=0.6, max_com_distance_m=10.0)
"""The test's settings: the simulated friction, any lever arm, the execution's 2 cm margin."""
NEAR_STROKE = replace(SCREEN, width_margin_m=0.005, fit_margin_m=0.005)
"""For candidates whose opening fits the stroke only with a smaller margin: the execution clamps
the margin to the stroke, so an object up to nearly the stroke wide can still be closed on (the
fingers' sweep needs some margin: with none it grazes the contacts)."""
MAX_GRID = 12
"""At most this many pads' centres along each footprint axis (wider footprints: coarser)."""
SCREEN_PAD_M = 0.015
"""The lowest 15 mm of the pads are what the screen closes with: the analytic test casts its
rays at a third of the pad's length above and below its centre, which on a full 38 mm pad as
low as it goes passes 11 mm above the table, over a phone or a pair of scissors the real pad's
lower edge closes on."""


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
    step = max(GRID_STEP_M, float(np.max(high[:2] - low[:2])) / (MAX_GRID - 1))
    middle, half = (low + high) / 2, (high - low) / 2  # a grid through the footprint's middle
    xs, ys = (middle[k] + step * np.arange(-(half[k] // step), half[k] // step + 1)
              for k in (0, 1))
    z = max(high[2] - depth_m, table_z + clearance_m + geometry.fingertip_z_m)
    # and across and along the footprint's principal axes, where a box fits the stroke best
    xy = vertices[:, :2] - vertices[:, :2].mean(axis=0)
    major = np.linalg.eigh(xy.T @ xy)[1][:, -1]
    principal = np.arctan2(major[1], major[0])
    turns = np.concatenate([[principal, principal + np.pi / 2],
                            np.radians(np.arange(0.0, 180.0, TURN_STEP_DEG))])
    closing = np.column_stack([np.cos(turns), np.sin(turns), np.zeros_like(turns)])
    down = np.array([0.0, 0.0, -1.0])
    rotations = np.stack([closing, np.cross(down, closing), np.broadcast_to(down, closing.shape)],
                         axis=2)
    grid = np.array([(x, y, z) for x in xs for y in ys])
    grid = grid[np.argsort(np.linalg.norm(grid[:, :2] - middle[:2], axis=1), kind="stable")]
    return (np.repeat(grid, len(turns), axis=0),
            np.tile(rotations, (len(grid), 1, 1)))


def holdable(client: int, body: int, geometry: GripperGeometry, table_z: float) -> bool:
    """Whether some top-down grasp of the grid passes the analytic test on ``body`` as it lies
    (``SCREEN``; ``NEAR_STROKE`` for the candidates that fit only with a smaller margin)."""
    pads = replace(geometry, pad_length_m=min(SCREEN_PAD_M, geometry.pad_length_m))
    positions, rotations = top_down_candidates(client, body, pads, table_z)
    near = []
    for i in range(0, len(positions), BATCH):
        batch = slice(i, i + BATCH)
        test = analyse_grasps(client, body, positions[batch], rotations[batch], pads, SCREEN)
        if test.valid.any():
            return True
        width = np.nan_to_num(test.width_m, nan=np.inf)
        near += list(i + np.flatnonzero(test.contacts & (width <= geometry.stroke_m)
                                        & (width + SCREEN.width_margin_m > geometry.stroke_m)))
    return bool(near) and bool(analyse_grasps(client, body, positions[near], rotations[near],
                                              pads, NEAR_STROKE).valid.any())
