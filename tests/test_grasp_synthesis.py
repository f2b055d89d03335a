"""Grasp label synthesis: normals, fitness terms, collisions, annealing and per-view synthesis."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from mvlab.grasp.annealing import (
    AnnealingSettings,
    GraspCandidate,
    anneal,
    refine,
)
from mvlab.grasp.fitness import (
    FitnessSettings,
    estimate_normals,
    evaluate_grasps,
    prepare_candidates,
    thin_to_voxels,
)
from mvlab.grasp.representation import wrap_grasp_angle
from mvlab.grasp.synthesis import object_pixels, pixel_centres_m, synthesize_grasps
from mvlab.sim.gripper import GripperGeometry

TOP_Z = 0.40
VIEW_K = 224
PIXEL_M = 0.45 / VIEW_K
# The 2F-85-like gripper these synthesis cases were sized for (the simulator's default is 2F-140).
GEOMETRY = GripperGeometry(stroke_m=0.085, pad_width_m=0.022, finger_depth_m=0.055,
                           palm_size_m=(0.12, 0.06, 0.07))
CAMERA_Z = np.array([0.0, 0.0, 1.0])


def box_surface(size=(0.04, 0.08, 0.04), step=0.002, top=TOP_Z, centre=(0.0, 0.0)):
    """Points (N, 3) of a box's top and four sides seen from above (camera frame, +Z down)."""
    sx, sy, sz = size
    xs = np.arange(-sx / 2, sx / 2 + 1e-9, step) + centre[0]
    ys = np.arange(-sy / 2, sy / 2 + 1e-9, step) + centre[1]
    zs = np.arange(top, top + sz + 1e-9, step)[1:]
    gx, gy = np.meshgrid(xs, ys)
    faces = [np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, top)])]
    for x in (xs[0], xs[-1]):
        fy, fz = np.meshgrid(ys, zs)
        faces.append(np.column_stack([np.full(fy.size, x), fy.ravel(), fz.ravel()]))
    for y in (ys[0], ys[-1]):
        fx, fz = np.meshgrid(xs[1:-1], zs)
        faces.append(np.column_stack([fx.ravel(), np.full(fx.size, y), fz.ravel()]))
    return np.vstack(faces)


@pytest.fixture(scope="module")
def box():
    points = box_surface()
    return points, estimate_normals(points, 16, CAMERA_Z)


def fibonacci_sphere(n, radius, centre):
    i = np.arange(n) + 0.5
    polar = np.arccos(1 - 2 * i / n)
    azimuth = np.pi * (1 + 5 ** 0.5) * i
    unit = np.column_stack([np.cos(azimuth) * np.sin(polar), np.sin(azimuth) * np.sin(polar),
                            np.cos(polar)])
    return centre + radius * unit, unit


