"""Picking one object: a grasp method decides a world grasp, the simulator executes it.

Shared by the grasp evaluation (``mvlab.episodes.grasp_eval``) and the clear-table scenario.
A method sees the world (for the feasibility check only: where the table, baskets and other
objects are), the gripper, the target's body id and its segmented cloud, and returns a
``GraspDecision`` or None when it finds no feasible grasp. A ``Picker`` decides and executes;
scripted pickers (tests) are plain functions with the same signature.

Methods (``make_method``):

* ``ours`` (the paper): the object's grasp views of the viewpoint setup, each view's axis taken
  from whichever side faces free space (its approach not rising from below the table); views in
  order of falling viewpoint entropy; the grasp network on a view, its decoded grasps (top_k)
  lifted to the world as the training labels are (the nearest visible surface, then
  ``GraspSettings.grasp_depth_m`` further along the approach), opened at least as wide as the
  observed cloud needs (``clearing_width``; first centred on it along the closing axis,
  ``centre_jaws``), a descending grasp backed off until the gripper
  at that opening clears the table (``mvlab.sim.gripper.clear_of_floor``), and tried in order
  of quality (weighted by a centre prior, ``centre_sigma_m``; a grasp within ``upright_deg``
  of straight down turned to approach straight down) until one is feasible
  (``mvlab.sim.feasibility``: observed points between the fingers, the open gripper free); the
  next view only when none is. Grasps the table pushes back by more than ``max_back_off_m``
  wait until every view's others were tried, and within each of those two groups grasps without
  a steady hold wait likewise: jaws meeting the observed outline outside the friction cone
  (``contact_mu``; seen along the approach and across it), or gravity turning the object
  about the jaws with an arm over ``max_lever_m``.
* ``ours_topdown``: the same on a single world top-down grasp view of the object.
* ``ours_random``: the same on the setup's views in a random order (a random feasible view).
* ``ours_steepest``: the same on the setup's views in order of the steepest approach (most
  nearly straight down first; ties by entropy): a tilted grasp low on an object must back off
  from the table, so the most downward view loses least to it.
* ``antipodal``: the analytic baseline of ``mvlab.grasp.antipodal`` (contact pairs on the
  cloud's top-down silhouette, approached from above), same feasibility check.
* ``antipodal_3d``: the same with contact pairs on the cloud itself and estimated normals
  (GPD / Dex-Net style, ``mvlab.grasp.antipodal.antipodal_3d_grasps``).
* ``scene_topdown``: a GG-CNN-style scene-level baseline: the same network architecture, with
  its own weights trained on scene views (``task=grasp_data_scene``), on one top-down view of
  the scene around the target (neighbours included, ``mvlab.views.scene``), same lift,
  feasibility check and try-in-order as ``ours``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import NamedTuple, Protocol

import numpy as np
from scipy.spatial.transform import Rotation

from mvlab.episodes.sliding import SlideSettings, slide_to_edge
from mvlab.grasp.antipodal import AntipodalSettings, antipodal_3d_grasps, antipodal_grasps
from mvlab.grasp.decode import DecodeSettings, decode_grasps
from mvlab.grasp.inference import predict_grasp_maps
from mvlab.grasp.representation import (
    Grasp2D,
    Grasp6D,
    grasp_to_world,
    metric_depth_image,
    upright,
    view_down,
)
from mvlab.grasp.retry import FailedGrasp, RetrySettings, repeats_failed, still_there
from mvlab.models.grasp_net import GraspNet
from mvlab.record.schemas import GRASP_QUALITY_TOPIC, GRASP_VIEW_TOPIC
from mvlab.sim.feasibility import (
    MAX_APPROACH_UP,
    centred_jaws,
    clearing_width,
    contacts_antipodal,
    gravity_lever,
    placement_check,
)
from mvlab.sim.grasp_execution import BasketRegion, GraspSettings, PickSettings, execute_grasp
from mvlab.sim.gripper import Gripper, clear_of_floor
from mvlab.sim.perception import ObjectCloud, segment_by_mask
from mvlab.sim.world import World
from mvlab.views import CloudError, ProjectionSettings, ViewpointSetup, grasp_views
from mvlab.views.entropy import rank_views
from mvlab.views.frame import local_reference_frame
from mvlab.views.projection import ViewBatch
from mvlab.views.scene import scene_topdown_view
from mvlab.views.viewpoints import OrthographicSetup, camera_rotations

METHODS = ("ours", "ours_topdown", "ours_random", "ours_steepest", "antipodal", "antipodal_3d",
           "scene_topdown")
ANALYTIC = ("antipodal", "antipodal_3d")
"""The methods without a network."""
NO_GRASP = "no_grasp"
TOP_K = 20
"""Decoded grasps a network method tries per view: most of a view's peaks lie where the
observed cloud has nothing between the fingers, so a longer list finds a feasible one more often."""
FLIP = np.diag([1.0, -1.0, -1.0])  # a camera looking from the opposite side (right-handed)
VIEW_ORDERS = ("entropy", "random", "steepest", "topdown")
MAX_BACK_OFF_M = 0.02
"""Default back-off (metres) beyond which a network method's grasp waits for a second pass."""
CENTRE_SIGMA_M = 0.03
"""Default width (metres) of the network methods' centre prior (``NetworkGraspMethod``)."""
UPRIGHT_DEG = 30.0
"""Default tilt (degrees) within which a network grasp is executed straight down."""
CENTRE_JAWS = True
"""Default: network grasps are centred on the observed cloud along their closing axis."""
CONTACT_MU = 0.5
"""Default friction coefficient of the network methods' contact check (``NetworkGraspMethod``)."""
MAX_LEVER_M = 0.08
"""Default gravity lever (metres) beyond which a network grasp waits (``NetworkGraspMethod``)."""


