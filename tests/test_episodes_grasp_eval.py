"""Grasp evaluation: seeded rounds, the same scenes for every method, the stopping rules, the
feasibility check, the antipodal baseline on a box, and summaries recomputed from recordings."""

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from mvlab.episodes.grasp_eval import EvalSettings, run_round, summarize, wilson_interval
from mvlab.episodes.picking import GraspDecision, PickResult, make_method, make_picker
from mvlab.grasp.checkpoint import load_checkpoint
from mvlab.grasp.inference import predict_grasp_maps
from mvlab.record import Recording
from mvlab.run.app import CONF_DIR, run_task
from mvlab.run.config import register_configs
from mvlab.run.tasks.grasp_eval import summary_from_recording
from mvlab.run.validate import SettingsError, check_settings
from mvlab.sim.feasibility import (
    Infeasible,
    clearing_width,
    placement_check,
    points_between_fingers,
)
from mvlab.sim.grasp_execution import BasketRegion, execute_grasp
from mvlab.sim.gripper import Gripper
from mvlab.sim.objects import ObjectSpec
from mvlab.sim.world import World
from tests.box_urdf import write_box_urdf

SIZES = {"box_a": (0.05, 0.04, 0.07), "box_b": (0.06, 0.05, 0.05), "box_c": (0.045, 0.045, 0.09),
         "box_d": (0.05, 0.03, 0.06), "box_e": (0.04, 0.04, 0.05)}


@pytest.fixture(scope="module")
def box_root(tmp_path_factory) -> Path:
    """A directory of URDF folders (the layout of the YCB set) holding five boxes."""
    root = tmp_path_factory.mktemp("boxes")
    for name, (x, y, z) in SIZES.items():
        (root / name).mkdir()
        write_box_urdf(root / name / f"{name}.urdf", name, (x, y, z))
    return root


@pytest.fixture(scope="module")
def boxes(box_root) -> list[ObjectSpec]:
    from mvlab.sim.urdf_set import urdf_object_set

    return urdf_object_set(box_root)


def failing(world, gripper, body, cloud, basket, rng, failed=()) -> PickResult:
    return PickResult(None, False, False, "nothing_grasped")


def succeeding(world, gripper, body, cloud, basket, rng, failed=()) -> PickResult:
    """Puts the object into the basket by hand."""
    world.set_pose(body, np.array([*basket.drop_xy, basket.aabb_min[2] + 0.05]),
                   np.array([0.0, 0.0, 0.0, 1.0]))
    return PickResult(None, bool(basket.contains(*world.aabb(body))), True, None)


def strip_timing(attempts):
    return [{k: v for k, v in a.items() if k != "decision_ms"} for a in attempts]


def test_scripted_pickers_follow_the_pile_rule(boxes):
    settings = EvalSettings("pile", rounds=1)
    stuck = run_round(failing, "fail", boxes, settings, seed=0, round_index=0)
    assert stuck.placed == 5 and len(stuck.attempts) == 3 and stuck.removed == 0
    assert [a["reason"] for a in stuck.attempts] == ["nothing_grasped"] * 3
    cleared = run_round(succeeding, "succeed", boxes, settings, seed=0, round_index=0)
    assert cleared.cleared and len(cleared.attempts) == cleared.placed == 5
    assert cleared.scene == stuck.scene  # the round's scene does not depend on the method


def test_same_seed_same_attempts_and_every_method_the_same_scenes(boxes):
    settings = EvalSettings("pile", rounds=2)
    picker = make_picker(make_method("antipodal"))
    first = [run_round(picker, "antipodal", boxes, settings, 4, r) for r in range(2)]
    again = run_round(picker, "antipodal", boxes, settings, 4, 1)
    assert strip_timing(first[1].attempts) == strip_timing(again.attempts)
    assert any(a["outcome"] == "success" for a in first[1].attempts)
    scripted = [run_round(failing, "fail", boxes, settings, 4, r) for r in range(2)]
    assert [r.scene for r in scripted] == [r.scene for r in first]
    assert first[0].scene != first[1].scene


