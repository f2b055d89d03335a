"""Retries that do not repeat a failed grasp.

An attempt that fails often leaves the object where it was: the next frame shows the same cloud,
and a deterministic method (views by entropy, analytic candidates by score) decides the same
grasp again, and fails again. A robot remembers: a grasp close to one that failed on the same
object, which has not moved since, is passed over (the next candidate is tried).

``FailedGrasp`` holds a failed grasp (world metres, quaternion [x, y, z, w], approach +Z,
closing +X) and where the object's observed cloud was centred when it was chosen;
``repeats_failed`` says whether a candidate repeats one of them.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from mvlab.bounds import require_positive


@dataclass(frozen=True)
class RetrySettings:
    """position_m / angle_deg: a candidate this close to a failed grasp (pads' centre, and both
    the approach and the closing axis, the latter either way round) repeats it; moved_m: a
    failure stops counting once the object's cloud centroid has moved this far."""

    position_m: float = 0.02
    angle_deg: float = 20.0
    moved_m: float = 0.01

    def __post_init__(self) -> None:
        require_positive(self, "position_m", "angle_deg", "moved_m")


@dataclass(frozen=True)
class FailedGrasp:
    """A grasp that failed: its pose and the target's cloud centroid (3,) when it was chosen."""

    position: np.ndarray
    orientation: np.ndarray
    centroid: np.ndarray


def still_there(failed: Sequence[FailedGrasp], centroid: np.ndarray,
                settings: RetrySettings) -> list[FailedGrasp]:
    """The failures whose object has not moved since (its cloud centroid within moved_m)."""
    c = np.asarray(centroid, dtype=np.float64)
    return [f for f in failed if np.linalg.norm(np.asarray(f.centroid) - c) <= settings.moved_m]


def repeats_failed(position: np.ndarray, orientation: np.ndarray,
                   failed: Sequence[FailedGrasp], settings: RetrySettings) -> bool:
    """Whether a grasp lies within position_m and angle_deg of any of ``failed``."""
    if not failed:
        return False
    axes = Rotation.from_quat(orientation).as_matrix()
    cos_limit = np.cos(np.radians(settings.angle_deg))
    for f in failed:
        if np.linalg.norm(np.asarray(position) - np.asarray(f.position)) > settings.position_m:
            continue
        other = Rotation.from_quat(f.orientation).as_matrix()
        if (axes[:, 2] @ other[:, 2] >= cos_limit
                and abs(axes[:, 0] @ other[:, 0]) >= cos_limit):
            return True
    return False
