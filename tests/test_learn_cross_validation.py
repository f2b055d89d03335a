"""k-fold cross-validation: stratified deterministic folds, by view and by instance."""

import numpy as np
import pytest

from mvlab.learn import CategoryModel, NearestNeighbourAgent, cross_validate, stratified_folds


def toy(seed: int = 0, categories: int = 3, instances: int = 4, views: int = 5):
    """Separable toy data: each category owns a block of the feature vector."""
    rng = np.random.default_rng(seed)
    dim = 4 * categories
    rows, labels, groups = [], [], []
    for k in range(categories):
        for i in range(instances):
            for _ in range(views):
                x = np.full(dim, 0.01) + rng.uniform(0.0, 0.01, dim)
                x[4 * k : 4 * k + 4] += rng.uniform(0.5, 1.0, 4)
                rows.append(x / x.sum())
                labels.append(f"cat{k}")
                groups.append(f"cat{k}_{i}")
    return np.array(rows), labels, groups


def test_separable_toy_is_learned_perfectly():
    x, labels, groups = toy()
    for make in (CategoryModel, NearestNeighbourAgent):
        result = cross_validate(make, x, labels, folds=10, seed=1)
        assert result.instance_accuracy == 1.0 and result.class_accuracy == 1.0
        assert len(result.fold_accuracies) == 10 and result.prediction_time_s > 0.0
        assert result.predictions == tuple(labels)
    by_instance = cross_validate(CategoryModel, x, labels, folds=4, seed=1, groups=groups)
    assert by_instance.instance_accuracy == 1.0


def test_micro_and_macro_accuracy_differ_on_imbalance():
    # 8 views of "big", 2 of "small"; "small" shares its features with "big" and is never
    # predicted (ties go to the first taught, "big" comes first): micro 8/10, macro (1 + 0)/2.
    x = np.full((10, 2), 0.5)
    labels = ["big"] * 8 + ["small"] * 2
    result = cross_validate(NearestNeighbourAgent, x, labels, folds=2, seed=0)
    assert result.instance_accuracy == pytest.approx(0.8)
    assert result.class_accuracy == pytest.approx(0.5)


def test_folds_are_stratified_and_deterministic():
    _, labels, groups = toy(categories=3, instances=4, views=5)
    folds = stratified_folds(labels, 10, seed=3)
    np.testing.assert_array_equal(folds, stratified_folds(labels, 10, seed=3))
    assert not np.array_equal(folds, stratified_folds(labels, 10, seed=4))
    sizes = np.bincount(folds, minlength=10)
    assert sizes.max() - sizes.min() <= 1
    labels_arr = np.array(labels)
    for c in ("cat0", "cat1", "cat2"):
        per_fold = np.bincount(folds[labels_arr == c], minlength=10)
        assert per_fold.max() - per_fold.min() <= 1


def test_group_folds_keep_instances_whole():
    _, labels, groups = toy(categories=3, instances=4, views=5)
    folds = stratified_folds(labels, 4, seed=0, groups=groups)
    groups_arr = np.array(groups)
    for g in set(groups):
        assert len(set(folds[groups_arr == g])) == 1
    labels_arr = np.array(labels)
    for c in ("cat0", "cat1", "cat2"):
        assert sorted(set(folds[labels_arr == c])) == [0, 1, 2, 3]


def test_bad_inputs():
    x, labels, groups = toy(categories=2, instances=2, views=2)
    with pytest.raises(ValueError, match="cannot fill 10 folds"):
        stratified_folds(labels, 10, 0, groups=groups)
    with pytest.raises(ValueError, match="several categories"):
        stratified_folds(["a", "b"] * 3, 2, 0, groups=["g"] * 6)
    with pytest.raises(ValueError, match="folds must be >= 2"):
        stratified_folds(labels, 1, 0)
    with pytest.raises(ValueError, match="features must be"):
        cross_validate(CategoryModel, x[:3], labels, folds=2)
