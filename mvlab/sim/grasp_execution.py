"""Executing one 6-DoF grasp in pybullet: approach, close, lift, carry to the basket, release.

A grasp counts as a success when the object ends inside the basket: the simulated pick-and-place
that labels synthesised grasps (paper, Sec. V-A) and scores predicted ones (Sec. V-D). The
gripper is parked again after every attempt so attempts do not affect each other; the function
draws no random numbers, so the same world state and inputs give the same result.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import pybullet as p

from mvlab.bounds import require_non_negative, require_positive
from mvlab.sim.gripper import Gripper

# Steps the fingers get to start moving before a stall (speed below the threshold) ends closing.
MIN_CLOSE_STEPS = 5


class GraspFailure(StrEnum):
    """Why a grasp attempt failed (the values are the recorded reason strings)."""

    COLLISION_ON_APPROACH = "collision_on_approach"
    NOTHING_GRASPED = "nothing_grasped"
    SLIPPED_DURING_TRANSPORT = "slipped_during_transport"
    MISSED_BASKET = "missed_basket"


@dataclass(frozen=True)
class BasketRegion:
    """The basket's inner volume as a world-frame axis-aligned box (metres).

    aabb_min: (x, y, z) of the inner floor's corner; aabb_max: (x, y, z) of the opposite rim corner.
    """

    aabb_min: tuple[float, float, float]
    aabb_max: tuple[float, float, float]

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.aabb_min, float), np.asarray(self.aabb_max, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite([lo, hi])):
            raise ValueError(f"BasketRegion: aabb_min/aabb_max must be 3 finite metres: {self}")
        if np.any(hi <= lo):
            raise ValueError(f"BasketRegion: aabb_max must exceed aabb_min on every axis: {self}")

    def contains(self, object_min: np.ndarray, object_max: np.ndarray) -> bool:
        """Whether an object, given by its world AABB (metres), lies in the basket.

        The AABB centre must lie above the inner footprint and above the floor, and the AABB's
        bottom below the rim: tall objects standing in the basket count, objects beside it or
        resting on top of it do not. The AABB is used instead of the base position because a
        model's inertial origin (pybullet's "position") may lie outside the object, and its
        centre rather than its bottom because mesh AABBs include collision margins (centimetres).
        """
        lo, hi = np.asarray(object_min, float), np.asarray(object_max, float)
        centre = (lo + hi) / 2
        in_footprint = np.all(centre[:2] >= self.aabb_min[:2]) and np.all(
            centre[:2] <= self.aabb_max[:2])
        return bool(in_footprint and centre[2] >= self.aabb_min[2] and lo[2] <= self.aabb_max[2])

    @classmethod
    def from_aabb(cls, aabb: np.ndarray) -> BasketRegion:
        """Region from a (2, 3) array of [min corner, max corner] in metres."""
        box = np.asarray(aabb, dtype=float)
        if box.shape != (2, 3):
            raise ValueError(f"BasketRegion.from_aabb: expected a (2, 3) AABB, got {box.shape}")
        return cls(tuple(box[0].tolist()), tuple(box[1].tolist()))

    @property
    def drop_xy(self) -> np.ndarray:
        """World (x, y) in metres above which objects are released: the basket's centre."""
        return (np.asarray(self.aabb_min[:2]) + np.asarray(self.aabb_max[:2])) / 2

    @property
    def rim_z(self) -> float:
        """World Z of the basket's rim in metres."""
        return float(self.aabb_max[2])


@dataclass(frozen=True)
class GraspSettings:
    """Motion and force parameters of a grasp attempt (metres, seconds, newtons).

    Closing ends after close_time_s or once the fingers move slower than close_stall_speed_m_s;
    settling after release ends after settle_time_s or once the object, no longer touching the
    gripper, rests on something slower than settle_speed_m_s (checked every
    hold_check_interval_steps, which also paces the checks that the object is still held).
    grasp_depth_m: how far past the nearest visible surface, along the approach, a grasp from a
    view puts the pads' centre (callers turning view grasps into poses read it; the execution
    itself goes to the pose it is given). 3 cm: lift tests of analytically valid labels on
    isolated objects succeed 46/46 at 3 cm, 58/59 at 1 and 2 cm, 45/46 at 0 cm
    (``bench/grasp_labelling.py``).
    """

    grasp_depth_m: float = 0.03
    width_margin_m: float = 0.02
    pregrasp_distance_m: float = 0.10
    approach_speed_m_s: float = 0.25
    grip_force_n: float = 40.0
    close_time_s: float = 0.4
    close_stall_speed_m_s: float = 0.001
    lift_height_m: float = 0.10
    transport_speed_m_s: float = 0.6
    drop_clearance_m: float = 0.04
    settle_time_s: float = 1.0
    settle_speed_m_s: float = 0.02
    hold_check_interval_steps: int = 8

    def __post_init__(self) -> None:
        require_positive(self, "pregrasp_distance_m", "approach_speed_m_s", "grip_force_n",
                         "close_time_s", "transport_speed_m_s", "settle_time_s",
                         "settle_speed_m_s")
        require_non_negative(self, "grasp_depth_m", "width_margin_m", "lift_height_m",
                             "drop_clearance_m")
        if self.hold_check_interval_steps < 1:
            raise ValueError("GraspSettings.hold_check_interval_steps must be >= 1, "
                             f"got {self.hold_check_interval_steps}")