@dataclass(frozen=True)
class GraspDecision:
    """A grasp chosen for one object, in the world frame.

    position (3,) metres, the grasp frame origin (between the pads); orientation (4,) quaternion
    [x, y, z, w] with +Z the approach and +X the closing direction; width_m the opening the
    method asks for (before the execution's margin and clamp); quality the method's score in
    [0, 1]; view {"setup", "index", "key"} the view it came from (index/key None when none),
    with "down", world down in its camera frame (what a ``down_input`` network reads), where
    a network chose;
    image_grasp {"u", "v", "angle", "width"} pixels / radians in that view, or None; seconds
    the wall time of the decision; view_depth (k, k) the normalised depth view and quality_map
    (k, k) the network's Q map on it, where a network chose the grasp (else None).
    """

    position: np.ndarray
    orientation: np.ndarray
    width_m: float
    quality: float
    view: dict
    image_grasp: dict | None
    seconds: float
    view_depth: np.ndarray | None = None
    quality_map: np.ndarray | None = None


@dataclass(frozen=True)
class PickResult:
    """decision None: the method found no feasible grasp; success: the object ended inside the
    target basket; lifted: it was held at the top of the 10 cm lift (VGN's rule,
    ``GraspResult.lifted``); reason: a GraspFailure value, ``no_grasp``, or None on
    success; slide: what the slide to the table's edge did before the grasp
    (``mvlab.episodes.sliding.Slide.to_dict``), None when there was none; avoided: how many
    earlier failed grasps on the unmoved object the method was told to pass over; failed: this
    attempt's grasp when it failed (for the next attempt's ``failed``), else None."""

    decision: GraspDecision | None
    success: bool
    lifted: bool
    reason: str | None
    slide: dict | None = None
    avoided: int = 0
    failed: FailedGrasp | None = None


Skip = Callable[[np.ndarray, np.ndarray], bool]
"""Whether a method passes over a candidate (world position (3,), quaternion [x, y, z, w])."""


class GraspMethod(Protocol):
    name: str

    def decide(self, world: World, gripper: Gripper, body: int, cloud: ObjectCloud,
               rng: np.random.Generator, skip: Skip | None = None) -> GraspDecision | None: ...


Picker = Callable[..., PickResult]
"""(world, gripper, body, cloud, basket, rng, failed=()) -> PickResult; ``failed`` (a keyword):
the grasps that failed on this object before (``mvlab.grasp.retry.FailedGrasp``)."""


def log_grasp_view(recorder, decision: GraspDecision | None, t: int) -> None:
    """The grasp view a network decided on (/grasp/view) and its Q map (/grasp/quality), at the
    attempt's log_time with the attempt's view key as frame_id; nothing for other methods."""
    if decision is None or decision.view_depth is None:
        return
    key = str(decision.view.get("key"))
    recorder.log_depth(decision.view_depth, t, topic=GRASP_VIEW_TOPIC, frame_id=key)
    recorder.log_depth(decision.quality_map, t, topic=GRASP_QUALITY_TOPIC, frame_id=key)


SETTLE_AFTER_S = 2.0
"""Most simulated seconds the scene gets to come to rest after an attempt (``World.settle``)."""


