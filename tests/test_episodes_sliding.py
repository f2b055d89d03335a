"""Slide-to-edge picking in pybullet: a box lying flat, wider than the stroke every way, is
pushed to the table's edge and pinched there; a box a grasp from above fits is left alone."""

import numpy as np
import pytest

from mvlab.episodes.grasp_eval import EvalSettings, run_round, summarize
from mvlab.episodes.picking import make_picker
from mvlab.episodes.sliding import SlideSettings, slide_to_edge
from mvlab.sim.gripper import Gripper
from mvlab.sim.perception import segment_by_mask
from mvlab.sim.pushing import palm_push
from mvlab.sim.urdf_set import urdf_object_set
from mvlab.sim.world import World
from tests.box_urdf import write_box_urdf
from tests.test_episodes_grasp_eval import strip_timing


class NoGrasp:
    """A method that never finds a grasp: whatever is picked, the slide picked."""

    name = "none"

    def decide(self, world, gripper, body, cloud, rng, skip=None):
        return None


def one_box(tmp_path, size):
    (tmp_path / "box").mkdir()
    write_box_urdf(tmp_path / "box" / "box.urdf", "box", size)
    return urdf_object_set(tmp_path)


SETTINGS = EvalSettings(scenario="isolated", rounds=1, attempts_per_placement=1,
                        record_frames=False)


def test_a_flat_box_too_wide_to_grasp_is_slid_to_the_edge_and_put_in_the_basket(tmp_path):
    objects = one_box(tmp_path, (0.21, 0.16, 0.05))  # lands flat: 16 cm against a 14 cm stroke
    without = run_round(make_picker(NoGrasp()), "none", objects, SETTINGS, 0, 0)
    assert [a["reason"] for a in without.attempts] == ["no_grasp"]
    assert without.attempts[0]["slide"] is None and without.removed == 0
    slid = run_round(make_picker(NoGrasp(), slide=SlideSettings()), "none", objects, SETTINGS,
                     0, 0)
    (attempt,) = slid.attempts
    assert attempt["outcome"] == "success" and slid.cleared, attempt
    assert attempt["view"]["setup"] == "edge" and attempt["slide"]["grasped_at_edge"]
    assert attempt["slide"]["pushes"] >= 1 and attempt["slide"]["distance_m"] > 0.2
    figures = summarize(slid.attempts, [slid.end_event("none", "isolated")])
    assert figures["slides"] == {"attempts": 1, "grasped_at_edge": 1, "successes": 1}
    again = run_round(make_picker(NoGrasp(), slide=SlideSettings()), "none", objects, SETTINGS,
                      0, 0)
    assert strip_timing(again.attempts) == strip_timing(slid.attempts)  # same seed, same pushes


def test_a_box_a_grasp_from_above_fits_is_not_slid(tmp_path):
    objects = one_box(tmp_path, (0.21, 0.10, 0.05))
    with World(SETTINGS.world) as world:
        body = world.load_object(objects[0], (0.55, 0.0, world.table_top_z + 0.03))
        world.settle()
        gripper = Gripper(world.client)
        cloud = segment_by_mask(world.render(np.random.default_rng(0)), [body])[body]
        before = world.aabb(body)
        assert slide_to_edge(world, gripper, body, cloud, np.random.default_rng(1)) is None
        assert np.allclose(world.aabb(body), before)


def test_the_palm_pushes_a_box_square_along_its_direction(tmp_path):
    objects = one_box(tmp_path, (0.21, 0.16, 0.05))
    with World(SETTINGS.world) as world:
        z = world.table_top_z
        body = world.load_object(objects[0], (0.50, 0.0, z + 0.03))
        world.settle()
        gripper = Gripper(world.client)
        start = world.aabb(body)
        # the palm's face from the box's trailing face (x = 0.395) for 15 cm along +x
        palm_push(gripper, np.array([start[0, 0], 0.0]), np.array([1.0, 0.0]), 0.15, z)
        world.settle()
        end = world.aabb(body)
        assert end[0, 0] - start[0, 0] == pytest.approx(0.15, abs=0.01)
        assert np.allclose(end[:, 1], start[:, 1], atol=0.01)  # no turn, no drift sideways
        with pytest.raises(ValueError, match="push distance"):
            palm_push(gripper, np.zeros(2), np.array([1.0, 0.0]), -0.1, z)
