"""Typed configuration of a run: the schema Hydra validates every override against.

Group options live as YAML under ``conf/``; these dataclasses are their schema, so an
unknown key, a wrong type or an unknown enum value fails before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


class ViewSetupName(Enum):
    orthographic = "orthographic"
    orbit = "orbit"
    sphere = "sphere"


class ModalityName(Enum):
    depth = "depth"
    rgb = "rgb"
    rgbd = "rgbd"


class Pooling(Enum):
    max = "max"
    avg = "avg"
    append = "append"


class Prior(Enum):
    empirical = "empirical"
    uniform = "uniform"


class SourceKind(Enum):
    """Where a task's perception comes from (``conf/source/``; each task says which it reads)."""

    live = "live"  # the simulator runs: scenes are built, seen and acted on now
    dataset = "dataset"  # the views of ``dataset=``: rendered or read from the cache, or from disk
    replay = "replay"  # a recording at ``source.path``


@dataclass
class ViewsConfig:
    """Virtual viewpoint setup (paper III-B); counts, not angles."""

    setup: ViewSetupName = ViewSetupName.orthographic
    azimuths: int = 0  # orbit/sphere: views around the frame's Z axis
    elevations: int = 0  # sphere: elevation levels spread over [-90, 90] degrees
    elevation_deg: float = 30.0  # orbit: elevation of the ring, degrees
    recognition_resolution: int = 64  # k for scale-invariant recognition views, pixels
    grasp_resolution: int = 64  # k for fixed-size grasp views, pixels
    grasp_side_m: float = 0.45  # l_g, side of the grasp projection plane, metres
    hole_radius: int = 2  # widest gap filled in RGB recognition views, pixels (0: none)


@dataclass
class ModalityConfig:
    """Which encoders form the object representation (paper V-C)."""

    name: ModalityName = ModalityName.depth
    # efficientnet_lite0|efficientnet_lite1|efficientnet_lite2|vit|histogram, or several joined
    # with "+" (their per-view features concatenated)
    rgb_encoder: str = "efficientnet_lite0"
    rgb_resolution: int = 112  # encoder input side, pixels
    vit_model: str = ""  # local directory or Hugging Face id already in the user's cache
    sharpen: float = 5.0  # exponent applied before L1 normalisation (1 = plain L1)
    # the depth block's own exponent (null: sharpen); the grasp-net bottleneck's active units
    # describe an object better than their sizes (README "Recognition results")
    depth_sharpen: float | None = 0.05


@dataclass
class DatasetConfig:
    """Recognition dataset: synthetic (rendered here) or a real one on disk."""

    name: str = "synthetic"  # synthetic | washington | restaurant
    categories: Any = 51  # a count (first n of the library) or a list of names
    instances_per_category: int = 6
    views_per_instance: int = 36  # per instance, over all camera elevations
    elevations_deg: list[float] = field(default_factory=lambda: [30.0, 45.0, 60.0])
    image_size: int = 128  # turntable camera resolution, pixels
    seed: int = 0
    root: str | None = None  # directory of a real dataset
    frame_stride: int = 1  # real datasets: keep every n-th frame
    # real datasets: views with fewer finite points are skipped (3: the fewest that define the
    # PCA reference frame); empty and all-NaN views are skipped too, each with a warning
    min_points: int = 3
    strict: bool = False  # real datasets: an empty / all-NaN / too-small view is an error


@dataclass
class SourceConfig:
    """Where perception frames come from: the simulator, the configured dataset or a recording."""

    kind: SourceKind = SourceKind.live
    path: str | None = None  # replay: an MCAP recording


@dataclass
class ProtocolConfig:
    """Simulated user of the open-ended protocol (paper V-C)."""

    tau: float = 0.75
    breakpoint: int = 100
    teach_views: int = 3


