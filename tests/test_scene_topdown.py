"""The scene_topdown baseline: the top-down scene view, attempts re-projected into it (the
dataset task=grasp_data_scene writes), and the method deciding a grasp in a real pybullet world."""

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from scipy.spatial.transform import Rotation

from mvlab.episodes.picking import make_method
from mvlab.episodes.scene_grasp_labels import (
    SceneLabelSettings,
    topdown_image_grasp,
    write_scene_shard,
)
from mvlab.grasp.dataset import ShardWriter, read_grasp_dataset, shard_paths
from mvlab.grasp.decode import DecodeSettings
from mvlab.models.grasp_net import build_grasp_net
from mvlab.run.app import CONF_DIR, run_task
from mvlab.run.config import register_configs
from mvlab.run.validate import SettingsError, check_settings
from mvlab.sim.feasibility import placement_check
from mvlab.sim.gripper import Gripper
from mvlab.sim.objects import ObjectSpec
from mvlab.sim.perception import segment_by_mask
from mvlab.sim.scenes import SceneObject, SceneSpec
from mvlab.sim.world import World, WorldConfig
from mvlab.views import ProjectionSettings
from mvlab.views.scene import scene_topdown_view
from tests.box_urdf import write_box_urdf

PIXEL_M = 0.45 / 64


def square(centre_xy, top_z, half_m=0.02, step_m=0.002) -> np.ndarray:
    """Points of a horizontal square (a box top) of side 2 * half_m at height top_z."""
    g = np.arange(-half_m, half_m + 1e-9, step_m)
    x, y = np.meshgrid(g + centre_xy[0], g + centre_xy[1])
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, top_z)])


def down_grasp(angle_world: float, tilt_deg: float = 0.0) -> np.ndarray:
    """Quaternion of a gripper approaching straight down (tilted about world x by tilt_deg),
    closing along world (cos a, sin a, 0)."""
    down = Rotation.from_matrix(np.diag([1.0, -1.0, -1.0]))
    closing = Rotation.from_rotvec([0.0, 0.0, -angle_world])  # about the gripper's +Z (down)
    tilt = Rotation.from_rotvec([np.radians(tilt_deg), 0.0, 0.0])
    return (tilt * down * closing).as_quat()


def test_scene_view_holds_the_neighbour_and_looks_down():
    target, neighbour = square((0.50, 0.00), 0.10), square((0.60, -0.05), 0.13)
    points = np.vstack([target, neighbour])
    batch = scene_topdown_view(points, target.mean(axis=0))
    own = scene_topdown_view(target, target.mean(axis=0))
    assert batch.depth.shape == (1, 64, 64) and batch.pixel_size_m == pytest.approx(PIXEL_M)
    np.testing.assert_allclose(batch.cam_to_world[0, :3, 2], [0.0, 0.0, -1.0])
    # neighbour centre: 0.10 m along camera +X (world +x), 0.05 m along camera +Y (world -y)
    u, v = round(31.5 + 0.10 / PIXEL_M), round(31.5 + 0.05 / PIXEL_M)
    assert (u, v) == (46, 39)
    assert batch.depth[0, v, u] > batch.depth[0, 31, 31] > 0  # the neighbour is 3 cm taller
    assert own.depth[0, v, u] == 0
    np.testing.assert_array_equal(batch.depth[0, 20:42, 20:42], own.depth[0, 20:42, 20:42])