@pytest.mark.parametrize("method", ["antipodal", "antipodal_3d"])
def test_antipodal_baselines_grasp_an_isolated_box(boxes, method):
    settings = EvalSettings("isolated", rounds=1, attempts_per_placement=1)
    result = run_round(make_picker(make_method(method)), method, boxes, settings, 0, 0)
    (attempt,) = result.attempts
    assert attempt["outcome"] == "success" and attempt["lifted"], attempt
    assert result.cleared and attempt["pose"] is not None


def test_feasibility_rejects_from_below_and_a_neighbour_a_miss_is_not_lifted(boxes):
    with World() as world:
        z = world.table_top_z
        target = world.load_object(boxes[0], (0.55, 0.0, z + 0.035))
        gripper = Gripper(world.client)
        down = np.array([1.0, 0.0, 0.0, 0.0])  # gripper +Z pointing down (180 deg about X)
        grasp = np.array([0.55, 0.0, z + 0.05])
        assert placement_check(world.client, gripper, grasp, down, 0.05, target) is None
        up = np.array([0.0, 0.0, 0.0, 1.0])  # +Z pointing up: from below the table
        assert placement_check(world.client, gripper, grasp, up, 0.05, target) == \
            Infeasible.FROM_BELOW
        # closing along world y: free alone, but the opened finger lands in a neighbour 17 mm away
        along_y = np.array([0.7071068, 0.7071068, 0.0, 0.0])
        assert placement_check(world.client, gripper, grasp, along_y, 0.05, target) is None
        world.load_object(boxes[1], (0.55, 0.062, z + 0.025))
        assert placement_check(world.client, gripper, grasp, along_y, 0.05, target) == \
            Infeasible.BLOCKED_AT_GRASP
        assert gripper.pose()[0][2] > 2.0  # parked again
        basket = BasketRegion.from_aabb(world.baskets[0].inner_aabb)
        missed = execute_grasp(world.client, gripper, grasp + [0.0, -0.12, 0.0], down, 0.05,
                               target, basket)
        assert missed.reason == "nothing_grasped" and not missed.lifted


def test_feasibility_needs_observed_points_between_the_fingers_and_free_fingers(boxes):
    """boxes[0] is 5 x 4 x 7 cm; a top-down grasp 2 cm below its top, closing along world x."""
    with World() as world:
        z = world.table_top_z
        target = world.load_object(boxes[0], (0.55, 0.0, z + 0.035))
        gripper = Gripper(world.client)
        down = np.array([1.0, 0.0, 0.0, 0.0])
        grasp = np.array([0.55, 0.0, z + 0.05])
        # the top face as a camera above sees it: a 5 x 4 cm grid of points at z + 7 cm
        u, v = np.meshgrid(np.linspace(-0.025, 0.025, 11), np.linspace(-0.02, 0.02, 9))
        top = np.column_stack([0.55 + u.ravel(), v.ravel(), np.full(u.size, z + 0.07)])
        # the fingers span the palm face (5.6 cm behind the pads' centre) to the tips (1.9 cm
        # past it): the top face, 2 cm above the centre, lies between them; the pad width
        # (2.7 cm) keeps the rows with |y| <= 1.35 cm: 5 of 9 (0.5 cm apart)
        assert points_between_fingers(top, grasp, down, 0.07, gripper.geometry) == 5 * 11
        assert clearing_width(top, grasp, down, gripper.geometry) == pytest.approx(0.05)
        assert placement_check(world.client, gripper, grasp, down, 0.05, target,
                               cloud=top) is None
        # the same grasp 12 cm beside the box closes on nothing the camera saw
        beside = grasp + [0.0, -0.12, 0.0]
        assert points_between_fingers(top, beside, down, 0.07, gripper.geometry) == 0
        assert placement_check(world.client, gripper, beside, down, 0.05, target,
                               cloud=top) == Infeasible.NOTHING_BETWEEN_FINGERS
        # opened to 2 cm + the 2 cm margin, the fingers land inside the 5 cm box
        assert placement_check(world.client, gripper, grasp, down, 0.02, target,
                               cloud=top) == Infeasible.BLOCKED_AT_GRASP