@dataclass
class GripperConfig:
    """The simulated parallel gripper (``mvlab.sim.gripper``), metres.

    stroke_m: largest opening (the paper's Robotiq 2F-140: 0.14); grasp_depth_m: how far past
    the nearest visible surface (along the approach) the pads' centre goes, so the pads close
    across the object rather than on its rim; grip_force_n: the force (newtons) each finger
    squeezes with; close_speed_m_s: each finger's top speed (m/s) while closing in a pick
    (grasp_eval, clear_table; the 2F-140 closes at up to 250 mm/s, both fingers together; null:
    as fast as the grip force drives a finger, about 1.7 m/s, as grasp_data's lift tests close).
    """

    stroke_m: float = 0.14
    grasp_depth_m: float = 0.03
    grip_force_n: float = 40.0
    close_speed_m_s: float | None = 0.125


@dataclass
class PhysicsConfig:
    """Dynamics of every loaded object, whatever its object set (``mvlab.sim.physics``)."""

    density_kg_m3: float = 400.0  # mass = density x collision volume
    lateral_friction: float = 0.6  # Coulomb coefficient (Bullet multiplies it with the pads' 1.0)


@dataclass
class SimConfig:
    """Simulation settings shared by every task that grasps (``mvlab.run.grasping``).

    time_step_s: pybullet's fixed step in seconds (1/480: ``mvlab.sim.world.WorldConfig``).
    """

    gripper: GripperConfig = field(default_factory=GripperConfig)
    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    time_step_s: float = 1.0 / 480.0


class SceneKind(Enum):
    isolated = "isolated"
    packed = "packed"
    pile = "pile"
    clutter = "clutter"


class Segmentation(Enum):
    mask = "mask"  # the simulator's per-body segmentation mask (ground truth identities)
    geometric = "geometric"  # table plane removed, Euclidean clusters (no identities)


@dataclass
class SceneCaptureTask:
    """A live pybullet scene seen by the fixed RGB-D camera, recorded frame by frame."""

    name: str = "scene_capture"
    scene: SceneKind = SceneKind.pile
    segmentation: Segmentation = Segmentation.mask
    objects: int = 5
    object_set: str = "synthetic"  # synthetic library, or a directory of URDF folders
    episodes: int = 2


@dataclass
class MakeDatasetTask:
    """Render the turntable recognition dataset into one (cached) recording."""

    name: str = "make_dataset"


class AgentName(Enum):
    category_model = "category_model"
    nearest_neighbour = "nearest_neighbour"


class RepresentationName(Enum):
    learned = "learned"  # views through the encoders of `modality`
    good = "good"  # hand-crafted GOOD-like descriptor (baseline)


@dataclass
class OpenEndedTask:
    """Simulated-user experiments of open-ended category learning (paper V-C)."""

    name: str = "open_ended"
    agent: AgentName = AgentName.category_model
    representation: RepresentationName = RepresentationName.learned
    # Laplace smoothing of the category model. The model's own default is 1, but with
    # probability-vector features over d ~ 1000 dimensions alpha = 1 outweighs every
    # accumulated value (a_ik <= n_k): the likelihood flattens and the prior decides (README).
    alpha: float = 1e-6
    # P(C_k) of the category model: n_k / N (the paper's) or uniform (an ablation)
    prior: Prior = Prior.empirical


@dataclass
class OfflineCVTask:
    """k-fold train-then-test cross-validation over a dataset (paper V-C, offline)."""

    name: str = "offline_cv"
    folds: int = 10
    by_instance: bool = False  # keep each instance's views in one fold
    agent: AgentName = AgentName.category_model
    representation: RepresentationName = RepresentationName.learned
    alpha: float = 1e-6  # as for open_ended
    prior: Prior = Prior.empirical


