"""Recognition latency per object, per view setup and modality, and one warm-cache experiment.

Latency: for each setup (orthographic 3, orbit 20, sphere 28 views) and modality (depth, rgb,
rgbd) the time from an object's cloud to its representation (views, encoders) plus the category
model's prediction, median over real turntable views of the synthetic library. Experiment: the
wall time of one open-ended experiment over the configured dataset with a warm feature cache
(loading features from the cache + the full simulated-user protocol); the first run fills the
caches and is not timed.

    .venv/bin/python bench/recognition.py --json recordings/bench/recognition.json
    .venv/bin/python bench/recognition.py --experiment-overrides dataset.categories=51

The best setup of the README (three stacked EfficientNet-Lite encoders on the sphere views):

    .venv/bin/python bench/recognition.py \
        --latency-overrides dataset.categories=10 dataset.instances_per_category=2 \
            dataset.views_per_instance=3 \
            modality.rgb_encoder=efficientnet_lite0+efficientnet_lite1+efficientnet_lite2 \
        --experiment-overrides dataset.categories=51 modality=rgb views=sphere \
            modality.rgb_encoder=efficientnet_lite0+efficientnet_lite1+efficientnet_lite2 \
            modality.sharpen=6 task.alpha=1e-12
"""

from __future__ import annotations

import argparse
import json
import time
from itertools import islice
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir

from mvlab.run.app import CONF_DIR
from mvlab.run.config import register_configs
from mvlab.run.context import RunContext

SETUPS = ("orthographic", "orbit", "sphere")
MODALITIES = ("depth", "rgb", "rgbd")


def config(*overrides: str):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def latency(common: list[str], objects: int) -> list[dict]:
    from mvlab.learn import CategoryModel
    from mvlab.run.recognition import pipeline_of, view_source

    rows = []
    cfg = config("task=open_ended", *common)
    ctx = RunContext(Path("."), None, Path(cfg.cache_dir), 0)
    views = list(islice(view_source(cfg, ctx), objects))
    for setup in SETUPS:
        for modality in MODALITIES:
            pipeline = pipeline_of(config("task=open_ended", f"views={setup}",
                                          f"modality={modality}", *common))
            pipeline(views[0].points, views[0].colors)  # warm-up (lazy init, caches)
            model = CategoryModel()
            stages: dict[str, list[float]] = {}
            for view in views:
                x, timings = pipeline.timed(view.points, view.colors)
                model.teach(view.category, x)
                start = time.perf_counter()
                model.predict(x)
                timings["predict"] = time.perf_counter() - start
                for k, v in timings.items():
                    stages.setdefault(k, []).append(v)
            ms = {k: 1000 * float(np.median(v)) for k, v in stages.items()}
            rows.append({"setup": setup, "modality": modality,
                         "views": pipeline.setup.view_count,
                         "ms_per_object": ms["total"] + ms["predict"],
                         "ms_views": ms.get("views"), "ms_depth": ms.get("depth"),
                         "ms_rgb": ms.get("rgb"), "ms_predict": ms["predict"]})
            print(f"{setup:>12} {modality:>5} {rows[-1]['views']:>3} views "
                  f"{rows[-1]['ms_per_object']:8.1f} ms/object", flush=True)
    return rows


def experiment_seconds(overrides: list[str]) -> dict:
    from mvlab.learn import ProtocolSettings, run_experiment
    from mvlab.run.recognition import agent_factory, features_of

    cfg = config("task=open_ended", *overrides)
    ctx = RunContext(Path("."), None, Path(cfg.cache_dir), int(cfg.seed))
    features_of(cfg, ctx)  # fill the dataset and feature caches (not timed)
    start = time.perf_counter()
    source, _, features = features_of(cfg, ctx)
    labels = source.labels()
    index = {view_id: i for i, (_, _, view_id) in enumerate(labels)}
    pool: dict[str, list[str]] = {}
    for category, _, view_id in labels:
        pool.setdefault(category, []).append(view_id)
    result = run_experiment(agent_factory(cfg)(), pool, int(cfg.seed), ProtocolSettings(),
                            features=lambda v: features[index[v]])
    seconds = time.perf_counter() - start
    return {"experiment_s": seconds, "categories": len(pool), "views": len(labels),
            "qci": result.qci, "alc": result.alc, "stop_reason": result.stop_reason}


def warm_cache_lookup(count: int = 3000, dim: int = 1280) -> dict:
    """Seconds per object of a warm feature-cache pack lookup (target < 0.2 ms per object)."""
    import tempfile

    from mvlab.models.feature_cache import FeatureCache, views_digest

    rng = np.random.default_rng(0)
    keys = [views_digest(str(i).encode()) for i in range(count)]
    settings = {"encoder": "bench", "dim": dim}
    with tempfile.TemporaryDirectory() as tmp:
        cache = FeatureCache(Path(tmp))
        cache.get_or_compute_many(settings, "bench", keys, lambda p: rng.random((len(p), dim)))
        start = time.perf_counter()
        out = cache.get_or_compute_many(settings, "bench", keys, lambda p: 1 / 0)
        per_object_s = (time.perf_counter() - start) / count
    assert out.shape == (count, dim)
    return {"cache_lookup_ms_per_object": per_object_s * 1e3, "cache_lookup_objects": count}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=30, help="object views timed per row")
    parser.add_argument("--latency-overrides", nargs="*",
                        default=["dataset.categories=10", "dataset.instances_per_category=2",
                                 "dataset.views_per_instance=3"])
    parser.add_argument("--experiment-overrides", nargs="*", default=["dataset.categories=51"])
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = latency(args.latency_overrides, args.objects)
    experiment = experiment_seconds(args.experiment_overrides)
    lookup = warm_cache_lookup()
    print(f"warm feature-cache lookup: {lookup['cache_lookup_ms_per_object']:.3f} ms per object "
          "(target < 0.2 ms)")
    print(f"one {experiment['categories']}-category experiment ({experiment['views']} views, "
          f"warm cache): {experiment['experiment_s']:.2f} s  (target <= 10 s)")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"latency": rows, **experiment, **lookup}, indent=2))


if __name__ == "__main__":
    main()
