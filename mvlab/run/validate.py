"""Every setting a user can get wrong, checked before any work starts.

``check_settings`` runs on the composed config before the task: keys the schema does not
know (``+viewz=sphere``), then the checks of the task (``TASK_CHECKS``, shared helpers for
the recognition tasks), then the task module's own ``validate(cfg)`` if it defines one, so a
new task adds its checks where it lives. A failed check is a ``SettingsError`` whose message
is ``key=value: what is allowed``; the app prints it as one line and exits with status 2.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
from collections.abc import Callable
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from mvlab.run.config import TASKS, Config


class SettingsError(ValueError):
    """A setting that cannot work: ``key=value: what is allowed``."""

    def __init__(self, key: str, value: object, rule: str) -> None:
        shown = "" if value is None else f"={value}"
        super().__init__(f"{key}{shown}: {rule}")
        self.key = key


def check_settings(cfg: DictConfig) -> None:
    """Raise SettingsError for the first setting of ``cfg`` that cannot work."""
    schema = OmegaConf.structured(Config)
    task_schema = TASKS.get(cfg.task.name)
    if task_schema is not None:
        schema.task = OmegaConf.structured(task_schema)
    unknown_keys(cfg, schema)
    check_source(cfg)
    at_least(cfg, "seed", 0)
    at_least(cfg, "torch_threads", 1)
    check_sim(cfg)
    TASK_CHECKS.get(cfg.task.name, lambda cfg: None)(cfg)
    own = getattr(importlib.import_module(f"mvlab.run.tasks.{cfg.task.name}"), "validate", None)
    if own is not None:
        own(cfg)


def unknown_keys(cfg: DictConfig, schema: DictConfig, prefix: str = "") -> None:
    """SettingsError naming a key of ``cfg`` that ``schema`` lacks and the closest valid keys."""
    for key in cfg:
        name = f"{prefix}{key}"
        if key not in schema:
            valid = [f"{prefix}{k}" for k in schema]
            close = difflib.get_close_matches(name, valid, n=3, cutoff=0.5)
            hint = f"did you mean {' or '.join(close)}?" if close else (
                f"valid keys: {', '.join(valid)}")
            raise SettingsError(name, None, f"unknown key; {hint}")
        child = schema._get_node(key)
        if isinstance(child, DictConfig) and not child._is_missing() and \
                dataclasses.is_dataclass(OmegaConf.get_type(child)):
            unknown_keys(cfg[key], child, f"{name}.")


def value_of(cfg: DictConfig, key: str):
    """The value at dotted ``key``; None when missing (``???``) or null."""
    return OmegaConf.select(cfg, key, default=None, throw_on_missing=False)


def at_least(cfg: DictConfig, key: str, low: float) -> None:
    value = value_of(cfg, key)
    if value is None or value < low:
        raise SettingsError(key, value, f"must be >= {low}")


def in_range(cfg: DictConfig, key: str, low: float, high: float, open_low: bool = False) -> None:
    value = value_of(cfg, key)
    if value is None or not (low < value if open_low else low <= value) or value > high:
        raise SettingsError(key, value, f"must be in {'(' if open_low else '['}{low}, {high}]")


def existing(cfg: DictConfig, key: str, kind: str, why: str) -> Path:
    """The path at ``key``: set, and an existing ``kind`` (file | directory)."""
    value = value_of(cfg, key)
    if not value:
        raise SettingsError(key, None, f"required: {why}")
    path = Path(value)
    if not (path.is_file() if kind == "file" else path.is_dir()):
        raise SettingsError(key, value, f"no such {kind}")
    return path


TASK_SOURCES: dict[str, tuple[str, ...]] = {
    "open_ended": ("dataset", "replay"),
    "offline_cv": ("dataset", "replay"),
    "clear_table": ("live", "replay"),
    "scene_capture": ("live",),
    "grasp_eval": ("live",),
    "grasp_data": ("live",),
    "make_dataset": ("live",),
}
"""The sources each task reads, its default first; train_grasp and grasp_data_scene read
``task.data`` and no source."""

SOURCE_MEANS = {"live": "the simulator", "dataset": "the views of dataset=",
                "replay": "a recording"}


def check_source(cfg: DictConfig) -> None:
    """SettingsError when the task does not read ``source`` (``source=live`` for open_ended)."""
    allowed = TASK_SOURCES.get(cfg.task.name)
    kind = cfg.source.kind.value
    if allowed is not None and kind not in allowed:
        reads = " or ".join(f"source={k} ({SOURCE_MEANS[k]})" for k in allowed)
        raise SettingsError("source", kind, f"task={cfg.task.name} reads {reads}")


def check_synthetic_dataset(cfg: DictConfig) -> None:
    """The synthetic turntable dataset: categories, instances, views, camera."""
    from mvlab.sim.library import CATEGORIES

    categories = value_of(cfg, "dataset.categories")
    if isinstance(categories, int) and not isinstance(categories, bool):
        if not 1 <= categories <= len(CATEGORIES):
            raise SettingsError("dataset.categories", categories,
                                f"must be 1..{len(CATEGORIES)}")
    elif OmegaConf.is_list(categories) or isinstance(categories, list):
        unknown = [c for c in categories if c not in CATEGORIES]
        if unknown or not categories:
            raise SettingsError("dataset.categories", list(categories),
                                f"unknown categories {unknown}; known: {', '.join(CATEGORIES)}"
                                if unknown else "must name at least one category")
    else:
        raise SettingsError("dataset.categories", categories,
                            f"must be a count 1..{len(CATEGORIES)} or a list of category names")
    at_least(cfg, "dataset.instances_per_category", 1)
    elevations = len(cfg.dataset.elevations_deg)
    if elevations < 1:
        raise SettingsError("dataset.elevations_deg", list(cfg.dataset.elevations_deg),
                            "must list at least one camera elevation")
    views = cfg.dataset.views_per_instance
    if views < 1 or views % elevations:
        raise SettingsError("dataset.views_per_instance", views,
                            f"must be a positive multiple of the {elevations} camera elevations "
                            f"(dataset.elevations_deg)")
    at_least(cfg, "dataset.image_size", 16)


def check_dataset(cfg: DictConfig) -> None:
    """The recognition dataset the source reads: a recording, or a dataset by name."""
    if cfg.source.kind.value == "replay":
        existing(cfg, "source.path", "file", "source=replay reads the recording at source.path")
        return
    name = cfg.dataset.name
    if name == "synthetic":
        check_synthetic_dataset(cfg)
        return
    if name not in ("washington", "restaurant"):
        raise SettingsError("dataset.name", name, "must be synthetic, washington or restaurant")
    existing(cfg, "dataset.root", "directory", f"dataset={name} reads the dataset directory "
             "at dataset.root")
    at_least(cfg, "dataset.frame_stride", 1)
    at_least(cfg, "dataset.min_points", 1)


def check_views(cfg: DictConfig) -> None:
    setup = cfg.views.setup.value
    if setup in ("orbit", "sphere"):
        at_least(cfg, "views.azimuths", 1)
    if setup == "sphere":
        at_least(cfg, "views.elevations", 1)
    at_least(cfg, "views.recognition_resolution", 8)
    at_least(cfg, "views.grasp_resolution", 8)
    if not cfg.views.grasp_side_m > 0:
        raise SettingsError("views.grasp_side_m", cfg.views.grasp_side_m, "must be > 0 metres")
    at_least(cfg, "views.hole_radius", 0)


def check_representation(cfg: DictConfig) -> None:
    """Encoders of the modality (learned representation) and the category model."""
    if cfg.task.representation.value == "learned":
        modality = cfg.modality.name.value
        if modality in ("rgb", "rgbd"):
            from mvlab.models.rgb import RGB_ENCODERS

            names = str(cfg.modality.rgb_encoder).split("+")
            for name in names:
                if name not in RGB_ENCODERS:
                    raise SettingsError("modality.rgb_encoder", cfg.modality.rgb_encoder,
                                        f"unknown encoder {name!r}; choose from "
                                        f"{', '.join(RGB_ENCODERS)}, or join several with '+'")
            if "vit" in names and not cfg.modality.vit_model:
                raise SettingsError("modality.vit_model", None, "required by "
                                    "modality.rgb_encoder=vit: a local directory or a Hugging "
                                    "Face id in your cache")
            at_least(cfg, "modality.rgb_resolution", 32)
        if modality in ("depth", "rgbd"):
            existing(cfg, "grasp_checkpoint", "file", "the depth modality encodes views with "
                     "the grasp network; train one with `mvlab task=train_grasp`")
        if not cfg.modality.sharpen > 0:
            raise SettingsError("modality.sharpen", cfg.modality.sharpen, "must be > 0")
        depth_sharpen = cfg.modality.get("depth_sharpen")
        if depth_sharpen is not None and not depth_sharpen > 0:
            raise SettingsError("modality.depth_sharpen", depth_sharpen, "must be null or > 0")
    if not cfg.task.alpha > 0:
        raise SettingsError("task.alpha", cfg.task.alpha, "must be > 0")


def check_open_ended(cfg: DictConfig) -> None:
    at_least(cfg, "experiments", 1)
    in_range(cfg, "protocol.tau", 0, 1, open_low=True)
    at_least(cfg, "protocol.breakpoint", 1)
    at_least(cfg, "protocol.teach_views", 1)
    check_dataset(cfg)
    check_views(cfg)
    check_representation(cfg)


def check_offline_cv(cfg: DictConfig) -> None:
    at_least(cfg, "task.folds", 2)
    check_dataset(cfg)
    check_views(cfg)
    check_representation(cfg)


def check_scene_capture(cfg: DictConfig) -> None:
    at_least(cfg, "task.objects", 1)
    at_least(cfg, "task.episodes", 1)


def check_sim(cfg: DictConfig) -> None:
    """The gripper and object physics every grasping task builds (``mvlab.run.grasping``)."""
    for key in ("sim.gripper.stroke_m", "sim.gripper.grip_force_n", "sim.physics.density_kg_m3",
                "sim.time_step_s"):
        if not value_of(cfg, key) > 0:
            raise SettingsError(key, value_of(cfg, key), "must be > 0")
    at_least(cfg, "sim.gripper.grasp_depth_m", 0)
    speed = value_of(cfg, "sim.gripper.close_speed_m_s")
    if speed is not None and not speed > 0:
        raise SettingsError("sim.gripper.close_speed_m_s", speed, "must be null or > 0")
    at_least(cfg, "sim.physics.lateral_friction", 0)


def check_network_grasping(cfg: DictConfig) -> None:
    """The network grasp methods' optional limits (``mvlab.episodes.picking``): null or >= 0."""
    from mvlab.run.grasping import NETWORK_LIMITS

    for key in NETWORK_LIMITS:
        value = value_of(cfg, f"task.{key}")
        if value is not None and not value >= 0:
            raise SettingsError(f"task.{key}", value, "must be null (off) or >= 0")


def check_grasp_data(cfg: DictConfig) -> None:
    """The labeller's fit margin: within the grasp motion's own opening margin."""
    from mvlab.sim.grasp_execution import GraspSettings

    value, limit = value_of(cfg, "task.fit_margin_m"), GraspSettings().width_margin_m
    if not 0 <= value <= limit:
        raise SettingsError("task.fit_margin_m", value,
                            f"must be in [0, {limit}] m (the opening's margin on approach)")


def check_make_dataset(cfg: DictConfig) -> None:
    if cfg.dataset.name != "synthetic":
        raise SettingsError("dataset", cfg.dataset.name, "task=make_dataset renders "
                            "dataset=synthetic; a real dataset is read from dataset.root as it is")
    check_synthetic_dataset(cfg)


TASK_CHECKS: dict[str, Callable[[DictConfig], None]] = {
    "open_ended": check_open_ended,
    "offline_cv": check_offline_cv,
    "make_dataset": check_make_dataset,
    "scene_capture": check_scene_capture,
    "grasp_eval": check_network_grasping,
    "clear_table": check_network_grasping,
    "grasp_data": check_grasp_data,
}
"""Checks of the tasks shipped here; a task module may add its own ``validate(cfg)``."""
