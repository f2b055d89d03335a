"""Labelled grasp views for training, and a synthetic generator of them for sanity runs.

The synthetic views are elongated blobs (ellipses with a domed top, boxes with a flat top) seen
from above, centred like ``mvlab.views`` centres an object; their positive grasps close across
the short axis at a few points along the long axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from mvlab.grasp.representation import Grasp2D


@dataclass(frozen=True)
class GraspSample:
    """One training view: normalised depth (H, W) float32 (0 = empty, nearer = larger), its
    positive grasps in pixels (stored as a tuple) and, where known, world down in the view's
    camera frame (3,) (``mvlab.grasp.representation.view_down``; None: unknown)."""

    depth: np.ndarray
    grasps: Sequence[Grasp2D]
    down: np.ndarray | None = None

    def __post_init__(self) -> None:
        depth = np.asarray(self.depth, dtype=np.float32)
        if depth.ndim != 2:
            raise ValueError(f"GraspSample.depth must be (H, W), got shape {depth.shape}")
        object.__setattr__(self, "depth", depth)
        object.__setattr__(self, "grasps", tuple(self.grasps))
        if self.down is not None:
            down = np.asarray(self.down, dtype=np.float32)
            if down.shape != (3,) or not np.all(np.isfinite(down)):
                raise ValueError(f"GraspSample.down must be a finite (3,) vector, got {down}")
            object.__setattr__(self, "down", down)


def synthetic_blob_samples(
    count: int,
    size_px: int,
    rng: np.random.Generator,
    grasps_per_view: int = 3,
) -> list[GraspSample]:
    """``count`` views (size_px x size_px) of random ellipses and boxes with their grasps.

    Long semi-axis 25-40 % of the view, short semi-axis 30-60 % of the long one, any orientation,
    centre within 3 pixels of the image centre. Grasp width is the short diameter plus 20 %.
    """
    if count < 1 or size_px < 8 or grasps_per_view < 1:
        raise ValueError("synthetic_blob_samples: need count >= 1, size_px >= 8, grasps >= 1")
    rows, cols = np.mgrid[0:size_px, 0:size_px].astype(np.float64)
    centre = (size_px - 1) / 2.0
    samples = []
    for _ in range(count):
        long_px = rng.uniform(0.25, 0.4) * size_px
        short_px = rng.uniform(0.3, 0.6) * long_px
        theta = rng.uniform(-np.pi / 2, np.pi / 2)
        cu, cv = centre + rng.uniform(-3, 3, size=2)
        du, dv = cols - cu, rows - cv
        x = (du * np.cos(theta) + dv * np.sin(theta)) / long_px
        y = (-du * np.sin(theta) + dv * np.cos(theta)) / short_px
        height = rng.uniform(0.3, 0.6)
        if rng.random() < 0.5:
            radius2 = x**2 + y**2
            depth = np.where(radius2 <= 1, height + 0.3 * np.sqrt(np.clip(1 - radius2, 0, 1)), 0)
        else:
            depth = np.where((np.abs(x) <= 1) & (np.abs(y) <= 1), height + 0.2, 0.0)
        offsets = rng.uniform(-0.5, 0.5, size=grasps_per_view) * long_px
        angle = float(np.mod(theta + np.pi, np.pi) - np.pi / 2)
        grasps = tuple(
            Grasp2D(
                u=float(cu + t * np.cos(theta)),
                v=float(cv + t * np.sin(theta)),
                angle=angle,
                width=float(2.4 * short_px),
            )
            for t in offsets
        )
        samples.append(GraspSample(depth.astype(np.float32), grasps))
    return samples