def test_the_scene_comes_to_rest_after_an_attempt(boxes):
    """A box still falling when an attempt fails at once (pre-grasp inside the table) is at
    rest when the picker returns, so the next frame shows where it lies."""

    class IntoTheTable:
        name = "into_the_table"

        def decide(self, world, gripper, body, cloud, rng, skip=None):
            # approach pointing up: the pre-grasp pose lies 8 cm under the table top
            grasp = np.array([0.45, 0.0, world.table_top_z + 0.02])
            return GraspDecision(grasp, np.array([0.0, 0.0, 0.0, 1.0]), 0.05, 1.0,
                                 {"setup": "none", "index": None, "key": None}, None, 0.0)

    with World() as world:
        z = world.table_top_z
        box = world.load_object(boxes[0], (0.55, 0.0, z + 0.2))  # 16 cm above its resting height
        world.step(24)  # falling
        assert not world.at_rest()
        gripper = Gripper(world.client)
        basket = BasketRegion.from_aabb(world.baskets[0].inner_aabb)
        result = make_picker(IntoTheTable())(world, gripper, box, None, basket,
                                             np.random.default_rng(0))
        assert result.reason == "collision_on_approach"
        assert world.at_rest() and world.aabb(box)[0][2] < z + 0.01  # landed and still


def test_wilson_interval():
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-3) and high == pytest.approx(0.9433, abs=1e-3)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def compose_config(*overrides: str):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_task_summary_is_recomputed_from_the_recording(box_root, tmp_path):
    cfg = compose_config("task=grasp_eval", "task.scenario=pile", "task.rounds=1",
                         "task.method=[antipodal]", f"task.object_root={box_root}",
                         "task.progress=false", "seed=2")
    summary = run_task(cfg, tmp_path)
    figures = summary["methods"]["antipodal"]
    assert summary_from_recording(tmp_path / "session.mcap") == {
        "antipodal": {k: v for k, v in figures.items() if not k.startswith("seconds")}}
    with Recording(tmp_path / "session.mcap") as rec:
        attempts = [m.value for m in rec.messages("/grasp/attempt")]
        ends = [m.value for m in rec.messages("/episode") if m.value["event"] == "end"]
        assert {m.topic for m in rec.messages()} >= {"/scene", "/camera/rgb", "/camera/depth",
                                                       "/objects/cloud", "/episode"}
    assert len(attempts) == figures["attempts"] >= 1
    assert summarize(attempts, ends)["successes"] == figures["successes"]
    assert {"method", "scenario", "round", "attempt", "object_id", "category", "view", "pose",
            "width_m", "quality", "outcome", "reason", "lifted", "image_grasp"} <= set(attempts[0])


def test_missing_object_root_is_a_clear_error(tmp_path):
    cfg = compose_config("task=grasp_eval", f"task.object_root={tmp_path / 'nowhere'}",
                         "task.method=antipodal")
    with pytest.raises(ValueError, match="task.object_root=.*no such directory"):
        run_task(cfg, tmp_path / "run")
    with pytest.raises(SettingsError, match="task.object_root=.*no such directory"):
        check_settings(cfg)
    bad_method = compose_config("task=grasp_eval", "task.method=[ours,grasp_everything]")
    with pytest.raises(SettingsError, match="task.method=grasp_everything: choose from ours"):
        check_settings(bad_method)


