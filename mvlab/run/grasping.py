"""The simulated gripper, grasp motion and object physics of a run, from ``cfg.sim``, and the
grasp labelling settings (with the hashed dataset settings) that grasp_data writes and
train_grasp looks up.

Every task that grasps (grasp_data, grasp_eval, clear_table) builds them here, so one setting
changes them all; anything ``cfg.sim`` does not name keeps the simulator's defaults.
"""

from __future__ import annotations

from dataclasses import asdict, replace

from omegaconf import DictConfig

from mvlab.sim.grasp_execution import GraspSettings, PickSettings
from mvlab.sim.gripper import GripperGeometry
from mvlab.sim.physics import ObjectPhysics
from mvlab.sim.world import WorldConfig


def gripper_geometry(cfg: DictConfig) -> GripperGeometry:
    """GripperGeometry with ``cfg.sim.gripper.stroke_m`` (metres)."""
    return GripperGeometry(stroke_m=float(cfg.sim.gripper.stroke_m))


def grasp_settings(cfg: DictConfig) -> GraspSettings:
    """GraspSettings with ``cfg.sim.gripper.grasp_depth_m`` (metres past the visible surface)
    and ``grip_force_n`` (newtons per finger)."""
    gripper = cfg.sim.gripper
    return GraspSettings(grasp_depth_m=float(gripper.grasp_depth_m),
                         grip_force_n=float(gripper.grip_force_n))


def pick_settings(cfg: DictConfig) -> PickSettings:
    """PickSettings with ``cfg.sim.gripper.close_speed_m_s`` (metres per second per finger,
    null: unlimited): how grasp_eval and clear_table close (grasp_data's lift tests do not)."""
    speed = cfg.sim.gripper.close_speed_m_s
    return PickSettings(close_speed_m_s=None if speed is None else float(speed))


def object_physics(cfg: DictConfig) -> ObjectPhysics:
    """ObjectPhysics with ``cfg.sim.physics`` density (kg/m^3) and lateral friction."""
    physics = cfg.sim.physics
    return ObjectPhysics(density_kg_m3=float(physics.density_kg_m3),
                         lateral_friction=float(physics.lateral_friction))


def world_config(cfg: DictConfig, base: WorldConfig | None = None) -> WorldConfig:
    """``base`` (default WorldConfig()) with the run's object physics and time step."""
    return replace(base or WorldConfig(), physics=object_physics(cfg),
                   time_step=float(cfg.sim.time_step_s))


def grasp_method(cfg: DictConfig, name: str, setup=None, **options):
    """The grasp method ``name`` (``mvlab.episodes.picking.make_method``) with the run's grasp
    network (``grasp_checkpoint``; ``grasp_scene_checkpoint`` for scene_topdown; loaded unless
    the method needs none), viewpoint setup
    (``setup``, default the run's ``views``), projection and grasp motion settings; ``options``
    go to ``make_method``."""
    from mvlab.episodes.picking import ANALYTIC, make_method
    from mvlab.run.recognition import projection_of, viewpoint_setup_of

    net = None
    if name not in ANALYTIC:
        import torch

        from mvlab.grasp.checkpoint import load_checkpoint

        torch.set_num_threads(int(cfg.torch_threads))
        checkpoint = cfg.grasp_scene_checkpoint if name == "scene_topdown" else (
            cfg.grasp_checkpoint)
        net, _, _ = load_checkpoint(checkpoint)
    return make_method(name, net=net, setup=setup or viewpoint_setup_of(cfg),
                       projection=projection_of(cfg), execution=grasp_settings(cfg), **options)


NETWORK_LIMITS = ("max_back_off_m", "centre_sigma_m", "upright_deg", "contact_mu", "max_lever_m")
"""The network grasp methods' optional limits a grasp_eval or clear_table task sets (null: off)."""


def network_options(task: DictConfig) -> dict:
    """``make_method`` keywords of a task's network grasp settings: its ``NETWORK_LIMITS``
    (floats or None) and ``centre_jaws``."""
    limits = {key: None if task[key] is None else float(task[key]) for key in NETWORK_LIMITS}
    return {**limits, "centre_jaws": bool(task.centre_jaws)}


def labelling_settings(cfg: DictConfig):
    """LabellingSettings of a grasp_data task config, the run's views and its ``sim`` group."""
    from mvlab.episodes.grasp_labelling import LabellingSettings
    from mvlab.run.recognition import projection_of, viewpoint_setup_of
    from mvlab.sim.antipodal import AnalyticSettings

    t = cfg.task
    execution = grasp_settings(cfg)
    return LabellingSettings(
        setup=viewpoint_setup_of(cfg), projection=projection_of(cfg),
        scene_weights=tuple((str(k), float(w)) for k, w in t.scene_weights.items()),
        isolated_objects=t.isolated_objects, crowded_objects=tuple(t.crowded_objects),
        scene_redraws=t.scene_redraws, pixel_step=t.pixel_step, angles=t.angles,
        executed_valid=t.executed_valid, executed_invalid=t.executed_invalid,
        record_min_score=float(t.record_min_score), max_approach_up=t.max_approach_up,
        gripper=gripper_geometry(cfg), execution=execution, world=world_config(cfg),
        analytic=AnalyticSettings(width_margin_m=execution.width_margin_m,
                                  fit_margin_m=float(t.fit_margin_m)))


def dataset_settings(cfg: DictConfig) -> dict:
    """Everything that decides a shard's content (not the shard count or range): hashed."""
    from mvlab.episodes.grasp_labelling import LABELLING_VERSION
    from mvlab.sim.library import LIBRARY_VERSION

    settings = labelling_settings(cfg)
    labelling = asdict(settings)
    labelling["setup"] = {"name": settings.setup.name, **labelling["setup"]}
    categories = cfg.dataset.categories
    return {
        "labelling_version": LABELLING_VERSION, "library_version": LIBRARY_VERSION,
        "seed": int(cfg.seed), "episodes_per_shard": int(cfg.task.episodes_per_shard),
        "object_sets": [str(s) for s in cfg.task.object_sets],
        "library": {"categories": categories if isinstance(categories, int) else list(categories),
                    "instances_per_category": int(cfg.dataset.instances_per_category),
                    "seed": int(cfg.dataset.seed)},
        "labelling": labelling,
    }
