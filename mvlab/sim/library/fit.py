"""Whether a parallel gripper can hold a library instance in its resting pose
(``mvlab.sim.fit``): the model's own frame, z up, which is how isolated and packed layouts place
it (a dropped object may come to rest on another face)."""

from __future__ import annotations

from functools import lru_cache

from mvlab.sim.fit import Fit, gripper_fit, hull_extent
from mvlab.sim.library.build import generate_model
from mvlab.sim.library.model import ObjectModel


def resting_extent(model: ObjectModel) -> tuple[float, float]:
    """(smallest horizontal width of the convex hull, height), metres, in the resting pose."""
    return hull_extent(model.solid.convex_hull.vertices)


@lru_cache(maxsize=4096)
def instance_extent(category: str, index: int, seed: int) -> tuple[float, float]:
    """``resting_extent`` of library instance ``index`` of ``category`` (library ``seed``)."""
    return resting_extent(generate_model(category, index, seed))


def instance_fit(category: str, index: int, seed: int, stroke_m: float) -> Fit:
    """The verdict on a library instance for a gripper of ``stroke_m`` metres."""
    return gripper_fit(*instance_extent(category, index, seed), stroke_m)
