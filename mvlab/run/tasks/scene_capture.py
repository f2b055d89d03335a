"""Live pybullet scenes seen by the fixed RGB-D camera: frames, object clouds, scene specs."""

from __future__ import annotations

from omegaconf import DictConfig

from mvlab.run.context import RunContext
from mvlab.run.objects import resolve_object_set
from mvlab.sim.perception import GeometricSegmentation, segment_by_mask, segment_geometric
from mvlab.sim.scenes import generate_scene, sample_objects
from mvlab.sim.world import World

EPISODE_NS = 1_000_000_000  # logical time between episodes


def run(cfg: DictConfig, ctx: RunContext) -> dict:
    task = cfg.task
    objects = resolve_object_set(
        task.object_set, cache_dir=ctx.cache_dir, seed=ctx.seed,
        categories=cfg.dataset.categories,
        instances_per_category=cfg.dataset.instances_per_category,
    )
    rng = ctx.rng(0)
    rec = ctx.recorder
    seen = 0
    with World() as world:
        intr = world.config.intrinsics
        rec.log_calibration(intr.matrix, intr.width, intr.height, 0)
        for episode in range(task.episodes):
            t = episode * EPISODE_NS
            chosen = sample_objects(objects, task.objects, rng)
            scene = generate_scene(world, task.scene.value, chosen, rng)
            rec.log_event("SceneSpec", {"episode": episode, **scene.to_dict()}, t)
            frame = world.render(rng)
            rec.log_transform("world", "camera", frame.cam_to_world, t)
            rec.log_rgb(frame.rgb, t)
            rec.log_depth(frame.depth, t)
            for object_id, cloud, spec in _segment(world, frame, task.segmentation.value, rng):
                rec.log_object(
                    cloud.points, cloud.colors, t, object_id=f"{episode}:{object_id}",
                    category=spec.category if spec else None,
                    instance=spec.instance_id if spec else None, episode=episode,
                )
                seen += 1
            rec.log_event("Episode", {"episode": episode, "event": "end",
                                      "objects": len(scene.objects)}, t)
            rec.boundary()
    return {"episodes": int(task.episodes), "frames": int(task.episodes), "object_clouds": seen}


def _segment(world: World, frame, method: str, rng):
    """(object id, cloud, ObjectSpec or None) per segmented object: by the simulator's mask
    (ids and labels known) or geometrically (table plane at its known height removed inside
    the workspace, Euclidean clusters, largest first, no identities)."""
    if method == "mask":
        clouds = segment_by_mask(frame, list(world.objects))
        return [(world.objects[b].instance_id, c, world.objects[b]) for b, c in clouds.items()]
    workspace = tuple(map(tuple, world.workspace))
    settings = GeometricSegmentation(table_height=world.table_top_z, crop=workspace)
    return [(f"cluster{c.label}", c, None) for c in segment_geometric(frame, settings, rng)]
