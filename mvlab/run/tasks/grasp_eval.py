"""Grasp evaluation (paper V-D, Table III): methods side by side on the same seeded scenes.

``task.method`` is one method or a list; each runs every round of ``task.scenario`` (see
``mvlab.episodes.grasp_eval`` for the protocols). The session records, per method and round,
``/episode`` start and end, the round's ``/scene``, the camera frame and object clouds at every
decision, and every attempt on ``/grasp/attempt``. The summary holds one block of figures per
method (``methods.<name>``), recomputable from the recording (``summary_from_recording``).
"""

from __future__ import annotations

import time
from pathlib import Path

from omegaconf import DictConfig, ListConfig

from mvlab.progress import progress_bar
from mvlab.run.context import RunContext

DEFAULT_ROUNDS = {"isolated": 10, "packed": 25, "pile": 25, "clutter": 10}
OBJECT_SETS = ("ycb", "library_heldout")
OBJECT_ROOT_RULE = ("no such directory; it must hold one folder per object with its URDF "
                    "(the YCB set: ../shared/ycb)")
METHOD_NS = 10**15  # logical time between the methods of a session (10^6 rounds each)


def method_names(value) -> list[str]:
    """task.method as a list of names (one name or a list)."""
    names = [str(v) for v in value] if isinstance(value, ListConfig | list | tuple) else [
        str(value)]
    if not names or len(set(names)) < len(names):
        raise ValueError(f"task.method: name one method or a list of distinct ones, got {names}")
    return names


def validate(cfg: DictConfig) -> None:
    """SettingsError for a scenario, method, object set, object root or count that cannot work
    (run by the app before any work)."""
    from mvlab.episodes.grasp_eval import SCENARIOS
    from mvlab.episodes.picking import METHODS
    from mvlab.run.validate import SettingsError

    t = cfg.task
    if t.scenario not in SCENARIOS:
        raise SettingsError("task.scenario", t.scenario, f"choose one of {', '.join(SCENARIOS)}")
    try:
        names = method_names(t.method)
    except ValueError as error:
        raise SettingsError("task.method", t.method, str(error)) from None
    for name in names:
        if name not in METHODS:
            raise SettingsError("task.method", name, f"choose from {', '.join(METHODS)}")
    if t.object_set not in OBJECT_SETS:
        raise SettingsError("task.object_set", t.object_set, f"choose {' or '.join(OBJECT_SETS)}")
    if t.object_set == "ycb" and not Path(str(t.object_root)).expanduser().is_dir():
        raise SettingsError("task.object_root", t.object_root, OBJECT_ROOT_RULE)
    for key in ("rounds", "attempts_per_placement", "crowded_objects", "clutter_objects",
                "top_k", "heldout_instances"):
        value = t[key]
        if value is not None and value < 1:
            raise SettingsError(f"task.{key}", value, "must be >= 1")


def evaluation_objects(cfg: DictConfig, ctx: RunContext) -> list:
    """The objects of task.object_set.

    ycb: the URDF folders of task.object_root. library_heldout: instances
    [n, n + task.heldout_instances) of every category of the procedural library, where n =
    dataset.instances_per_category, with dataset.seed: grasp_data trains on instances [0, n)
    of the same seed, so these are never trained on.
    """
    task = cfg.task
    if task.object_set == "ycb":
        from mvlab.sim.urdf_set import urdf_object_set

        root = Path(str(task.object_root)).expanduser()
        if not root.is_dir():
            raise ValueError(f"task.object_root={task.object_root}: {OBJECT_ROOT_RULE}")
        objects = urdf_object_set(root)
        if not objects:
            raise ValueError(f"task.object_root={task.object_root!r} holds no */*.urdf objects")
        return objects
    if task.object_set == "library_heldout":
        from mvlab.sim.library import build_instance, select_categories

        first = int(cfg.dataset.instances_per_category)
        return [build_instance(c, i, int(cfg.dataset.seed), ctx.cache_dir / "objects")
                for c in select_categories(cfg.dataset.categories)
                for i in range(first, first + int(task.heldout_instances))]
    raise ValueError(f"task.object_set={task.object_set!r}: choose one of {OBJECT_SETS}")


