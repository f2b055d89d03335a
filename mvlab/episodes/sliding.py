"""Slide-to-edge picking: a flat object too wide for the stroke is pushed over the table's edge
and pinched there (``mvlab.grasp.edge`` has the geometry, ``mvlab.sim.pushing`` the push).

The same for every grasp method: the picker runs it before the method decides, on the object's
observed cloud, so methods compared on the same scenes meet such objects alike. Closed loop: a
push, the scene left to settle, a fresh camera frame, until the object overhangs enough or
``EdgeSettings.max_pushes`` pushes are spent (then the method decides on the last cloud, as it
would have without the slide). A push whose path (baskets, other objects) is blocked is not
made.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mvlab.grasp.edge import (
    EdgeGrasp,
    EdgeSettings,
    edge_grasp,
    needs_edge,
    plan_slide,
    push_towards,
    table_edges,
)
from mvlab.sim.gripper import Gripper
from mvlab.sim.perception import ObjectCloud, segment_by_mask
from mvlab.sim.pushing import PushSettings, palm_push
from mvlab.sim.world import World, body_aabb

SETTLE_AFTER_PUSH_S = 1.0
"""Most simulated seconds the scene gets to come to rest after a push."""


@dataclass(frozen=True)
class SlideSettings:
    """What a slide plans with (``EdgeSettings``) and how it pushes (``PushSettings``)."""

    edge: EdgeSettings = field(default_factory=EdgeSettings)
    push: PushSettings = field(default_factory=PushSettings)


@dataclass(frozen=True)
class Slide:
    """What a slide did: the edge it pushed to, its pushes and their total distance (metres),
    the object's last observed cloud (None: it left the camera's sight) and the edge grasp
    found on it (None: it did not overhang enough)."""

    edge: str
    pushes: int
    distance_m: float
    cloud: ObjectCloud | None
    grasp: EdgeGrasp | None

    def to_dict(self) -> dict:
        """The attempt event's ``slide`` field."""
        return {"edge": self.edge, "pushes": self.pushes,
                "distance_m": round(self.distance_m, 4), "grasped_at_edge": self.grasp is not None}


def _observe(world: World, body: int, rng: np.random.Generator
             ) -> tuple[ObjectCloud | None, np.ndarray]:
    """The target's cloud and every other object's points in a fresh frame."""
    clouds = segment_by_mask(world.render(rng), sorted(world.objects))
    others = [c.points for b, c in clouds.items() if b != body]
    return clouds.get(body), np.concatenate(others) if others else np.zeros((0, 3), np.float32)


def slide_to_edge(world: World, gripper: Gripper, body: int, cloud: ObjectCloud,
                  rng: np.random.Generator, settings: SlideSettings | None = None
                  ) -> Slide | None:
    """Push the object to the table's edge and find its edge grasp; None when it does not need
    one (``needs_edge``) or no edge has a clear path."""
    settings = settings or SlideSettings()
    table_z, geometry = world.table_top_z, gripper.geometry
    if not needs_edge(cloud.points, table_z, geometry, settings.edge):
        return None
    edges = table_edges(world.config.table_center_xy, world.config.table_size_xy)
    baskets = [body_aabb(world.client, b.body_id)[:, :2] for b in world.baskets]
    others = np.zeros((0, 3), np.float32)
    if len(world.objects) > 1:
        _, others = _observe(world, body, rng)
    pusher = (settings.push.standoff_m + geometry.palm_size_m[1], geometry.palm_size_m[0])
    plan = plan_slide(cloud.points, edges, baskets, others, pusher, settings.edge)
    if plan is None:
        return None
    pushes, distance, current = 0, 0.0, cloud
    grasp = edge_grasp(current.points, plan.edge, table_z, geometry, settings.edge)
    while grasp is None and pushes < settings.edge.max_pushes:
        step = push_towards(current.points, plan.edge, settings.edge)
        if step.distance_m <= 0:
            break
        palm_push(gripper, step.start_xy, step.direction, step.distance_m, table_z,
                  settings.push)
        world.settle(SETTLE_AFTER_PUSH_S)
        pushes, distance = pushes + 1, distance + step.distance_m
        seen, _ = _observe(world, body, rng)
        if seen is None:
            return Slide(plan.edge.name, pushes, distance, None, None)
        current = seen
        grasp = edge_grasp(current.points, plan.edge, table_z, geometry, settings.edge)
    return Slide(plan.edge.name, pushes, distance, current, grasp)