def make_picker(method: GraspMethod, settings: GraspSettings | None = None,
                slide: SlideSettings | None = None, retry: RetrySettings | None = None,
                pick_settings: PickSettings | None = None) -> Picker:
    """decide, then execute in simulation (approach, close, lift, carry, release), then let the
    scene come to rest: an object a failed attempt knocked over would otherwise still be rolling
    when the camera takes the next decision's frame, and that grasp would aim where it was.

    slide (None: never): an object too wide for the stroke lying flat is first pushed to the
    table's edge and grasped there (``mvlab.episodes.sliding``), whatever the method; when the
    push does not get it far enough, the method decides on its last observed cloud.

    retry (None: never): the method passes over grasps that repeat one of ``failed`` on an
    object that has not moved since (``mvlab.grasp.retry``), whatever the method.

    pick_settings (None: the defaults): how the fingers close and the held object is carried
    into the basket (``mvlab.sim.grasp_execution.PickSettings``); every carry clears the
    tallest other object on the table and releases where the basket's contents are lowest
    (``basket_drop``)."""
    settings = settings or GraspSettings()
    pick_settings = pick_settings or PickSettings()

    def pick(world: World, gripper: Gripper, body: int, cloud: ObjectCloud,
             basket: BasketRegion, rng: np.random.Generator,
             failed: Sequence[FailedGrasp] = ()) -> PickResult:
        start = time.perf_counter()
        slid = None if slide is None else slide_to_edge(world, gripper, body, cloud, rng, slide)
        if slid is not None and slid.cloud is None:
            return PickResult(None, False, False, NO_GRASP, slid.to_dict())
        seen = cloud if slid is None else slid.cloud
        at_edge = slid is not None and slid.grasp is not None
        skip, live = (None, 0) if at_edge else retry_skip(failed, seen, retry)
        if at_edge:  # its seconds include the pushes
            g = slid.grasp
            decision = GraspDecision(g.position, g.orientation, g.width_m, 1.0,
                                     {"setup": "edge", "index": None, "key": slid.edge}, None,
                                     time.perf_counter() - start)
        else:
            decision = method.decide(world, gripper, body, seen, rng, skip=skip)
        record = None if slid is None else slid.to_dict()
        if decision is None:
            return PickResult(None, False, False, NO_GRASP, record, live)
        drop_xy, fill_z, contents_z = basket_drop(world, basket, body)
        table_z = world.top_z(exclude=body)
        clear_z = max((z for z in (table_z, contents_z) if z is not None), default=None)
        result = execute_grasp(world.client, gripper, decision.position, decision.orientation,
                               decision.width_m, body, basket, settings, clear_z=clear_z,
                               pick=pick_settings, fill_z=fill_z, drop_xy=drop_xy)
        world.settle(SETTLE_AFTER_S)
        return PickResult(decision, result.success, result.lifted, result.reason, record,
                          live, None if result.success or seen is None
                          else failed_grasp(decision, seen))

    return pick


def retry_skip(failed: Sequence[FailedGrasp], cloud: ObjectCloud,
               retry: RetrySettings | None) -> tuple[Skip | None, int]:
    """The test a method passes over candidates with: those repeating a grasp of ``failed``
    still live for an object observed as ``cloud`` (``mvlab.grasp.retry``), and how many are
    live; (None, 0) without retry settings or failures, or none live."""
    live = [] if retry is None or not failed else still_there(failed, cloud.centroid, retry)
    if not live:
        return None, 0
    return (lambda p, q: repeats_failed(p, q, live, retry)), len(live)


def failed_grasp(decision: GraspDecision, cloud: ObjectCloud) -> FailedGrasp:
    """A decided grasp that failed, with the centroid of the cloud it was decided on."""
    return FailedGrasp(np.asarray(decision.position), np.asarray(decision.orientation),
                       cloud.centroid)


DROP_GRID_M = 0.02
"""Spacing (metres) of the release points a pick chooses from in a basket holding objects."""
DROP_INSET_M = 0.04
"""How far (metres) inside the basket's walls those points lie."""
DROP_REACH_M = 0.03
"""How far (metres) around an object's footprint in the basket a release counts as over it."""


