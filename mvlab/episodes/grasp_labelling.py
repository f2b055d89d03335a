"""Dense grasp labels on the full simulated geometry, a sample verified in simulation (Sec. V-A).

One episode: a scene (isolated, packed or pile, drawn by weight) is generated on the table, the
fixed camera renders it, each object is segmented by the simulator's mask, and each of its grasp
views (``mvlab.views``, projected from that partial single-camera cloud as at test time) whose
approach does not point upwards gets dense candidates: every ``pixel_step``-th object pixel (a
checkerboard for 2) x ``angles`` closing angles over [-pi/2, pi/2). A candidate becomes a 6-DoF
pose as the network's grasps do at test time (``mvlab.grasp.representation.grasp_to_world``):
the nearest visible surface within Delta of the pixel, the pads' centre ``grasp_depth_m``
beyond it along the approach, gripper +X = camera +X turned by the angle about camera +Z; a
descending grasp whose open gripper would reach into the table backs off along its approach.

Each candidate is scored analytically on the object's full collision geometry in the simulator
(``mvlab.sim.antipodal``: contacts on both jaws within the pad, width within the stroke,
antipodal friction cones on the mesh normals, free finger and palm sweeps against everything).
A random sample of the valid ones (``executed_valid``) and of the invalid ones that touch the
object (``executed_invalid``) is verified by a lift test (``mvlab.sim.grasp_execution.lift_test``:
close, lift, shake); the other valid candidates whose opened gripper at the pose touches nothing
but the target are recorded unexecuted with their score, for the reader to keep while the
measured precision of the score allows. pybullet's saveState / restoreState wrap every attempt.
Every random choice comes from a generator seeded by (seed, episode), and each episode runs in a
fresh simulator, so an episode's labels depend on nothing but those two and the settings.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import pybullet as p
from scipy.ndimage import minimum_filter
from scipy.spatial.transform import Rotation

from mvlab.grasp.representation import FINGER_RADIUS_M
from mvlab.sim.antipodal import AnalyticSettings, analyse_grasps
from mvlab.sim.feasibility import gripper_blocked
from mvlab.sim.grasp_execution import GraspResult, GraspSettings, LiftSettings, lift_test
from mvlab.sim.gripper import Gripper, GripperGeometry, clear_of_floor
from mvlab.sim.objects import ObjectSpec
from mvlab.sim.perception import ObjectCloud, segment_by_mask
from mvlab.sim.scenes import SceneConfig, SceneSpec, generate_scene, sample_objects
from mvlab.sim.world import World, WorldConfig
from mvlab.views import CloudError, ProjectionSettings, ViewpointSetup, object_views
from mvlab.views.projection import ViewBatch
from mvlab.views.viewpoints import OrthographicSetup

LABELLING_VERSION = 2
"""Bumped whenever the labelling procedure changes what an episode records."""

METHOD = "analytic"
LABEL_SCENE_KINDS = ("isolated", "packed", "pile")
NOT_EXECUTED = "not_executed"
"""Outcome of a recorded candidate that was scored but not executed."""


@dataclass(frozen=True)
class LabellingSettings:
    """What an episode holds and how its grasps are labelled.

    scene_weights: (kind, weight) pairs, the chance of each scene kind; isolated_objects /
    crowded_objects: objects in an isolated scene and the inclusive (min, max) range for packed
    and pile scenes; scene_redraws: fresh object draws tried when a layout does not fit;
    pixel_step: candidates at object pixels with (u + v) % pixel_step == 0 (1: every pixel, 2: a
    checkerboard); angles: closing angles per pixel; executed_valid / executed_invalid: valid
    and invalid-but-touching candidates lift-tested per view; record_min_score: unexecuted
    valid candidates below this analytic score are not recorded; max_approach_up: views whose
    approach direction (camera +Z) has a world z component above this are skipped (0.2 allows
    approaches up to about 11.5 degrees above horizontal); surface_radius_m: Delta, the radius
    around a grasp pixel searched for the nearest visible surface. The grasp depth is
    ``execution.grasp_depth_m``.
    """

    scene_weights: tuple[tuple[str, float], ...] = (
        ("isolated", 0.5), ("packed", 0.25), ("pile", 0.25))
    isolated_objects: int = 1
    crowded_objects: tuple[int, int] = (4, 6)
    scene_redraws: int = 5
    pixel_step: int = 1
    angles: int = 8
    executed_valid: int = 8
    executed_invalid: int = 2
    record_min_score: float = 0.3
    max_approach_up: float = 0.2
    surface_radius_m: float = FINGER_RADIUS_M
    setup: ViewpointSetup = field(default_factory=OrthographicSetup)
    projection: ProjectionSettings = field(default_factory=ProjectionSettings)
    gripper: GripperGeometry = field(default_factory=GripperGeometry)
    execution: GraspSettings = field(default_factory=GraspSettings)
    analytic: AnalyticSettings = field(default_factory=AnalyticSettings)
    lift: LiftSettings = field(default_factory=LiftSettings)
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
        for name in ("scene_redraws", "pixel_step", "angles"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("executed_valid", "executed_invalid"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.surface_radius_m > 0:
            raise ValueError(f"surface_radius_m must be > 0 metres, got {self.surface_radius_m}")
        if self.analytic.width_margin_m != self.execution.width_margin_m:
            raise ValueError(f"analytic.width_margin_m ({self.analytic.width_margin_m}) must equal "
                             f"execution.width_margin_m ({self.execution.width_margin_m})")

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
class LabelledGrasp:
    """A scored candidate of a view: image grasp (u, v pixels, angle radians, width pixels), the
    clearing opening width_m (metres), the analytic score, world position (3,) metres and
    orientation [x, y, z, w], and the lift test's result (None when not executed)."""

    view: GraspView
    u: float
    v: float
    angle: float
    width_px: float
    width_m: float
    score: float
    position: np.ndarray
    orientation: np.ndarray
    result: GraspResult | None


