"""Viewpoint setups (counts, directions, validation) and viewpoint entropy / ranking."""

import numpy as np
import pytest

from mvlab.views import (
    OrbitSetup,
    OrthographicSetup,
    SphereSetup,
    best_view,
    camera_rotations,
    object_views,
    rank_views,
    viewpoint_entropy,
    viewpoint_setup,
)


@pytest.mark.parametrize(
    ("setup", "count"),
    [
        (OrthographicSetup(), 3),
        (OrbitSetup(azimuths=20, elevation_deg=60.0), 20),
        (OrbitSetup(azimuths=12, elevation_deg=30.0), 12),
        (SphereSetup(azimuths=7, elevations=4), 28),
        (SphereSetup(azimuths=5, elevations=4), 20),
        (SphereSetup(azimuths=6, elevations=4), 24),
        (SphereSetup(azimuths=4, elevations=3), 12),
        (viewpoint_setup("orbit", azimuths=24), 24),
    ],
)
def test_view_counts(setup, count):
    assert setup.view_count == count
    rotations = camera_rotations(setup)
    assert rotations.shape == (count, 3, 3)
    identity = np.tile(np.eye(3), (count, 1, 1))
    np.testing.assert_allclose(rotations.transpose(0, 2, 1) @ rotations, identity, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0)
    directions = np.round(rotations[:, :, 2], 9)
    assert len(np.unique(directions, axis=0)) == count


def test_orthographic_views_look_along_the_frame_axes():
    np.testing.assert_allclose(camera_rotations(OrthographicSetup())[:, :, 2], -np.eye(3),
                               atol=1e-12)


def test_orbit_is_elevated_and_evenly_spaced():
    rotations = camera_rotations(OrbitSetup(azimuths=8, elevation_deg=60.0))
    towards_camera = -rotations[:, :, 2]
    np.testing.assert_allclose(towards_camera[:, 2], np.sin(np.deg2rad(60.0)))
    azimuth = np.arctan2(towards_camera[:, 1], towards_camera[:, 0])
    np.testing.assert_allclose(np.diff(np.unwrap(azimuth)), 2 * np.pi / 8)
    # image rows point down the object's Z axis: an upright object stands upright in its views
    assert np.all(rotations[:, 2, 1] < 0)


def test_sphere_levels_avoid_the_poles():
    setup = SphereSetup(azimuths=7, elevations=4)
    np.testing.assert_allclose(setup.elevation_levels_deg(), [-67.5, -22.5, 22.5, 67.5])
    np.testing.assert_allclose(SphereSetup(3, 1).elevation_levels_deg(), [0.0])
    elevation = np.rad2deg(np.arcsin(-camera_rotations(setup)[:, 2, 2]))
    np.testing.assert_allclose(np.sort(np.unique(np.round(elevation, 6))),
                               [-67.5, -22.5, 22.5, 67.5])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: OrbitSetup(azimuths=0), "azimuths must be a positive integer"),
        (lambda: OrbitSetup(azimuths=2.5), "azimuths must be a positive integer"),
        (lambda: OrbitSetup(elevation_deg=120.0), "elevation_deg"),
        (lambda: SphereSetup(elevations=-1), "elevations must be a positive integer"),
        (lambda: viewpoint_setup("cube"), "unknown viewpoint setup 'cube'"),
        (lambda: viewpoint_setup("sphere", rings=4), "bad parameters for viewpoint setup"),
    ],
)
def test_bad_setups_raise(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_entropy_of_uniform_and_single_pixel_views():
    k = 16
    assert viewpoint_entropy(np.full((k, k), 0.3)) == pytest.approx(np.log2(k * k))
    single = np.zeros((k, k))
    single[3, 5] = 0.7
    assert viewpoint_entropy(single) == pytest.approx(0.0)
    assert viewpoint_entropy(np.zeros((k, k))) == 0.0
    two = np.zeros((k, k))
    two[0, :2] = [1.0, 3.0]
    assert viewpoint_entropy(two) == pytest.approx(-(0.25 * np.log2(0.25) + 0.75 * np.log2(0.75)))


def test_entropy_is_vectorised_and_rejects_bad_views():
    views = np.zeros((3, 8, 8))
    views[0, :4] = 1.0
    views[1, :, :] = 1.0
    views[2, 0, 0] = 1.0
    np.testing.assert_allclose(viewpoint_entropy(views), [5.0, 6.0, 0.0])
    np.testing.assert_array_equal(rank_views(views), [1, 0, 2])
    assert best_view(views) == 1
    with pytest.raises(ValueError, match="non-negative"):
        viewpoint_entropy(-views)
    with pytest.raises(ValueError, match=r"\(\.\.\., k, k\)"):
        viewpoint_entropy(np.ones(5))


def test_rank_ties_keep_the_lower_index():
    views = np.ones((4, 4, 4))
    np.testing.assert_array_equal(rank_views(views), [0, 1, 2, 3])


def test_best_grasp_view_sees_the_most_surface(rng):
    """A flat plate: the view along its normal (+Z) covers most pixels and wins."""
    plate = np.column_stack([rng.uniform(-0.1, 0.1, 5000), rng.uniform(-0.06, 0.04, 5000),
                             rng.normal(0, 1e-3, 5000)])
    views = object_views(plate, None, OrthographicSetup())
    assert views.best_grasp_view() == 2
    np.testing.assert_array_equal(rank_views(views.grasp.depth)[0], 2)
