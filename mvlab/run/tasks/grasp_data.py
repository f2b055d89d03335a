"""Dense grasp labels, a sample verified in simulation, in resumable shards of episodes (V-A).

Shard i holds episodes [i * n, (i + 1) * n) (n = task.episodes_per_shard) and is written to
``<cache_dir>/grasp_data/<settings-hash>/shard-NNNNN.mcap`` under a temporary name, renamed
when complete. Episode e depends only on (seed, e) and the settings, so an interrupted run
resumes by skipping the shards that exist, and processes given disjoint
[task.shard_start, task.shard_stop) ranges fill one dataset together. The session records one
``/episode`` event per shard of the range (written or cached) and a summary with the executed
attempts, the recorded labels and their rates per second of this run. The gripper, grasp depth
and object physics come from ``cfg.sim`` (``mvlab.run.grasping``); the shard layout and the
settings hash belong to ``mvlab.grasp.dataset``.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path

from omegaconf import DictConfig

from mvlab.progress import progress_bar
from mvlab.run.context import RunContext
from mvlab.run.grasping import dataset_settings, labelling_settings
from mvlab.run.objects import resolve_object_set

EVALUATION_ONLY = ("ycb",)  # object sets kept out of training data (folder names)
STAT_NAMES = ("episodes", "views", "attempts", "successes", "labels")


def training_objects(cfg: DictConfig, ctx: RunContext) -> list:
    """The union of the configured object sets; evaluation-only sets are refused."""
    objects = []
    for name in cfg.task.object_sets:
        if any(part.lower() in EVALUATION_ONLY for part in Path(str(name)).parts):
            raise ValueError(f"task.object_sets: {name!r} is an evaluation-only object set "
                             "and must not be used for grasp training data")
        objects += resolve_object_set(
            str(name), cache_dir=ctx.cache_dir, seed=int(cfg.dataset.seed),
            categories=cfg.dataset.categories,
            instances_per_category=cfg.dataset.instances_per_category)
    if not objects:
        raise ValueError("task.object_sets is empty: name at least one object set")
    return objects


def write_shard(path: Path, episodes: range, objects: list, settings, seed: int,
                config_text: str, bar) -> None:
    """Label ``episodes`` into the shard recording ``path``, which appears when complete."""
    from mvlab.episodes.grasp_labelling import attempt_event, label_episode
    from mvlab.grasp.dataset import ShardWriter

    with ShardWriter(path, seed, config_text) as writer:
        for episode in episodes:
            labels = label_episode(objects, settings, seed, episode)
            writer.start_episode(episode, labels.scene.to_dict())
            writer.views(episode, [(v.key, v.depth) for v in labels.views])
            for index, grasp in enumerate(labels.grasps):
                writer.attempt(attempt_event(grasp, episode, index, labels.scene.kind, settings))
            executed = labels.executed
            writer.end_episode(episode, {
                "scene": labels.scene.kind, "views": len(labels.views),
                "attempts": len(executed),
                "successes": sum(g.result.success for g in executed),
                "labels": len(labels.grasps)})
            bar.update()


def shard_stats(path: Path) -> dict:
    """Episodes, views, attempts and successes of a finished shard, per scene kind."""
    from mvlab.record import Recording

    counts: Counter = Counter()
    with Recording(path) as rec:
        for message in rec.messages("/episode"):
            event = message.value
            if event["event"] == "end":
                kind = event["scene"]
                counts[(kind, "episodes")] += 1
                for name in ("views", "attempts", "successes", "labels"):
                    counts[(kind, name)] += int(event[name])
    kinds = sorted({kind for kind, _ in counts})
    return {kind: {name: counts[(kind, name)] for name in STAT_NAMES} for kind in kinds}


def _totals(per_kind: dict) -> dict:
    totals = {name: sum(k[name] for k in per_kind.values()) for name in STAT_NAMES}
    attempts = totals["attempts"]
    totals["success_rate"] = totals["successes"] / attempts if attempts else None
    return totals


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    from mvlab.grasp.dataset import data_dir, dataset_digest, shard_path, write_settings

    task = cfg.task
    stop = task.shards if task.shard_stop is None else task.shard_stop
    if not 0 <= task.shard_start <= stop <= task.shards or task.episodes_per_shard < 1:
        raise ValueError(f"need 0 <= task.shard_start ({task.shard_start}) <= task.shard_stop "
                         f"({stop}) <= task.shards ({task.shards}) and task.episodes_per_shard "
                         f">= 1 ({task.episodes_per_shard})")
    start_time = time.perf_counter()
    settings_dict = dataset_settings(cfg)
    digest = dataset_digest(settings_dict)
    directory = data_dir(ctx.cache_dir, digest)
    write_settings(directory, settings_dict)
    shards = range(task.shard_start, stop)
    todo = {i for i in shards if not shard_path(directory, i).exists()}
    settings = labelling_settings(cfg)
    objects = training_objects(cfg, ctx) if todo else []
    n = task.episodes_per_shard
    per_kind: dict[str, dict[str, int]] = {}
    written: dict[str, dict[str, int]] = {}
    rec = ctx.recorder
    with progress_bar(total=len(todo) * n, desc="grasp episodes", unit="episode",
                      enabled=task.progress) as bar:
        for i in shards:
            path = shard_path(directory, i)
            cached = i not in todo
            if not cached:
                config_text = json.dumps({**settings_dict, "shard": i,
                                          "episodes": [i * n, (i + 1) * n]}, indent=2)
                write_shard(path, range(i * n, (i + 1) * n), objects, settings, int(cfg.seed),
                            config_text, bar)
            stats = shard_stats(path)
            for kind, values in stats.items():
                per_kind.setdefault(kind, Counter()).update(values)
                if not cached:
                    written.setdefault(kind, Counter()).update(values)
            rec.log_event("Episode", {"episode": path.stem, "event": "end", "shard": str(path),
                                      "status": "cached" if cached else "written",
                                      "episode_range": [i * n, (i + 1) * n], **_totals(stats)}, i)
            bar.set_postfix(_totals(per_kind))
    seconds = time.perf_counter() - start_time
    totals, new = _totals(per_kind), _totals(written)
    by_scene = {kind: {**dict(values), "success_rate": values["successes"] / values["attempts"]
                       if values["attempts"] else None} for kind, values in per_kind.items()}
    summary = {
        "settings_hash": digest, "data_dir": str(directory), **totals, "by_scene": by_scene,
        "shards": {"total": int(task.shards), "range": [int(task.shard_start), int(stop)],
                   "written": len(todo), "cached": len(shards) - len(todo),
                   "complete": len(list(directory.glob("shard-*.mcap")))},
        "seconds": seconds, "attempts_written": new["attempts"],
        "attempts_per_s": new["attempts"] / seconds if new["attempts"] else None,
        "labels_written": new["labels"],
        "labels_per_hour": 3600 * new["labels"] / seconds if new["labels"] else None,
    }
    rec.log_event("Episode", {"episode": "grasp_data", "event": "summary", **summary}, stop)
    return summary