def test_network_attempts_record_their_grasp_view_and_q_map(box_root, tmp_path):
    cfg = compose_config("task=grasp_eval", "task.scenario=pile", "task.rounds=1",
                         "task.method=[ours]", f"task.object_root={box_root}",
                         "task.progress=false", "task.record_frames=false", "seed=2")
    run_task(cfg, tmp_path)
    net = load_checkpoint(Path(cfg.grasp_checkpoint))[0]
    with Recording(tmp_path / "session.mcap") as rec:
        attempts = {m.log_time: m.value for m in rec.messages("/grasp/attempt")}
        views = {m.log_time: m for m in rec.messages("/grasp/view")}
        maps = {m.log_time: m for m in rec.messages("/grasp/quality")}
    decided = {t for t, a in attempts.items() if a["pose"] is not None}
    assert decided and set(views) == set(maps) == decided
    for t in decided:
        key = attempts[t]["view"]["key"]
        assert views[t].frame_id == maps[t].frame_id == key
        assert views[t].value.shape == maps[t].value.shape == (64, 64)
        # the recorded Q map is the network's on the recorded view (the pair rerun draws)
        [predicted], _ = predict_grasp_maps(net, views[t].value[None],
                                            np.array([attempts[t]["view"]["down"]]))
        np.testing.assert_allclose(maps[t].value, predicted.quality, atol=1e-6)


def _one_box(tmp_path: Path, size_m: tuple[float, float, float], rounds: int):
    """A one-box object set, the shipped network and isolated settings with one attempt."""
    from mvlab.sim.urdf_set import urdf_object_set

    (tmp_path / "box").mkdir()
    write_box_urdf(tmp_path / "box" / "box.urdf", "box", size_m)
    net = load_checkpoint(Path(compose_config().grasp_checkpoint))[0]
    settings = EvalSettings(scenario="isolated", rounds=rounds, attempts_per_placement=1,
                            record_frames=False)
    return urdf_object_set(tmp_path), net, settings


def test_ours_tries_grasps_the_table_would_back_off_last(tmp_path):
    from scipy.spatial.transform import Rotation

    from mvlab.grasp.representation import Grasp2D, grasp_to_world, metric_depth_image
    from mvlab.views import grasp_views
    from mvlab.views.frame import local_reference_frame

    # the sphere setup's views are all tilted 22.5 degrees or more from the object's axes: low
    # grasps on the box must back off from the table, some by more than the limit (1 cm here:
    # the session-15 network's first grasps on this 12 cm box back off 1.5-2.7 cm)
    objects, net, settings = _one_box(tmp_path, (0.08, 0.05, 0.12), rounds=6)
    back_offs = {}
    limit_m = 0.01
    for limit in (limit_m, None):
        method = make_method("ours", net=net, max_back_off_m=limit, upright_deg=None)
        found = []

        def pick(world, gripper, body, cloud, basket, rng, failed=(), method=method, found=found):
            decision = method.decide(world, gripper, body, cloud, rng)
            if decision is not None:  # where the grasp sat before any back-off
                frame = local_reference_frame(np.asarray(cloud.points, dtype=np.float64))
                index = decision.view["index"]
                batch = grasp_views(cloud.points, frame, method.rotations(frame.axes)[0])
                depth_m = metric_depth_image(batch.depth[index],
                                             lambda d: batch.camera_depth_m(index, d))
                lifted = grasp_to_world(Grasp2D(**decision.image_grasp),
                                        batch.cam_to_world[index], batch.pixel_size_m, depth_m)
                approach = Rotation.from_quat(decision.orientation).as_matrix()[:, 2]
                deep = lifted.position + method.execution.grasp_depth_m * approach
                found.append(float(np.linalg.norm(decision.position - deep)))
            return PickResult(decision, False, False, "nothing_grasped")

        for r in range(settings.round_count(len(objects))):
            run_round(pick, "ours", objects, settings, 0, r)
        back_offs[limit] = found
    limited, unlimited = np.array(back_offs[limit_m]), np.array(back_offs[None])
    assert len(limited) == len(unlimited) == 6  # the same placements
    # grasps within the limit come first where a view has one: more decisions stay within it
    assert (limited <= limit_m).sum() >= (unlimited <= limit_m).sum() + 2


