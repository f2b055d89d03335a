"""Whether a parallel gripper can hold a library instance resting on the table at all.

A geometric screen, not a simulation. An object on the table can only be closed on across a
horizontal direction (a finger cannot pass under it), so in its resting pose (the model's own
frame, z up: how isolated and packed layouts place it; a dropped object may come to rest on
another face) it is *too wide* when its convex hull is wider than the stroke less
``WIDTH_MARGIN_M`` in every horizontal direction (sampled every ``TURN_STEP_DEG``), and *too
thin* when it is lower than ``MIN_HEIGHT_M`` (the pads stop 5 mm above the table).
"""

from __future__ import annotations

from enum import StrEnum
from functools import lru_cache

import numpy as np

from mvlab.sim.library.build import generate_model
from mvlab.sim.library.model import ObjectModel

WIDTH_MARGIN_M = 0.01
MIN_HEIGHT_M = 0.012
TURN_STEP_DEG = 2.0


class Fit(StrEnum):
    """The screen's verdict on one instance."""

    OK = "ok"
    TOO_WIDE = "too wide"
    TOO_THIN = "too thin"


def resting_extent(model: ObjectModel) -> tuple[float, float]:
    """(smallest horizontal width of the convex hull, height), metres, in the resting pose."""
    hull = model.solid.convex_hull.vertices
    turns = np.radians(np.arange(0.0, 180.0, TURN_STEP_DEG))
    widths = np.ptp(hull[:, :1] * np.cos(turns) + hull[:, 1:2] * np.sin(turns), axis=0)
    return float(widths.min()), float(np.ptp(hull[:, 2]))


def gripper_fit(width_m: float, height_m: float, stroke_m: float) -> Fit:
    """The verdict for an object ``width_m`` wide at its narrowest and ``height_m`` high."""
    if stroke_m <= WIDTH_MARGIN_M:
        raise ValueError(f"stroke_m must exceed the {WIDTH_MARGIN_M} m margin, got {stroke_m}")
    if width_m > stroke_m - WIDTH_MARGIN_M:
        return Fit.TOO_WIDE
    return Fit.TOO_THIN if height_m < MIN_HEIGHT_M else Fit.OK


@lru_cache(maxsize=4096)
def instance_extent(category: str, index: int, seed: int) -> tuple[float, float]:
    """``resting_extent`` of library instance ``index`` of ``category`` (library ``seed``)."""
    return resting_extent(generate_model(category, index, seed))


def instance_fit(category: str, index: int, seed: int, stroke_m: float) -> Fit:
    """The verdict on a library instance for a gripper of ``stroke_m`` metres."""
    return gripper_fit(*instance_extent(category, index, seed), stroke_m)