def basket_drop(world: World, basket: BasketRegion, body: int
                ) -> tuple[np.ndarray, float | None, float | None]:
    """Where to release into the basket and how high its contents stand, ``body`` aside:
    (world xy (2,) metres, top z of the contents under that point or None, top z of all the
    contents or None). An empty basket: its centre. One holding objects (clear_table keeps
    what it placed; grasp_eval removes it): the point of a DROP_GRID_M grid, DROP_INSET_M
    inside the walls, with the lowest contents under it (their bounding boxes, DROP_REACH_M
    wider), nearest the centre among equals: an object dropped onto another that sticks out
    above the rim stays above it and is not in the basket. Where every such point has
    contents above the rim (a tall object standing in a small basket), the contents' own
    bounding boxes decide: dropped beside it, the object leans on it inside the basket;
    dropped onto its top, it falls off the basket (clear_table seed 0 round 0, a 29 cm cereal
    box standing in the basket)."""
    boxes = [box for box in (world.aabb(b) for b in world.objects if b != body)
             if basket.contains(*box)]
    if not boxes:
        return basket.drop_xy, None, None
    lo = np.asarray(basket.aabb_min[:2]) + DROP_INSET_M
    hi = np.asarray(basket.aabb_max[:2]) - DROP_INSET_M
    grid = np.stack(np.meshgrid(np.arange(lo[0], hi[0] + 1e-9, DROP_GRID_M),
                                np.arange(lo[1], hi[1] + 1e-9, DROP_GRID_M)), -1).reshape(-1, 2)
    floor = float(basket.aabb_min[2])
    centre = np.linalg.norm(grid - basket.drop_xy, axis=1)
    for reach in (DROP_REACH_M, 0.0):
        height = np.full(len(grid), floor)
        for box_lo, box_hi in boxes:
            over = np.all((grid >= box_lo[:2] - reach) & (grid <= box_hi[:2] + reach), axis=1)
            height[over] = np.maximum(height[over], box_hi[2])
        best = int(np.lexsort((centre, height))[0])
        if height[best] <= basket.rim_z:
            break
    under = None if height[best] == floor else float(height[best])
    return grid[best], under, max(float(b[1][2]) for b in boxes)


