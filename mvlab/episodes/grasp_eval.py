"""Grasp evaluation (paper V-D, Table III): isolated, packed, pile and clutter removal.

Protocols (a round starts from one settled scene):

* isolated: one object alone, dropped at a random orientation over +-10 cm of the workspace
  centre and settled; up to ``attempts_per_placement`` attempts; ``rounds`` placements per
  object of the set (round r places object r // rounds).
* packed (upright, not touching) / pile (dropped into a box that is then removed):
  ``crowded_objects`` objects drawn from the set, attempts until the table is clear or
  ``pile_failures`` consecutive failures (the paper's pile rule).
* clutter: ``clutter_objects`` objects over the whole workspace, two baskets; until clear or
  ``clutter_failures`` consecutive failures.

Holdable: at every attempt the target is screened where it lies (``mvlab.sim.holdable``: does
any top-down grasp on its footprint pass the analytic test on its full geometry); the attempt
records the verdict (``target_holdable``), a round's end the objects left on the table that
no such grasp could hold (``left_unholdable``), and the summary gives success and clearing
both over everything and over what could be held (a YCB cracker box lying flat is 16 cm wide
against a 14 cm stroke). Such an object is first pushed to the table's edge and grasped there
when ``make_picker`` is given slide settings (``mvlab.episodes.sliding``; the task's
``slide_to_edge``); the attempt records the slide.

Every attempt targets one visible object (the one with the fewest failed attempts, then the
highest cloud top) and places it into the basket nearer to it; an object that ends in the
basket is removed from the table. A method that finds no feasible grasp fails that attempt
(reason ``no_grasp``). Objects knocked off the table (or into a basket without a grasp) are
removed and count as not cleared. The grasps that failed on an object are handed to the picker
at its next attempts (with ``make_picker``'s retry settings, the task's ``avoid_failed``, a
method passes over those that repeat one on an object that has not moved, whatever the method;
the attempt records how many, ``avoided``).

Determinism: the scene of round r comes from a generator seeded by (seed, scenario, r) only,
never by the method, and the world is rebuilt from that SceneSpec, so every method starts round
r from the same scene; the camera noise and the method's generator of attempt a are seeded by
(seed, scenario, r, a).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from mvlab.episodes.picking import NO_GRASP, Picker, PickResult, log_grasp_view
from mvlab.grasp.retry import FailedGrasp
from mvlab.sim.grasp_execution import BasketRegion
from mvlab.sim.gripper import Gripper, GripperGeometry
from mvlab.sim.holdable import holdable
from mvlab.sim.objects import ObjectSpec
from mvlab.sim.perception import ObjectCloud, segment_by_mask
from mvlab.sim.scenes import SceneConfig, SceneSpec, build_scene, generate_scene, sample_objects
from mvlab.sim.world import World, WorldConfig

SCENARIOS = ("isolated", "packed", "pile", "clutter")
ROUND_NS = 1_000_000_000  # logical time between rounds
ATTEMPT_NS = 1_000_000  # logical time between the attempts of a round


@dataclass(frozen=True)
class EvalSettings:
    """The protocol of one scenario (see the module docstring); drop_side_m: the side of the
    square isolated objects are dropped over; scene_redraws: fresh object draws when a layout
    does not fit; record_frames: log the camera frame and object clouds at every decision."""

    scenario: str
    rounds: int
    attempts_per_placement: int = 3
    crowded_objects: int = 5
    clutter_objects: int = 15
    pile_failures: int = 3
    clutter_failures: int = 5
    drop_side_m: float = 0.20
    scene_redraws: int = 5
    record_frames: bool = True
    gripper: GripperGeometry = field(default_factory=GripperGeometry)
    world: WorldConfig = field(default_factory=WorldConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise ValueError(f"unknown grasp scenario {self.scenario!r}; choose one of "
                             f"{SCENARIOS}")
        counts = ("rounds", "attempts_per_placement", "crowded_objects", "clutter_objects",
                  "pile_failures", "clutter_failures", "scene_redraws")
        for name in counts:
            if getattr(self, name) < 1:
                raise ValueError(f"grasp evaluation: {name} must be >= 1, got "
                                 f"{getattr(self, name)}")

    @property
    def max_failures(self) -> int:
        """Consecutive failures that end a round."""
        return {"isolated": self.attempts_per_placement, "clutter": self.clutter_failures}.get(
            self.scenario, self.pile_failures)

    def round_count(self, objects: int) -> int:
        """Rounds of the scenario for a set of ``objects`` objects."""
        return self.rounds * objects if self.scenario == "isolated" else self.rounds


def scene_rng(seed: int, scenario: str, round_index: int) -> np.random.Generator:
    """The generator of round r's scene: a function of (seed, scenario, r) only."""
    return np.random.default_rng([int(seed), SCENARIOS.index(scenario), int(round_index)])


