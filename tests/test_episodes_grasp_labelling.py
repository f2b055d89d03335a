"""Grasp labelling: view grasp -> world pose, view filter, scene draws, dense analytic labels
verified by lift tests in pybullet, and the recorded dataset read back as training samples."""

from pathlib import Path

import numpy as np
import pybullet_data
import pytest
from scipy.spatial.transform import Rotation

from mvlab.episodes.grasp_labelling import (
    CHECKS,
    LabellingSettings,
    approach_allowed,
    check_outcomes,
    draw_scene_kind,
    label_episode,
    nearest_surface_m,
    view_grasp_pose,
)
from mvlab.grasp.dataset import read_grasp_dataset, shard_paths
from mvlab.grasp.representation import Grasp2D, grasp_depth, grasp_to_world, view_down
from mvlab.record import Recorder
from mvlab.record.schemas import GRASP_VIEW_TOPIC
from mvlab.run.objects import resolve_object_set
from mvlab.sim.antipodal import AnalyticSettings
from mvlab.sim.urdf_set import urdf_object_set
from mvlab.views import ProjectionSettings
from mvlab.views.viewpoints import OrthographicSetup


def pose(rotation: np.ndarray, translation=(0.3, -0.2, 1.1)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation, translation
    return T


def test_view_grasp_pose_follows_the_camera_and_matches_grasp_to_world():
    cam = pose(Rotation.random(random_state=3).as_matrix())
    angle = 0.7
    point = np.array([0.02, -0.01, 0.44])
    position, quat = view_grasp_pose(cam, point, angle)
    R = Rotation.from_quat(quat).as_matrix()
    np.testing.assert_allclose(position, cam[:3, :3] @ point + cam[:3, 3])
    np.testing.assert_allclose(R[:, 2], cam[:3, 2], atol=1e-12)  # approach = camera +Z
    closing = np.cos(angle) * cam[:3, 0] + np.sin(angle) * cam[:3, 1]
    np.testing.assert_allclose(R[:, 0], closing, atol=1e-12)  # closing = camera X turned
    depth = np.full((8, 8), np.nan)
    depth[4, 4] = point[2]
    lifted = grasp_to_world(Grasp2D(4.0, 4.0, angle, 3.0), cam, 0.01, depth)
    np.testing.assert_allclose(lifted.quaternion, quat, atol=1e-12)


def test_views_approaching_from_below_are_skipped():
    down = pose(np.diag([1.0, -1.0, -1.0]))  # camera +Z = world -Z: top-down
    side = pose(Rotation.from_euler("y", 90, degrees=True).as_matrix())  # horizontal approach
    up = pose(np.eye(3))  # camera +Z = world +Z: from under the table
    poses = np.stack([down, side, up])
    assert approach_allowed(poses, 0.2).tolist() == [True, True, False]
    assert approach_allowed(poses, -0.5).tolist() == [True, False, False]


def test_scene_kinds_drawn_by_weight_with_object_counts(rng):
    settings = LabellingSettings(scene_weights=(("isolated", 0.0), ("pile", 1.0)),
                                 crowded_objects=(4, 6))
    draws = [draw_scene_kind(settings, rng) for _ in range(40)]
    assert {kind for kind, _ in draws} == {"pile"}
    assert {count for _, count in draws} == {4, 5, 6}
    with pytest.raises(ValueError, match="scene_weights"):
        LabellingSettings(scene_weights=(("clutter", 1.0),))
    with pytest.raises(ValueError, match="scene_weights"):
        LabellingSettings(scene_weights=(("isolated", 0.0),))
    with pytest.raises(ValueError, match="width_margin_m"):
        LabellingSettings(analytic=AnalyticSettings(width_margin_m=0.01, fit_margin_m=0.01))


def test_nearest_surface_is_grasp_depth_at_every_pixel(rng):
    depth = np.where(rng.random((16, 16)) < 0.3, rng.uniform(0.4, 0.6, (16, 16)), np.nan)
    nearest = nearest_surface_m(depth, 2.5)
    expected = np.array([[grasp_depth(depth, u, v, 1.0, 2.5) for u in range(16)]
                         for v in range(16)])
    np.testing.assert_array_equal(np.isnan(nearest), np.isnan(expected))
    np.testing.assert_allclose(nearest[np.isfinite(expected)], expected[np.isfinite(expected)])


def small_settings(**values) -> LabellingSettings:
    values = {"pixel_step": 3, "angles": 4, "executed_valid": 3, "executed_invalid": 1,
              **values}
    return LabellingSettings(setup=OrthographicSetup(), projection=ProjectionSettings(),
                             scene_weights=(("isolated", 1.0),), **values)


def test_episode_is_deterministic_and_grasps_lie_on_the_object():
    objects = urdf_object_set(Path(pybullet_data.getDataPath()) / "random_urdfs",
                              labelled=False)[:20]
    settings = small_settings()
    first = label_episode(objects, settings, seed=5, episode=2)
    again = label_episode(objects, settings, seed=5, episode=2)
    assert first.scene == again.scene and len(first.scene.objects) == 1
    assert first.executed, "an isolated random_urdfs object should get some lift test"
    for a, b in zip(first.grasps, again.grasps, strict=True):
        np.testing.assert_array_equal(a.position, b.position)
        assert a.result == b.result and a.score == b.score
    placed = np.array(first.scene.objects[0].position)
    keys = {v.key for v in first.views}
    for grasp in first.grasps:
        assert grasp.view.key in keys and grasp.view.cam_to_world[2, 2] <= 0.2
        assert np.linalg.norm(grasp.position[:2] - placed[:2]) < 0.15
        assert grasp.position[2] > settings.world.table_height
        assert grasp.width_m <= settings.gripper.stroke_m
    per_view = [sum(g.view is v and g.result is not None for g in first.grasps)
                for v in first.views]
    assert max(per_view) <= settings.executed_valid + settings.executed_invalid


def test_labelling_on_a_library_mesh_yields_verified_positives(tmp_path):
    bottle = resolve_object_set("synthetic", cache_dir=tmp_path, seed=0,
                                categories=["water_bottle"], instances_per_category=1)
    settings = small_settings(executed_valid=4, executed_invalid=0)
    labels = label_episode(bottle, settings, seed=0, episode=0)
    verified = [g for g in labels.executed if g.score > 0]
    assert verified, "a standing bottle should have analytically valid grasps"
    assert sum(g.result.success for g in verified) >= 0.75 * len(verified)
    unexecuted = [g for g in labels.grasps if g.result is None]
    assert all(g.score >= settings.record_min_score for g in unexecuted)
    assert len(labels.grasps) > len(labels.executed)  # dense: more labels than lift tests


def test_lift_tests_by_analytic_verdict(tmp_path):
    """Candidates failing one analytic check hold less often than valid ones (what each check
    is worth is measured this way: bench/grasp_labelling.py --by-check)."""
    objects = resolve_object_set("synthetic", cache_dir=tmp_path, seed=0,
                                 categories=["water_bottle", "food_box"], instances_per_category=1)
    outcomes = [o for episode in range(2) for o in check_outcomes(
        objects, small_settings(pixel_step=2), seed=0, episode=episode, per_check=2)]
    verdicts = {v for v, _ in outcomes}
    assert verdicts <= set(CHECKS) and "valid" in verdicts and len(verdicts) > 1
    valid = [ok for v, ok in outcomes if v == "valid"]
    failing = [ok for v, ok in outcomes if v != "valid"]
    assert np.mean(valid) >= 0.75 and np.mean(valid) > np.mean(failing)


def write_shard(path: Path, views: dict[str, int],
                attempts: list[tuple[str, int, str, float]],
                orientations: dict[str, list[float]] | None = None) -> None:
    """A hand-made shard: views (key -> log_time), attempts (key, log_time, outcome, score),
    each view's grasp orientation ([x, y, z, w]; default: the identity, approaching upwards)."""
    orientations = orientations or {}
    with Recorder(path, task="grasp_data", seed=0, config_yaml="{}") as rec:
        for key, t in views.items():
            rec.log_depth(np.full((8, 8), 0.5, np.float32), t, topic=GRASP_VIEW_TOPIC,
                          frame_id=key)
        for i, (key, t, outcome, score) in enumerate(attempts):
            rec.log_event("GraspAttempt", {
                "episode": 0, "attempt": i, "object_id": "0:a", "category": None,
                "method": "analytic", "view": {"setup": "orthographic", "index": 0, "key": key},
                "pose": {"position": [0, 0, 1],
                         "orientation": orientations.get(key, [0, 0, 0, 1])}, "width_m": 0.03,
                "quality": score, "outcome": outcome, "reason": None, "u": 3.0, "v": 4.0,
                "angle_rad": 0.5, "width_px": 4.0, "jaw_px": 3.0, "pixel_size_m": 0.007,
                "stroke_m": 0.14}, t)


def test_dataset_joins_views_and_keeps_positives(tmp_path):
    write_shard(tmp_path / "shard-00000.mcap", {"v0": 10, "v1": 20},
                [("v0", 10, "success", 0.8), ("v0", 10, "failure", 0.1),
                 ("v1", 20, "failure", 0.2), ("v1", 20, "not_executed", 0.7)])
    data = read_grasp_dataset(shard_paths(tmp_path), min_score=0.5)
    # executed at score >= 0.5: one, a success: precision 1, so the unexecuted 0.7 counts
    assert data.precision == 1.0 and data.unexecuted_used
    assert data.keys == ("v0", "v1") and data.executed == 3 and data.positives == 2
    assert data.negatives == 2 and data.executed_successes == 1
    assert data.samples[0].grasps == (Grasp2D(3.0, 4.0, 0.5, 4.0, 0.8),)
    assert (data.jaw_px, data.pixel_size_m, data.stroke_m) == (3.0, 0.007, 0.14)
    # at 0.1 the precision is 1/3 < 0.9: only verified successes are positives
    strict = read_grasp_dataset(shard_paths(tmp_path), min_score=0.1)
    assert strict.precision == pytest.approx(1 / 3) and not strict.unexecuted_used
    assert strict.keys == ("v0",) and strict.positives == 1
    assert len(read_grasp_dataset(shard_paths(tmp_path), min_positives=0,
                                  min_score=0.1).samples) == 2


def test_dataset_keeps_only_views_approaching_from_above_a_limit(tmp_path):
    down = [1.0, 0.0, 0.0, 0.0]  # half a turn about x: the approach +Z points down
    write_shard(tmp_path / "shard-00000.mcap", {"v0": 10, "v1": 20},
                [("v0", 10, "success", 0.8), ("v1", 20, "success", 0.8)], {"v0": down})
    every = read_grasp_dataset(shard_paths(tmp_path))
    assert every.keys == ("v0", "v1") and every.approach_up == pytest.approx((-1.0, 1.0))
    downward = read_grasp_dataset(shard_paths(tmp_path), max_approach_up=-0.5)
    assert downward.keys == ("v0",) and downward.approach_up == pytest.approx((-1.0,))
    assert downward.positives == 1


def test_dataset_samples_carry_world_down_in_their_view_frame(tmp_path):
    cam = pose(Rotation.random(random_state=5).as_matrix())
    _, quat = view_grasp_pose(cam, np.array([0.0, 0.0, 0.4]), 0.5)  # write_shard's angle
    write_shard(tmp_path / "shard-00000.mcap", {"v0": 10},
                [("v0", 10, "success", 0.8)], {"v0": list(quat)})
    (sample,) = read_grasp_dataset(shard_paths(tmp_path)).samples
    np.testing.assert_allclose(sample.down, -cam[2, :3], atol=1e-6)
    np.testing.assert_allclose(view_down(cam), -cam[2, :3])
    # turned back into the world frame it is straight down
    np.testing.assert_allclose(sample.down @ cam[:3, :3].T, [0, 0, -1], atol=1e-6)


def test_dataset_refuses_attempts_without_their_view(tmp_path):
    write_shard(tmp_path / "shard-00000.mcap", {"v0": 10}, [("v0", 11, "success", 0.9)])
    with pytest.raises(ValueError, match="not logged at its log_time"):
        read_grasp_dataset(shard_paths(tmp_path))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="holds no shard"):
        shard_paths(tmp_path / "empty")
    with pytest.raises(FileNotFoundError, match="neither a shard directory nor a file"):
        shard_paths(tmp_path / "missing")