@dataclass(frozen=True)
class PickSettings:
    """How a pick closes on the object and carries it into the basket, beyond ``GraspSettings``
    (kept apart: the grasp labels' lift tests close unlimited and do not carry, and their
    settings, hashed, stay as they were).

    close_speed_m_s: each finger's top speed while closing (metres per second; None: as fast
    as the grip force drives it, about 1.7 m/s). 0.125: the Robotiq 2F-140 closes at 30-250
    mm/s, both fingers together. Once the fingers stall the limit is lifted, so they keep up
    with an object that shifts in the pads (held to the limit, a finger lags behind it and the
    grip is lost). A finger at 1.7 m/s throws what it strikes: in clutter, neighbours of the
    target flew off the table (grasp_eval clutter seed 1 round 7).
    steady_s: above the basket, the most seconds the held object gets to stop swinging in the
    pads (its speed below ``GraspSettings.settle_speed_m_s``) before its centre is seen again
    and brought over the release point, then released (0: released on arrival; a long object
    held off its centre swings during the carry, and its centre is then not where the carry
    put it).
    """

    close_speed_m_s: float | None = 0.125
    steady_s: float = 1.0

    def __post_init__(self) -> None:
        require_non_negative(self, "steady_s")
        if self.close_speed_m_s is not None:
            require_positive(self, "close_speed_m_s")


@dataclass(frozen=True)
class GraspResult:
    """Outcome of one attempt.

    success: the object ended inside the basket (released there, or dropped by the gripper after
    the lift and fallen in: the paper counts what is in the basket at the end). reason: a
    GraspFailure value, None on success. object_position: the centre of the object's final
    world AABB (metres). sim_time_s: simulated seconds the attempt used. open_width_m: the
    opening the gripper approached with (after the margin and clamping to the stroke). lifted:
    execute_grasp held the object at the top of its lift (lift_height_m, 10 cm: VGN's rule).
    """

    success: bool
    reason: str | None
    object_position: tuple[float, float, float]
    sim_time_s: float
    open_width_m: float
    lifted: bool = False


class Clock:
    """Steps one pybullet client and counts the simulated time."""

    def __init__(self, client: int) -> None:
        self.client = client
        self.dt = float(p.getPhysicsEngineParameters(physicsClientId=client)["fixedTimeStep"])
        self.steps = 0

    def step(self) -> None:
        p.stepSimulation(physicsClientId=self.client)
        self.steps += 1

    def n_steps(self, duration_s: float) -> int:
        return max(1, int(np.ceil(duration_s / self.dt)))


def min_jerk_path(start: np.ndarray, end: np.ndarray, speed_m_s: float,
                  clock: Clock) -> np.ndarray:
    """Positions (K, 3), one per step, from start to end with a minimum-jerk time profile."""
    distance = float(np.linalg.norm(end - start))
    # A minimum-jerk profile peaks at 1.875x its mean speed; size the duration on the mean.
    k = clock.n_steps(distance / speed_m_s)
    s = np.arange(1, k + 1) / k
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    return start + blend[:, None] * (end - start)


def _validate_pose(position: np.ndarray, orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pos = np.asarray(position, dtype=float)
    orn = np.asarray(orientation, dtype=float)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise ValueError(f"grasp position must be 3 finite metres, got {position}")
    norm = np.linalg.norm(orn) if orn.shape == (4,) else 0.0
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"grasp orientation must be a nonzero quaternion [x, y, z, w], "
                         f"got {orientation}")
    return pos, orn / norm


