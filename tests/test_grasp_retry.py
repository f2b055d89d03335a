"""Retries that do not repeat a failed grasp: the geometry of "the same grasp", and a method
in pybullet that, told of its failure on an unmoved box, decides a different grasp."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mvlab.episodes.picking import make_method, make_picker
from mvlab.grasp.retry import FailedGrasp, RetrySettings, repeats_failed, still_there
from mvlab.sim.grasp_execution import BasketRegion
from mvlab.sim.gripper import Gripper
from mvlab.sim.perception import segment_by_mask
from mvlab.sim.world import World
from tests.test_episodes_sliding import one_box

DOWN = Rotation.from_euler("x", 180, degrees=True)  # approach straight down, closing along x


def test_a_grasp_repeats_a_failure_within_the_position_and_both_axis_limits():
    s = RetrySettings()
    failed = [FailedGrasp(np.zeros(3), DOWN.as_quat(), np.zeros(3))]
    assert repeats_failed(np.array([0.01, 0.0, 0.0]), DOWN.as_quat(), failed, s)
    assert not repeats_failed(np.array([0.03, 0.0, 0.0]), DOWN.as_quat(), failed, s)
    # the closing axis reversed is the same parallel-jaw grasp; turned 45 degrees it is not
    flipped = (Rotation.from_euler("z", 180, degrees=True) * DOWN).as_quat()
    turned = (DOWN * Rotation.from_euler("z", 45, degrees=True)).as_quat()
    tilted = (DOWN * Rotation.from_euler("y", 30, degrees=True)).as_quat()
    assert repeats_failed(np.zeros(3), flipped, failed, s)
    assert not repeats_failed(np.zeros(3), turned, failed, s)
    assert not repeats_failed(np.zeros(3), tilted, failed, s)  # another approach
    assert not repeats_failed(np.zeros(3), DOWN.as_quat(), [], s)
    # a failure stops counting once the object has moved
    assert still_there(failed, np.array([0.005, 0.0, 0.0]), s) == failed
    assert still_there(failed, np.array([0.02, 0.0, 0.0]), s) == []
    with pytest.raises(ValueError, match="position_m"):
        RetrySettings(position_m=0.0)


def test_told_of_its_failure_on_an_unmoved_box_a_method_grasps_elsewhere(tmp_path):
    objects = one_box(tmp_path, (0.05, 0.05, 0.12))
    with World() as world:
        body = world.load_object(objects[0], (0.55, 0.0, world.table_top_z + 0.061))
        world.settle()
        gripper = Gripper(world.client)
        cloud = segment_by_mask(world.render(np.random.default_rng(0)), [body])[body]
        method = make_method("antipodal")
        first = method.decide(world, gripper, body, cloud, np.random.default_rng(1))
        failed = [FailedGrasp(first.position, first.orientation, cloud.centroid)]
        settings = RetrySettings()
        again = method.decide(world, gripper, body, cloud, np.random.default_rng(1),
                              skip=lambda p, q: repeats_failed(p, q, failed, settings))
        assert again is not None
        assert repeats_failed(first.position, first.orientation, failed, settings)
        assert not repeats_failed(again.position, again.orientation, failed, settings)
        # the picker passes over it only with retry settings, and says how many it avoided
        basket = BasketRegion.from_aabb(world.baskets[0].inner_aabb)
        plain = make_picker(method)(world, gripper, body, cloud, basket,
                                    np.random.default_rng(1), failed=failed)
        assert plain.avoided == 0
        assert np.allclose(plain.decision.position, first.position)
        world.remove_object(body)
        body = world.load_object(objects[0], (0.55, 0.0, world.table_top_z + 0.061))
        world.settle()
        cloud = segment_by_mask(world.render(np.random.default_rng(0)), [body])[body]
        retried = make_picker(method, retry=settings)(world, gripper, body, cloud, basket,
                                                      np.random.default_rng(1), failed=failed)
        assert retried.avoided == 1
        assert not repeats_failed(retried.decision.position, retried.decision.orientation,
                                  failed, settings)
