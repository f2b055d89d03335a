"""Train the grasp autoencoder on a recorded grasp dataset and write its checkpoint (paper V-B).

The data are the shards of a grasp_data settings hash (or a shard directory or file), read by
``mvlab.grasp.dataset`` (which decides the positives: verified successes, plus unexecuted labels
scoring >= task.min_score while the score's measured precision is >= task.min_precision); each
view with enough positives is a sample. The checkpoint keeps the best validation epoch. The
split by object (train / validation / held-out test), the initial weights, the shuffling and
the augmentation follow from the run's seed.
The checkpoint (weights, config, metrics; ``torch.load(weights_only=True)`` loadable) goes to
``<run_dir>/grasp_net.pt`` and, with task.output set, there too. With task.evaluate a given
checkpoint is scored on the validation and test split instead (nothing is trained or written).
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from omegaconf import DictConfig, OmegaConf, open_dict

from mvlab.run.context import RunContext

CHECKPOINT_NAME = "grasp_net.pt"
_DIGEST = re.compile(r"[0-9a-f]{16}")


def data_source(cfg: DictConfig, ctx: RunContext) -> Path:
    """The dataset task.data names: a settings hash, a path, or (empty) the default settings."""
    from mvlab.grasp.dataset import data_dir, dataset_digest
    from mvlab.run.config import GraspDataTask
    from mvlab.run.grasping import dataset_settings

    data = str(cfg.task.data)
    if not data:
        default = cfg.copy()
        with open_dict(default):
            default.task = OmegaConf.structured(GraspDataTask)
        return data_dir(ctx.cache_dir, dataset_digest(dataset_settings(default)))
    if _DIGEST.fullmatch(data) and data_dir(ctx.cache_dir, data).is_dir():
        return data_dir(ctx.cache_dir, data)
    return Path(data).expanduser()


def validate(cfg: DictConfig) -> None:
    """SettingsError for an optimisation setting that cannot work (run before any work)."""
    from mvlab.run.validate import SettingsError, at_least, in_range

    at_least(cfg, "task.epochs", 1)
    at_least(cfg, "task.batch_size", 1)
    in_range(cfg, "task.max_rotation_deg", 0.0, 180.0)
    for key in ("task.learning_rate", "task.quality_weight", "task.angle_weight",
                "task.channel_scale"):
        value = OmegaConf.select(cfg, key)
        if value is None or not value > 0:
            raise SettingsError(key, value, "must be > 0")
    evaluate = OmegaConf.select(cfg, "task.evaluate")
    if evaluate and not Path(evaluate).expanduser().is_file():
        raise SettingsError("task.evaluate", evaluate, "no such checkpoint file")
    decay = OmegaConf.select(cfg, "task.ema_decay")
    if decay is not None and not 0 < decay < 1:
        raise SettingsError("task.ema_decay", decay, "must be null (off) or in (0, 1)")


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    import numpy as np
    import torch

    from mvlab.grasp.augment import AugmentSettings
    from mvlab.grasp.checkpoint import load_checkpoint, save_checkpoint
    from mvlab.grasp.dataset import read_grasp_dataset, shard_paths
    from mvlab.grasp.training import TrainingSettings, evaluate_split, train_grasp_net
    from mvlab.models.grasp_net import GraspNetConfig, build_grasp_net

    task = cfg.task
    start = time.perf_counter()
    source = data_source(cfg, ctx)
    paths = shard_paths(source)
    max_up = None if task.max_approach_up is None else float(task.max_approach_up)
    data = read_grasp_dataset(paths, task.min_positives, task.min_score, task.min_precision,
                              max_up)
    max_width_px = task.max_width_px or data.stroke_m / data.pixel_size_m
    jaw_px = data.jaw_px if task.jaw_px is None else float(task.jaw_px)
    torch.set_num_threads(int(cfg.torch_threads))
    settings = TrainingSettings(
        epochs=task.epochs, batch_size=task.batch_size, learning_rate=task.learning_rate,
        lr_schedule=task.lr_schedule, reconstruction_weight=task.reconstruction_weight,
        quality_weight=float(task.quality_weight), angle_weight=float(task.angle_weight),
        ema_decay=None if task.ema_decay is None else float(task.ema_decay),
        val_fraction=task.val_fraction,
        test_fraction=task.test_fraction, seed=ctx.seed, jaw_px=jaw_px,
        quality_floor=None if task.quality_floor is None else float(task.quality_floor),
        spot_px=None if task.spot_px is None else float(task.spot_px),
        augment=AugmentSettings(max_rotation_rad=float(np.radians(task.max_rotation_deg)),
                                mirror=bool(task.mirror)) if task.augment else None,
        progress=task.progress)
    objects = data.objects
    dataset = {"source": str(source), "shards": len(paths), "views": len(data.samples),
               "positive_grasps": data.positives, "positives_per_view": data.positives_per_view,
               "executed_attempts": data.executed, "executed_successes": data.executed_successes,
               "negatives": data.negatives, "score_precision": data.precision,
               "unexecuted_used": data.unexecuted_used, "min_score": task.min_score,
               "max_approach_up": max_up}
    if task.evaluate:
        trained, _, _ = load_checkpoint(Path(task.evaluate).expanduser())
        scores = evaluate_split(trained, data.samples, settings, objects)
        return {**scores, "checkpoint": str(task.evaluate), "dataset": dataset,
                "seconds": time.perf_counter() - start}
    model = build_grasp_net(GraspNetConfig(max_width_px=float(max_width_px),
                                           skip_connections=bool(task.skip_connections),
                                           angle_bins=int(task.angle_bins),
                                           down_input=bool(task.down_input)
                                           ).widened(float(task.channel_scale)),
                            seed=ctx.seed)
    history = train_grasp_net(model, data.samples, settings, objects)
    for epoch, (train, val, rate) in enumerate(zip(history["train_loss"], history["val_loss"],
                                                   history["val_success_rate"], strict=True)):
        ctx.recorder.log_event("Episode", {
            "episode": epoch, "event": "end", "train_loss": train, "val_loss": val,
            "val_success_rate": rate,
            "val_strict_success_rate": history["val_strict_success_rate"][epoch]}, epoch)
    best = history["best_epoch"]
    metrics = {
        "val_success_rate": history["val_success_rate"][best],
        "val_strict_success_rate": history["val_strict_success_rate"][best],
        "best_epoch": best,
        "val_strict_success_rate_per_epoch": history["val_strict_success_rate"],
        "train_loss": history["train_loss"], "val_loss": history["val_loss"],
        "val_success_rate_per_epoch": history["val_success_rate"],
        "train_size": history["train_size"], "val_size": history["val_size"],
        **{k: v for k, v in history.items() if k.startswith("test_")}, "dataset": dataset,
    }
    config = {
        **model.config.to_dict(), "grasp_resolution": data.samples[0].depth.shape[0],
        "pixel_size_m": data.pixel_size_m, "jaw_px": jaw_px, "seed": ctx.seed,
        "training": {"epochs": task.epochs, "batch_size": task.batch_size,
                     "learning_rate": task.learning_rate,
                     "reconstruction_weight": task.reconstruction_weight,
                     "quality_weight": task.quality_weight, "angle_weight": task.angle_weight,
                     "max_rotation_deg": task.max_rotation_deg, "mirror": task.mirror,
                     "ema_decay": task.ema_decay,
                     "val_fraction": task.val_fraction, "test_fraction": task.test_fraction,
                     "augment": bool(task.augment),
                     "min_positives": task.min_positives, "min_score": task.min_score,
                     "min_precision": task.min_precision,
                     "quality_floor": task.quality_floor, "max_approach_up": max_up},
        "data": {"source": str(source), "stroke_m": data.stroke_m},
    }
    checkpoint = save_checkpoint(ctx.run_dir / CHECKPOINT_NAME, model, config, metrics)
    outputs = [str(checkpoint)]
    if task.output:
        outputs.append(str(save_checkpoint(Path(task.output), model, config, metrics)))
    return {**metrics, "checkpoints": outputs, "seconds": time.perf_counter() - start}