@dataclass(frozen=True)
class EpisodeLabels:
    """Everything one episode produced: its scene, the views grasps were tried in, the labels."""

    episode: int
    scene: SceneSpec
    views: tuple[GraspView, ...]
    grasps: tuple[LabelledGrasp, ...]

    @property
    def executed(self) -> tuple[LabelledGrasp, ...]:
        return tuple(g for g in self.grasps if g.result is not None)


def approach_allowed(cam_to_world: np.ndarray, max_approach_up: float) -> np.ndarray:
    """(V,) whether each view's approach direction (camera +Z, world frame) rises at most
    ``max_approach_up`` (world z component of the unit vector); poses (V, 4, 4)."""
    return np.asarray(cam_to_world)[:, 2, 2] <= max_approach_up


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


def nearest_surface_m(depth_m: np.ndarray, radius_px: float) -> np.ndarray:
    """(H, W) nearest metric depth among filled pixels within radius_px of each pixel (NaN where
    none): ``representation.grasp_depth`` for every pixel at once."""
    r = int(np.floor(radius_px))
    rows, cols = np.mgrid[-r:r + 1, -r:r + 1]
    disk = rows**2 + cols**2 <= radius_px**2
    filled = np.where(np.isfinite(depth_m), depth_m, np.inf)
    nearest = minimum_filter(filled, footprint=disk, mode="constant", cval=np.inf)
    return np.where(np.isfinite(nearest), nearest, np.nan)


