"""The scene_topdown baseline's training data: an object-view grasp dataset's recorded attempts
re-projected into top-down scene views (``mvlab.episodes.scene_grasp_labels``).

task.data names the source: a grasp_data settings hash under ``<cache_dir>/grasp_data``, a
shard directory or one shard file. Each finished source shard becomes
the shard of the same name under ``<cache_dir>/grasp_data/<hash>/``, the hash of the source's
name and settings, the re-projection settings and the views, so a rerun converts only the
source shards that appeared since (the source may still be growing). The summary names the
hash to train on: ``mvlab task=train_grasp task.data=<settings_hash>``.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import asdict
from pathlib import Path

from omegaconf import DictConfig

from mvlab.progress import progress_bar
from mvlab.run.context import RunContext
from mvlab.run.recognition import projection_of


def scene_label_settings(cfg: DictConfig):
    """SceneLabelSettings of the task config, the run's views and its ``sim`` group."""
    from mvlab.episodes.scene_grasp_labels import SceneLabelSettings
    from mvlab.run.grasping import world_config

    return SceneLabelSettings(max_tilt_deg=float(cfg.task.max_tilt_deg),
                              projection=projection_of(cfg), world=world_config(cfg))


def dataset_settings(cfg: DictConfig, source: Path) -> dict:
    """Everything that decides a scene-view shard's content: hashed into the dataset's name."""
    from mvlab.episodes.scene_grasp_labels import SCENE_LABELS_VERSION
    from mvlab.grasp.dataset import SETTINGS_NAME

    settings_file = source / SETTINGS_NAME if source.is_dir() else None
    labels = asdict(scene_label_settings(cfg))
    return {
        "scene_labels_version": SCENE_LABELS_VERSION, "seed": int(cfg.seed),
        "source": source.name,
        "source_settings": json.loads(settings_file.read_text())
        if settings_file is not None and settings_file.is_file() else None,
        "max_tilt_deg": labels["max_tilt_deg"], "projection": labels["projection"],
        "world": labels["world"],
    }


def validate(cfg: DictConfig) -> None:
    """SettingsError when task.data names no source (run by the app before any work)."""
    from mvlab.run.validate import SettingsError

    if not str(cfg.task.data):
        raise SettingsError("task.data", cfg.task.data, "name the object-view grasp dataset to "
                            "re-project (a grasp_data settings hash, a shard directory or file)")


def source_of(cfg: DictConfig, ctx: RunContext) -> Path:
    """The source dataset task.data names: a settings hash under the cache, else a path."""
    from mvlab.grasp.dataset import data_dir

    data = str(cfg.task.data)
    if data_dir(ctx.cache_dir, data).is_dir():
        return data_dir(ctx.cache_dir, data)
    return Path(data).expanduser()


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    from mvlab.episodes.scene_grasp_labels import write_scene_shard
    from mvlab.grasp.dataset import data_dir, dataset_digest, shard_paths, write_settings

    start = time.perf_counter()
    source = source_of(cfg, ctx)
    sources = shard_paths(source)
    settings_dict = dataset_settings(cfg, source)
    digest = dataset_digest(settings_dict)
    directory = data_dir(ctx.cache_dir, digest)
    if directory.resolve() == source.resolve():
        raise ValueError(f"task.data={cfg.task.data!r} is a scene-view dataset already")
    write_settings(directory, settings_dict)
    settings = scene_label_settings(cfg)
    todo = [path for path in sources if not (directory / path.name).exists()]
    counts: Counter = Counter()
    with progress_bar(total=len(todo), desc="scene shards", unit="shard",
                      enabled=cfg.task.progress) as bar:
        for i, path in enumerate(todo):
            config_text = json.dumps({**settings_dict, "source_shard": path.name}, indent=2,
                                     default=list)
            shard = write_scene_shard(path, directory / path.name, int(cfg.seed), settings,
                                      config_text)
            counts.update(shard)
            ctx.recorder.log_event("Episode", {"episode": path.stem, "event": "end",
                                               "shard": str(directory / path.name), **shard}, i)
            bar.update()
    return {
        "settings_hash": digest, "data_dir": str(directory), "source": str(source),
        "shards": {"source": len(sources), "written": len(todo),
                   "cached": len(sources) - len(todo)},
        "written": dict(counts), "max_tilt_deg": settings.max_tilt_deg,
        "train": f"mvlab task=train_grasp task.data={digest}",
        "seconds": time.perf_counter() - start,
    }
