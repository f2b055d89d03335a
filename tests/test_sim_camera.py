"""Camera model: projection conventions, depth linearisation, Kinect noise, point clouds."""

import numpy as np
import pybullet as p
import pytest

from mvlab.sim.camera import (
    Camera,
    CameraIntrinsics,
    KinectNoise,
    depth_to_points,
    linear_depth,
    look_at,
)
from mvlab.sim.world import World, WorldConfig


def test_look_at_is_an_optical_frame_pointing_at_the_target():
    pose = look_at(np.array([1.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0]))
    assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3))
    assert np.isclose(np.linalg.det(pose[:3, :3]), 1.0)
    assert np.allclose(pose[:3, 2], np.array([-1.0, 0.0, -1.0]) / np.sqrt(2))
    assert pose[2, 1] < 0  # image +Y (down) points downwards in the world


def test_linear_depth_inverts_the_opengl_depth_buffer():
    near, far = 0.1, 5.0
    z = np.array([0.1, 0.5, 1.0, 4.9])
    ndc = (far + near) / (far - near) - 2 * far * near / ((far - near) * z)
    assert np.allclose(linear_depth((ndc + 1) / 2, near, far), z, rtol=1e-5)


def test_back_projection_of_a_flat_depth_image():
    intr = CameraIntrinsics.centred(40, 30, 50.0)
    pts = depth_to_points(np.full((30, 40), 2.0, np.float32), intr, np.eye(4))
    assert np.allclose(pts[..., 2], 2.0)
    assert np.allclose(pts[15, 0], [(0 - 19.5) * 2 / 50, (15 - 14.5) * 2 / 50, 2.0])
    with pytest.raises(ValueError, match="intrinsics"):
        depth_to_points(np.ones((10, 10)), intr, np.eye(4))


def test_point_cloud_of_a_known_box_lands_on_the_box(rng):
    with World(WorldConfig(intrinsics=CameraIntrinsics.centred(320, 240, 262.5))) as world:
        lo, hi = np.array([0.50, -0.05, 0.70]), np.array([0.60, 0.05, 0.80])
        box = world.add_box((lo + hi) / 2, hi - lo, (1.0, 0.0, 0.0, 1.0))
        frame = world.render(rng)
        assert frame.rgb.shape == (240, 320, 3) and frame.rgb.dtype == np.uint8
        pts = frame.points()[(frame.segmentation == box) & (frame.depth > 0)]
        assert len(pts) > 500
        # within noise (~3 mm at 1 m) plus a pixel's footprint at the box edges
        assert np.all(pts >= lo - 0.012) and np.all(pts <= hi + 0.012)
        assert np.allclose(pts.min(axis=0), lo, atol=0.012)
        assert np.allclose(pts.max(axis=0), hi, atol=0.012)
        # the visible faces of the box: top (z = 0.8) and the one facing the camera (x = 0.6)
        on_face = (np.abs(pts[:, 2] - hi[2]) < 0.01) | (np.abs(pts[:, 0] - hi[0]) < 0.01)
        assert on_face.mean() > 0.95
        red = frame.rgb[frame.segmentation == box].astype(int)
        assert np.all(red[:, 0] > red[:, 1])


def test_kinect_noise_statistics_quantisation_and_range():
    noise = KinectNoise()
    clean = np.full((200, 200), 1.5, np.float32)
    a = noise.apply(clean, np.random.default_rng(3))
    b = noise.apply(clean, np.random.default_rng(3))
    assert np.array_equal(a, b)
    sigma = float(KinectNoise.axial_sigma(1.5))
    assert abs(a.std() - sigma) < 0.5 * sigma + 0.003
    assert abs(a.mean() - 1.5) < 0.002
    disparity = noise.baseline_m * noise.focal_px / a
    steps = disparity / noise.disparity_step_px
    assert np.allclose(steps, np.round(steps), atol=1e-3)
    out = noise.apply(np.array([[0.3, 4.5, 0.0, 2.0]], np.float32), np.random.default_rng(0))
    assert np.array_equal(out[0, :3], [0.0, 0.0, 0.0]) and out[0, 3] > 0


def test_lateral_jitter_moves_depth_edges():
    noise = KinectNoise(lateral_sigma_px=1.0)
    step = np.where(np.arange(64)[None, :] < 32, 1.0, 2.0) * np.ones((64, 1), np.float32)
    out = noise.apply(step.astype(np.float32), np.random.default_rng(1))
    far_near_column = out[:, 31]
    assert np.any(far_near_column > 1.5) and np.any(far_near_column < 1.5)


def test_render_requires_an_rng_when_noisy():
    client = p.connect(p.DIRECT)
    try:
        cam = Camera(CameraIntrinsics.centred(16, 16, 20.0), look_at([1, 0, 1], [0, 0, 0]))
        with pytest.raises(ValueError, match="rng"):
            cam.render(client)
        cam.noise = None
        frame = cam.render(client)
        assert np.all(frame.depth == 0) and np.all(frame.segmentation == -1)
    finally:
        p.disconnect(physicsClientId=client)


def test_worlds_are_independent_clients():
    with World() as a, World() as b:
        assert a.client != b.client
        box = a.add_box((0.5, 0.0, 0.8), (0.05, 0.05, 0.05), (1, 1, 1, 1))
        assert p.getNumBodies(physicsClientId=a.client) == p.getNumBodies(
            physicsClientId=b.client) + 1
        assert box == p.getNumBodies(physicsClientId=a.client) - 1
