"""Offline evaluation: k-fold train-then-test cross-validation over a dataset (paper V-C)."""

from __future__ import annotations

from itertools import islice

import numpy as np
from omegaconf import DictConfig

from mvlab.run.context import RunContext
from mvlab.run.recognition import agent_factory, features_of

TIMED_VIEWS = 20  # views whose representation is recomputed (uncached) to time the pipeline


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    from mvlab.learn import cross_validate

    source, pipeline, features = features_of(cfg, ctx)
    encode_s = float(np.mean([pipeline.timed(v.points, v.colors)[1]["total"]
                              for v in islice(source, TIMED_VIEWS)]))
    labels = source.labels()
    result = cross_validate(
        agent_factory(cfg), features, [c for c, _, _ in labels], folds=cfg.task.folds,
        seed=ctx.seed, groups=[i for _, i, _ in labels] if cfg.task.by_instance else None,
    )
    return {
        "instance_accuracy": float(result.instance_accuracy),
        "class_accuracy": float(result.class_accuracy),
        "seconds_per_object": encode_s + float(result.prediction_time_s),
        "encode_seconds_per_object": encode_s,
        "predict_seconds_per_object": float(result.prediction_time_s),
        "fold_accuracies": [float(a) for a in result.fold_accuracies],
        "views": len(labels), "categories": len({c for c, _, _ in labels}),
        "skipped_views": source.skipped_views,
        "dataset": source.key, "representation": pipeline.settings,
    }