@dataclass
class GraspDataTask:
    """Grasp labels verified in simulation, in resumable shards (paper V-A; see the task module).

    object_sets: training objects (synthetic library, random_urdfs, URDF directories; never the
    evaluation YCB set); scene_weights: chance of each scene kind; crowded_objects: [min, max]
    objects of packed and pile scenes; pixel_step / angles: dense candidates at object pixels
    with (u + v) % pixel_step == 0, each at `angles` closing angles; executed_valid /
    executed_invalid: analytically valid and invalid-but-touching candidates lift-tested per
    view; record_min_score: unexecuted valid candidates scoring below this are not recorded;
    max_approach_up: views whose approach (camera +Z) has a world z above this are skipped;
    fit_margin_m: clearance (metres) the stroke must leave beyond a valid grasp's clearing
    width, at most the grasp motion's width margin (0.02 before session 13: lift tests of
    candidates failing only that check succeed about as often as valid ones,
    bench/grasp_labelling.py --by-check). Gripper and object physics come from `sim`.
    shards x episodes_per_shard episodes in all; this process fills shards [shard_start,
    shard_stop) (None: to the end).
    """

    name: str = "grasp_data"
    object_sets: list[str] = field(default_factory=lambda: ["synthetic", "random_urdfs"])
    scene_weights: dict[str, float] = field(
        default_factory=lambda: {"isolated": 0.5, "packed": 0.25, "pile": 0.25})
    isolated_objects: int = 1
    crowded_objects: list[int] = field(default_factory=lambda: [4, 6])
    scene_redraws: int = 5
    pixel_step: int = 1
    angles: int = 8
    executed_valid: int = 8
    executed_invalid: int = 2
    record_min_score: float = 0.3
    max_approach_up: float = 0.2
    fit_margin_m: float = 0.005
    episodes_per_shard: int = 4
    shards: int = 200
    shard_start: int = 0
    shard_stop: int | None = None
    progress: bool = True


@dataclass
class TrainGraspTask:
    """Train the grasp autoencoder on a recorded grasp dataset (paper V-B).

    data: a grasp_data settings hash under <cache_dir>/grasp_data, a shard directory or one
    shard file; empty: the default grasp_data settings of this run's views, dataset and seed.
    min_positives: views with fewer successful grasps are left out. jaw_px / max_width_px: the
    rectangle jaw size and the width W = 1 stands for (pixels); None: as recorded / the gripper
    stroke. output: also write the checkpoint there. val_fraction / test_fraction: shares of the
    objects (all views of an object on one side) for model selection and for the held-out test
    scored once with the selected weights. evaluate: score that checkpoint on the same split
    instead of training.
    """

    name: str = "train_grasp"
    data: str = ""
    epochs: int = 50
    batch_size: int = 16
    learning_rate: float = 1e-3
    lr_schedule: str = "constant"  # or cosine (mvlab.grasp.training.TrainingSettings)
    reconstruction_weight: float = 1.0
    # scales the quality loss (mvlab.grasp.training: positives are ~1.5 % of a view's pixels)
    quality_weight: float = 30.0
    # scales the cos / sin angle terms (over the positive pixels; angle-binned nets have none)
    angle_weight: float = 1.0
    # per-step decay of the weight average validated and kept (None: the trained weights)
    ema_decay: float | None = 0.99
    val_fraction: float = 0.2
    test_fraction: float = 0.1
    augment: bool = True
    # the augmentation's largest rotation of a view, degrees: grasp views are in the object's
    # PCA frame, so their grasps' angles lie mostly along the image axes, and a network trained
    # on every rotation of them learns the angle far worse (README "Shipped checkpoint")
    max_rotation_deg: float = 0.0
    # mirror each view axis at random (the closing angles stay those of the PCA frame)
    mirror: bool = False
    min_positives: int = 1
    # unexecuted labels scoring >= min_score are positives while the score's precision on the
    # executed ones at that threshold is >= min_precision (mvlab.grasp.dataset)
    min_score: float = 0.3
    min_precision: float = 0.9
    # quality target of a positive: floor + (1 - floor) x its analytic score (None: 1 for all)
    quality_floor: float | None = 0.5
    # the square marked around each positive's centre, pixels (None: the rectangle's centre third)
    spot_px: float | None = None
    # U-Net-style encoder features into the decoder (mvlab.models.grasp_net; the paper: off)
    skip_connections: bool = False
    # every layer's channels times this, the last convolution's excepted so the depth
    # representation keeps its size (mvlab.models.grasp_net GraspNetConfig.widened; 1: as shipped)
    channel_scale: float = 1.0
    # world down in each view's camera frame into every decoder layer (mvlab.models.grasp_net;
    # the paper: off): the views' PCA frame hides gravity, which decides whether a grasp lifts
    down_input: bool = False
    # views whose approach has a world z above this are left out (None: all; -1 is straight
    # down): the grasp evaluation's task.max_approach_up should then match it
    max_approach_up: float | None = None
    # a quality and a width map per closing-angle bin (mvlab.models.grasp_net; 0: the paper's
    # cos / sin angle maps)
    angle_bins: int = 0
    jaw_px: float | None = None
    max_width_px: float | None = None
    output: str | None = None
    # a grasp-net checkpoint to score on this dataset's validation and test split instead of
    # training one (the split the same seed and fractions give a training run)
    evaluate: str = ""
    progress: bool = True