@dataclass
class NetworkGraspMethod:
    """What every grasp-network method holds: the network, how views are projected and decoded,
    the grasp motion its feasibility check assumes, the limit on the approach's world z and on
    the back-off from the table.

    max_back_off_m: a grasp the table pushes back along its approach by more than this (metres;
    ``clear_of_floor``) is tried only after every view's grasps within it (None: no limit). The
    view shows the object alone, not the table, so the network cannot see that a tilted grasp
    low on an object must back off; backed off, the pads close above the object (isolated YCB,
    network 88c43a553c92, 2 placements per object: 16 % success backed off by over 5 mm, 88 %
    otherwise).

    centre_sigma_m: a view's grasps are tried in order of quality x exp(-d^2 / 2 sigma^2), d the
    horizontal distance (metres) from the pads' centre to the observed cloud's centroid (None:
    quality alone). The labels' lift test holds an object for a 10 cm lift and a shake, the
    evaluation carries it to a basket, where a grasp near one end of a long object slips or
    swings; the centroid stands in for the unseen centre of mass. Chosen on seed 0 (isolated
    YCB, ours_steepest, 10 rounds: none 73.7 %, 3 cm 77.8, 6 cm 75.9, 10 cm 75.4; with the
    carry centring the held object, none 77.0 %, 3 cm 80.3); held-out seed 1: none 77.2 %, 3 cm
    79.7 (README "Grasp evaluation").

    upright_deg: a grasp whose approach is within this many degrees of straight down is executed
    straight down, turned about its pads' centre (None: as its view has it). No view of the
    sphere setup looks along an object axis, so a flat object's grasps come tilted by about
    22.5 degrees; tilted, the lower finger meets the table first and the back-off lifts the
    pads above a thin object. Measured (ours_steepest, seed 0, 1 placement of each held-out
    library instance): none 45.8 % (76/166), 30 degrees 56.8 % (84/148); isolated YCB, 10
    placements per object: 80.3 % and 80.8 %.

    centre_jaws: move each grasp along its closing axis to the middle of the observed points
    between its fingers (``mvlab.sim.feasibility.centred_jaws``) before its opening is sized:
    the network places a grasp's pixel anywhere on the object, and the symmetric fingers then
    push the object sideways while closing (README "Grasp evaluation" has the measurements).

    contact_mu: a grasp whose jaws meet the observed outline (seen along the approach) turned
    from square to the closing axis by more than a friction cone of this coefficient allows
    (``mvlab.sim.feasibility.contacts_antipodal``) is tried only after every view's grasps
    that pass (None: no check). The network's quality does not know the friction cone: on
    boxes it ranks grasps across a corner high, and the box slides out; turned away outright,
    such grasps left the single-view methods (ours_topdown, scene_topdown) with no grasp at
    all in most rounds, while closing on a box at a slant often turns it square. The check
    also reads the outline across the approach (``contact_flare``): pads that end above the
    widest section of what they hold (a lying can, a box's rounded edge, a standing box from
    the side) squeeze it out of the fingers along the approach (README "Grasp evaluation",
    "A steady hold: the outline across the approach, gravity's arm (session 19)").

    max_lever_m: a grasp with which gravity turns the object about the jaws' closing axis with a
    longer arm than this (metres; ``mvlab.sim.feasibility.gravity_lever``, to the centre of the
    observed cloud's box) waits like one outside the friction cone (None: no check). Only the
    pads' friction resists that torque: grasps 11-16 cm from a hammer's middle slipped in
    transport (isolated YCB seed 0, ``ours_steepest``: 6 of 15 attempts failed), where the side
    grasps 5-6 cm from a standing cracker box's middle hold.
    """

    name: str
    net: GraspNet
    projection: ProjectionSettings = field(default_factory=ProjectionSettings)
    decode: DecodeSettings = field(default_factory=lambda: DecodeSettings(top_k=TOP_K))
    execution: GraspSettings = field(default_factory=GraspSettings)
    max_approach_up: float = MAX_APPROACH_UP
    max_back_off_m: float | None = MAX_BACK_OFF_M
    centre_sigma_m: float | None = CENTRE_SIGMA_M
    upright_deg: float | None = UPRIGHT_DEG
    centre_jaws: bool = CENTRE_JAWS
    contact_mu: float | None = CONTACT_MU
    max_lever_m: float | None = MAX_LEVER_M

    def __post_init__(self) -> None:
        for name in ("max_back_off_m", "centre_sigma_m", "upright_deg", "contact_mu",
                     "max_lever_m"):
            value = getattr(self, name)
            if value is not None and not value >= 0:
                raise ValueError(f"{self.name}: {name} must be None or >= 0, got {value}")
        self.net.eval()

    def prior_order(self, candidates: list[LiftedGrasp], cloud: np.ndarray) -> list[LiftedGrasp]:
        """A view's lifted grasps in the order they are tried (the centre prior, above)."""
        if not self.centre_sigma_m or not candidates:
            return candidates
        centre = np.asarray(cloud, dtype=np.float64)[:, :2].mean(axis=0)
        d = np.array([np.linalg.norm(c.position[:2] - centre) for c in candidates])
        score = np.array([c.grasp.quality for c in candidates]) * np.exp(
            -0.5 * (d / self.centre_sigma_m) ** 2)
        return [candidates[i] for i in np.argsort(-score, kind="stable")]

    def pass_of(self, c: LiftedGrasp, cloud: np.ndarray, gripper: Gripper) -> int:
        """Which pass tries a lifted grasp: 0 within ``max_back_off_m`` with a steady hold (its
        contacts in the friction cone, ``contact_mu``, and gravity's arm about its jaws at most
        ``max_lever_m``), 1 within but not, 2 beyond with, 3 beyond without."""
        beyond = self.max_back_off_m is not None and c.back_off_m > self.max_back_off_m
        square = self.contact_mu is None or contacts_antipodal(
            cloud, c.position, c.grasp.quaternion, gripper.geometry, self.contact_mu)
        steady = square and (self.max_lever_m is None or gravity_lever(
            cloud, c.position, c.grasp.quaternion) <= self.max_lever_m)
        return 2 * beyond + (not steady)

    def first_feasible(self, world: World, gripper: Gripper, body: int, batch: ViewBatch,
                       order: list[int], cloud: np.ndarray, keep: np.ndarray | None = None,
                       skip: Skip | None = None) -> tuple[int, FeasibleGrasp] | None:
        """The first feasible grasp over the views ``order`` (indices into ``batch``), each
        view's grasps in order of quality (with the centre prior), in four passes over every
        view (``pass_of``): grasps within ``max_back_off_m`` whose contacts lie in the friction
        cone first, then those within whose contacts do not, then the same beyond the back-off
        limit; as (view index, grasp) or None; grasps ``skip`` names are passed over. Each
        view is lifted once."""
        lifted: dict[int, tuple[list[tuple[LiftedGrasp, int]], np.ndarray]] = {}
        for attempt_pass in range(4):
            for index in order:
                if index not in lifted:
                    grasps, quality = lift_view_grasps(self.net, self.decode, self.execution,
                                                       world, gripper, batch, index, cloud, keep,
                                                       self.upright_deg, self.centre_jaws)
                    lifted[index] = ([(c, self.pass_of(c, cloud, gripper))
                                      for c in self.prior_order(grasps, cloud)], quality)
                candidates, quality = lifted[index]
                for c, tried_in in candidates:
                    if tried_in != attempt_pass or (
                            skip is not None and skip(c.position, c.grasp.quaternion)):
                        continue
                    if placement_check(world.client, gripper, c.position, c.grasp.quaternion,
                                       c.grasp.width, body, self.execution, self.max_approach_up,
                                       cloud) is None:
                        return index, FeasibleGrasp(c.image, c.position, c.grasp, quality)
        return None


