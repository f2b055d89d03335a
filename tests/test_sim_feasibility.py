"""Jaw centring on the observed cloud (``mvlab.sim.feasibility.centred_jaws``), with real
pybullet grasps on a tall box."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from mvlab.sim.feasibility import centred_jaws, clearing_width
from mvlab.sim.grasp_execution import BasketRegion, execute_grasp
from mvlab.sim.gripper import Gripper, GripperGeometry

TOP_DOWN = np.array(p.getQuaternionFromEuler([np.pi, 0.0, 0.0]))  # closing along world x


def _box_cloud(low, high, step=0.002) -> np.ndarray:
    """Points on the top face of an axis-aligned box (metres)."""
    xs, ys = np.meshgrid(np.arange(low[0], high[0] + 1e-9, step),
                         np.arange(low[1], high[1] + 1e-9, step))
    return np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, high[2])])


def test_jaws_move_to_the_middle_of_the_points_between_them():
    geometry = GripperGeometry()
    cloud = _box_cloud((0.02, -0.01, 0.0), (0.08, 0.01, 0.05))
    grasp = np.array([0.0, 0.0, 0.05])
    assert clearing_width(cloud, grasp, TOP_DOWN, geometry) == pytest.approx(0.16)
    position, width = centred_jaws(cloud, grasp, TOP_DOWN, geometry)
    np.testing.assert_allclose(position, [0.05, 0.0, 0.05], atol=1e-9)  # along x only
    assert width == pytest.approx(0.06)
    assert clearing_width(cloud, position, TOP_DOWN, geometry) == pytest.approx(0.06)
    # nothing in the slab (the points lie beside the pads): the grasp stays where it was
    beside = cloud + np.array([0.0, 0.05, 0.0])
    position, width = centred_jaws(beside, grasp, TOP_DOWN, geometry)
    np.testing.assert_array_equal(position, grasp)
    assert width == 0.0


def _attempt_on_box(half: tuple[float, float, float], grasp: np.ndarray, centre: bool):
    """One top-down attempt on a 100 g box of half extents ``half`` (metres) resting at the
    origin of a fresh world, opened as its observed top needs, centred on it first or not."""
    geometry = GripperGeometry()
    cloud = _box_cloud((-half[0], -half[1], 0.0), (half[0], half[1], 2 * half[2]))
    position, width = (centred_jaws(cloud, grasp, TOP_DOWN, geometry) if centre
                       else (grasp, clearing_width(cloud, grasp, TOP_DOWN, geometry)))
    client = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        ground = p.createCollisionShape(p.GEOM_BOX, halfExtents=(1, 1, 0.05),
                                        physicsClientId=client)
        p.createMultiBody(0, ground, basePosition=(0, 0, -0.05), physicsClientId=client)
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
        box = p.createMultiBody(0.1, shape, basePosition=(0, 0, half[2]), physicsClientId=client)
        p.changeDynamics(box, -1, lateralFriction=0.6, physicsClientId=client)
        for _ in range(60):
            p.stepSimulation(physicsClientId=client)
        basket = BasketRegion(aabb_min=(0.3, -0.1, 0.0), aabb_max=(0.5, 0.1, 0.3))
        return execute_grasp(client, Gripper(client, geometry), position, TOP_DOWN, width, box,
                             basket)
    finally:
        p.disconnect(physicsClientId=client)


def test_an_off_centre_grasp_on_a_box_near_the_stroke_holds_once_centred():
    # 12 cm wide: 3 cm off centre the fingers would need 18 cm, more than the 14 cm stroke, so
    # one lands on the box; centred, 12 cm and the 2 cm margin fit
    half = (0.06, 0.03, 0.03)
    off = np.array([0.03, 0.0, 0.03])
    assert _attempt_on_box(half, off, centre=False).reason == "nothing_grasped"
    assert _attempt_on_box(half, off, centre=True).success