def attempt_rng(seed: int, scenario: str, round_index: int, attempt: int,
                stream: int) -> np.random.Generator:
    """Generator of one attempt's camera noise (stream 0) or method (stream 1)."""
    return np.random.default_rng([int(seed), SCENARIOS.index(scenario), int(round_index),
                                  int(attempt), int(stream)])


def round_scene(world: World, objects: Sequence[ObjectSpec], settings: EvalSettings, seed: int,
                round_index: int) -> SceneSpec:
    """The settled scene round ``round_index`` starts from (the world is left holding it)."""
    rng = scene_rng(seed, settings.scenario, round_index)
    kind, scene_config = settings.scenario, settings.scene
    if kind == "isolated":
        chosen: list[ObjectSpec] | None = [objects[round_index // settings.rounds]]
        scene_config = replace(scene_config, isolated_drop_side=settings.drop_side_m)
    error: Exception | None = None
    count = settings.clutter_objects if kind == "clutter" else settings.crowded_objects
    for _ in range(settings.scene_redraws):
        if kind != "isolated":
            chosen = sample_objects(objects, min(count, len(objects)), rng)
        try:
            scene = generate_scene(world, kind, chosen, rng, scene_config)
        except ValueError as exc:  # the layout found no free place: draw again
            error = exc
            continue
        if scene.objects:
            return scene
    raise ValueError(f"round {round_index}: no {kind} scene after {settings.scene_redraws} "
                     f"draws (scene_redraws): {error or 'every object left the table'}")


def nearest_basket(world: World, cloud: ObjectCloud) -> BasketRegion:
    """The basket whose centre is nearest (in xy) to the object cloud's centroid."""
    centre = cloud.centroid
    basket = min(world.baskets, key=lambda b: float(np.linalg.norm(
        b.inner_aabb.mean(axis=0)[:2] - centre[:2])))
    return BasketRegion.from_aabb(basket.inner_aabb)


def _off_table(world: World) -> list[int]:
    """Objects that left the table without a grasp: fallen off it or into a basket (an object
    pushed beyond the workspace but still on the table stays to be cleared)."""
    return [body for body in world.objects if not world.on_table(body)]


@dataclass(frozen=True)
class RoundResult:
    """One round: its scene, attempt events, objects placed / removed by grasps / lost, and
    those left on the table that the gripper could not hold where they lie."""

    round: int
    scene: SceneSpec
    attempts: tuple[dict, ...]
    placed: int
    removed: int
    lost: int
    left_unholdable: int = 0

    @property
    def cleared(self) -> bool:
        return self.removed == self.placed

    @property
    def cleared_holdable(self) -> bool:
        """Everything the gripper could hold was removed (what is left cannot be held)."""
        return self.removed + self.left_unholdable == self.placed

    def end_event(self, method: str, scenario: str) -> dict:
        successes = sum(a["outcome"] == "success" for a in self.attempts)
        return {"episode": self.round, "event": "end", "method": method, "scenario": scenario,
                "placed": self.placed, "removed": self.removed, "lost": self.lost,
                "cleared": self.cleared, "left_unholdable": self.left_unholdable,
                "cleared_holdable": self.cleared_holdable, "attempts": len(self.attempts),
                "successes": successes}


def attempt_event(method: str, scenario: str, round_index: int, attempt: int,
                  spec: ObjectSpec, result: PickResult, target_holdable: bool = True) -> dict:
    """The ``mvlab.GraspAttempt`` payload of one attempt (pose None: no grasp was found);
    target_holdable: the screen's verdict on the target where it lay when it was chosen."""
    d = result.decision
    return {
        "episode": round_index, "round": round_index, "attempt": attempt, "method": method,
        "scenario": scenario, "object_id": f"{round_index}:{spec.instance_id}",
        "instance": spec.instance_id, "category": spec.category,
        "view": d.view if d else {"setup": "none", "index": None, "key": None},
        "pose": {"position": d.position.tolist(), "orientation": d.orientation.tolist()}
        if d else None,
        "width_m": d.width_m if d else 0.0, "quality": d.quality if d else 0.0,
        "outcome": "success" if result.success else "failure",
        "reason": None if result.success else (result.reason or NO_GRASP),
        "lifted": bool(result.lifted), "image_grasp": d.image_grasp if d else None,
        "decision_ms": 1000.0 * d.seconds if d else None, "target_holdable": bool(target_holdable),
        "slide": result.slide, "avoided": result.avoided,
    }


def run_round(picker: Picker, method: str, objects: Sequence[ObjectSpec],
              settings: EvalSettings, seed: int, round_index: int, recorder=None,
              time_offset_ns: int = 0) -> RoundResult:
    """Round ``round_index`` of a scenario with one picker, in a fresh simulator; ``recorder``
    (a ``mvlab.record.Recorder`` or None) gets the round's scene, frames, clouds, attempts at
    logical times from ``time_offset_ns + round_index * ROUND_NS``."""
    t0 = time_offset_ns + round_index * ROUND_NS
    with World(settings.world) as world:
        spec = round_scene(world, objects, settings, seed, round_index)
        bodies = build_scene(world, spec)
        if recorder is not None:
            recorder.log_event("Episode", {"episode": round_index, "event": "start",
                                           "method": method, "scenario": settings.scenario}, t0)
            recorder.log_event("SceneSpec", {"episode": round_index, **spec.to_dict()}, t0)
        gripper = Gripper(world.client, settings.gripper)
        failures: Counter = Counter()
        failed: dict[int, list[FailedGrasp]] = {}
        attempts: list[dict] = []
        removed = lost = consecutive = 0
        while consecutive < settings.max_failures and world.objects:
            for body in _off_table(world):
                world.remove_object(body)
                lost += 1
            if not world.objects:
                break
            a = len(attempts)
            t = t0 + (a + 1) * ATTEMPT_NS
            frame = world.render(attempt_rng(seed, settings.scenario, round_index, a, 0))
            clouds = segment_by_mask(frame, sorted(world.objects))
            if not clouds:
                break
            target = min(clouds, key=lambda b: (failures[b], -float(clouds[b].points[:, 2].max()),
                                                b))
            if recorder is not None and settings.record_frames:
                _log_frame(recorder, frame, clouds, world, round_index, t)
            target_spec = world.objects[target]
            can_hold = holdable(world.client, target, settings.gripper, world.table_top_z)
            result = picker(world, gripper, target, clouds[target],
                            nearest_basket(world, clouds[target]),
                            attempt_rng(seed, settings.scenario, round_index, a, 1),
                            failed=failed.get(target, ()))
            event = attempt_event(method, settings.scenario, round_index, a, target_spec, result,
                                  can_hold)
            attempts.append(event)
            if recorder is not None:
                recorder.log_event("GraspAttempt", event, t)
                log_grasp_view(recorder, result.decision, t)
            if result.success:
                world.remove_object(target)
                removed += 1
                consecutive = 0
            else:
                failures[target] += 1
                consecutive += 1
                if result.failed is not None:
                    failed.setdefault(target, []).append(result.failed)
        off = _off_table(world)
        lost += len(off)
        unholdable = sum(not holdable(world.client, b, settings.gripper, world.table_top_z)
                         for b in world.objects if b not in off)
    out = RoundResult(round_index, spec, tuple(attempts), len(bodies), removed, lost,
                      unholdable)
    if recorder is not None:
        recorder.log_event("Episode", out.end_event(method, settings.scenario),
                           t0 + ROUND_NS - 1)
    return out


def _log_frame(recorder, frame, clouds: dict[int, ObjectCloud], world: World, round_index: int,
               t: int) -> None:
    recorder.log_transform("world", "camera", frame.cam_to_world, t)
    recorder.log_rgb(frame.rgb, t)
    recorder.log_depth(frame.depth, t)
    for body, cloud in clouds.items():
        spec = world.objects[body]
        recorder.log_object(cloud.points, cloud.colors, t,
                            object_id=f"{round_index}:{spec.instance_id}",
                            category=spec.category, instance=spec.instance_id,
                            episode=round_index)


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score 95% interval of a success proportion; (0, 1) with no trials."""
    if trials == 0:
        return 0.0, 1.0
    phat = successes / trials
    denominator = 1 + z * z / trials
    centre = (phat + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(phat * (1 - phat) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def summarize(attempts: Sequence[dict], rounds: Sequence[dict]) -> dict:
    """Figures of one method on one scenario from its attempt events and round end events
    (as recorded on /grasp/attempt and /episode): attempts, successes, success_rate with a
    Wilson 95% interval, lifted_rate, first_attempt_rate (rounds whose first attempt
    succeeded), declutter_rate (removed / placed), rounds_cleared, per-object success,
    failure reasons, ms per decision (decisions that found a grasp, edge grasps aside);
    ``holdable``: the same success rate and interval over attempts whose target the gripper
    could hold where it lay, and the rounds cleared of everything it could hold (None for
    recordings made before the screen existed); ``slides``: attempts whose target was pushed to
    the table's edge first, those grasped there and their successes."""
    n = len(attempts)
    successes = sum(a["outcome"] == "success" for a in attempts)
    lifted = sum(bool(a["lifted"]) for a in attempts)
    firsts = [a for a in attempts if a["attempt"] == 0]
    placed = sum(r["placed"] for r in rounds)
    removed = sum(r["removed"] for r in rounds)
    per_object: dict[str, dict] = {}
    for a in attempts:
        o = per_object.setdefault(a["instance"], {"attempts": 0, "successes": 0})
        o["attempts"] += 1
        o["successes"] += a["outcome"] == "success"
    for o in per_object.values():
        o["success_rate"] = o["successes"] / o["attempts"]
    ms = [a["decision_ms"] for a in attempts  # edge grasps' time is mostly their pushes'
          if a["decision_ms"] is not None and a["view"]["setup"] != "edge"]
    low, high = wilson_interval(successes, n)
    screened = all("target_holdable" in a for a in attempts) and all(
        "cleared_holdable" in r for r in rounds)
    holdable = None
    if screened:
        held = [a for a in attempts if a["target_holdable"]]
        held_ok = sum(a["outcome"] == "success" for a in held)
        holdable = {"attempts": len(held), "successes": held_ok,
                    "success_rate": held_ok / len(held) if held else None,
                    "success_ci95": list(wilson_interval(held_ok, len(held))),
                    "rounds_cleared": sum(bool(r["cleared_holdable"]) for r in rounds)}
    return {
        "rounds": len(rounds), "attempts": n, "successes": successes,
        "success_rate": successes / n if n else None, "success_ci95": [low, high],
        "lifted_rate": lifted / n if n else None,
        "first_attempt_rate": sum(a["outcome"] == "success" for a in firsts) / len(firsts)
        if firsts else None,
        "placed": placed, "removed": removed,
        "declutter_rate": removed / placed if placed else None,
        "rounds_cleared": sum(bool(r["cleared"]) for r in rounds),
        "per_object": dict(sorted(per_object.items())),
        "failure_reasons": dict(sorted(Counter(a["reason"] for a in attempts
                                               if a["outcome"] == "failure").items())),
        "ms_per_decision": float(np.mean(ms)) if ms else None,
        "holdable": holdable,
        "slides": _slides(attempts),
    }


def _slides(attempts: Sequence[dict]) -> dict:
    slid = [a for a in attempts if a.get("slide")]
    at_edge = [a for a in slid if a["slide"]["grasped_at_edge"]]
    return {"attempts": len(slid), "grasped_at_edge": len(at_edge),
            "successes": sum(a["outcome"] == "success" for a in at_edge)}