@dataclass
class ViewGraspMethod(NetworkGraspMethod):
    """The grasp network on an object's grasp views (``ours`` and its view ablations).

    views: "entropy" (falling viewpoint entropy), "random" (a random order), "steepest" (the
    most downward approach first, ties by entropy) or "topdown" (one world top-down view).
    """

    setup: ViewpointSetup = field(default_factory=OrthographicSetup)
    views: str = "entropy"

    def __post_init__(self) -> None:
        if self.views not in VIEW_ORDERS:
            raise ValueError(f"{self.name}: views must be one of {VIEW_ORDERS}, "
                             f"got {self.views!r}")
        super().__post_init__()

    def rotations(self, frame_axes: np.ndarray) -> tuple[np.ndarray, list[bool], str]:
        """Camera rotations (V, 3, 3) in the object frame, whether each was flipped to face free
        space, and the setup name recorded with the view."""
        if self.views == "topdown":
            down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
            return (frame_axes.T @ down)[None], [False], "topdown"
        rotations = np.array(camera_rotations(self.setup))
        flipped = []
        for i, rotation in enumerate(rotations):
            rises = (frame_axes @ rotation[:, 2])[2] > self.max_approach_up
            if rises:
                rotations[i] = rotation @ FLIP
            flipped.append(bool(rises))
        return rotations, flipped, self.setup.name

    def view_order(self, batch: ViewBatch, rng: np.random.Generator) -> np.ndarray:
        """Indices of the batch's views in the order they are tried."""
        if self.views == "random":
            return rng.permutation(batch.view_count)
        order = rank_views(batch.depth)
        if self.views == "steepest":  # world z of each view's approach, lowest first
            order = order[np.argsort(batch.cam_to_world[order, 2, 2], kind="stable")]
        return order

    def decide(self, world: World, gripper: Gripper, body: int, cloud: ObjectCloud,
               rng: np.random.Generator, skip: Skip | None = None) -> GraspDecision | None:
        start = time.perf_counter()
        try:
            frame = local_reference_frame(np.asarray(cloud.points, dtype=np.float64))
        except CloudError:
            return None
        rotations, flipped, setup_name = self.rotations(frame.axes)
        batch = grasp_views(cloud.points, frame, rotations, self.projection)
        found = self.first_feasible(world, gripper, body, batch,
                                    self.view_order(batch, rng).tolist(), cloud.points,
                                    skip=skip)
        if found is None:
            return None
        index, grasp = found
        key = f"{index}{'-flipped' if flipped[index] else ''}"
        return _decision(grasp, {"setup": setup_name, "index": int(index), "key": key,
                                 "down": _down_list(batch, index)}, batch.depth[index], start)


def _down_list(batch: ViewBatch, index: int) -> list[float]:
    """World down in view ``index``'s camera frame, as the attempt event records it."""
    return [round(float(x), 6) for x in view_down(batch.cam_to_world[index])]


@dataclass(frozen=True)
class LiftedGrasp:
    """A decoded grasp lifted to the world: image grasp (pixels), the pads' position (3,)
    metres, the world grasp (its width the opening the observed cloud needs) and how far the
    table backed it off along its approach (metres)."""

    image: Grasp2D
    position: np.ndarray
    grasp: Grasp6D
    back_off_m: float


class FeasibleGrasp(NamedTuple):
    """A network method's chosen grasp with the Q map (k, k) of its view."""

    image: Grasp2D
    position: np.ndarray
    grasp: Grasp6D
    quality_map: np.ndarray


