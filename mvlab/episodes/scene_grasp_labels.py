"""Scene-level grasp labels: recorded grasp attempts re-projected into top-down scene views.

The training data of the ``scene_topdown`` baseline (a GG-CNN-style scene-level grasp map, issue
11), made from an object-view grasp dataset (``mvlab.grasp.dataset``, ``task=grasp_data``) and
written in the same layout, so ``task=train_grasp`` trains on it unchanged. For each recorded
episode: the scene is rebuilt from its ``/scene`` SceneSpec, the fixed camera renders it (depth
noise from a generator seeded by (seed, episode)), every object is segmented by the simulator's
mask, and each object that has attempts gets one top-down scene view
(``mvlab.views.scene.scene_topdown_view``: every object's cloud, the neighbours included, the
table and baskets left out, centred on that object's centroid). Each of its attempts whose
approach (gripper +Z) lies within ``max_tilt_deg`` (default 20 degrees) of straight down becomes
a rectangle in that view: centre = the orthographic projection of the recorded grasp position,
angle = the recorded closing axis (gripper +X) projected into the image plane, width =
width_m / pixel size. A tilted attempt is thus read as the vertical grasp at its projected centre
(at 20 degrees and a 3 cm grasp depth the pads' centre shifts about 1 cm, 1.5 pixels).
Outcome, quality and the dataset constants are kept, so the reader makes positives and
negatives as for the object views (successes positive, executed failures negative, unexecuted
labels while the score's precision allows). Attempts of other objects never enter a view.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mvlab.grasp.dataset import ShardWriter, shard_episodes
from mvlab.grasp.representation import wrap_grasp_angle
from mvlab.sim.perception import segment_by_mask
from mvlab.sim.scenes import SceneSpec, build_scene
from mvlab.sim.world import World, WorldConfig
from mvlab.views import CloudError, ProjectionSettings
from mvlab.views.projection import ViewBatch
from mvlab.views.scene import scene_topdown_view

SCENE_LABELS_VERSION = 2
"""Bumped whenever the re-projection changes what a scene-view shard records (2: scenes are
rebuilt with objects where they were, ``World.load_object``; version 1 views showed library
objects displaced by their inertial origin's offset, about 3 cm)."""

SETUP = "scene_topdown"
"""The view setup name of a scene view (view key ``<object_id>:scene``)."""


@dataclass(frozen=True)
class SceneLabelSettings:
    """max_tilt_deg: largest angle (degrees) between an attempt's approach and straight down
    that is re-projected; projection: the grasp view settings (those of the source dataset);
    world: the work cell and camera the scenes are rebuilt and rendered in."""

    max_tilt_deg: float = 20.0
    projection: ProjectionSettings = field(default_factory=ProjectionSettings)
    world: WorldConfig = field(default_factory=WorldConfig)

    def __post_init__(self) -> None:
        if not 0.0 <= self.max_tilt_deg < 90.0:
            raise ValueError(f"scene labels: max_tilt_deg must lie in [0, 90) degrees, got "
                             f"{self.max_tilt_deg}")


@dataclass(frozen=True)
class SceneView:
    """One target's scene view: key, object_id, normalised depth (k, k) and its attempts
    (``mvlab.GraspAttempt`` events with u, v, angle_rad, width_px in this view)."""

    key: str
    object_id: str
    depth: np.ndarray
    attempts: tuple[dict, ...]


def topdown_image_grasp(position: np.ndarray, orientation_xyzw: np.ndarray, width_m: float,
                        batch: ViewBatch, max_tilt_deg: float) -> dict | None:
    """u, v (pixels), angle_rad and width_px of a world grasp (position (3,) metres, gripper
    quaternion [x, y, z, w], +Z approach, +X closing) in view 0 of a top-down ``batch``; None
    when its approach is more than ``max_tilt_deg`` from the view's direction."""
    rotation = Rotation.from_quat(np.asarray(orientation_xyzw, dtype=np.float64)).as_matrix()
    camera = batch.cam_to_world[0, :3, :3]
    if float(rotation[:, 2] @ camera[:, 2]) < np.cos(np.radians(max_tilt_deg)):
        return None
    u, v, _ = batch.project(0, np.asarray(position, dtype=np.float64))
    closing = camera.T @ rotation[:, 0]
    angle = float(wrap_grasp_angle(np.arctan2(closing[1], closing[0])))
    return {"u": round(float(u), 4), "v": round(float(v), 4), "angle_rad": round(angle, 6),
            "width_px": round(float(width_m) / batch.pixel_size_m, 4)}


def scene_rng(seed: int, episode: int) -> np.random.Generator:
    """The depth-noise generator of an episode's re-render: (seed, version, episode) only."""
    return np.random.default_rng([int(seed), SCENE_LABELS_VERSION, int(episode)])


def scene_episode_views(scene: SceneSpec, events: Sequence[dict], episode: int, seed: int,
                        settings: SceneLabelSettings) -> tuple[list[SceneView], int]:
    """The scene views of one recorded episode with their re-projected attempts, and the
    number of attempts left out for their tilt (objects without a cloud drop theirs too)."""
    by_object: dict[str, list[dict]] = {}
    for event in events:
        by_object.setdefault(str(event["object_id"]), []).append(event)
    views: list[SceneView] = []
    tilted = 0
    with World(settings.world) as world:
        bodies = build_scene(world, scene)
        clouds = segment_by_mask(world.render(scene_rng(seed, episode)), bodies)
        if not clouds:
            return [], 0
        points = np.concatenate([c.points for c in clouds.values()])
        for body, cloud in clouds.items():
            object_id = f"{episode}:{world.objects[body].instance_id}"
            attempts = by_object.get(object_id, [])
            if not attempts:
                continue
            try:
                batch = scene_topdown_view(points, cloud.centroid, settings.projection)
            except CloudError:
                continue
            key = f"{object_id}:scene"
            kept = []
            for event in attempts:
                if not np.isclose(float(event["pixel_size_m"]), batch.pixel_size_m):
                    raise ValueError(f"episode {episode}: the attempts were labelled at "
                                     f"{event['pixel_size_m']} m per pixel, the scene views "
                                     f"have {batch.pixel_size_m}: use the source dataset's "
                                     "grasp_side_m and grasp_resolution")
                image = topdown_image_grasp(event["pose"]["position"],
                                            event["pose"]["orientation"], event["width_m"],
                                            batch, settings.max_tilt_deg)
                if image is None:
                    tilted += 1
                    continue
                kept.append({**event, **image,
                             "view": {"setup": SETUP, "index": 0, "key": key}})
            if kept:
                views.append(SceneView(key, object_id, batch.depth[0], tuple(kept)))
    return views, tilted


def write_scene_shard(source: Path, path: Path, seed: int, settings: SceneLabelSettings,
                      config_text: str) -> dict:
    """Re-project every episode of the object-view shard ``source`` into the scene-view shard
    ``path`` (which appears when complete); returns its counts: episodes, views, attempts by
    outcome, tilted (left out)."""
    counts = {"episodes": 0, "views": 0, "success": 0, "failure": 0, "not_executed": 0,
              "tilted": 0}
    with ShardWriter(path, seed, config_text) as writer:
        for episode, scene, events in shard_episodes(source):
            views, tilted = scene_episode_views(SceneSpec.from_dict(scene), events, episode,
                                                seed, settings)
            writer.start_episode(episode, scene)
            writer.views(episode, [(v.key, v.depth) for v in views])
            for view in views:
                for event in view.attempts:
                    writer.attempt(event)
                    counts[event["outcome"]] += 1
            writer.end_episode(episode, {"scene": scene["kind"], "views": len(views),
                                         "attempts": sum(len(v.attempts) for v in views),
                                         "tilted": tilted})
            counts["episodes"] += 1
            counts["views"] += len(views)
            counts["tilted"] += tilted
    return counts