def test_plane_normals_are_the_plane_normal_facing_the_camera():
    rng = np.random.default_rng(0)
    normal = np.array([0.3, -0.2, 0.9])
    normal /= np.linalg.norm(normal)
    u = np.cross(normal, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    ab = rng.uniform(-0.05, 0.05, size=(2000, 2))
    points = np.array([0.0, 0.0, 0.4]) + ab[:, :1] * u + ab[:, 1:] * v
    normals = estimate_normals(points, 12, CAMERA_Z)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(normals, np.tile(-normal, (len(points), 1)), atol=1e-6)


def test_sphere_normals_are_radial_and_face_the_camera():
    points, radial = fibonacci_sphere(3000, 0.05, np.array([0.0, 0.0, 0.4]))
    normals = estimate_normals(points, 16, CAMERA_Z)
    assert np.min(np.abs(np.sum(normals * radial, axis=1))) > 0.99
    assert np.all(normals[:, 2] <= 0)
    unoriented = estimate_normals(points, 16)
    np.testing.assert_allclose(np.abs(np.sum(unoriented * normals, axis=1)), 1.0, atol=1e-9)


@pytest.mark.parametrize("points, k, message", [
    (np.zeros((10, 2)), 5, "shape"),
    (np.full((10, 3), np.nan), 5, "finite"),
    (np.zeros((10, 3)), 11, "k must be"),
])
def test_estimate_normals_rejects_bad_input(points, k, message):
    with pytest.raises(ValueError, match=message):
        estimate_normals(points, k)


def test_closing_across_the_short_side_beats_the_long_side(box):
    points, normals = box
    short, long_ = evaluate_grasps(points, normals, [[0, 0], [0, 0]], [0.0, np.pi / 2],
                                   [0.042, 0.082], GEOMETRY).fitness
    assert short > long_ > 0
    # A 10 cm long side does not fit the 8.5 cm stroke: every opening collides.
    long_box = box_surface(size=(0.04, 0.10, 0.04))
    widths = np.linspace(0.01, GEOMETRY.stroke_m, 30)
    terms = evaluate_grasps(long_box, estimate_normals(long_box, 16, CAMERA_Z),
                            np.zeros((30, 2)), np.full(30, np.pi / 2), widths, GEOMETRY)
    assert not terms.valid.any() and np.all(terms.colliding > 0)
    assert np.all(terms.fitness == 0)


def test_collision_check_flags_an_opening_narrower_than_the_object(box):
    points, normals = box
    terms = evaluate_grasps(points, normals, np.zeros((3, 2)), np.zeros(3),
                            [0.02, 0.036, 0.042], GEOMETRY)
    assert terms.colliding[0] > 0 and terms.colliding[1] > 0 and terms.colliding[2] == 0
    assert terms.valid.tolist() == [False, False, True]


def test_palm_collides_with_a_taller_neighbour(box):
    points, normals = box
    post = box_surface(size=(0.01, 0.01, 0.09), top=TOP_Z - 0.05, centre=(0.045, 0.0))
    scene = np.vstack([points, post])
    scene_normals = estimate_normals(scene, 16, CAMERA_Z)
    across, along = evaluate_grasps(scene, scene_normals, np.zeros((2, 2)), [0.0, np.pi / 2],
                                    [0.042, 0.082], GEOMETRY).colliding
    assert across > 0  # the 12 cm palm spans the post when closing along x
    assert along == 0  # closing along y, the post is beside the 6 cm wide palm


def test_grasp_off_the_object_scores_zero(box):
    points, normals = box
    terms = evaluate_grasps(points, normals, [[0.15, 0.15], [0.05, 0.0]], [0.0, 0.0],
                            [0.05, 0.05], GEOMETRY)
    assert terms.fitness.tolist() == [0.0, 0.0]
    assert not terms.valid.any()
    assert np.isnan(prepare_candidates(points, normals, [[0.15, 0.15]],
                                       GEOMETRY).grasp_points[0, 2])


def test_fitness_terms_by_hand_on_a_flat_plate():
    # A 6 x 6 cm plate one point thick (side faces absent): every point is between the fingers
    # of a grasp opened to 5 cm only within the pad strip; normals face the camera, so the
    # alignment with the closing axis is 0 and so is the stability.
    xs = np.arange(-0.03, 0.0301, 0.002)
    gx, gy = np.meshgrid(xs, xs)
    plate = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, TOP_Z)])
    normals = np.tile([0.0, 0.0, -1.0], (len(plate), 1))
    settings = FitnessSettings(voxel_m=None)
    terms = evaluate_grasps(plate, normals, [[0.0, 0.0]], [0.0], [0.08], GEOMETRY, settings)
    in_strip = np.abs(plate[:, 1]) <= GEOMETRY.pad_width_m / 2
    assert terms.coverage[0] == pytest.approx(in_strip.mean())
    assert terms.stability[0] == 0.0 and terms.centre[0] == 1.0
    assert terms.width[0] == pytest.approx(1 - 0.08 / GEOMETRY.stroke_m)
    expected = (terms.coverage[0] + 0.5 + 0.5 * terms.width[0]) / settings.weight_sum
    assert terms.fitness[0] == pytest.approx(expected)


def test_refine_closes_across_the_short_side(box):
    points, normals = box
    settings = AnnealingSettings()
    rng = np.random.default_rng(3)
    for phi0 in (-1.2, 0.7, 1.5):
        phi, width, fitness = refine(GraspCandidate(0.0, 0.0, phi0, GEOMETRY.stroke_m), points,
                                     normals, GEOMETRY, settings, rng)
        assert abs(phi) < 0.2
        assert 0.040 < width < 0.05
        assert -np.pi / 2 <= phi < np.pi / 2
        reference = evaluate_grasps(points, normals, [[0, 0]], [0.0], [0.042], GEOMETRY)
        assert fitness > reference.fitness[0] - 0.01


def test_annealing_improves_on_the_random_start(box):
    points, normals = box
    rng = np.random.default_rng(7)
    centres = rng.uniform(-0.01, 0.01, size=(32, 2))
    candidates = prepare_candidates(points, normals, centres, GEOMETRY)
    phi0 = rng.uniform(-np.pi / 2, np.pi / 2, 32)
    result = anneal(candidates, phi0, np.full(32, GEOMETRY.stroke_m), AnnealingSettings(), rng)
    started_valid = result.initial_fitness > 0
    assert np.all(result.terms.fitness[started_valid] >= result.initial_fitness[started_valid])
    assert result.terms.fitness.mean() > result.initial_fitness.mean() + 0.05
    assert result.terms.valid.mean() > 0.9


def test_annealing_leaves_collision_from_a_narrow_start(box):
    points, normals = box
    rng = np.random.default_rng(11)
    candidates = prepare_candidates(points, normals, np.zeros((16, 2)), GEOMETRY)
    result = anneal(candidates, np.zeros(16), np.full(16, 0.02), AnnealingSettings(), rng)
    assert np.all(result.initial_fitness == 0)
    assert result.terms.valid.all()


