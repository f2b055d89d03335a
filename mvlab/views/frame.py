"""Local reference frame of an object cloud (paper Sec. III-A): centroid + PCA axes, signs fixed.

X and Y are the first and second eigenvectors of the normalised covariance, Z = X x Y. Eigenvector
signs are arbitrary, so, as in the GOOD descriptor, X and Y are turned towards the side holding the
majority of points; when that majority is within a margin (a near-symmetric spread) the sign of the
third moment decides, so sensor noise does not flip the frame. The same object in any pose thereby
gets the same frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvlab.views.cloud import DegenerateCloudError, finite_cloud

POINT_SPREAD_M = 1e-9
LINE_SPREAD_RATIO = 1e-6


@dataclass(frozen=True)
class ObjectFrame:
    """Object reference frame in world coordinates plus the cloud's bounding box in that frame.

    `axes` holds X, Y, Z as columns (world directions); `origin` is the centroid (metres).
    `bbox_min_m` / `bbox_max_m` bound the cloud in object coordinates.
    """

    origin: np.ndarray
    axes: np.ndarray
    bbox_min_m: np.ndarray
    bbox_max_m: np.ndarray

    @property
    def largest_side_m(self) -> float:
        """Largest side of the object's bounding box in its own frame (l_p of the paper)."""
        return float(np.max(self.bbox_max_m - self.bbox_min_m))

    @property
    def object_to_world(self) -> np.ndarray:
        """Homogeneous (4, 4) transform from object to world coordinates."""
        pose = np.eye(4)
        pose[:3, :3] = self.axes
        pose[:3, 3] = self.origin
        return pose

    def to_object(self, points_world: np.ndarray) -> np.ndarray:
        """World points (..., 3) in metres -> object coordinates."""
        return (np.asarray(points_world) - self.origin) @ self.axes

    def to_world(self, points_object: np.ndarray) -> np.ndarray:
        """Object-frame points (..., 3) in metres -> world coordinates."""
        return np.asarray(points_object) @ self.axes.T + self.origin


def local_reference_frame(points: np.ndarray, sign_margin: float = 0.1) -> ObjectFrame:
    """Object frame of an (N, 3) world cloud in metres; NaN/inf rows are ignored.

    `sign_margin` is the lead, as a fraction of all points, one side of an axis needs over the
    other for the point majority to fix that axis' sign. Raises CloudError for empty or tiny
    clouds and DegenerateCloudError when the points lie on a line or at one point; a planar
    cloud gets a stable frame (Z is its normal).
    """
    pts, _ = finite_cloud(points)
    return frame_and_local_points(pts, sign_margin)[0]


def frame_and_local_points(
    points: np.ndarray, sign_margin: float = 0.1
) -> tuple[ObjectFrame, np.ndarray]:
    """Object frame of a finite (N, 3) cloud and its points in that frame, as (3, N) metres."""
    if not 0.0 <= sign_margin < 1.0:
        raise ValueError(f"sign_margin must lie in [0, 1), got {sign_margin}")
    n_points = len(points)
    centroid = np.full(n_points, 1.0 / n_points) @ points
    centred_t = (points - centroid).T
    eigenvalues, eigenvectors = np.linalg.eigh(centred_t @ centred_t.T / n_points)
    spread = np.sqrt(np.clip(eigenvalues[::-1], 0.0, None))
    if spread[0] < POINT_SPREAD_M:
        raise DegenerateCloudError(
            f"object cloud is degenerate: all {n_points} points coincide "
            f"(spread {spread[0]:.2e} m)"
        )
    if spread[1] < LINE_SPREAD_RATIO * spread[0]:
        raise DegenerateCloudError(
            f"object cloud is degenerate: all {n_points} points lie on a line "
            f"(second spread {spread[1]:.2e} m vs first {spread[0]:.2e} m)"
        )
    principal = eigenvectors[:, ::-1][:, :2]
    principal = principal * _canonical_signs(principal)
    principal = principal * _majority_signs(principal.T @ centred_t, sign_margin)
    axes = np.column_stack([principal, _cross(principal[:, 0], principal[:, 1])])
    local_t = axes.T @ centred_t
    frame = ObjectFrame(
        origin=centroid, axes=axes, bbox_min_m=local_t.min(axis=1), bbox_max_m=local_t.max(axis=1)
    )
    return frame, local_t


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs more than the whole PCA here)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _canonical_signs(vectors: np.ndarray) -> np.ndarray:
    """Signs making each column's largest-magnitude component positive (tie-break only)."""
    rows = np.argmax(np.abs(vectors), axis=0)
    return np.where(vectors[rows, np.arange(vectors.shape[1])] < 0.0, -1.0, 1.0)


def _majority_signs(coords_t: np.ndarray, margin: float) -> np.ndarray:
    """Per-axis sign turning each row of (A, N) coordinates towards its majority side.

    The point majority decides where it leads by more than `margin`; otherwise the normalised
    third moment does when it exceeds `margin`; otherwise (a symmetric spread) the sign stays.
    """
    n_points = coords_t.shape[1]
    majority = (
        np.count_nonzero(coords_t > 0, axis=1) - np.count_nonzero(coords_t < 0, axis=1)
    ) / n_points
    squares = coords_t * coords_t
    second = squares.sum(axis=1) / n_points
    third = (squares * coords_t).sum(axis=1) / n_points
    skew = third / np.maximum(second, np.finfo(float).tiny) ** 1.5
    fallback = np.where(np.abs(skew) > margin, skew, 1.0)
    decided = np.where(np.abs(majority) > margin, majority, fallback)
    return np.where(decided < 0.0, -1.0, 1.0)