def test_ours_steepest_orders_views_by_the_approach_then_by_entropy():
    from mvlab.views import grasp_views, viewpoint_setup
    from mvlab.views.entropy import rank_views
    from mvlab.views.frame import local_reference_frame

    rng = np.random.default_rng(0)
    cloud = rng.normal(size=(2000, 3)) * [0.04, 0.02, 0.01] + [0.5, 0.0, 0.75]
    frame = local_reference_frame(cloud)
    net = load_checkpoint(Path(compose_config().grasp_checkpoint))[0]
    orders = {}
    for name in ("ours", "ours_steepest"):
        method = make_method(name, net=net, setup=viewpoint_setup("sphere"))  # 28 views
        batch = grasp_views(cloud, frame, method.rotations(frame.axes)[0])
        orders[name] = method.view_order(batch, rng)
    approach_z = batch.cam_to_world[orders["ours_steepest"], 2, 2]
    assert np.all(np.diff(approach_z) >= 0) and approach_z[0] == batch.cam_to_world[:, 2, 2].min()
    np.testing.assert_array_equal(orders["ours"], rank_views(batch.depth))
    assert sorted(orders["ours_steepest"]) == list(range(batch.view_count))
    assert not np.array_equal(orders["ours"], orders["ours_steepest"])


def test_centre_prior_tries_a_grasp_near_the_centroid_before_a_better_one_at_an_end():
    from mvlab.episodes.picking import LiftedGrasp
    from mvlab.grasp.representation import Grasp2D, Grasp6D

    net = load_checkpoint(Path(compose_config().grasp_checkpoint))[0]
    cloud = np.array([[-0.15, 0.0, 0.72], [0.15, 0.0, 0.72], [0.0, 0.0, 0.75]])
    down = np.array([1.0, 0.0, 0.0, 0.0])

    def lifted(x_m, quality):
        position = np.array([x_m, 0.0, 0.73])
        return LiftedGrasp(Grasp2D(0, 0, 0, 4, quality), position,
                           Grasp6D(position, down, 0.03, quality), 0.0)

    end, centre, far = lifted(0.12, 0.9), lifted(0.01, 0.6), lifted(-0.14, 0.95)
    candidates = [far, end, centre]  # decoded order: quality
    assert make_method("ours", net=net, centre_sigma_m=None).prior_order(
        candidates, cloud) == candidates
    # 3 cm: 0.6 x exp(-0.5 (1/3)^2) = 0.57 beats 0.9 x exp(-0.5 x 16) ~ 0.0003
    assert make_method("ours", net=net, centre_sigma_m=0.03).prior_order(
        candidates, cloud) == [centre, end, far]
    with pytest.raises(ValueError, match="centre_sigma_m must be None or >= 0"):
        make_method("ours", net=net, centre_sigma_m=-0.01)


def test_near_vertical_grasps_on_a_flat_box_are_executed_straight_down_and_hold(tmp_path):
    from scipy.spatial.transform import Rotation

    from mvlab.views import viewpoint_setup

    # 18 mm thick: no sphere view looks straight down on it, so its grasps come tilted (with
    # the session-8 network 5 of 8 held tilted, 8 of 8 turned upright; the session-9 and -15
    # ones hold both ways; the session-15 one takes 6 of 8 from views 60-68 degrees off
    # vertical when the steep views' tilted grasps would back off from the table)
    objects, net, settings = _one_box(tmp_path, (0.10, 0.06, 0.018), rounds=8)
    tilts, successes = {}, {}
    for upright_deg in (None, 30.0):
        picker = make_picker(make_method("ours_steepest", net=net, setup=viewpoint_setup("sphere"),
                                         upright_deg=upright_deg))
        attempts = [a for r in range(settings.round_count(1))
                    for a in run_round(picker, "ours", objects, settings, 0, r).attempts]
        approach = [Rotation.from_quat(a["pose"]["orientation"]).as_matrix()[:, 2]
                    for a in attempts]
        tilts[upright_deg] = [np.degrees(np.arccos(np.clip(-z[2], -1.0, 1.0))) for z in approach]
        successes[upright_deg] = sum(a["outcome"] == "success" for a in attempts)
    assert min(tilts[None]) > 10
    # turned: a grasp from a view within 30 degrees of vertical is executed straight down
    assert not any(0.5 < t <= 30.0 for t in tilts[30.0])
    assert sum(t < 0.5 for t in tilts[30.0]) >= 6 and successes[30.0] >= 7