def test_synthesis_is_deterministic_and_sorted(box):
    points, normals = box
    settings = AnnealingSettings(iterations=60)
    first = synthesize_grasps(points, PIXEL_M, VIEW_K, GEOMETRY, np.random.default_rng(5),
                              n_candidates=24, settings=settings)
    again = synthesize_grasps(points, PIXEL_M, VIEW_K, GEOMETRY, np.random.default_rng(5),
                              n_candidates=24, settings=settings)
    other = synthesize_grasps(points, PIXEL_M, VIEW_K, GEOMETRY, np.random.default_rng(6),
                              n_candidates=24, settings=settings)
    assert [g.grasp for g in first] == [g.grasp for g in again]
    assert [g.grasp for g in first] != [g.grasp for g in other]
    qualities = [g.grasp.quality for g in first]
    assert qualities == sorted(qualities, reverse=True) and qualities[-1] > 0


def test_synthesized_grasps_sit_on_the_object_and_close_across_it(box):
    points, normals = box
    grasps = synthesize_grasps(points, PIXEL_M, VIEW_K, GEOMETRY, np.random.default_rng(2),
                               n_candidates=48, normals=normals)
    assert len(grasps) > 30
    occupied = {tuple(p) for p in object_pixels(points, PIXEL_M, VIEW_K)}
    for g in grasps:
        assert (int(g.grasp.u), int(g.grasp.v)) in occupied
        assert g.grasp.width == pytest.approx(g.width_m / PIXEL_M)
        np.testing.assert_allclose(g.grasp_point_cam[:2],
                                   pixel_centres_m([[g.grasp.u, g.grasp.v]], PIXEL_M, VIEW_K)[0])
        assert g.grasp_point_cam[2] == pytest.approx(TOP_Z)
    for g in grasps[:10]:
        assert abs(wrap_grasp_angle(g.grasp.angle)) < 0.25
        # Just wider than the box seen from the grasp point: 2 (2 cm + |x|), plus a little.
        assert 0.04 < g.width_m < 2 * (0.02 + abs(g.grasp_point_cam[0])) + 0.012


def test_pixel_convention_matches_the_views():
    # Pixel u covers camera x in [(u - k/2) s, (u + 1 - k/2) s); its centre is at (u + 0.5 - k/2) s.
    k, s = 4, 0.01
    points = np.array([[-0.0199, 0.0001, 0.3], [0.0199, -0.0001, 0.3], [0.5, 0.0, 0.3]])
    np.testing.assert_array_equal(object_pixels(points, s, k), [[0, 2], [3, 1]])
    np.testing.assert_allclose(pixel_centres_m([[0, 2], [3, 1]], s, k),
                               [[-0.015, 0.005], [0.015, -0.005]])


def test_any_geometry_with_the_finger_attributes_works(box):
    @dataclass(frozen=True)
    class SmallGripper:
        stroke_m: float = 0.05
        pad_length_m: float = 0.02
        pad_width_m: float = 0.015
        pad_thickness_m: float = 0.006
        finger_depth_m: float = 0.04
        palm_size_m: tuple[float, float, float] = (0.08, 0.04, 0.05)

    points, normals = box
    terms = evaluate_grasps(points, normals, np.zeros((2, 2)), [0.0, np.pi / 2], [0.045, 0.05],
                            SmallGripper())
    assert terms.valid.tolist() == [True, False]


def test_settings_errors_name_the_setting(box):
    points, _ = box
    with pytest.raises(ValueError, match="coverage_weight"):
        FitnessSettings(coverage_weight=-1.0)
    with pytest.raises(ValueError, match="voxel_m"):
        FitnessSettings(voxel_m=0.0)
    with pytest.raises(ValueError, match="end_temperature"):
        AnnealingSettings(end_temperature=1.0)
    with pytest.raises(ValueError, match="iterations"):
        AnnealingSettings(iterations=0)
    with pytest.raises(ValueError, match="view_side_m"):
        synthesize_grasps(points, 0.3 / VIEW_K, VIEW_K, GEOMETRY, np.random.default_rng(0))
    with pytest.raises(ValueError, match="points_cam must have shape"):
        synthesize_grasps(points[:, :2], PIXEL_M, VIEW_K, GEOMETRY, np.random.default_rng(0))
    wide = replace(AnnealingSettings(), fitness=FitnessSettings(view_side_m=0.3))
    assert synthesize_grasps(points, 0.3 / VIEW_K, VIEW_K, GEOMETRY, np.random.default_rng(0),
                             n_candidates=4, settings=wide)


def test_thinning_keeps_one_point_per_voxel():
    points = np.array([[0.0011, 0.0, 0.0], [0.0012, 0.0, 0.0], [0.0051, 0.0, 0.0]])
    np.testing.assert_array_equal(thin_to_voxels(points, 0.004), [0, 2])

