"""Local reference frame of an object cloud (paper Sec. III-A): centroid + PCA axes, signs fixed.

X, Y, Z are the eigenvectors of the normalised covariance in descending eigenvalue order, with
Z = X x Y. Eigenvector signs are arbitrary, so, as in the GOOD descriptor, each axis is turned
towards the side holding the majority of points (weighted by squared distance from the centroid);
where that majority is within a margin (a near-symmetric spread, where sensor noise could flip
it) the sign of the third moment decides.
The two most decisive axes keep their signs and the least decisive one follows from Z = X x Y, so
an object symmetric about one axis (a cylinder seen from one side) still gets the same frame in
any pose. Only for shapes without two decisive axes does a tie-break apply, and those are
symmetric under the resulting 180-degree turn, so their views do not change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvlab.views.cloud import DegenerateCloudError, finite_cloud

POINT_SPREAD_M = 1e-9
LINE_SPREAD_RATIO = 1e-6
SIGN_MARGIN = 0.05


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
        return np.einsum("...j,ji->...i", np.asarray(points_world) - self.origin, self.axes)

    def to_world(self, points_object: np.ndarray) -> np.ndarray:
        """Object-frame points (..., 3) in metres -> world coordinates."""
        return np.einsum("...j,ij->...i", np.asarray(points_object), self.axes) + self.origin


def local_reference_frame(points: np.ndarray, sign_margin: float = SIGN_MARGIN) -> ObjectFrame:
    """Object frame of an (N, 3) world cloud in metres; NaN/inf rows are ignored.

    `sign_margin` is the lead, as a fraction of the squared-distance-weighted points, one side
    of an axis needs over the other for the majority to fix that axis' sign. Raises CloudError
    for empty or tiny clouds and DegenerateCloudError when the points lie on a line or at one
    point; a planar cloud gets a stable frame (Z is its normal).
    """
    pts, _ = finite_cloud(points)
    return frame_and_local_points(pts, sign_margin)[0]


def frame_and_local_points(
    points: np.ndarray, sign_margin: float = SIGN_MARGIN
) -> tuple[ObjectFrame, np.ndarray]:
    """Object frame of a finite (N, 3) cloud and its points in that frame, as (3, N) metres.

    Products over points use np.einsum, not BLAS: on a busy machine a multi-threaded BLAS call
    on these thin matrices can stall for milliseconds.
    """
    if not 0.0 <= sign_margin < 1.0:
        raise ValueError(f"sign_margin must lie in [0, 1), got {sign_margin}")
    n_points = len(points)
    centroid = np.einsum("ni->i", points) / n_points
    centred_t = np.subtract(points.T, centroid[:, None], order="C")
    covariance = np.einsum("in,jn->ij", centred_t, centred_t) / n_points
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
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
    axes = eigenvectors[:, ::-1] * _canonical_signs(eigenvectors[:, ::-1])
    local_t = np.einsum("ji,jn->in", axes, centred_t)
    signs = _disambiguated_signs(axes, local_t, sign_margin)
    axes = axes * signs
    local_t *= signs[:, None]
    frame = ObjectFrame(
        origin=centroid, axes=axes, bbox_min_m=local_t.min(axis=1), bbox_max_m=local_t.max(axis=1)
    )
    return frame, local_t


def _canonical_signs(vectors: np.ndarray) -> np.ndarray:
    """Signs making each column's largest-magnitude component positive (tie-break only)."""
    rows = np.argmax(np.abs(vectors), axis=0)
    return np.where(vectors[rows, np.arange(vectors.shape[1])] < 0.0, -1.0, 1.0)


def _disambiguated_signs(axes: np.ndarray, coords_t: np.ndarray, margin: float) -> np.ndarray:
    """Signs (3,) for the orthonormal columns of `axes` making the frame right-handed.

    coords_t: (3, N) points along those axes. An axis is decided by its point majority, each
    point weighted by its squared distance from the centroid plane (so the many points close to
    it, which a slight tilt moves across, do not decide) where that leads by more than `margin`,
    else by its normalised third moment where that exceeds `margin`; an axis without spread (a
    plate's normal) is never decided. The least decisive axis takes the sign that makes the
    frame right-handed.
    """
    n_points = coords_t.shape[1]
    second = np.einsum("an,an->a", coords_t, coords_t) / n_points
    flat = np.sqrt(second) < LINE_SPREAD_RATIO * np.sqrt(second[0])
    safe_second = np.where(flat, 1.0, second)
    majority = np.einsum("an,an->a", coords_t, np.abs(coords_t)) / n_points / safe_second
    skew = np.einsum("an,an,an->a", coords_t, coords_t, coords_t) / n_points / safe_second**1.5
    by_majority = ~flat & (np.abs(majority) > margin)
    by_skew = ~flat & ~by_majority & (np.abs(skew) > margin)
    statistic = np.where(by_majority, majority, np.where(by_skew, skew, 1.0))
    signs = np.where(statistic < 0.0, -1.0, 1.0)
    rank = 2 * by_majority + by_skew.astype(int)
    least_decisive = np.lexsort((np.abs(statistic), rank))[0]
    signs[least_decisive] = 1.0
    if np.linalg.det(axes * signs) < 0.0:
        signs[least_decisive] = -1.0
    return signs
