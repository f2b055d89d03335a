"""Analytic grasp test by ray casts on the simulated geometry, and the lift verification."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mvlab.sim.antipodal import AnalyticSettings, analyse_grasps
from mvlab.sim.grasp_execution import lift_test
from mvlab.sim.gripper import Gripper, GripperGeometry, clear_of_floor
from mvlab.sim.physics import ObjectPhysics
from mvlab.sim.world import World, WorldConfig

TOP_DOWN = np.diag([1.0, -1.0, -1.0])  # closing along world x, approach world -z


def turned(angle: float) -> np.ndarray:
    return TOP_DOWN @ Rotation.from_rotvec([0, 0, angle]).as_matrix()


def dynamic_box(world: World, size, centre_xy=(0.55, 0.0)) -> int:
    import pybullet as p

    half = [s / 2 for s in size]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=world.client)
    body = p.createMultiBody(0.3, col, basePosition=[*centre_xy, world.table_top_z + half[2]],
                             physicsClientId=world.client)
    p.changeDynamics(body, -1, lateralFriction=0.6, physicsClientId=world.client)
    return body


@pytest.fixture
def world():
    with World(WorldConfig(noise=None, physics=ObjectPhysics())) as w:
        yield w


def test_box_across_its_short_side_is_valid_with_its_width(world):
    box = dynamic_box(world, (0.05, 0.20, 0.06))
    geometry = GripperGeometry()
    centre = np.array([0.55, 0.0, world.table_top_z + 0.04])
    rotations = np.stack([turned(0.0), turned(np.pi / 2), turned(np.pi / 4)])
    result = analyse_grasps(world.client, box, np.repeat(centre[None], 3, axis=0), rotations,
                            geometry)
    assert result.valid.tolist() == [True, False, False]
    assert result.width_m[0] == pytest.approx(0.05, abs=1e-3)
    assert not result.contacts[1]  # 20 cm along the closing line: no jaw reaches a surface
    assert 0 < result.score[0] <= 1 and result.score[1] == 0
    assert result.com_distance_m[0] == pytest.approx(0.0, abs=1e-3)  # hangs right below


def test_a_box_nearly_the_stroke_wide_fits_only_with_a_smaller_fit_margin(world):
    box = dynamic_box(world, (0.13, 0.05, 0.06))  # 13 cm across a 14 cm stroke
    centre = np.array([[0.55, 0.0, world.table_top_z + 0.04]])
    strict = analyse_grasps(world.client, box, centre, turned(0.0)[None], GripperGeometry())
    assert strict.contacts[0] and not strict.fits[0] and not strict.valid[0]
    assert strict.failing_only(AnalyticSettings())["fit"][0]  # every other check passes
    near = AnalyticSettings(fit_margin_m=0.005)
    relaxed = analyse_grasps(world.client, box, centre, turned(0.0)[None], GripperGeometry(),
                             near)
    assert relaxed.fits[0] and relaxed.valid[0]
    with pytest.raises(ValueError, match="fit_margin_m"):
        AnalyticSettings(fit_margin_m=0.03)  # beyond the opening's own margin


def test_off_centre_grasp_and_blocked_sweep_are_invalid(world):
    box = dynamic_box(world, (0.05, 0.20, 0.06))
    neighbour = dynamic_box(world, (0.03, 0.04, 0.15), centre_xy=(0.55 + 0.07, 0.0))
    z = world.table_top_z + 0.04
    positions = np.array([[0.55, 0.08, z], [0.55, 0.0, z]])
    result = analyse_grasps(world.client, box, positions, np.stack([turned(0.0)] * 2),
                            GripperGeometry())
    # 8 cm from the centre of mass: beyond max_com_distance_m
    assert result.com_distance_m[0] > AnalyticSettings().max_com_distance_m
    assert not result.valid[0]
    # the tall neighbour stands under the 17 cm palm on its way down
    assert result.collides[1] and not result.valid[1]
    assert neighbour != box


def test_valid_grasp_survives_the_lift_test_and_empty_air_does_not(world):
    box = dynamic_box(world, (0.05, 0.20, 0.06))
    gripper = Gripper(world.client)
    position = np.array([0.55, 0.0, world.table_top_z + 0.04])
    quat = Rotation.from_matrix(TOP_DOWN).as_quat()
    result = lift_test(world.client, gripper, position, quat, 0.05, box)
    assert result.success and result.reason is None
    assert result.object_position[2] > world.table_top_z + 0.08  # held up after the lift
    missed = lift_test(world.client, gripper, position + [0.0, 0.3, 0.0], quat, 0.05, box)
    assert not missed.success and missed.reason == "nothing_grasped"


def test_clear_of_floor_raises_descending_grasps_only():
    geometry = GripperGeometry()
    side = Rotation.from_euler("y", 90, degrees=True).as_matrix()  # approach along world x
    positions = np.array([[0.5, 0.0, 0.70], [0.5, 0.0, 0.80], [0.5, 0.0, 0.70]])
    moved = clear_of_floor(positions, np.stack([TOP_DOWN, TOP_DOWN, side]), geometry, 0.70,
                           clearance_m=0.005)
    assert moved[0, 2] == pytest.approx(0.70 + 0.005 + geometry.fingertip_z_m)
    np.testing.assert_allclose(moved[1:], positions[1:])  # already clear / not descending


def test_a_tilted_grasp_backs_off_only_as_far_as_its_opening_needs():
    geometry = GripperGeometry()
    tilted = Rotation.from_euler("y", 30, degrees=True).as_matrix() @ TOP_DOWN
    position = np.array([[0.5, 0.0, 0.72]])
    wide = clear_of_floor(position, tilted[None], geometry, 0.70, clearance_m=0.005)
    narrow = clear_of_floor(position, tilted[None], geometry, 0.70, clearance_m=0.005,
                            opening_m=0.06)
    assert np.linalg.norm(narrow - position) < np.linalg.norm(wide - position) - 0.01
    for moved, opening in ((wide, geometry.stroke_m), (narrow, 0.06)):
        lowest = (moved[0, 2] + tilted[2] @ geometry.corners(opening).T).min()
        assert lowest == pytest.approx(0.705)  # the opened gripper just clears the table