@dataclass
class GraspDataSceneTask:
    """The scene_topdown baseline's training data: the attempts of an object-view grasp dataset
    re-projected into top-down scene views (mvlab/episodes/scene_grasp_labels.py).

    data: the source (a grasp_data settings hash under cache_dir, a shard directory or
    file); max_tilt_deg: attempts whose approach is
    further than this from straight down are left out.
    """

    name: str = "grasp_data_scene"
    data: str = ""
    max_tilt_deg: float = 20.0
    progress: bool = True


@dataclass
class GraspEvalTask:
    """Grasp evaluation, methods side by side on the same seeded scenes (paper V-D, Table III).

    scenario: isolated | packed | pile | clutter (protocols in mvlab/episodes/grasp_eval.py);
    method: one of ours | ours_topdown | ours_random | ours_steepest | antipodal | antipodal_3d |
    scene_topdown, or a list;
    grasp_views: the viewpoint setup of the network methods (default sphere: the views the
    shipped network was trained on; orthographic: the paper's, README "Grasp evaluation" has
    both; recognition ``views`` do not matter);
    object_set: ycb (the directory object_root) or library_heldout (procedural-library
    instances grasp_data never trains on: indices [dataset.instances_per_category, + heldout_
    instances) of every category); rounds: None = the scenario's default (isolated 10 per
    object, packed / pile 25, clutter 10); top_k: decoded grasps tried per view;
    max_approach_up: largest world z of a feasible approach direction; max_back_off_m: the
    network methods try grasps the table backs off by more (metres) only after the others of
    every view (null: in the order they come; mvlab/episodes/picking.py); centre_sigma_m: the
    network methods' centre prior, a view's grasps tried by quality x a Gaussian (metres) of
    their distance from the object cloud's centroid (null: quality alone); upright_deg: network
    grasps within this tilt (degrees) of straight down are executed straight down (null: as
    their view has them); centre_jaws: network grasps centred on the observed cloud along their
    closing axis before their opening is sized (mvlab/episodes/picking.py); contact_mu: network
    grasps whose jaws meet the observed outline outside a friction cone of this coefficient are
    tried after the others (null: no check; mvlab/episodes/picking.py); max_lever_m: likewise
    those with which gravity turns the object about the jaws with a longer arm (metres; null:
    no check); slide_to_edge: an
    object lying flat too wide for the stroke is pushed to the table's edge and grasped there,
    before any method decides (mvlab/episodes/sliding.py); avoid_failed: a method passes over
    grasps that repeat one that failed on the same object, not moved since
    (mvlab/grasp/retry.py); record_frames: log the camera frame and object clouds at every
    decision.
    """

    name: str = "grasp_eval"
    scenario: str = "isolated"
    method: Any = "ours"
    grasp_views: ViewSetupName = ViewSetupName.sphere
    object_set: str = "ycb"
    object_root: str = "../shared/ycb"
    heldout_instances: int = 2
    rounds: int | None = None
    attempts_per_placement: int = 3
    crowded_objects: int = 5
    clutter_objects: int = 15
    top_k: int = 20
    max_approach_up: float = 0.0
    max_back_off_m: float | None = 0.02
    centre_sigma_m: float | None = 0.03
    upright_deg: float | None = 30.0
    centre_jaws: bool = True
    contact_mu: float | None = 0.5
    max_lever_m: float | None = 0.08
    slide_to_edge: bool = True
    avoid_failed: bool = True
    record_frames: bool = True
    progress: bool = True


