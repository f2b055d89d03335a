"""Real pybullet tests of the floating gripper and 6-DoF grasp execution."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest
from scipy.spatial.transform import Rotation

from mvlab.sim.grasp_execution import (
    BasketRegion,
    GraspFailure,
    GraspSettings,
    PickSettings,
    execute_grasp,
    object_aabb,
)
from mvlab.sim.gripper import Gripper, GripperGeometry

TOP_DOWN = np.array(p.getQuaternionFromEuler([np.pi, 0.0, 0.0]))
BASKET_CENTER = np.array([0.0, 0.45])
BASKET_INNER = np.array([0.24, 0.24])
BASKET_HEIGHT = 0.10
WALL = 0.01


def _box(client: int, half: tuple[float, float, float], position: tuple[float, float, float],
         mass: float) -> int:
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client)
    body = p.createMultiBody(mass, col, basePosition=position, physicsClientId=client)
    p.changeDynamics(body, -1, lateralFriction=0.8, physicsClientId=client)
    return body


def _world() -> tuple[int, BasketRegion]:
    """A DIRECT client: ground table with top at z=0 and an open basket made of boxes."""
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    p.setTimeStep(1 / 240, physicsClientId=client)
    _box(client, (1.0, 1.0, 0.05), (0.0, 0.0, -0.05), 0.0)
    cx, cy = BASKET_CENTER
    hx, hy = BASKET_INNER / 2
    h = BASKET_HEIGHT / 2
    _box(client, (hx + WALL, hy + WALL, WALL / 2), (cx, cy, WALL / 2), 0.0)
    for sx in (-1, 1):
        _box(client, (WALL / 2, hy + WALL, h), (cx + sx * (hx + WALL / 2), cy, h), 0.0)
    for sy in (-1, 1):
        _box(client, (hx, WALL / 2, h), (cx, cy + sy * (hy + WALL / 2), h), 0.0)
    basket = BasketRegion(aabb_min=(cx - hx, cy - hy, WALL),
                          aabb_max=(cx + hx, cy + hy, BASKET_HEIGHT))
    return client, basket


@pytest.fixture
def world():
    client, basket = _world()
    yield client, basket
    p.disconnect(physicsClientId=client)


def _settle(client: int, steps: int = 60) -> None:
    for _ in range(steps):
        p.stepSimulation(physicsClientId=client)


def test_top_down_grasp_on_small_box_ends_in_basket(world):
    client, basket = world
    obj = _box(client, (0.025, 0.025, 0.025), (0.0, 0.0, 0.025), 0.1)
    _settle(client)
    gripper = Gripper(client)
    result = execute_grasp(client, gripper, np.array([0.0, 0.0, 0.025]), TOP_DOWN, 0.05, obj,
                           basket)
    assert result.success, result
    assert result.reason is None
    assert basket.contains(*object_aabb(client, obj))


def test_grasp_in_empty_air_grasps_nothing(world):
    client, basket = world
    obj = _box(client, (0.025, 0.025, 0.025), (0.3, 0.0, 0.025), 0.1)
    _settle(client)
    start = p.getBasePositionAndOrientation(obj, physicsClientId=client)[0]
    result = execute_grasp(client, Gripper(client), np.array([0.0, 0.0, 0.1]), TOP_DOWN, 0.05,
                           obj, basket)
    assert not result.success
    assert result.reason == GraspFailure.NOTHING_GRASPED == "nothing_grasped"
    np.testing.assert_allclose(result.object_position, start, atol=1e-4)


def test_approach_through_neighbour_aborts_with_collision(world):
    client, basket = world
    obj = _box(client, (0.025, 0.025, 0.025), (0.0, 0.0, 0.025), 0.1)
    _box(client, (0.025, 0.025, 0.05), (0.055, 0.0, 0.05), 0.2)
    _settle(client)
    result = execute_grasp(client, Gripper(client), np.array([0.0, 0.0, 0.025]), TOP_DOWN, 0.05,
                           obj, basket)
    assert not result.success
    assert result.reason == "collision_on_approach"


def test_side_grasp_on_tall_box_ends_in_basket(world):
    client, basket = world
    obj = _box(client, (0.02, 0.02, 0.075), (0.0, 0.0, 0.075), 0.15)
    _settle(client)
    # Approach along world +X, fingers closing along world Y: columns X, Y, Z of the grasp frame.
    rotation = np.column_stack([[0, 1, 0], [0, 0, 1], [1, 0, 0]]).astype(float)
    orientation = Rotation.from_matrix(rotation).as_quat()
    result = execute_grasp(client, Gripper(client), np.array([0.0, 0.0, 0.09]), orientation,
                           0.04, obj, basket)
    assert result.success, result
    assert basket.contains(*object_aabb(client, obj))


def test_width_beyond_stroke_is_clamped(world):
    client, basket = world
    obj = _box(client, (0.025, 0.025, 0.025), (0.0, 0.0, 0.025), 0.1)
    _settle(client)
    gripper = Gripper(client)
    result = execute_grasp(client, gripper, np.array([0.0, 0.0, 0.025]), TOP_DOWN, 0.3, obj,
                           basket)
    assert result.open_width_m == pytest.approx(gripper.geometry.stroke_m)
    assert result.success, result
    assert gripper.geometry.clamp_width(0.3) == gripper.geometry.stroke_m
    assert gripper.geometry.clamp_width(-0.01) == 0.0


def _attempt(client: int, basket: BasketRegion, obj: int):
    orientation = np.array(p.getQuaternionFromEuler([np.pi, 0.0, np.pi / 2 + 0.3]))
    return execute_grasp(client, Gripper(client), np.array([0.01, 0.005, 0.03]), orientation,
                         0.045, obj, basket)


def test_same_inputs_give_identical_results():
    results = []
    for _ in range(2):
        client, basket = _world()
        obj = _box(client, (0.03, 0.02, 0.03), (0.0, 0.0, 0.03), 0.12)
        _settle(client)
        results.append(_attempt(client, basket, obj))
        p.disconnect(physicsClientId=client)
    assert results[0] == results[1]
    assert results[0].success, results[0]


def test_restored_state_repeats_attempt_and_gripper_is_parked(world):
    client, basket = world
    obj = _box(client, (0.03, 0.02, 0.03), (0.0, 0.0, 0.03), 0.12)
    gripper = Gripper(client)
    _settle(client)
    state = p.saveState(physicsClientId=client)
    first = execute_grasp(client, gripper, np.array([0.0, 0.0, 0.03]), TOP_DOWN, 0.04, obj, basket)
    position, _ = gripper.pose()
    np.testing.assert_allclose(position, gripper.park_position, atol=1e-6)
    assert gripper.width() == pytest.approx(gripper.geometry.stroke_m)
    p.restoreState(state, physicsClientId=client)
    second = execute_grasp(client, gripper, np.array([0.0, 0.0, 0.03]), TOP_DOWN, 0.04, obj,
                           basket)
    assert first == second
    assert first.success, first


def test_heavy_object_slips_during_transport(world):
    client, basket = world
    obj = _box(client, (0.025, 0.025, 0.025), (0.0, 0.0, 0.025), 20.0)
    _settle(client)
    result = execute_grasp(client, Gripper(client), np.array([0.0, 0.0, 0.025]), TOP_DOWN, 0.05,
                           obj, basket, GraspSettings(grip_force_n=20.0))
    assert result.reason == "slipped_during_transport"
    assert result.object_position[2] < 0.05


def test_release_outside_basket_region_misses(world):
    client, _ = world
    obj = _box(client, (0.025, 0.025, 0.025), (0.0, 0.0, 0.025), 0.1)
    _settle(client)
    # A basket region floating in the air above empty table: the object falls through it.
    floating = BasketRegion(aabb_min=(-0.5, -0.1, 0.3), aabb_max=(-0.3, 0.1, 0.4))
    result = execute_grasp(client, Gripper(client), np.array([0.0, 0.0, 0.025]), TOP_DOWN, 0.05,
                           obj, floating)
    assert result.reason == "missed_basket"
    assert result.object_position[0] == pytest.approx(-0.4, abs=0.05)
    assert result.object_position[2] < 0.05


def test_body_matches_geometry():
    client = p.connect(p.DIRECT)
    geometry = GripperGeometry()
    gripper = Gripper(client, geometry)
    gripper.teleport(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), 0.06)
    left, right = (np.array(p.getAABB(gripper.body_id, link, physicsClientId=client))
                   for link in gripper.finger_links)
    palm = np.array(p.getAABB(gripper.body_id, -1, physicsClientId=client))
    p.disconnect(physicsClientId=client)
    assert right[0, 0] - left[1, 0] == pytest.approx(0.06, abs=1e-6)
    assert left[1, 0] == pytest.approx(-0.03, abs=1e-6)
    assert right[1, 2] == pytest.approx(geometry.fingertip_z_m, abs=1e-6)
    assert right[1, 1] - right[0, 1] == pytest.approx(geometry.pad_width_m, abs=1e-6)
    assert right[1, 0] - right[0, 0] == pytest.approx(geometry.pad_thickness_m, abs=1e-6)
    assert palm[1, 2] == pytest.approx(geometry.palm_face_z_m, abs=1e-6)
    assert right[1, 2] - palm[1, 2] == pytest.approx(geometry.finger_depth_m, abs=1e-6)


def test_bad_inputs_raise_clear_errors(world):
    client, basket = world
    gripper = Gripper(client)
    with pytest.raises(ValueError, match="width_m"):
        execute_grasp(client, gripper, np.zeros(3), TOP_DOWN, -0.01, 0, basket)
    with pytest.raises(ValueError, match="orientation"):
        execute_grasp(client, gripper, np.zeros(3), np.zeros(4), 0.05, 0, basket)
    with pytest.raises(ValueError, match="position"):
        execute_grasp(client, gripper, np.array([0.0, np.nan, 0.0]), TOP_DOWN, 0.05, 0, basket)
    with pytest.raises(ValueError, match="aabb_max"):
        BasketRegion(aabb_min=(0.0, 0.0, 0.0), aabb_max=(0.1, -0.1, 0.1))
    with pytest.raises(ValueError, match="grip_force_n"):
        GraspSettings(grip_force_n=0.0)
    with pytest.raises(ValueError, match="finger_depth_m"):
        GripperGeometry(finger_depth_m=0.01)


def test_basket_contains_uses_footprint_and_lowest_point():
    basket = BasketRegion(aabb_min=(0.0, 0.0, 0.01), aabb_max=(0.2, 0.2, 0.1))
    standing_tall = (np.array([0.08, 0.08, 0.01]), np.array([0.12, 0.12, 0.26]))
    beside = (np.array([0.25, 0.08, 0.0]), np.array([0.3, 0.12, 0.05]))
    above_rim = (np.array([0.08, 0.08, 0.12]), np.array([0.12, 0.12, 0.16]))
    assert basket.contains(*standing_tall)
    assert not basket.contains(*beside)
    assert not basket.contains(*above_rim)
    np.testing.assert_allclose(basket.drop_xy, [0.1, 0.1])
    assert BasketRegion.from_aabb(np.array([[0.0, 0.0, 0.01], [0.2, 0.2, 0.1]])) == basket


def test_gripper_lost_to_simulation_reset_is_reported(world):
    client, basket = world
    gripper = Gripper(client)
    assert gripper.exists()
    p.resetSimulation(physicsClientId=client)
    _box(client, (0.025, 0.025, 0.025), (0.0, 0.0, 0.025), 0.1)
    assert not gripper.exists()
    with pytest.raises(RuntimeError, match="create a new Gripper"):
        execute_grasp(client, gripper, np.zeros(3), TOP_DOWN, 0.05, 0, basket)


def test_object_held_near_one_end_is_centred_over_the_basket(world):
    client, basket = world
    # a 32 cm bar held 12 cm from its centre: releasing the hand over the basket's centre would
    # put the bar's centre at the 24 cm basket's wall; the carry centres the bar instead
    bar = _box(client, (0.16, 0.012, 0.03), (0.0, 0.0, 0.03), 0.05)
    _settle(client)
    across = Rotation.from_euler("xz", [np.pi, np.pi / 2]).as_quat()  # down, closing along y
    result = execute_grasp(client, Gripper(client), np.array([0.12, 0.0, 0.035]), across, 0.024,
                           bar, basket)
    assert result.success, result
    centre = np.mean(object_aabb(client, bar), axis=0)
    np.testing.assert_allclose(centre[:2], BASKET_CENTER, atol=0.04)


def _pick_beside(client: int, basket: BasketRegion, half: tuple[float, float, float],
                 centre: tuple[float, float, float], mass: float, settle_steps: int,
                 **carry) -> float:
    """Pick a 5 cm cube at the origin into the basket (it must succeed) with a box (half
    extents, centre, kg) standing in the way; how far (metres) the box moved. ``carry``:
    execute_grasp's clear_z / fill_z, or a callable of the box's top z giving them."""
    obj = _box(client, (0.025, 0.025, 0.025), (0.0, 0.0, 0.025), 0.1)
    obstacle = _box(client, half, centre, mass)
    _settle(client, settle_steps)
    top = float(object_aabb(client, obstacle)[1][2])
    before = np.array(p.getBasePositionAndOrientation(obstacle, physicsClientId=client)[0])
    options = {k: v(top) if callable(v) else v for k, v in carry.items()}
    result = execute_grasp(client, Gripper(client), np.array([0.0, 0.0, 0.025]), TOP_DOWN, 0.05,
                           obj, basket, **options)
    after = np.array(p.getBasePositionAndOrientation(obstacle, physicsClientId=client)[0])
    assert result.success, result
    return float(np.linalg.norm(after - before))


@pytest.mark.parametrize("clear", [False, True])
def test_carry_clears_what_stands_on_the_table(world, clear):
    """A 30 cm box stands between the object and the basket: a carry at the rim's height
    knocks it over, one told to clear its top (clear_z) passes over it."""
    client, basket = world
    moved = _pick_beside(client, basket, (0.10, 0.02, 0.15), (0.0, 0.22, 0.15), 0.5, 60,
                         clear_z=(lambda top: top) if clear else None)
    assert (moved < 0.002) if clear else (moved > 0.05), moved


@pytest.mark.parametrize("filled", [False, True])
def test_release_passes_over_what_the_basket_already_holds(world, filled):
    """A 21 cm box stands in the basket where the carry arrives: released at the rim's height
    the held cube knocks it, released over its top (fill_z) it does not."""
    client, basket = world
    moved = _pick_beside(client, basket, (0.03, 0.03, 0.10), (0.0, 0.42, 0.11), 0.3, 120,
                         fill_z=(lambda top: top) if filled else None)
    assert (moved < 0.002) if filled else (moved > 0.05), moved


@pytest.mark.parametrize("speed", [None, 0.125])
def test_fingers_close_no_faster_than_the_set_speed(world, speed):
    client, _ = world
    gripper = Gripper(client)
    gripper.teleport(np.array([0.0, 0.0, 0.5]), TOP_DOWN, gripper.geometry.stroke_m)
    gripper.command_width(0.0, 40.0, speed)
    fastest = 0.0
    for _ in range(120):
        p.stepSimulation(physicsClientId=client)
        fastest = max(fastest, gripper.finger_speed())
    if speed is None:  # the 40 N drive alone
        assert fastest > 1.0
    else:
        assert 0.9 * speed < fastest <= 1.01 * speed


def test_a_slow_close_pushes_a_neighbour_the_finger_clips_less_far():
    """A light cube beside the target, at the edge of the -X finger's path (the pad spans
    |y| <= 13.5 mm): the 2F-140's closing speed (the pick default) nudges it, the unlimited
    drive knocks it away; the grasp succeeds both ways."""
    moved = {}
    for speed in (None, 0.125):
        client, basket = _world()
        try:
            target = _box(client, (0.02, 0.02, 0.03), (0.0, 0.0, 0.03), 0.1)
            neighbour = _box(client, (0.012, 0.012, 0.012), (-0.045, 0.022, 0.012), 0.02)
            _settle(client)
            start = np.mean(object_aabb(client, neighbour), axis=0)
            result = execute_grasp(client, Gripper(client), np.array([0.0, 0.0, 0.03]),
                                   TOP_DOWN, 0.10, target, basket,
                                   pick=PickSettings(close_speed_m_s=speed))
            assert result.success, (speed, result)
            moved[speed] = float(np.linalg.norm(
                np.mean(object_aabb(client, neighbour), axis=0) - start))
        finally:
            p.disconnect(physicsClientId=client)
    assert moved[None] > 0.05 and moved[0.125] < 0.03, moved
