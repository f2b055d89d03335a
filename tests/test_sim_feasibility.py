"""Jaw centring on the observed cloud (``mvlab.sim.feasibility.centred_jaws``), the contact
check (``contacts_antipodal``: the outline seen along the approach and across it) and gravity's
arm about the jaws (``gravity_lever``), with real pybullet grasps on boxes and a lying
cylinder."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from mvlab.sim.feasibility import (
    centred_jaws,
    clearing_width,
    contact_flare,
    contact_slopes,
    contacts_antipodal,
    gravity_lever,
)
from mvlab.sim.grasp_execution import BasketRegion, PickSettings, execute_grasp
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


BASKET = BasketRegion(aabb_min=(0.3, -0.1, 0.0), aabb_max=(0.5, 0.1, 0.3))


def _settled_on_table(client: int, shape: int, position, orientation=(0, 0, 0, 1)) -> int:
    """A 100 g body of collision ``shape`` (friction 0.6) placed on a ground plane at z = 0 of
    ``client``, under gravity, after 60 steps; its body id."""
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    ground = p.createCollisionShape(p.GEOM_BOX, halfExtents=(1, 1, 0.05), physicsClientId=client)
    p.createMultiBody(0, ground, basePosition=(0, 0, -0.05), physicsClientId=client)
    body = p.createMultiBody(0.1, shape, basePosition=position, baseOrientation=orientation,
                             physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=0.6, physicsClientId=client)
    for _ in range(60):
        p.stepSimulation(physicsClientId=client)
    return body


def _attempt_on_box(half: tuple[float, float, float], grasp: np.ndarray, centre: bool,
                    orientation: np.ndarray = TOP_DOWN):
    """One top-down attempt on a 100 g box of half extents ``half`` (metres) resting at the
    origin of a fresh world, opened as its observed top needs, centred on it first or not."""
    geometry = GripperGeometry()
    cloud = _box_cloud((-half[0], -half[1], 0.0), (half[0], half[1], 2 * half[2]))
    position, width = (centred_jaws(cloud, grasp, orientation, geometry) if centre
                       else (grasp, clearing_width(cloud, grasp, orientation, geometry)))
    client = p.connect(p.DIRECT)
    try:
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
        box = _settled_on_table(client, shape, (0, 0, half[2]))
        return execute_grasp(client, Gripper(client, geometry), position, orientation, width,
                             box, BASKET)
    finally:
        p.disconnect(physicsClientId=client)


def test_an_off_centre_grasp_on_a_box_near_the_stroke_holds_once_centred():
    # 12 cm wide: 3 cm off centre the fingers would need 18 cm, more than the 14 cm stroke, so
    # one lands on the box (and presses it, touching, until the lift: at the 2F-140's closing
    # speed it fails there, at the unlimited speed it touched too little to count as grasped);
    # centred, 12 cm and the 2 cm margin fit
    half = (0.06, 0.03, 0.03)
    off = np.array([0.03, 0.0, 0.03])
    assert not _attempt_on_box(half, off, centre=False).success
    assert _attempt_on_box(half, off, centre=True).success


def test_a_grasp_across_a_box_corner_fails_and_the_contact_check_rejects_it():
    # a 16 x 21 cm box lying flat (a YCB cracker box) is wider than the 14 cm stroke both ways;
    # closing at 45 degrees across a corner, on an 8 cm chord, each jaw meets a face at 45 degrees
    geometry = GripperGeometry()
    half = (0.08, 0.105, 0.03)
    across = np.array(p.getQuaternionFromEuler([np.pi, 0.0, -np.pi / 4]))  # closing along (1, -1)
    corner = np.array([half[0], half[1], 0.03]) - 0.04 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    cloud = _box_cloud((-half[0], -half[1], 0.0), (half[0], half[1], 2 * half[2]))
    position, width = centred_jaws(cloud, corner, across, geometry)
    assert 0.08 < width < 0.11  # the chord, plus the pads' width at 45 degrees
    assert min(contact_slopes(cloud, position, across, geometry)) > 0.8
    assert not contacts_antipodal(cloud, position, across, geometry, mu=0.5)
    assert not _attempt_on_box(half, corner, centre=True, orientation=across).success
    # square to a 6 cm wide box both jaws meet their faces head on, and it holds
    small = (0.03, 0.05, 0.03)
    square = np.array([0.0, 0.0, 0.03])
    cloud = _box_cloud((-small[0], -small[1], 0.0), (small[0], small[1], 2 * small[2]))
    assert max(contact_slopes(cloud, square, TOP_DOWN, geometry)) < 0.05
    assert contacts_antipodal(cloud, square, TOP_DOWN, geometry, mu=0.5)
    assert _attempt_on_box(small, square, centre=True).success


def test_contact_slopes_follow_a_cylinder_outline_off_its_axis():
    # a 7 cm can seen from above: closing through its axis the jaws meet it square, 2 cm to the
    # side they meet its outline at a slant; with no points in the pads' reach nothing is told
    geometry = GripperGeometry()
    angles = np.linspace(0, 2 * np.pi, 720, endpoint=False)
    rings = [np.column_stack([r * np.cos(angles), r * np.sin(angles), np.full(720, 0.1)])
             for r in np.arange(0.002, 0.0351, 0.002)]
    cloud = np.concatenate(rings)
    through = contact_slopes(cloud, np.array([0.0, 0.0, 0.1]), TOP_DOWN, geometry)
    aside = contact_slopes(cloud, np.array([0.0, 0.02, 0.1]), TOP_DOWN, geometry)
    assert max(through) < 0.1
    assert min(aside) > 0.5
    assert contact_slopes(cloud, np.array([0.0, 0.2, 0.1]), TOP_DOWN, geometry) is None


def _lying_cylinder_attempt(radius: float, length: float, grasp: np.ndarray) -> bool:
    """Whether a top-down pick (closing across) holds a 100 g cylinder lying along world y
    on the table of a fresh world, opened to its diameter."""
    client = p.connect(p.DIRECT)
    try:
        shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=radius, height=length,
                                       physicsClientId=client)
        can = _settled_on_table(client, shape, (0, 0, radius),
                                p.getQuaternionFromEuler([np.pi / 2, 0, 0]))
        return execute_grasp(client, Gripper(client, GripperGeometry()), grasp, TOP_DOWN,
                             2 * radius, can, BASKET, pick=PickSettings()).success
    finally:
        p.disconnect(physicsClientId=client)


def test_contact_flare_tells_pads_that_end_above_a_lying_cans_widest_section():
    # a 7 cm can lying along y, its outline all round (as seen from the side): pads centred on
    # its axis meet it square; pads whose fingertips end 2 cm above the axis meet surfaces
    # facing the palm, the squeeze drives the can out along the approach, and it slips
    geometry = GripperGeometry()
    radius, length = 0.035, 0.10
    angles = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    cloud = np.array([[radius * np.cos(a), y, radius + radius * np.sin(a)]
                      for a in angles for y in np.linspace(-length / 2, length / 2, 26)])
    on_axis = np.array([0.0, 0.0, radius])
    high = np.array([0.0, 0.0, radius + 0.04])
    assert abs(contact_flare(cloud, on_axis, TOP_DOWN, geometry)) < 0.05
    assert contact_flare(cloud, high, TOP_DOWN, geometry) > 1.0
    assert contacts_antipodal(cloud, on_axis, TOP_DOWN, geometry, mu=0.5)
    assert not contacts_antipodal(cloud, high, TOP_DOWN, geometry, mu=0.5)
    assert max(contact_slopes(cloud, high, TOP_DOWN, geometry)) < 0.05  # square seen from above
    assert _lying_cylinder_attempt(radius, length, on_axis)
    assert not _lying_cylinder_attempt(radius, length, high)
    assert contact_flare(cloud, np.array([0.0, 0.3, radius]), TOP_DOWN, geometry) is None


def test_gravity_lever_is_the_offset_across_a_horizontal_closing_axis():
    # a 6 x 10 x 6 cm box: top-down through its centre no arm; from the side (approach along
    # +y, closing along x) with the pads 3 cm short of its centre, 3 cm; closing vertically, none
    cloud = _box_cloud((-0.03, -0.05, 0.0), (0.03, 0.05, 0.06))
    cloud = np.concatenate([cloud, cloud - [0.0, 0.0, 0.06]])  # top and bottom faces
    side = np.array(p.getQuaternionFromEuler([-np.pi / 2, 0.0, 0.0]))  # approach +y, closing x
    vertical = np.array(p.getQuaternionFromEuler([0.0, np.pi / 2, 0.0]))  # closing along -z
    assert gravity_lever(cloud, np.array([0.0, 0.0, 0.03]), TOP_DOWN) == pytest.approx(0.0)
    assert gravity_lever(cloud, np.array([0.0, 0.0, 0.03]), side) == pytest.approx(0.0)
    assert gravity_lever(cloud, np.array([0.0, -0.03, 0.03]), side) == pytest.approx(0.03)
    assert gravity_lever(cloud, np.array([0.01, -0.03, 0.03]), vertical) == pytest.approx(0.0)


def test_network_grasps_outside_the_friction_cone_wait_for_a_later_pass():
    # on a 6 x 10 cm box: square across its short side (pass 0), across a corner (pass 1),
    # square but backed off by more than the limit (pass 2), square but 4 cm from the middle
    # (pass 1 with a 3 cm lever limit); without the checks every grasp within the limit is in
    # pass 0
    from mvlab.episodes.picking import LiftedGrasp, make_method
    from mvlab.grasp.checkpoint import load_checkpoint
    from mvlab.grasp.representation import Grasp2D, Grasp6D

    weights = Path(__file__).resolve().parents[1] / "mvlab" / "models" / "weights"
    net, _, _ = load_checkpoint(weights / "grasp_net.pt")
    gripper = Gripper(p.connect(p.DIRECT), GripperGeometry())
    cloud = _box_cloud((-0.03, -0.05, 0.0), (0.03, 0.05, 0.06))
    corner_turn = np.array(p.getQuaternionFromEuler([np.pi, 0.0, -np.pi / 4]))
    corner = np.array([0.03, 0.05, 0.06]) - 0.02 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)

    def lifted(position, orientation, back_off):
        return LiftedGrasp(Grasp2D(32.0, 32.0, 0.0, 10.0, 0.5), np.asarray(position),
                           Grasp6D(np.asarray(position), orientation, 0.06, 0.5), back_off)

    square = lifted([0.0, 0.0, 0.06], TOP_DOWN, 0.0)
    across = lifted(corner, corner_turn, 0.0)
    backed = lifted([0.0, 0.0, 0.06], TOP_DOWN, 0.05)
    levered = lifted([0.0, 0.04, 0.06], TOP_DOWN, 0.0)  # square, 4 cm from the box's middle
    checked = make_method("ours", net=net, contact_mu=0.5, max_back_off_m=0.02, max_lever_m=0.03)
    grasps = (square, across, backed, levered)
    assert [checked.pass_of(g, cloud, gripper) for g in grasps] == [0, 1, 2, 1]
    unchecked = make_method("ours", net=net, contact_mu=None, max_back_off_m=0.02,
                            max_lever_m=None)
    assert [unchecked.pass_of(g, cloud, gripper) for g in grasps] == [0, 0, 2, 0]
    p.disconnect(gripper.client)
