"""Grasp labels verified in simulation (paper Sec. V-A): scene -> views -> candidates -> attempts.

One episode: a scene (isolated, packed or pile, drawn by weight) is generated on the table, the
fixed camera renders it, each object is segmented by the simulator's mask, and each of its grasp
views (``mvlab.views``) whose approach does not point upwards gets annealed grasp candidates
(``mvlab.grasp.synthesis``); the best few per view are executed as pick-and-place into a basket.
pybullet's saveState / restoreState wrap every attempt, so attempts are independent and leave the
scene as it was. Every random choice comes from a generator seeded by (seed, episode), and each
episode runs in a fresh simulator, so an episode's labels depend on nothing but those two and
the settings.

A view grasp becomes a 6-DoF world pose through the view's camera pose: gripper +Z (approach) is
camera +Z, gripper +X (closing) is camera +X turned by the grasp angle about camera +Z, and the
position is the synthesised grasp point (nearest surface within Delta = 2.5 cm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from mvlab.grasp.annealing import AnnealingSettings
from mvlab.grasp.fitness import FitnessSettings
from mvlab.grasp.synthesis import SynthesizedGrasp, synthesize_grasps
from mvlab.sim.feasibility import approach_allowed, gripper_blocked
from mvlab.sim.grasp_execution import BasketRegion, GraspResult, GraspSettings, execute_grasp
from mvlab.sim.gripper import Gripper, GripperGeometry
from mvlab.sim.objects import ObjectSpec
from mvlab.sim.perception import ObjectCloud, segment_by_mask
from mvlab.sim.scenes import SceneConfig, SceneSpec, generate_scene, sample_objects
from mvlab.sim.world import World, WorldConfig
from mvlab.views import CloudError, ObjectViews, ProjectionSettings, ViewpointSetup, object_views
from mvlab.views.viewpoints import OrthographicSetup

LABELLING_VERSION = 1
"""Bumped whenever the labelling procedure changes what an episode records."""

METHOD = "annealing"
LABEL_SCENE_KINDS = ("isolated", "packed", "pile")


@dataclass(frozen=True)
class LabellingSettings:
    """What an episode holds and how its grasps are labelled.

    scene_weights: (kind, weight) pairs, the chance of each scene kind; isolated_objects /
    crowded_objects: objects in an isolated scene and the inclusive (min, max) range for packed
    and pile scenes; scene_redraws: fresh object draws tried when a layout does not fit;
    candidates_per_view: annealed candidates per grasp view; executed_per_view: best valid ones
    executed in simulation; max_approach_up: views whose approach direction (camera +Z) has a
    world z component above this are skipped (a gripper would have to come from under the
    table; 0.2 allows approaches up to about 11.5 degrees above horizontal, which a standing
    object's side views can need when its local frame is slightly tilted); skip_blocked: leave
    out, before executing, labels whose opened gripper placed at the grasp pose already touches
    the table, a basket or another object (the synthesis sees only the object's own cloud; such
    grasps would fail with a collision on approach, and the paper discards them as negatives).
    """

    scene_weights: tuple[tuple[str, float], ...] = (
        ("isolated", 0.5), ("packed", 0.25), ("pile", 0.25))
    isolated_objects: int = 1
    crowded_objects: tuple[int, int] = (4, 6)
    scene_redraws: int = 5
    candidates_per_view: int = 32
    executed_per_view: int = 3
    max_approach_up: float = 0.2
    skip_blocked: bool = True
    setup: ViewpointSetup = field(default_factory=OrthographicSetup)
    projection: ProjectionSettings = field(default_factory=ProjectionSettings)
    annealing: AnnealingSettings = field(default_factory=AnnealingSettings)
    gripper: GripperGeometry = field(default_factory=GripperGeometry)
    execution: GraspSettings = field(default_factory=GraspSettings)
    scene: SceneConfig = field(default_factory=SceneConfig)
    world: WorldConfig = field(default_factory=WorldConfig)

    def __post_init__(self) -> None:
        kinds = [kind for kind, _ in self.scene_weights]
        weights = np.array([w for _, w in self.scene_weights], dtype=float)
        unknown = sorted(set(kinds) - set(LABEL_SCENE_KINDS))
        if not kinds or unknown or len(set(kinds)) < len(kinds):
            raise ValueError(f"scene_weights: kinds must be distinct ones of {LABEL_SCENE_KINDS}, "
                             f"got {kinds}")
        if not (np.all(np.isfinite(weights)) and np.all(weights >= 0) and weights.sum() > 0):
            raise ValueError(f"scene_weights: weights must be >= 0 with a positive sum, "
                             f"got {weights.tolist()}")
        low, high = self.crowded_objects
        if self.isolated_objects < 1 or not 1 <= low <= high:
            raise ValueError("isolated_objects must be >= 1 and crowded_objects a range "
                             f"1 <= min <= max, got {self.isolated_objects} and "
                             f"{self.crowded_objects}")
        for name in ("scene_redraws", "candidates_per_view", "executed_per_view"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not np.isclose(self.annealing.fitness.view_side_m, self.projection.grasp_side_m):
            raise ValueError(f"annealing.fitness.view_side_m ({self.annealing.fitness.view_side_m}"
                             f" m) must equal the grasp view side projection.grasp_side_m "
                             f"({self.projection.grasp_side_m} m)")

    @classmethod
    def for_views(cls, setup: ViewpointSetup, projection: ProjectionSettings,
                  fitness: FitnessSettings | None = None, annealing_iterations: int = 150,
                  **values: object) -> LabellingSettings:
        """Settings whose fitness centre term is measured on the projection's grasp side."""
        fitness = fitness or FitnessSettings(view_side_m=projection.grasp_side_m)
        annealing = AnnealingSettings(iterations=annealing_iterations, fitness=fitness)
        return cls(setup=setup, projection=projection, annealing=annealing, **values)

    @property
    def pixel_size_m(self) -> float:
        """Metres per grasp-view pixel."""
        return self.projection.grasp_side_m / self.projection.grasp_resolution

    @property
    def jaw_px(self) -> float:
        """Size (pixels) of a grasp rectangle across the closing direction: the pad width."""
        return self.gripper.pad_width_m / self.pixel_size_m


@dataclass(frozen=True)
class GraspView:
    """One grasp view of an object: normalised depth (k, k) float32 (0 = empty, nearer larger),
    camera pose cam_to_world (4, 4), its index in the setup and a key unique over episodes."""

    key: str
    object_id: str
    category: str | None
    index: int
    depth: np.ndarray
    cam_to_world: np.ndarray


@dataclass(frozen=True)
class LabelledAttempt:
    """A synthesised grasp executed in simulation: its view, label, world pose and outcome.

    position: (3,) metres; orientation: (4,) quaternion [x, y, z, w] of the gripper frame;
    rank: the label's place among its view's valid candidates (0 = best fitness).
    """

    view: GraspView
    label: SynthesizedGrasp
    rank: int
    position: np.ndarray
    orientation: np.ndarray
    result: GraspResult


@dataclass(frozen=True)
class EpisodeLabels:
    """Everything one episode produced: its scene, the views grasps were tried in, the attempts."""

    episode: int
    scene: SceneSpec
    views: tuple[GraspView, ...]
    attempts: tuple[LabelledAttempt, ...]


def view_grasp_pose(cam_to_world: np.ndarray, point_cam: np.ndarray,
                    angle_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) metres and gripper orientation [x, y, z, w] of a view grasp.

    point_cam: the grasp point in the view's camera frame (metres); angle_rad: closing direction
    from camera +X towards +Y. Gripper +Z = camera +Z, +X = camera +X turned by the angle.
    """
    pose = np.asarray(cam_to_world, dtype=np.float64)
    position = pose[:3, :3] @ np.asarray(point_cam, dtype=np.float64) + pose[:3, 3]
    turn = Rotation.from_rotvec([0.0, 0.0, float(angle_rad)]).as_matrix()
    orientation = Rotation.from_matrix(pose[:3, :3] @ turn).as_quat(canonical=True)
    return position, orientation


def draw_scene_kind(settings: LabellingSettings, rng: np.random.Generator) -> tuple[str, int]:
    """A scene kind drawn by weight and its object count."""
    kinds = [kind for kind, _ in settings.scene_weights]
    weights = np.array([w for _, w in settings.scene_weights], dtype=float)
    kind = kinds[int(rng.choice(len(kinds), p=weights / weights.sum()))]
    if kind == "isolated":
        return kind, settings.isolated_objects
    low, high = settings.crowded_objects
    return kind, int(rng.integers(low, high + 1))


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    """The generator of one episode: a function of the run seed and the episode index only."""
    return np.random.default_rng([int(seed), LABELLING_VERSION, int(episode)])


def label_episode(objects: Sequence[ObjectSpec], settings: LabellingSettings, seed: int,
                  episode: int) -> EpisodeLabels:
    """Generate episode ``episode`` of a run seeded ``seed`` in a fresh simulator."""
    rng = episode_rng(seed, episode)
    with World(settings.world) as world:
        scene = _generate(world, objects, settings, rng)
        frame = world.render(rng)
        clouds = segment_by_mask(frame, list(world.objects))
        gripper = Gripper(world.client, settings.gripper)
        state = p.saveState(physicsClientId=world.client)
        views: list[GraspView] = []
        attempts: list[LabelledAttempt] = []
        for body in sorted(clouds):
            spec = world.objects[body]
            basket = _nearest_basket(world, body)
            for view, labels in _object_labels(clouds[body], spec, episode, settings, rng):
                executed = 0
                for rank, label in enumerate(labels):
                    if executed == settings.executed_per_view:
                        break
                    position, orientation = view_grasp_pose(
                        view.cam_to_world, label.grasp_point_cam, label.grasp.angle)
                    if settings.skip_blocked and _blocked(world, gripper, position, orientation,
                                                          label.width_m, body, settings):
                        p.restoreState(state, physicsClientId=world.client)
                        continue
                    result = execute_grasp(world.client, gripper, position, orientation,
                                           label.width_m, body, basket, settings.execution)
                    p.restoreState(state, physicsClientId=world.client)
                    attempts.append(LabelledAttempt(view, label, rank, position, orientation,
                                                    result))
                    executed += 1
                if executed:
                    views.append(view)
        p.removeState(state, physicsClientId=world.client)
    return EpisodeLabels(episode, scene, tuple(views), tuple(attempts))


def _generate(world: World, objects: Sequence[ObjectSpec], settings: LabellingSettings,
              rng: np.random.Generator) -> SceneSpec:
    """A settled scene of a drawn kind; objects that do not fit the layout are drawn again."""
    kind, count = draw_scene_kind(settings, rng)
    error: ValueError | None = None
    for _ in range(settings.scene_redraws):
        chosen = sample_objects(objects, count, rng)
        try:
            scene = generate_scene(world, kind, chosen, rng, settings.scene)
        except ValueError as exc:  # the layout found no free place: draw other objects
            error = exc
            continue
        if scene.objects:
            return scene
    raise ValueError(f"no {kind} scene of {count} objects after {settings.scene_redraws} draws "
                     f"(scene_redraws): {error}")


def _blocked(world: World, gripper: Gripper, position: np.ndarray, orientation: np.ndarray,
             width_m: float, body: int, settings: LabellingSettings) -> bool:
    """Whether the gripper, opened as for the attempt and placed at the grasp pose, touches
    anything but the target body (the caller restores the saved state afterwards)."""
    opening = settings.gripper.clamp_width(width_m + settings.execution.width_margin_m)
    return gripper_blocked(world.client, gripper, [(position, orientation)], opening,
                           body) is not None


def _nearest_basket(world: World, body: int) -> BasketRegion:
    centre = world.aabb(body).mean(axis=0)
    basket = min(world.baskets, key=lambda b: float(np.linalg.norm(
        b.inner_aabb.mean(axis=0)[:2] - centre[:2])))
    return BasketRegion.from_aabb(basket.inner_aabb)


def _object_labels(cloud: ObjectCloud, spec: ObjectSpec, episode: int, settings: LabellingSettings,
                   rng: np.random.Generator) -> list[tuple[GraspView, list[SynthesizedGrasp]]]:
    """Each allowed grasp view of one object cloud with its valid labels, best first; views
    without a valid label are left out."""
    try:
        views: ObjectViews = object_views(cloud.points, cloud.colors, settings.setup,
                                          settings.projection)
    except CloudError:
        return []
    batch = views.grasp
    object_id = f"{episode}:{spec.instance_id}"
    allowed = approach_allowed(batch.cam_to_world, settings.max_approach_up)
    points = np.asarray(cloud.points, dtype=np.float64)
    out = []
    for index in np.flatnonzero(allowed).tolist():
        pose = batch.cam_to_world[index]
        points_cam = (points - pose[:3, 3]) @ pose[:3, :3]
        labels = synthesize_grasps(points_cam, batch.pixel_size_m, batch.resolution,
                                   settings.gripper, rng, settings.candidates_per_view,
                                   settings.annealing)
        if labels:
            view = GraspView(f"{object_id}:{index}", object_id, spec.category, index,
                             batch.depth[index], pose)
            out.append((view, labels))
    return out


def attempt_event(attempt: LabelledAttempt, episode: int, index: int, scene_kind: str,
                  settings: LabellingSettings) -> dict:
    """The ``mvlab.GraspAttempt`` payload of an attempt, with the image grasp for training.

    Besides the schema's fields: view.key (the /grasp/view frame_id), scene (kind), rank, the
    image grasp u, v (pixels), angle_rad, width_px and jaw_px, pixel_size_m, the fitness terms
    (coverage, stability, centre), and the executed opening open_width_m and sim_time_s.
    """
    view, label, result = attempt.view, attempt.label, attempt.result
    return {
        "episode": episode, "attempt": index, "object_id": view.object_id,
        "category": view.category, "method": METHOD,
        "view": {"setup": settings.setup.name, "index": view.index, "key": view.key},
        "pose": {"position": attempt.position.tolist(),
                 "orientation": attempt.orientation.tolist()},
        "width_m": label.width_m, "quality": label.grasp.quality,
        "outcome": "success" if result.success else "failure", "reason": result.reason,
        "scene": scene_kind, "rank": attempt.rank,
        "u": label.grasp.u, "v": label.grasp.v, "angle_rad": label.grasp.angle,
        "width_px": label.grasp.width, "jaw_px": settings.jaw_px,
        "pixel_size_m": settings.pixel_size_m, "coverage": label.coverage,
        "stability": label.stability, "centre": label.centre,
        "open_width_m": result.open_width_m, "sim_time_s": result.sim_time_s,
    }