def test_attempts_on_a_box_too_wide_to_hold_count_apart(tmp_path):
    from mvlab.sim.urdf_set import urdf_object_set

    # 20 x 16 x 1.5 cm: it lands flat, wider than the 14 cm stroke every way
    for name, size in (("tray", (0.20, 0.16, 0.015)), ("cube", (0.05, 0.04, 0.07))):
        (tmp_path / name).mkdir()
        write_box_urdf(tmp_path / name / f"{name}.urdf", name, size)
    objects = urdf_object_set(tmp_path)
    settings = EvalSettings(scenario="isolated", rounds=1, attempts_per_placement=2,
                            record_frames=False)
    rounds = [run_round(failing, "fail", objects, settings, 0, r) for r in range(2)]
    fits = {(a["instance"], a["target_holdable"]) for r in rounds for a in r.attempts}
    assert fits == {("tray", False), ("cube", True)}
    assert [r.left_unholdable for r in rounds] == [0, 1]  # round 0 places the cube
    figures = summarize([a for r in rounds for a in r.attempts],
                        [r.end_event("fail", "isolated") for r in rounds])
    assert figures["rounds_cleared"] == 0 and figures["attempts"] == 4
    assert figures["holdable"]["attempts"] == 2 and figures["holdable"]["successes"] == 0
    assert figures["holdable"]["rounds_cleared"] == 1  # the tray's: nothing holdable was left
    hand = run_round(succeeding, "hand", objects, settings, 0, 1)
    assert hand.cleared and hand.cleared_holdable
    old = summarize([{k: v for k, v in a.items() if k != "target_holdable"}
                     for a in hand.attempts],
                    [hand.end_event("hand", "isolated")])
    assert old["holdable"] is None  # recordings from before the screen


def test_network_grasps_are_centred_on_the_cloud_along_their_closing_axis(tmp_path):
    from scipy.spatial.transform import Rotation

    from mvlab.views import viewpoint_setup

    objects, net, settings = _one_box(tmp_path, (0.10, 0.07, 0.05), rounds=6)
    offsets = {}
    for centre in (False, True):
        method = make_method("ours_steepest", net=net, setup=viewpoint_setup("sphere"),
                             centre_jaws=centre)
        found = []

        def pick(world, gripper, body, cloud, basket, rng, failed=(), method=method, found=found):
            decision = method.decide(world, gripper, body, cloud, rng)
            if decision is not None:  # the box's centre from the pads' centre, closing axis
                closing = Rotation.from_quat(decision.orientation).as_matrix()[:, 0]
                centre_xyz = world.aabb(body).mean(axis=0)
                found.append(abs(float((centre_xyz - decision.position) @ closing)))
            return PickResult(decision, False, False, "nothing_grasped")

        for r in range(settings.round_count(len(objects))):
            run_round(pick, "ours_steepest", objects, settings, 0, r)
        offsets[centre] = np.array(found)
    assert len(offsets[True]) == len(offsets[False]) == 6
    assert offsets[True].max() < 0.01  # the observed points are centred within millimetres
    assert offsets[True].mean() < offsets[False].mean()