def object_aabb(client: int, object_id: int) -> tuple[np.ndarray, np.ndarray]:
    """World AABB (min, max corners, metres) over all links of a body."""
    n_links = p.getNumJoints(object_id, physicsClientId=client)
    boxes = np.array([p.getAABB(object_id, link, physicsClientId=client)
                      for link in range(-1, n_links)])
    return boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)


def execute_grasp(client: int, gripper: Gripper, position: np.ndarray, orientation: np.ndarray,
                  width_m: float, object_id: int, basket: BasketRegion,
                  settings: GraspSettings | None = None, clear_z: float | None = None,
                  pick: PickSettings | None = None, fill_z: float | None = None,
                  drop_xy: np.ndarray | None = None) -> GraspResult:
    """Attempt a grasp at a grasp-frame pose (metres, quaternion [x, y, z, w]) and opening.

    Opens to width_m + margin (clamped to the stroke), starts pregrasp_distance_m back along the
    approach axis, approaches along +Z aborting on contact with anything but the target, closes
    with the force limit, lifts, carries the held object's centre above the release point and
    releases it. The carry goes high enough that the held object and the gripper pass
    drop_clearance_m over the basket's rim and over clear_z (world z, metres: the top of
    whatever else stands on the table; None: the rim only), then comes down above the basket
    to drop_clearance_m over its rim, or over fill_z (world z, metres: the top of what already
    lies in the basket there), to release the object's centre over drop_xy (world xy, metres;
    None: the basket's centre; ``PickSettings``: default ones when None).
    """
    settings = settings or GraspSettings()
    pick = pick or PickSettings()
    pos, orn = _validate_pose(position, orientation)
    if not np.isfinite(width_m) or width_m < 0:
        raise ValueError(f"grasp width_m must be finite and >= 0 metres, got {width_m}")
    if gripper.client != client or not gripper.exists():
        raise RuntimeError(f"gripper body {gripper.body_id} is not in pybullet client {client} "
                           "(was the simulation reset?); create a new Gripper")
    open_width = gripper.geometry.clamp_width(width_m + settings.width_margin_m)
    clock = Clock(client)
    progress = {"lifted": False}
    try:
        reason = _run_attempt(clock, gripper, pos, orn, open_width, object_id, basket, settings,
                              pick, progress, clear_z, fill_z,
                              basket.drop_xy if drop_xy is None else np.asarray(drop_xy, float))
    finally:
        gripper.park()
    final = np.mean(object_aabb(client, object_id), axis=0)
    return GraspResult(success=reason is None, reason=None if reason is None else str(reason),
                       object_position=tuple(float(v) for v in final),
                       sim_time_s=clock.steps * clock.dt, open_width_m=open_width,
                       lifted=progress["lifted"])


def _run_attempt(clock: Clock, gripper: Gripper, pos: np.ndarray, orn: np.ndarray,
                 open_width: float, object_id: int, basket: BasketRegion,
                 settings: GraspSettings, pick: PickSettings, progress: dict,
                 clear_z: float | None, fill_z: float | None, drop_xy: np.ndarray
                 ) -> GraspFailure | None:
    """Run the attempt's phases; the failure, None on success; progress["lifted"] is set
    once the object is held at the top of the lift."""
    client = clock.client
    approach = np.array(p.getMatrixFromQuaternion(orn.tolist())).reshape(3, 3)[:, 2]
    pregrasp = pos - settings.pregrasp_distance_m * approach

    gripper.teleport(pregrasp, orn, open_width)
    p.performCollisionDetection(physicsClientId=client)
    if gripper.bodies_in_contact() - {object_id}:
        return GraspFailure.COLLISION_ON_APPROACH
    for target in min_jerk_path(pregrasp, pos, settings.approach_speed_m_s, clock):
        gripper.move_to(target, orn)
        clock.step()
        if gripper.bodies_in_contact() - {object_id}:
            return GraspFailure.COLLISION_ON_APPROACH

    if not _close(clock, gripper, object_id, settings, pick.close_speed_m_s):
        return GraspFailure.NOTHING_GRASPED

    lift_top = pos + np.array([0.0, 0.0, settings.lift_height_m])
    if not _carry(clock, gripper, pos, lift_top, orn, object_id, settings):
        return GraspFailure.SLIPPED_DURING_TRANSPORT
    progress["lifted"] = True
    hang = lift_top[2] - min(gripper.lowest_point_z(), object_aabb(client, object_id)[0][2])
    floor_z = basket.rim_z if fill_z is None else max(basket.rim_z, fill_z)
    release_z = max(lift_top[2], floor_z + settings.drop_clearance_m + hang)
    carry_z = release_z if clear_z is None else max(
        release_z, clear_z + settings.drop_clearance_m + hang)
    above_lift = np.array([lift_top[0], lift_top[1], carry_z])
    above_basket = np.array([*(drop_xy - held_offset_xy(client, object_id, lift_top)),
                             carry_z])
    release = np.array([above_basket[0], above_basket[1], release_z])
    for a, b in ((lift_top, above_lift), (above_lift, above_basket), (above_basket, release)):
        if not _carry(clock, gripper, a, b, orn, object_id, settings):
            return _dropped(clock, gripper, object_id, basket, settings)
    if pick.steady_s > 0:
        if not _steady(clock, gripper, object_id, settings, pick.steady_s):
            return _dropped(clock, gripper, object_id, basket, settings)
        centre_xy = np.mean(object_aabb(client, object_id), axis=0)[:2]
        over_centre = release + np.array([*(drop_xy - centre_xy), 0.0])
        if not _carry(clock, gripper, release, over_centre, orn, object_id, settings):
            return _dropped(clock, gripper, object_id, basket, settings)

    gripper.command_width(gripper.geometry.stroke_m, settings.grip_force_n)
    _come_to_rest(clock, gripper, object_id, settings)
    in_basket = basket.contains(*object_aabb(client, object_id))
    return None if in_basket else GraspFailure.MISSED_BASKET