def eval_settings(cfg: DictConfig):
    """EvalSettings of the task config."""
    from mvlab.episodes.grasp_eval import EvalSettings
    from mvlab.run.grasping import gripper_geometry, world_config

    t = cfg.task
    rounds = DEFAULT_ROUNDS.get(str(t.scenario), 1) if t.rounds is None else int(t.rounds)
    return EvalSettings(
        scenario=str(t.scenario), rounds=rounds,
        attempts_per_placement=int(t.attempts_per_placement),
        crowded_objects=int(t.crowded_objects), clutter_objects=int(t.clutter_objects),
        record_frames=bool(t.record_frames), gripper=gripper_geometry(cfg),
        world=world_config(cfg))


def grasp_methods(cfg: DictConfig, names: list[str]) -> dict:
    """Each named method with the run's network, task.grasp_views and gripper settings."""
    from mvlab.grasp.decode import DecodeSettings
    from mvlab.run.grasping import grasp_method, network_options
    from mvlab.views import viewpoint_setup

    t = cfg.task
    setup = viewpoint_setup(str(getattr(t.grasp_views, "value", t.grasp_views)))
    return {name: grasp_method(cfg, name, setup=setup, decode=DecodeSettings(top_k=int(t.top_k)),
                               max_approach_up=float(t.max_approach_up), **network_options(t))
            for name in names}


def summary_from_recording(path: Path) -> dict:
    """Per-method figures recomputed from a grasp_eval session's /grasp/attempt and /episode."""
    from mvlab.episodes.grasp_eval import summarize
    from mvlab.record import Recording

    attempts: dict[str, list] = {}
    rounds: dict[str, list] = {}
    with Recording(path) as rec:
        for m in rec.messages("/grasp/attempt"):
            attempts.setdefault(m.value["method"], []).append(m.value)
        for m in rec.messages("/episode"):
            if m.value["event"] == "end" and "method" in m.value:
                rounds.setdefault(m.value["method"], []).append(m.value)
    return {name: summarize(attempts.get(name, []), rounds[name]) for name in rounds}


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    from mvlab.episodes.grasp_eval import run_round, summarize
    from mvlab.episodes.picking import ANALYTIC, make_picker
    from mvlab.episodes.sliding import SlideSettings
    from mvlab.grasp.retry import RetrySettings
    from mvlab.run.grasping import grasp_settings, pick_settings

    names = method_names(cfg.task.method)
    settings = eval_settings(cfg)
    objects = evaluation_objects(cfg, ctx)
    methods = grasp_methods(cfg, names)
    rounds = settings.round_count(len(objects))
    summary: dict = {"scenario": settings.scenario, "object_set": str(cfg.task.object_set),
                     "objects": len(objects), "rounds": rounds,
                     "grasp_views": str(getattr(cfg.task.grasp_views, "value",
                                                cfg.task.grasp_views)), "methods": {}}
    from mvlab.record.digest import file_digest

    if any(name not in (*ANALYTIC, "scene_topdown") for name in names):
        summary["network"] = {"checkpoint": str(cfg.grasp_checkpoint),
                              "digest": file_digest(cfg.grasp_checkpoint)[:12]}
    if "scene_topdown" in names:
        summary["scene_network"] = {"checkpoint": str(cfg.grasp_scene_checkpoint),
                                    "digest": file_digest(cfg.grasp_scene_checkpoint)[:12]}
    for k, name in enumerate(names):
        slide = SlideSettings() if cfg.task.slide_to_edge else None
        retry = RetrySettings() if cfg.task.avoid_failed else None
        picker = make_picker(methods[name], grasp_settings(cfg), slide, retry,
                             pick_settings(cfg))
        start = time.perf_counter()
        attempts, ends = [], []
        for r in progress_bar(range(rounds), desc=f"{name} {settings.scenario}", unit="round",
                              enabled=cfg.task.progress):
            result = run_round(picker, name, objects, settings, ctx.seed, r, ctx.recorder,
                               k * METHOD_NS)
            attempts += result.attempts
            ends.append(result.end_event(name, settings.scenario))
        figures = summarize(attempts, ends)
        figures["seconds"] = time.perf_counter() - start
        figures["seconds_per_round"] = figures["seconds"] / rounds
        summary["methods"][name] = figures
    return summary