@dataclass
class ClearTableTask:
    """Clear the table (paper V-D, Fig. 1): teach, recognise, ask when unsure, grasp, sort.

    objects: on the table per round, of ``categories`` categories drawn from the dataset's
    (object_set=synthetic: held-out library instances, see the task module; a directory of URDF
    folders: one object per folder, folder names as categories); scene: the layout (isolated =
    objects apart, the paper's Fig. 11); baskets: category -> left | right (empty: alternate in
    name order); teach_views: views of other instances the user teaches each category with;
    ask_below: the robot asks when its confidence (posterior margin of the top two categories,
    [0, 1]) is below it; method: the grasp method (``mvlab.episodes.picking``; default
    ours_steepest, which cleared 464 of 500 objects over seeds 0-9 in session 12, README
    "Clear the table"); grasp_views: its viewpoint setup (default sphere: the views the shipped
    network was trained on; orthographic: the paper's; recognition uses ``views``);
    max_back_off_m, centre_sigma_m, upright_deg, centre_jaws, contact_mu, max_lever_m: the
    network methods' back-off limit, centre prior, upright turn, jaw centring, contact check and
    lever limit, as for grasp_eval; avoid_failed: the grasp method passes over grasps that
    repeat one that failed on the same object, not moved since, live and in replay
    (mvlab/grasp/retry.py). fit_gripper
    (object_set=synthetic): draw only instances the gripper can hold in their resting pose
    (``mvlab.sim.library.fit``: some library instances, plates or keyboards, are wider than the
    stroke in every direction or thinner than the pads' height above the table); false draws
    any held-out instance.
    """

    name: str = "clear_table"
    objects: int = 5
    categories: int = 5
    scene: SceneKind = SceneKind.isolated
    baskets: dict[str, str] = field(default_factory=dict)
    teach_views: int = 3
    ask_below: float = 0.3
    rounds: int = 1
    method: str = "ours_steepest"
    grasp_views: ViewSetupName = ViewSetupName.sphere
    max_back_off_m: float | None = 0.02
    centre_sigma_m: float | None = 0.03
    upright_deg: float | None = 30.0
    centre_jaws: bool = True
    contact_mu: float | None = 0.5
    max_lever_m: float | None = 0.08
    avoid_failed: bool = True
    object_set: str = "synthetic"
    fit_gripper: bool = True
    representation: RepresentationName = RepresentationName.learned
    alpha: float = 1e-6  # as for open_ended
    prior: Prior = Prior.empirical


TASKS: dict[str, type] = {
    "scene_capture": SceneCaptureTask,
    "make_dataset": MakeDatasetTask,
    "open_ended": OpenEndedTask,
    "offline_cv": OfflineCVTask,
    "grasp_data": GraspDataTask,
    "train_grasp": TrainGraspTask,
    "grasp_data_scene": GraspDataSceneTask,
    "grasp_eval": GraspEvalTask,
    "clear_table": ClearTableTask,
}


@dataclass
class Config:
    task: Any = MISSING
    views: ViewsConfig = field(default_factory=ViewsConfig)
    modality: ModalityConfig = field(default_factory=ModalityConfig)
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    source: SourceConfig = field(default_factory=SourceConfig)
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    pooling: Pooling = Pooling.append  # best for every setup and modality (README table)
    experiments: int = 10  # open-ended experiments; experiment i uses seed + i
    seed: int = 0
    cache_dir: str = "recordings/cache"  # content-hashed caches (datasets, meshes, features)
    grasp_checkpoint: str = "mvlab/models/weights/grasp_net.pt"
    # the scene_topdown baseline's network (trained on task=grasp_data_scene's views)
    grasp_scene_checkpoint: str = "mvlab/models/weights/grasp_net_scene.pt"
    torch_threads: int = 2
    # skip a job whose run directory holds an ok summary.json of the same config (README)
    resume: bool = False


def register_configs() -> None:
    """Store the schemas in Hydra's ConfigStore (idempotent)."""
    cs = ConfigStore.instance()
    cs.store(name="mvlab_schema", node=Config)
    for name, cls in TASKS.items():
        cs.store(group="schema/task", name=name, node=cls)