def test_topdown_attempt_reprojects_to_the_hand_computed_rectangle():
    centre = np.array([0.5, 0.0, 0.1])
    batch = scene_topdown_view(square(centre[:2], 0.1), centre)
    position = centre + [0.05, 0.02, -0.01]
    image = topdown_image_grasp(position, down_grasp(np.radians(30.0)), 0.04, batch, 20.0)
    # camera X = world x, camera Y = world -y: the closing direction (cos 30, sin 30) in the
    # world is (cos 30, -sin 30) in the image, angle -30 degrees; the centre pixel is offset
    # by (+0.05, -0.02) m / pixel size from the image centre 31.5
    assert image["u"] == pytest.approx(31.5 + 0.05 / PIXEL_M, abs=1e-3)
    assert image["v"] == pytest.approx(31.5 - 0.02 / PIXEL_M, abs=1e-3)
    assert image["angle_rad"] == pytest.approx(np.radians(-30.0), abs=1e-5)
    assert image["width_px"] == pytest.approx(0.04 / PIXEL_M, abs=1e-3)
    # a closing axis turned by 180 degrees is the same parallel-jaw grasp
    flipped = topdown_image_grasp(position, down_grasp(np.radians(210.0)), 0.04, batch, 20.0)
    assert flipped["angle_rad"] == pytest.approx(image["angle_rad"], abs=1e-5)
    assert topdown_image_grasp(position, down_grasp(0.0, 15.0), 0.04, batch, 20.0) is not None
    assert topdown_image_grasp(position, down_grasp(0.0, 25.0), 0.04, batch, 20.0) is None


@pytest.fixture(scope="module")
def box_specs(tmp_path_factory) -> list[ObjectSpec]:
    root = tmp_path_factory.mktemp("scene_boxes")
    specs = []
    for name, size in {"target": (0.05, 0.04, 0.06), "neighbour": (0.05, 0.05, 0.09)}.items():
        path = root / f"{name}.urdf"
        write_box_urdf(path, name, size)
        specs.append(ObjectSpec(str(path), "box", name))
    return specs


def two_box_scene(specs: list[ObjectSpec], table_z: float) -> SceneSpec:
    placed = [(specs[0], (0.55, 0.0, table_z + 0.03)), (specs[1], (0.55, 0.12, table_z + 0.045))]
    return SceneSpec(0, "packed", tuple(
        SceneObject(s.instance_id, s.category, s.urdf, 1.0, position, (0.0, 0.0, 0.0, 1.0),
                    s.source) for s, position in placed))


def write_source_shard(path: Path, scene: SceneSpec, table_z: float) -> None:
    """An object-view shard of one episode: a vertical success and failure on the target's
    top, and a success from the side."""
    base = {"episode": 3, "object_id": "3:target", "category": "box", "method": "analytic",
            "view": {"setup": "orthographic", "index": 2, "key": "3:target:2"}, "quality": 0.8,
            "reason": None, "scene": "packed", "u": 1.0, "v": 2.0, "angle_rad": 0.0,
            "width_px": 1.0, "jaw_px": 2.0, "pixel_size_m": PIXEL_M, "stroke_m": 0.085,
            "width_m": 0.04}
    top = [0.56, -0.01, table_z + 0.04]
    attempts = [
        {**base, "attempt": 0, "outcome": "success",
         "pose": {"position": top, "orientation": down_grasp(np.radians(90.0)).tolist()}},
        {**base, "attempt": 1, "outcome": "failure",
         "pose": {"position": top, "orientation": down_grasp(0.0).tolist()}},
        {**base, "attempt": 2, "outcome": "success",  # from the side: left out
         "pose": {"position": top, "orientation": [0.0, 0.7071068, 0.0, 0.7071068]}},
    ]
    with ShardWriter(path, 0, "{}") as writer:
        writer.start_episode(3, scene.to_dict())
        writer.views(3, [("3:target:2", np.zeros((64, 64), np.float32))])
        for event in attempts:
            writer.attempt(event)
        writer.end_episode(3, {})


