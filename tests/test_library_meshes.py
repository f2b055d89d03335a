"""Procedural object library, in memory: every category yields valid, varied, plausible solids."""

import numpy as np
import pytest

from mvlab.sim.library import CATEGORIES, generate_model, select_categories
from mvlab.sim.library.build import instance_rng

WASHINGTON = {
    "apple", "ball", "banana", "bell_pepper", "binder", "bowl", "calculator", "camera", "cap",
    "cell_phone", "cereal_box", "coffee_mug", "comb", "dry_battery", "flashlight", "food_bag",
    "food_box", "food_can", "food_cup", "food_jar", "garlic", "glue_stick", "greens",
    "hand_towel", "instant_noodles", "keyboard", "kleenex", "lemon", "lightbulb", "lime",
    "marker", "mushroom", "notebook", "onion", "orange", "peach", "pear", "pitcher", "plate",
    "potato", "rubber_eraser", "scissors", "shampoo", "soda_can", "sponge", "stapler", "tomato",
    "toothbrush", "toothpaste", "water_bottle", "pliers",
}


def test_categories_are_the_51_washington_ones_sorted():
    assert set(CATEGORIES) == WASHINGTON
    assert list(CATEGORIES) == sorted(CATEGORIES)
    assert select_categories(3) == list(CATEGORIES[:3])
    assert select_categories(["lime", "lemon"]) == ["lime", "lemon"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_category_builds_watertight_plausible_solids(seed):
    for category in CATEGORIES:
        model = generate_model(category, seed % 2, seed)
        for part in model.parts:
            mesh = part.mesh
            assert mesh.is_watertight and mesh.is_winding_consistent, (category, part.name)
            assert mesh.volume > 0, (category, part.name)
            assert all(0.0 <= c <= 1.0 for c in part.rgba), (category, part.name)
        solid = model.solid
        assert solid.is_watertight and solid.volume > 0, category
        assert 0.01 < model.extents.max() < 0.5, (category, model.extents)
        assert 0.003 < model.mass < 1.5, (category, model.mass)
        # object frame: resting on z = 0, centred over the origin
        lo, hi = solid.bounds
        assert abs(lo[2]) < 1e-9 and np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9), category


@pytest.mark.parametrize("category", ["apple", "coffee_mug", "cereal_box", "scissors", "greens"])
def test_instances_of_a_category_differ_in_size_and_colour(category):
    models = [generate_model(category, i, 0) for i in range(6)]
    sizes = {tuple(np.round(m.extents, 4)) for m in models}
    colours = {m.parts[0].rgba for m in models}
    assert len(sizes) == 6 and len(colours) == 6


def test_same_seed_same_model_other_seed_other_model():
    a, b, c = (generate_model("banana", 2, s) for s in (7, 7, 8))
    assert np.array_equal(a.solid.vertices, b.solid.vertices)
    assert [p.rgba for p in a.parts] == [p.rgba for p in b.parts]
    assert not np.allclose(a.extents, c.extents)


def test_fine_grained_neighbours_overlap_in_size():
    def sizes(category):
        return np.array([generate_model(category, i, 0).extents.max() for i in range(12)])

    for small, large in [("lime", "lemon"), ("peach", "orange"), ("food_box", "cereal_box"),
                         ("marker", "glue_stick")]:
        assert sizes(small).max() > sizes(large).min(), (small, large)


def test_bad_input_is_rejected_with_a_clear_message():
    with pytest.raises(ValueError, match="unknown object category 'teapot'"):
        generate_model("teapot", 0, 0)
    with pytest.raises(ValueError, match="instance index"):
        instance_rng("apple", -1, 0)
    with pytest.raises(ValueError, match="seed"):
        instance_rng("apple", 0, -3)
    with pytest.raises(ValueError, match="categories must be 1..51"):
        select_categories(52)