def lift_view_grasps(net: GraspNet, decode: DecodeSettings, execution: GraspSettings,
                     world: World, gripper: Gripper, batch: ViewBatch, index: int,
                     cloud: np.ndarray, keep: np.ndarray | None = None,
                     upright_deg: float | None = None,
                     centre_jaws: bool = False) -> tuple[list[LiftedGrasp], np.ndarray]:
    """The network's decoded grasps of view ``index`` in order of quality, lifted to the world
    (nearest visible surface, ``execution.grasp_depth_m`` further along the approach), turned
    to approach straight down about that point where their approach is within ``upright_deg``
    of it (None: as the view has it; ``mvlab.grasp.representation.upright``), centred on the
    target's observed cloud (N, 3) along the closing axis where ``centre_jaws``
    (``mvlab.sim.feasibility.centred_jaws``), opened at least as wide as that cloud needs and
    backed off the table only as far as that opening needs; with the view's Q map (k, k).
    ``keep`` (k, k) bool: pixels where grasps may lie (None: all)."""
    maps, _ = predict_grasp_maps(net, batch.depth[index : index + 1],
                                 view_down(batch.cam_to_world[index : index + 1]))
    view_maps = maps[0] if keep is None else replace(maps[0], quality=maps[0].quality * keep)
    depth_m = metric_depth_image(batch.depth[index],
                                 lambda d: batch.camera_depth_m(index, d))
    geometry = gripper.geometry
    lifted = []
    for g in decode_grasps(view_maps, net.config.max_width_px, decode):
        world_grasp = grasp_to_world(g, batch.cam_to_world[index], batch.pixel_size_m,
                                     depth_m)
        if not world_grasp.is_valid:
            continue
        rotation = Rotation.from_quat(world_grasp.quaternion).as_matrix()
        deep = world_grasp.position + execution.grasp_depth_m * rotation[:, 2]
        if upright_deg is not None:
            rotation = upright(rotation, upright_deg)
            world_grasp = replace(world_grasp,
                                  quaternion=Rotation.from_matrix(rotation).as_quat())
        if centre_jaws:
            deep, _ = centred_jaws(cloud, deep, world_grasp.quaternion, geometry)
        # a predicted width can fall short of what the observed cloud needs
        width = max(world_grasp.width,
                    clearing_width(cloud, deep, world_grasp.quaternion, geometry))
        opening = geometry.clamp_width(width + execution.width_margin_m)
        position = clear_of_floor(deep, rotation[None], geometry, world.table_top_z,
                                  opening_m=opening)[0]
        width = max(width, clearing_width(cloud, position, world_grasp.quaternion, geometry))
        lifted.append(LiftedGrasp(g, position, replace(world_grasp, width=width),
                                  float(np.linalg.norm(position - deep))))
    return lifted, view_maps.quality


def _decision(found: FeasibleGrasp, view: dict, view_depth: np.ndarray,
              start: float) -> GraspDecision:
    g, position, world_grasp, quality_map = found
    return GraspDecision(
        position=position, orientation=world_grasp.quaternion,
        width_m=float(world_grasp.width), quality=float(world_grasp.quality), view=view,
        image_grasp={"u": g.u, "v": g.v, "angle": g.angle, "width": g.width},
        seconds=time.perf_counter() - start, view_depth=np.asarray(view_depth, np.float32),
        quality_map=np.asarray(quality_map, np.float32))


@dataclass
class SceneGraspMethod(NetworkGraspMethod):
    """``scene_topdown``: the grasp network (its own checkpoint, trained on scene views) on one
    top-down view of the whole scene around the target (``mvlab.views.scene``: every object
    the camera sees, the neighbours included, centred on the target's centroid); decoded grasps
    tried in order of quality until one is feasible, as for ``ours``. Grasps are decoded on the
    target's pixels only (its own cloud's footprint in the view), as a scene-level method that
    is given the target's segment picks it: elsewhere the map's peaks belong to the neighbours.

    The neighbours come from a fresh render of the fixed camera (depth noise from the method's
    generator), segmented by mask; the target's cloud is the one the method is given.
    """

    def decide(self, world: World, gripper: Gripper, body: int, cloud: ObjectCloud,
               rng: np.random.Generator, skip: Skip | None = None) -> GraspDecision | None:
        start = time.perf_counter()
        others = segment_by_mask(world.render(rng), sorted(set(world.objects) - {body}))
        points = np.concatenate([cloud.points, *(c.points for c in others.values())])
        try:
            batch = scene_topdown_view(points, cloud.centroid, self.projection)
            target = scene_topdown_view(cloud.points, cloud.centroid, self.projection)
        except CloudError:
            return None
        found = self.first_feasible(world, gripper, body, batch, [0], cloud.points,
                                    keep=target.depth[0] > 0, skip=skip)
        if found is None:
            return None
        return _decision(found[1], {"setup": self.name, "index": 0, "key": "scene",
                                    "down": _down_list(batch, 0)}, batch.depth[0], start)