def test_recorded_attempts_become_a_scene_dataset_train_grasp_reads(box_specs, tmp_path):
    table_z = WorldConfig().table_height
    scene = two_box_scene(box_specs, table_z)
    source = tmp_path / "shard-00000.mcap"
    write_source_shard(source, scene, table_z)
    out = tmp_path / "scene" / "shard-00000.mcap"
    out.parent.mkdir()
    counts = write_scene_shard(source, out, 0, SceneLabelSettings(), "{}")
    assert counts == {"episodes": 1, "views": 1, "success": 1, "failure": 1,
                      "not_executed": 0, "tilted": 1}
    data = read_grasp_dataset([out])
    assert data.keys == ("3:target:scene",) and data.negatives == 1
    (sample,) = data.samples
    (grasp,) = sample.grasps
    with World() as world:  # the target's centroid as the camera sees it
        bodies = [world.load_object(o.spec, o.position, o.orientation_xyzw)
                  for o in scene.objects]
        clouds = segment_by_mask(world.render(np.random.default_rng(0)), bodies)
        centroid = clouds[bodies[0]].centroid
    assert grasp.u == pytest.approx(31.5 + (0.56 - centroid[0]) / PIXEL_M, abs=0.05)
    assert grasp.v == pytest.approx(31.5 - (-0.01 - centroid[1]) / PIXEL_M, abs=0.05)
    assert grasp.angle == pytest.approx(-np.pi / 2)  # world y is image -v: wrapped to -pi/2
    assert grasp.width == pytest.approx(0.04 / PIXEL_M, abs=1e-3)
    # the neighbour 12 cm along world +y lies 17 pixels up the image, inside the view
    assert sample.depth[int(round(31.5 - (0.12 - centroid[1]) / PIXEL_M)), 32] > 0


def test_scene_topdown_decides_a_feasible_grasp_on_a_box(box_specs):
    with World() as world:
        scene = two_box_scene(box_specs, world.table_top_z)
        bodies = [world.load_object(o.spec, o.position, o.orientation_xyzw)
                  for o in scene.objects]
        gripper = Gripper(world.client)
        cloud = segment_by_mask(world.render(np.random.default_rng(1)), bodies)[bodies[0]]
        # an untrained net's peaks lie anywhere (most on empty pixels, some on the neighbour):
        # only a grasp lifted onto the target passes the feasibility check
        method = make_method("scene_topdown", net=build_grasp_net(seed=0),
                             projection=ProjectionSettings(), decode=DecodeSettings(top_k=400))
        decision = method.decide(world, gripper, bodies[0], cloud, np.random.default_rng(2))
        assert decision is not None and decision.view["setup"] == "scene_topdown"
        rotation = Rotation.from_quat(decision.orientation).as_matrix()
        np.testing.assert_allclose(rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-9)
        assert np.all(np.abs(decision.position[:2] - [0.55, 0.0]) < 0.02)  # on the target
        assert placement_check(world.client, gripper, decision.position, decision.orientation,
                               decision.width_m, bodies[0], method.execution,
                               method.max_approach_up) is None


def compose_config(*overrides: str):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_task_converts_new_source_shards_once(box_specs, tmp_path):
    table_z = WorldConfig().table_height
    (tmp_path / "src").mkdir()
    write_source_shard(tmp_path / "src" / "shard-00000.mcap", two_box_scene(box_specs, table_z),
                       table_z)
    cfg = compose_config("task=grasp_data_scene", f"task.data={tmp_path / 'src'}",
                         f"cache_dir={tmp_path / 'cache'}", "task.progress=false")
    summary = run_task(cfg, tmp_path / "run1")
    assert summary["shards"] == {"source": 1, "written": 1, "cached": 0}
    assert summary["written"]["success"] == 1 and summary["written"]["tilted"] == 1
    assert summary["train"] == f"mvlab task=train_grasp task.data={summary['settings_hash']}"
    data = read_grasp_dataset(shard_paths(Path(summary["data_dir"])))
    assert data.keys == ("3:target:scene",)
    again = run_task(cfg, tmp_path / "run2")
    assert again["settings_hash"] == summary["settings_hash"]
    assert again["shards"] == {"source": 1, "written": 0, "cached": 1}
    with pytest.raises(SettingsError, match="task.data"):
        check_settings(compose_config("task=grasp_data_scene"))


def test_scene_topdown_needs_its_network():
    with pytest.raises(ValueError, match="needs the grasp network"):
        make_method("scene_topdown")
