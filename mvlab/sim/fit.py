"""Whether a parallel gripper can hold an object resting on the table at all, in its pose.

A geometric screen, not a simulation. An object on the table can only be closed on across a
horizontal direction (a finger cannot pass under it), so it is *too wide* when its convex hull
is wider than the stroke less ``WIDTH_MARGIN_M`` in every horizontal direction (sampled every
``TURN_STEP_DEG``), and *too thin* when it is lower than ``MIN_HEIGHT_M`` (the pads stop 5 mm
above the table). A YCB cracker box lying flat (16 x 21 cm) is too wide for the 14 cm stroke;
standing on an end or a side it is not.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from mvlab.sim.physics import link_solids

WIDTH_MARGIN_M = 0.01
MIN_HEIGHT_M = 0.012
TURN_STEP_DEG = 2.0


class Fit(StrEnum):
    """The screen's verdict on one object in one pose."""

    OK = "ok"
    TOO_WIDE = "too wide"
    TOO_THIN = "too thin"


def hull_extent(points: np.ndarray) -> tuple[float, float]:
    """(smallest horizontal width, height) in metres of (N, 3) points (z up), as their convex
    hull's: the width over directions every ``TURN_STEP_DEG``."""
    points = np.asarray(points, dtype=np.float64)
    turns = np.radians(np.arange(0.0, 180.0, TURN_STEP_DEG))
    widths = np.ptp(points[:, :1] * np.cos(turns) + points[:, 1:2] * np.sin(turns), axis=0)
    return float(widths.min()), float(np.ptp(points[:, 2]))


def gripper_fit(width_m: float, height_m: float, stroke_m: float) -> Fit:
    """The verdict for an object ``width_m`` wide at its narrowest and ``height_m`` high."""
    if stroke_m <= WIDTH_MARGIN_M:
        raise ValueError(f"stroke_m must exceed the {WIDTH_MARGIN_M} m margin, got {stroke_m}")
    if width_m > stroke_m - WIDTH_MARGIN_M:
        return Fit.TOO_WIDE
    return Fit.TOO_THIN if height_m < MIN_HEIGHT_M else Fit.OK


def body_vertices(client: int, body: int) -> np.ndarray:
    """(N, 3) world-frame vertices (metres) of a loaded body's collision solids, every link."""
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


def body_fit(client: int, body: int, stroke_m: float) -> Fit:
    """The verdict on a loaded body in its current pose for a gripper of ``stroke_m`` metres."""
    return gripper_fit(*hull_extent(body_vertices(client, body)), stroke_m)