def _dropped(clock: Clock, gripper: Gripper, object_id: int, basket: BasketRegion,
             settings: GraspSettings) -> GraspFailure | None:
    """An object the gripper lost after the lift: where it comes to rest decides, as for a
    released one (one that slips above the basket falls into it: the task is done)."""
    _come_to_rest(clock, gripper, object_id, settings)
    in_basket = basket.contains(*object_aabb(clock.client, object_id))
    return None if in_basket else GraspFailure.SLIPPED_DURING_TRANSPORT


def _come_to_rest(clock: Clock, gripper: Gripper, object_id: int,
                  settings: GraspSettings) -> None:
    """Step for at most settle_time_s, until the object rests off the gripper (``_settled``)."""
    for i in range(clock.n_steps(settings.settle_time_s)):
        clock.step()
        if i % settings.hold_check_interval_steps == 0 and _settled(gripper, object_id, settings):
            break


def held_offset_xy(client: int, object_id: int, grasp_position: np.ndarray) -> np.ndarray:
    """World xy (2,) metres from the grasp position to the held object's centre (its AABB's),
    as the robot sees the object in its hand at the top of the lift: the carry puts the object's
    centre, not the hand, above the basket's centre, so an object held near one end lands in the
    basket too (a 24 x 20 cm basket misses objects held more than 10-12 cm off their centre)."""
    return np.mean(object_aabb(client, object_id), axis=0)[:2] - np.asarray(grasp_position)[:2]


def _close(clock: Clock, gripper: Gripper, object_id: int, settings: GraspSettings,
           speed_m_s: float | None = None) -> bool:
    """Close with the force limit (and at most speed_m_s per finger: close_time_s is then
    extended by the time the fingers need to travel the opening at that speed) until the
    fingers stall, then hold with the force limit alone; whether both touch the object."""
    gripper.command_width(0.0, settings.grip_force_n, speed_m_s)
    travel_s = 0.0 if speed_m_s is None else gripper.width() / 2 / speed_m_s
    for i in range(clock.n_steps(settings.close_time_s + travel_s)):
        clock.step()
        if i >= MIN_CLOSE_STEPS and gripper.finger_speed() < settings.close_stall_speed_m_s:
            break
    if speed_m_s is not None:
        gripper.command_width(0.0, settings.grip_force_n)
    return all(gripper.fingers_touching(object_id))


def _carry(clock: Clock, gripper: Gripper, start: np.ndarray, end: np.ndarray, orn: np.ndarray,
           object_id: int, settings: GraspSettings) -> bool:
    """Move the closed gripper from start to end; False as soon as the object is dropped."""
    if np.allclose(start, end):
        return True
    for i, target in enumerate(min_jerk_path(start, end, settings.transport_speed_m_s, clock)):
        gripper.move_to(target, orn)
        clock.step()
        if i % settings.hold_check_interval_steps == 0 and not gripper.touching(object_id):
            return False
    return gripper.touching(object_id)


