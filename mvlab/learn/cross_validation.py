"""Offline k-fold cross-validation, train-then-test (paper Sec. V-C, offline evaluation).

Folds are stratified by category and drawn from ``np.random.default_rng(seed)``. Without groups
the folds split views: for each category in sorted order, its views are permuted and dealt to the
folds round-robin, the deal continuing across categories so fold sizes differ by at most one.
With ``groups`` (instance ids, one per view) the folds split instances the same way: each
instance (which must belong to one category) is dealt whole, so no object is in both training
and test data. Each fold trains a fresh agent on the other folds (``teach``, in view order) and
predicts its own views. Accuracies pool the predictions of all folds: instance accuracy (micro)
= correct / predictions, average class accuracy (macro) = mean over categories of per-category
recall. Prediction time is the mean wall time of one ``predict`` call, in seconds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from mvlab.learn.agent import Agent


@dataclass(frozen=True)
class CrossValidationResult:
    """Pooled accuracies over the folds, per-fold instance accuracies and the predictions."""

    instance_accuracy: float
    class_accuracy: float
    prediction_time_s: float
    fold_accuracies: tuple[float, ...]
    predictions: tuple[str, ...]
    folds: np.ndarray


def stratified_folds(
    labels: Sequence[str], folds: int, seed: int, groups: Sequence[str] | None = None
) -> np.ndarray:
    """Fold index (0 .. folds-1) of every view; see the module docstring for the rule."""
    labels_arr = np.asarray(labels, dtype=str)
    if folds < 2:
        raise ValueError(f"cross-validation: folds must be >= 2, got {folds}")
    if groups is None:
        unit_of_view = np.arange(labels_arr.size)
        unit_label = labels_arr
    else:
        units = np.asarray(groups, dtype=str)
        if units.shape != labels_arr.shape:
            raise ValueError(
                f"cross-validation: {units.size} groups for {labels_arr.size} labels"
            )
        unit_ids, unit_of_view = np.unique(units, return_inverse=True)
        unit_label = np.empty(unit_ids.size, dtype=labels_arr.dtype)
        unit_label[unit_of_view] = labels_arr
        mixed = unit_label[unit_of_view] != labels_arr
        if np.any(mixed):
            bad = units[np.argmax(mixed)]
            raise ValueError(f"cross-validation: group {bad!r} holds views of several categories")
    if unit_label.size < folds:
        kind = "views" if groups is None else "groups"
        raise ValueError(f"cross-validation: {unit_label.size} {kind} cannot fill {folds} folds")
    rng = np.random.default_rng(seed)
    dealt = np.concatenate(
        [rng.permutation(np.flatnonzero(unit_label == c)) for c in np.unique(unit_label)]
    )
    unit_fold = np.empty(unit_label.size, dtype=np.int64)
    unit_fold[dealt] = np.arange(dealt.size) % folds
    return unit_fold[unit_of_view]


def cross_validate(
    make_agent: Callable[[], Agent],
    features: ArrayLike,
    labels: Sequence[str],
    folds: int = 10,
    seed: int = 0,
    groups: Sequence[str] | None = None,
) -> CrossValidationResult:
    """k-fold train-then-test evaluation of fresh ``make_agent()`` learners.

    ``features``: (M, d) probability vectors, one row per view; ``labels``: their categories;
    ``groups``: optional instance ids (split by instance instead of by view).
    """
    x = np.asarray(features, dtype=np.float64)
    truth = np.asarray(labels, dtype=str)
    if x.ndim != 2 or x.shape[0] != truth.size:
        raise ValueError(
            f"cross-validation: features must be (M, d) with M = {truth.size} labels, "
            f"got {x.shape}"
        )
    fold_of = stratified_folds(truth, folds, seed, groups)
    predicted = np.empty(truth.size, dtype=object)
    fold_accuracies = []
    elapsed = 0.0
    for f in range(folds):
        agent = make_agent()
        test = np.flatnonzero(fold_of == f)
        for i in np.flatnonzero(fold_of != f):
            agent.teach(str(truth[i]), x[i])
        start = time.perf_counter()
        predicted[test] = [agent.predict(x[i]) for i in test]
        elapsed += time.perf_counter() - start
        fold_accuracies.append(float(np.mean(predicted[test] == truth[test])))
    hits = predicted == truth
    recalls = [float(hits[truth == c].mean()) for c in np.unique(truth)]
    return CrossValidationResult(
        instance_accuracy=float(hits.mean()),
        class_accuracy=float(np.mean(recalls)),
        prediction_time_s=elapsed / truth.size,
        fold_accuracies=tuple(fold_accuracies),
        predictions=tuple(str(p) for p in predicted),
        folds=fold_of,
    )