@dataclass
class AntipodalMethod:
    """Analytic antipodal grasps on the object cloud (no learning), tried best first with the
    same opening rule and feasibility check as the network methods; max_tries caps how many
    (None: every candidate, as GPD / Dex-Net rank all theirs; on isolated YCB, 3 placements
    per object, 20 tries left 11 of 59 attempts without a feasible grasp, every candidate 5 of
    55); sampler: ``antipodal_grasps`` (top-down) or ``antipodal_3d_grasps``."""

    name: str = "antipodal"
    settings: AntipodalSettings = field(default_factory=AntipodalSettings)
    sampler: Callable = antipodal_grasps
    execution: GraspSettings = field(default_factory=GraspSettings)
    max_approach_up: float = MAX_APPROACH_UP
    max_tries: int | None = None

    def decide(self, world: World, gripper: Gripper, body: int, cloud: ObjectCloud,
               rng: np.random.Generator, skip: Skip | None = None) -> GraspDecision | None:
        start = time.perf_counter()
        geometry = gripper.geometry
        grasps = self.sampler(cloud.points, geometry.stroke_m, world.table_top_z,
                              geometry.fingertip_z_m, rng, self.settings)
        for grasp in grasps[: self.max_tries]:  # [:None] is every candidate
            orientation = Rotation.from_matrix(grasp.rotation).as_quat(canonical=True)
            if skip is not None and skip(grasp.centre, orientation):
                continue
            width = max(grasp.width, clearing_width(cloud.points, grasp.centre, orientation,
                                                    geometry))
            if placement_check(world.client, gripper, grasp.centre, orientation, width,
                               body, self.execution, self.max_approach_up,
                               cloud.points) is not None:
                continue
            return GraspDecision(
                position=grasp.centre, orientation=orientation, width_m=width,
                quality=grasp.quality, view={"setup": "none", "index": None, "key": None},
                image_grasp=None, seconds=time.perf_counter() - start)
        return None


def make_method(name: str, *, net: GraspNet | None = None, setup: ViewpointSetup | None = None,
                projection: ProjectionSettings | None = None,
                decode: DecodeSettings | None = None, execution: GraspSettings | None = None,
                max_approach_up: float = MAX_APPROACH_UP,
                antipodal: AntipodalSettings | None = None,
                max_back_off_m: float | None = MAX_BACK_OFF_M,
                centre_sigma_m: float | None = CENTRE_SIGMA_M,
                upright_deg: float | None = UPRIGHT_DEG,
                centre_jaws: bool = CENTRE_JAWS,
                contact_mu: float | None = CONTACT_MU,
                max_lever_m: float | None = MAX_LEVER_M) -> GraspMethod:
    """ours | ours_topdown | ours_random | antipodal | antipodal_3d | scene_topdown (see the
    module docstring).

    The network methods need ``net`` (for scene_topdown the scene-view network); setup /
    projection / decode default to the orthographic setup, the default projection and
    DecodeSettings(top_k=TOP_K); execution is the GraspSettings
    the picker executes with (its width margin and pre-grasp distance shape the check);
    max_back_off_m / centre_sigma_m / upright_deg / centre_jaws / contact_mu / max_lever_m: the
    network methods' back-off limit, centre prior, upright turn, jaw centring, contact check and
    lever limit (``NetworkGraspMethod``).
    """
    execution = execution or GraspSettings()
    if name in ANALYTIC:
        sampler = antipodal_grasps if name == "antipodal" else antipodal_3d_grasps
        return AntipodalMethod(name=name, settings=antipodal or AntipodalSettings(),
                               sampler=sampler, execution=execution,
                               max_approach_up=max_approach_up)
    views = {"ours": "entropy", "ours_topdown": "topdown", "ours_random": "random",
             "ours_steepest": "steepest"}
    if name not in METHODS:
        raise ValueError(f"unknown grasp method {name!r}; choose one of {METHODS}")
    if net is None:
        raise ValueError(f"grasp method {name!r} needs the grasp network (net=...)")
    if name == "scene_topdown":
        return SceneGraspMethod(name=name, net=net,
                                projection=projection or ProjectionSettings(),
                                decode=decode or DecodeSettings(top_k=TOP_K), execution=execution,
                                max_approach_up=max_approach_up, max_back_off_m=max_back_off_m,
                                centre_sigma_m=centre_sigma_m, upright_deg=upright_deg,
                                centre_jaws=centre_jaws, contact_mu=contact_mu,
                                max_lever_m=max_lever_m)
    return ViewGraspMethod(
        name=name, net=net, setup=setup or OrthographicSetup(), views=views[name],
        projection=projection or ProjectionSettings(),
        decode=decode or DecodeSettings(top_k=TOP_K), execution=execution,
        max_approach_up=max_approach_up, max_back_off_m=max_back_off_m,
        centre_sigma_m=centre_sigma_m, upright_deg=upright_deg, centre_jaws=centre_jaws,
        contact_mu=contact_mu, max_lever_m=max_lever_m)
