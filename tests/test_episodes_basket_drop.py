"""Where a pick releases into a basket that already holds objects (real pybullet world)."""

import numpy as np

from mvlab.episodes.picking import basket_drop
from mvlab.sim.grasp_execution import BasketRegion
from mvlab.sim.urdf_set import urdf_object_set
from mvlab.sim.world import World
from tests.box_urdf import write_box_urdf


def test_an_empty_basket_takes_the_object_at_its_centre_a_filled_one_where_it_is_lowest(
        tmp_path):
    (tmp_path / "post").mkdir()
    write_box_urdf(tmp_path / "post" / "post.urdf", "post", (0.05, 0.05, 0.16))
    (post_spec,) = urdf_object_set(tmp_path)
    with World() as world:
        basket = BasketRegion.from_aabb(world.baskets[1].inner_aabb)
        drop_xy, under, contents = basket_drop(world, basket, body=-1)
        np.testing.assert_allclose(drop_xy, basket.drop_xy)
        assert under is None and contents is None
        floor = basket.aabb_min[2]
        post = world.load_object(post_spec, (*basket.drop_xy, floor + 0.08))
        world.settle(1.0)
        top = float(world.aabb(post)[1][2])
        assert top > basket.rim_z  # it stands out of the basket at its centre
        drop_xy, under, contents = basket_drop(world, basket, body=-1)
        lo, hi = world.aabb(post)
        assert not np.all((drop_xy >= lo[:2] - 0.03) & (drop_xy <= hi[:2] + 0.03))
        assert np.all(drop_xy >= np.asarray(basket.aabb_min[:2]) + 0.04 - 1e-9)
        assert np.all(drop_xy <= np.asarray(basket.aabb_max[:2]) - 0.04 + 1e-9)
        assert under is None and contents == top
        # the object being picked is never its own obstacle
        drop_xy, under, contents = basket_drop(world, basket, body=post)
        np.testing.assert_allclose(drop_xy, basket.drop_xy)
        assert under is None and contents is None


def test_beside_a_tall_object_filling_the_basket_not_onto_its_top(tmp_path):
    """A 14 x 19 x 25 cm box standing 1.5 cm off the centre of the 24 x 20 cm basket leaves no
    point 3 cm clear of it: the release goes beside it (where its own footprint is not), not
    onto its top 15 cm above the rim, from which a dropped object falls off the basket."""
    (tmp_path / "block").mkdir()
    write_box_urdf(tmp_path / "block" / "block.urdf", "block", (0.14, 0.19, 0.25))
    (spec,) = urdf_object_set(tmp_path)
    with World() as world:
        basket = BasketRegion.from_aabb(world.baskets[1].inner_aabb)
        cx, cy = basket.drop_xy
        block = world.load_object(spec, (cx + 0.015, cy, basket.aabb_min[2] + 0.125))
        world.settle(1.0)
        lo, hi = world.aabb(block)
        assert hi[2] > basket.rim_z + 0.1  # still standing
        drop_xy, under, contents = basket_drop(world, basket, body=-1)
        assert drop_xy[0] < lo[0]  # beside it, on the wider side
        assert under is None and contents == float(hi[2])