def view_candidates(batch: ViewBatch, index: int, settings: LabellingSettings, table_z: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Dense candidates of one view: (C, 2) pixels (u, v), (C,) angles, (C, 3) world positions
    and (C, 3, 3) grasp-frame rotations. Descending grasps back off until the open gripper
    clears the table top table_z (``mvlab.sim.gripper.clear_of_floor``), as at test time."""
    depth = batch.depth[index]
    k = batch.resolution
    filled = depth > 0
    depth_m = np.where(filled, batch.camera_depth_m(index, depth), np.nan)
    surface = nearest_surface_m(depth_m, settings.surface_radius_m / batch.pixel_size_m)
    v, u = np.nonzero(filled & ((np.add.outer(np.arange(k), np.arange(k)) %
                                 settings.pixel_step) == 0))
    angles = -np.pi / 2 + np.pi * np.arange(settings.angles) / settings.angles
    pixels = np.repeat(np.column_stack([u, v]), settings.angles, axis=0)
    angle = np.tile(angles, len(u))
    z = surface[pixels[:, 1], pixels[:, 0]] + settings.execution.grasp_depth_m
    cam = np.column_stack([(pixels - (k - 1) / 2.0) * batch.pixel_size_m, z])
    pose = batch.cam_to_world[index]
    c, s = np.cos(angle), np.sin(angle)
    turn = np.zeros((len(angle), 3, 3))
    turn[:, 0, 0], turn[:, 0, 1], turn[:, 1, 0], turn[:, 1, 1] = c, -s, s, c
    turn[:, 2, 2] = 1.0
    rotations = pose[:3, :3] @ turn
    positions = clear_of_floor(cam @ pose[:3, :3].T + pose[:3, 3], rotations, settings.gripper,
                               table_z)
    return pixels, angle, positions, rotations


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
    views: list[GraspView] = []
    grasps: list[LabelledGrasp] = []
    with _episode(objects, settings, seed, episode) as (scene, sim, object_views):
        for body, (view, batch, index) in object_views:
            labelled = _label_view(*sim, body, view, batch, index, settings)
            if labelled:
                views.append(view)
                grasps += labelled
    return EpisodeLabels(episode, scene, tuple(views), tuple(grasps))


@contextmanager
def _episode(objects: Sequence[ObjectSpec], settings: LabellingSettings, seed: int,
             episode: int) -> Iterator[tuple]:
    """The scene of an episode in a fresh simulator: (scene, (world, gripper, saved state,
    the episode's generator), [(object body, (grasp view, batch, index))])."""
    rng = episode_rng(seed, episode)
    with World(settings.world) as world:
        scene = _generate(world, objects, settings, rng)
        frame = world.render(rng)
        clouds = segment_by_mask(frame, list(world.objects))
        gripper = Gripper(world.client, settings.gripper)
        state = p.saveState(physicsClientId=world.client)
        views = [(body, view) for body in sorted(clouds)
                 for view in _object_views(clouds[body], world.objects[body], episode, settings)]
        yield scene, (world, gripper, state, rng), views
        p.removeState(state, physicsClientId=world.client)


CHECKS = ("valid", "fit", "sweep", "cone", "lever")
"""Verdicts of :func:`check_outcomes`: valid, or failing only that analytic check."""


def check_outcomes(objects: Sequence[ObjectSpec], settings: LabellingSettings, seed: int,
                   episode: int, per_check: int) -> list[tuple[str, bool]]:
    """(verdict, lift test succeeded) of the grasps of one episode, to measure what each
    analytic check is worth: per grasp view up to ``per_check`` valid candidates and as many
    failing only each check (``AnalyticGrasps.failing_only``), drawn at random among those
    the opened gripper can be placed at (the labeller's placement test, which no positive
    skips)."""
    out: list[tuple[str, bool]] = []
    with _episode(objects, settings, seed, episode) as (_, sim, object_views):
        for body, (_, batch, index) in object_views:
            out += _check_view(*sim, body, batch, index, settings, per_check)
    return out


def _check_view(world: World, gripper: Gripper, state: int, rng: np.random.Generator,
                body: int, batch: ViewBatch, index: int, settings: LabellingSettings,
                per_check: int) -> list[tuple[str, bool]]:
    """:func:`check_outcomes` of one grasp view."""
    scored = _scored_candidates(world, body, batch, index, settings)
    if scored is None:
        return []
    _, _, positions, quats, analysis, widths, opening = scored
    groups = {"valid": analysis.valid, **analysis.failing_only(settings.analytic)}
    out: list[tuple[str, bool]] = []
    for verdict in CHECKS:
        tested = 0
        for i in rng.permutation(np.flatnonzero(groups[verdict]))[:4 * per_check]:
            blocked = gripper_blocked(world.client, gripper, [(positions[i], quats[i])],
                                      opening[i], [set()])
            p.restoreState(state, physicsClientId=world.client)
            if blocked is not None:
                continue
            result = lift_test(world.client, gripper, positions[i], quats[i], float(widths[i]),
                               body, settings.execution, settings.lift)
            p.restoreState(state, physicsClientId=world.client)
            out.append((verdict, bool(result.success)))
            tested += 1
            if tested == per_check:
                break
    gripper.park()
    return out


def _scored_candidates(world: World, body: int, batch: ViewBatch, index: int,
                       settings: LabellingSettings) -> tuple | None:
    """A view's dense candidates, analysed: pixels, angles, positions, orientations [x, y, z,
    w], the ``AnalyticGrasps``, clearing widths and approach openings (metres); None without
    candidates."""
    pixels, angles, positions, rotations = view_candidates(batch, index, settings,
                                                           world.table_top_z)
    if not len(pixels):
        return None
    analysis = analyse_grasps(world.client, body, positions, rotations, settings.gripper,
                              settings.analytic)
    # both jaws' first hits past the closing line give a negative clearing width: open to 0
    widths = np.maximum(np.where(np.isfinite(analysis.width_m), analysis.width_m,
                                 settings.gripper.stroke_m), 0.0)
    quats = Rotation.from_matrix(rotations).as_quat(canonical=True)
    opening = np.clip(widths + settings.execution.width_margin_m, 0.0, settings.gripper.stroke_m)
    return pixels, angles, positions, quats, analysis, widths, opening


def _label_view(world: World, gripper: Gripper, state: int, rng: np.random.Generator,
                body: int, view: GraspView, batch: ViewBatch, index: int,
                settings: LabellingSettings) -> list[LabelledGrasp]:
    """Score a view's dense candidates, lift-test a sample, keep the recordable ones."""
    scored = _scored_candidates(world, body, batch, index, settings)
    if scored is None:
        return []
    pixels, angles, positions, quats, analysis, widths, opening = scored
    # Rays starting inside a body (a palm corner below the table top) report no hit: the
    # opened gripper placed at the pose must touch nothing, the target included.
    valid = np.array([i for i in np.flatnonzero(analysis.valid)
                      if gripper_blocked(world.client, gripper, [(positions[i], quats[i])],
                                         opening[i], [set()]) is None], dtype=np.int64)
    p.restoreState(state, physicsClientId=world.client)
    score = np.zeros(len(pixels))
    score[valid] = analysis.score[valid]
    touching = np.setdiff1d(np.flatnonzero(analysis.contacts), valid)
    executed = set(rng.permutation(valid)[:settings.executed_valid].tolist())
    executed |= set(rng.permutation(touching)[:settings.executed_invalid].tolist())
    recorded = sorted(executed | {int(i) for i in valid if score[i] >= settings.record_min_score})
    out = []
    for i in recorded:
        quat, width_m = quats[i], float(widths[i])
        result = None
        if i in executed:
            result = lift_test(world.client, gripper, positions[i], quat, width_m, body,
                               settings.execution, settings.lift)
            p.restoreState(state, physicsClientId=world.client)
        out.append(LabelledGrasp(view, float(pixels[i, 0]), float(pixels[i, 1]),
                                 float(angles[i]), width_m / settings.pixel_size_m, width_m,
                                 float(score[i]), positions[i], quat, result))
    gripper.park()
    return out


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


def _object_views(cloud: ObjectCloud, spec: ObjectSpec, episode: int,
                  settings: LabellingSettings) -> list[tuple[GraspView, ViewBatch, int]]:
    """Each allowed grasp view of one object cloud with its batch and index."""
    try:
        views = object_views(cloud.points, cloud.colors, settings.setup, settings.projection)
    except CloudError:
        return []
    batch = views.grasp
    object_id = f"{episode}:{spec.instance_id}"
    allowed = approach_allowed(batch.cam_to_world, settings.max_approach_up)
    return [(GraspView(f"{object_id}:{index}", object_id, spec.category, index,
                       batch.depth[index], batch.cam_to_world[index]), batch, index)
            for index in np.flatnonzero(allowed).tolist()]


def attempt_event(grasp: LabelledGrasp, episode: int, index: int, scene_kind: str,
                  settings: LabellingSettings) -> dict:
    """The ``mvlab.GraspAttempt`` payload of a labelled grasp (fields in the schema's docs).

    outcome: success / failure of the lift test, or not_executed; quality: the analytic score.
    """
    view, result = grasp.view, grasp.result
    if result is None:
        outcome, reason = NOT_EXECUTED, None
    else:
        outcome, reason = ("success" if result.success else "failure"), result.reason
    return {
        "episode": episode, "attempt": index, "object_id": view.object_id,
        "category": view.category, "method": METHOD,
        "view": {"setup": settings.setup.name, "index": view.index, "key": view.key},
        "pose": {"position": [round(float(x), 6) for x in grasp.position],
                 "orientation": [round(float(x), 6) for x in grasp.orientation]},
        "width_m": round(grasp.width_m, 6), "quality": round(grasp.score, 5),
        "outcome": outcome, "reason": reason, "scene": scene_kind,
        "u": grasp.u, "v": grasp.v, "angle_rad": round(grasp.angle, 6),
        "width_px": round(grasp.width_px, 4), "jaw_px": settings.jaw_px,
        "pixel_size_m": settings.pixel_size_m, "stroke_m": settings.gripper.stroke_m,
    }