def _steady(clock: Clock, gripper: Gripper, object_id: int, settings: GraspSettings,
            most_s: float) -> bool:
    """Hold the gripper still for at most most_s seconds, until the held object moves slower
    than settle_speed_m_s; False as soon as it is dropped."""
    for i in range(clock.n_steps(most_s)):
        clock.step()
        if i % settings.hold_check_interval_steps == 0:
            if not gripper.touching(object_id):
                return False
            linear, _ = p.getBaseVelocity(object_id, physicsClientId=clock.client)
            if i > 0 and float(np.linalg.norm(linear)) < settings.settle_speed_m_s:
                break
    return gripper.touching(object_id)


def _settled(gripper: Gripper, object_id: int, settings: GraspSettings) -> bool:
    """Whether the released object rests on something other than the gripper."""
    client = gripper.client
    if gripper.touching(object_id):
        return False
    supports = {c[2] for c in p.getContactPoints(bodyA=object_id, physicsClientId=client)}
    linear, _ = p.getBaseVelocity(object_id, physicsClientId=client)
    return bool(supports) and float(np.linalg.norm(linear)) < settings.settle_speed_m_s


@dataclass(frozen=True)
class LiftSettings:
    """The cheap verification of a grasp (metres, seconds): placed open at the pose, close, lift
    lift_height_m straight up, shake shake_m along world x and back, hold hold_time_s.
    Success: both fingers still touch the object and it hangs at least half the lift above where
    it started. Skipping the approach (the analytic test sweeps it) and the basket carry makes it
    about a fifth of a pick-and-place's simulated time."""

    lift_height_m: float = 0.10
    shake_m: float = 0.03
    hold_time_s: float = 0.05

    def __post_init__(self) -> None:
        require_positive(self, "lift_height_m", "shake_m", "hold_time_s")


def lift_test(client: int, gripper: Gripper, position: np.ndarray, orientation: np.ndarray,
              width_m: float, object_id: int, settings: GraspSettings | None = None,
              lift: LiftSettings | None = None) -> GraspResult:
    """Verify a grasp by closing at the pose (opened to width_m + margin), lifting and shaking.

    Fails with collision_on_approach when the opened gripper at the pose touches anything,
    nothing_grasped when a finger does not touch the object after closing, and
    slipped_during_transport when it is lost while lifting, shaking or holding. The gripper is
    parked afterwards; no random numbers are drawn.
    """
    settings = settings or GraspSettings()
    lift = lift or LiftSettings()
    pos, orn = _validate_pose(position, orientation)
    if not np.isfinite(width_m) or width_m < 0:
        raise ValueError(f"grasp width_m must be finite and >= 0 metres, got {width_m}")
    open_width = gripper.geometry.clamp_width(width_m + settings.width_margin_m)
    clock = Clock(client)
    try:
        reason = _run_lift(clock, gripper, pos, orn, open_width, object_id, settings, lift)
    finally:
        gripper.park()
    final = np.mean(object_aabb(client, object_id), axis=0)
    return GraspResult(success=reason is None, reason=None if reason is None else str(reason),
                       object_position=tuple(float(v) for v in final),
                       sim_time_s=clock.steps * clock.dt, open_width_m=open_width)


def _run_lift(clock: Clock, gripper: Gripper, pos: np.ndarray, orn: np.ndarray,
              open_width: float, object_id: int, settings: GraspSettings,
              lift: LiftSettings) -> GraspFailure | None:
    client = clock.client
    gripper.teleport(pos, orn, open_width)
    p.performCollisionDetection(physicsClientId=client)
    if gripper.bodies_in_contact():
        return GraspFailure.COLLISION_ON_APPROACH
    start_z = float(object_aabb(client, object_id)[0][2])
    if not _close(clock, gripper, object_id, settings):
        return GraspFailure.NOTHING_GRASPED
    top = pos + np.array([0.0, 0.0, lift.lift_height_m])
    waypoints = [pos, top]
    waypoints += [top + np.array([lift.shake_m, 0.0, 0.0]), top]
    for start, end in zip(waypoints[:-1], waypoints[1:], strict=True):
        if not _carry(clock, gripper, start, end, orn, object_id, settings):
            return GraspFailure.SLIPPED_DURING_TRANSPORT
    for _ in range(clock.n_steps(lift.hold_time_s)):
        clock.step()
    held = all(gripper.fingers_touching(object_id))
    raised = object_aabb(client, object_id)[0][2] - start_z >= lift.lift_height_m / 2
    return None if held and raised else GraspFailure.SLIPPED_DURING_TRANSPORT
