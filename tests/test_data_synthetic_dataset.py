"""The synthetic dataset recording: labels read back, identical for the same seed, cached."""

import time

import numpy as np
import pytest

from mvlab.data.synthetic_dataset import (
    SyntheticDatasetSettings,
    dataset_path,
    synthetic_dataset,
)

SETTINGS = SyntheticDatasetSettings(categories=("apple", "coffee_mug", "cereal_box"),
                                    instances_per_category=1, views_per_instance=3,
                                    image_size=64, seed=3)


@pytest.fixture(scope="module")
def objects_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


def test_dataset_labels_determinism_and_cache(objects_cache, tmp_path):
    first = synthetic_dataset(SETTINGS, objects_cache, progress=False)
    labels = first.labels()
    assert len(labels) == 9
    assert sorted({c for c, _, _ in labels}) == ["apple", "cereal_box", "coffee_mug"]
    assert all(view_id.startswith(instance) for _, instance, view_id in labels)
    views = list(first)
    assert [(v.category, v.instance_id, v.view_id) for v in views] == labels
    assert all(len(v.points) > 100 and v.colors.shape == v.points.shape for v in views)

    start = time.perf_counter()
    again = synthetic_dataset(SETTINGS, objects_cache, progress=False)
    assert time.perf_counter() - start < 1.0 and again.path == first.path

    other_cache = tmp_path / "elsewhere"
    (other_cache / "objects").mkdir(parents=True)
    for src in (objects_cache / "objects").iterdir():  # same meshes, fresh render
        (other_cache / "objects" / src.name).symlink_to(src)
    rebuilt = list(synthetic_dataset(SETTINGS, other_cache, progress=False))
    for a, b in zip(views, rebuilt, strict=True):
        np.testing.assert_array_equal(a.points, b.points)
        np.testing.assert_array_equal(a.colors, b.colors)


def test_settings_change_the_cache_key(tmp_path):
    other = SyntheticDatasetSettings(categories=SETTINGS.categories, instances_per_category=1,
                                     views_per_instance=3, image_size=64, seed=4)
    assert dataset_path(other, tmp_path) != dataset_path(SETTINGS, tmp_path)


def test_views_must_divide_over_elevations():
    with pytest.raises(ValueError, match="views_per_instance"):
        SyntheticDatasetSettings(views_per_instance=10)
