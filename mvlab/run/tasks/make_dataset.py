"""Render (or find in the cache) the synthetic turntable recognition dataset."""

from __future__ import annotations

import time

from omegaconf import DictConfig

from mvlab.run.context import RunContext
from mvlab.run.recognition import synthetic_settings


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    from mvlab.data.synthetic_dataset import dataset_path, synthetic_dataset

    if cfg.dataset.name != "synthetic":
        raise ValueError(f"task=make_dataset renders dataset=synthetic; dataset={cfg.dataset.name}"
                         " is read from dataset.root as it is")
    settings = synthetic_settings(cfg)
    cached = dataset_path(settings, ctx.cache_dir).exists()
    start = time.perf_counter()
    views = synthetic_dataset(settings, ctx.cache_dir)
    seconds = time.perf_counter() - start
    labels = views.labels()
    categories = sorted({c for c, _, _ in labels})
    ctx.recorder.log_event("Episode", {"episode": 0, "event": "summary", "dataset": str(views.path),
                                       "views": len(labels), "cached": cached}, 0)
    return {
        "dataset": str(views.path), "key": views.key, "cached": cached, "views": len(labels),
        "categories": len(categories), "instances": len({i for _, i, _ in labels}),
        "seconds": seconds, "views_per_s": None if cached else len(labels) / seconds,
    }
