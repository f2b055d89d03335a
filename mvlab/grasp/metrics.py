"""The field's rectangle metric for planar grasps (paper V-B, after Jiang et al. / GG-CNN).

A predicted grasp is correct when its rectangle overlaps some ground-truth rectangle with
IoU above 25 % and their angles differ by less than 30 degrees, angles taken modulo pi
(a parallel-jaw grasp is symmetric under a half turn).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from shapely.geometry import Polygon

from mvlab.grasp.representation import Grasp2D

IOU_THRESHOLD = 0.25
ANGLE_THRESHOLD_RAD = float(np.deg2rad(30.0))


def angle_difference(a: float, b: float) -> float:
    """Smallest difference (radians, in [0, pi/2]) between two grasp angles modulo pi."""
    diff = np.mod(a - b, np.pi)
    return float(min(diff, np.pi - diff))


def rectangle_iou(a: Grasp2D, b: Grasp2D, jaw_px: float | None = None) -> float:
    """Intersection over union of two grasp rectangles (polygons in pixel coordinates)."""
    poly_a = Polygon(a.corners(jaw_px))
    poly_b = Polygon(b.corners(jaw_px))
    if not (poly_a.is_valid and poly_b.is_valid) or poly_a.area == 0 or poly_b.area == 0:
        return 0.0
    union = poly_a.union(poly_b).area
    return float(poly_a.intersection(poly_b).area / union) if union > 0 else 0.0


def grasp_matches(
    predicted: Grasp2D,
    truths: Sequence[Grasp2D],
    jaw_px: float | None = None,
    iou_threshold: float = IOU_THRESHOLD,
    angle_threshold_rad: float = ANGLE_THRESHOLD_RAD,
) -> bool:
    """True when ``predicted`` satisfies the rectangle metric against any of ``truths``."""
    return any(
        angle_difference(predicted.angle, truth.angle) < angle_threshold_rad
        and rectangle_iou(predicted, truth, jaw_px) > iou_threshold
        for truth in truths
    )


def success_rate(
    predictions: Sequence[Grasp2D | None],
    truths: Sequence[Sequence[Grasp2D]],
    jaw_px: float | None = None,
) -> float:
    """Fraction of views whose top-1 prediction is correct; a missing prediction (None) fails."""
    if len(predictions) != len(truths):
        raise ValueError(
            f"{len(predictions)} predictions for {len(truths)} views: need one per view"
        )
    if not predictions:
        raise ValueError("success_rate needs at least one view")
    hits = [
        p is not None and grasp_matches(p, t, jaw_px)
        for p, t in zip(predictions, truths, strict=True)
    ]
    return float(np.mean(hits))
