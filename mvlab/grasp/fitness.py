"""Fitness of parallel-jaw grasp candidates on an object cloud in a grasp view (paper Sec. V-A).

Frames and units: points are metres in the view's camera frame, camera +Z the viewing and
approach direction, x = y = 0 the view centre (the projection of the object's centroid). A
candidate is a grasp point (x, y) with a closing angle phi (radians, about camera +Z from +X
towards +Y) and an opening width w (metres). Its grasp frame follows ``mvlab.sim.gripper``:
origin at the pads' centre, +X the closing axis (cos phi, sin phi, 0), +Y the pad axis, +Z the
approach. The grasp depth z0 is the smallest camera Z among points within ``surface_radius_m``
(the paper's Delta) of the grasp point in the image plane; the pads' centre sits
``grasp_depth_offset_m`` beyond it, at zc = z0 + offset.

With s, t, z a point's grasp-frame coordinates along the closing axis, the pad axis and Z:

- between the fingers: |s| <= w/2, |t| <= pad_width/2, |z - zc| <= pad_length/2;
- colliding: a point in a jaw's volume on approach (w/2 < |s| <= w/2 + pad_thickness,
  |t| <= pad_width/2, z <= zc + pad_length/2: anywhere the finger sweeps down to its tip) or
  in front of the palm (|s|, |t| within half the palm's extents, z <= the palm face);

The fitness terms, each in [0, 1]:

- coverage: points between the fingers / all object points (paper criterion i);
- stability: the antipodal score sqrt(a_minus * a_plus), a_side being the share of the points
  between the fingers on that jaw's side of the grasp point (s <= 0 or s > 0) whose normal n
  lies in the friction cone about the closing axis x_grasp, |n . x_grasp| >= 1 / sqrt(1 + mu^2);
  0 when a side has none (paper criterion ii: finger normals against the normals of the points
  between the fingers). Means of |n . x_grasp| instead score 45-degree corner pinches (which
  slip) above face grasps; means over thin bands at the outermost points reward tilted,
  corner-only contacts on boxes, because tilting drops the top face's edge out of the band;
- centre: 1 - |(x, y)| / (view_side/2), clipped at 0 (paper criterion iii);
- width economy: 1 - w / stroke (prefers the narrowest opening that clears the object).

fitness = (weighted sum of the terms) / (sum of the weights) for valid candidates, else 0. A
candidate is valid when a surface lies within Delta, w is in (0, stroke], at most
``max_colliding_points`` points collide and at least one point lies between the fingers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.spatial import cKDTree

from mvlab.grasp.representation import FINGER_RADIUS_M

GRASP_VIEW_SIDE_M = 0.45
"""l_g of the paper: side of the square grasp-view plane (metres)."""

_FAR_M = 1.0e3
"""Coordinate of padding entries: far outside every gripper region."""


class FingerGeometry(Protocol):
    """Gripper dimensions in metres (``mvlab.sim.gripper.GripperGeometry`` satisfies this).

    stroke_m: largest opening; pad_length_m / pad_width_m / pad_thickness_m: pad extents along
    the grasp frame's Z / Y / X; finger_depth_m: palm face to fingertips along Z;
    palm_size_m: palm box extents along X, Y, Z.
    """

    stroke_m: float
    pad_length_m: float
    pad_width_m: float
    pad_thickness_m: float
    finger_depth_m: float
    palm_size_m: tuple[float, float, float]


@dataclass(frozen=True)
class FitnessSettings:
    """Weights of the fitness terms and the region sizes (metres) they are measured with.

    view_side_m must be the grasp view's plane side (pixel size x k); the centre term is
    normalised by half of it. friction_coefficient: mu of the pads on the object, whose cone
    decides which normals count as antipodal (0.5 is conservative against the simulated
    pads' 1.0). voxel_m: before evaluation the cloud is thinned to its first point
    in each cube of this side (None keeps every point), so that the cost and the terms depend on
    the surface rather than on the camera's sampling density.
    """

    coverage_weight: float = 1.0
    stability_weight: float = 1.0
    centre_weight: float = 0.5
    width_weight: float = 0.5
    surface_radius_m: float = FINGER_RADIUS_M
    grasp_depth_offset_m: float = 0.0
    view_side_m: float = GRASP_VIEW_SIDE_M
    max_colliding_points: int = 0
    voxel_m: float | None = 0.004
    friction_coefficient: float = 0.5

    def __post_init__(self) -> None:
        weights = ("coverage_weight", "stability_weight", "centre_weight", "width_weight")
        for name in weights:
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"FitnessSettings.{name} must be a finite weight >= 0, "
                                 f"got {value}")
        if self.weight_sum <= 0:
            raise ValueError("FitnessSettings: at least one weight must be > 0")
        for name in ("surface_radius_m", "view_side_m", "friction_coefficient"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"FitnessSettings.{name} must be > 0, got {value}")
        if not np.isfinite(self.grasp_depth_offset_m):
            raise ValueError("FitnessSettings.grasp_depth_offset_m must be finite metres, "
                             f"got {self.grasp_depth_offset_m}")
        if self.voxel_m is not None and not (np.isfinite(self.voxel_m) and self.voxel_m > 0):
            raise ValueError(f"FitnessSettings.voxel_m must be > 0 metres or None, "
                             f"got {self.voxel_m}")
        if self.max_colliding_points < 0:
            raise ValueError("FitnessSettings.max_colliding_points must be >= 0, "
                             f"got {self.max_colliding_points}")

    @property
    def friction_cone_cos(self) -> float:
        """Cosine of the friction cone's half-angle, atan(mu)."""
        return 1.0 / math.hypot(1.0, self.friction_coefficient)

    @property
    def weight_sum(self) -> float:
        return self.coverage_weight + self.stability_weight + self.centre_weight + \
            self.width_weight


def as_cloud(points: np.ndarray, name: str) -> np.ndarray:
    """points as a float (N, 3) array of finite metres; ValueError naming `name` otherwise."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name} must be finite metres")
    return pts


def estimate_normals(points: np.ndarray, k: int = 16,
                     view_direction: np.ndarray | None = None) -> np.ndarray:
    """Unit surface normals (N, 3) by PCA over each point's k nearest neighbours (itself included).

    The normal is the covariance's least-variance axis. With view_direction (3,) (e.g. the
    camera's +Z in the points' frame) each normal is flipped to face the viewer (n . d <= 0);
    without it the sign is arbitrary.
    """
    pts = as_cloud(points, "points")
    if not 3 <= k <= len(pts):
        raise ValueError(f"estimate_normals: k must be in [3, N={len(pts)}], got {k}")
    _, neighbours = cKDTree(pts).query(pts, k=k)
    local = pts[neighbours]
    local -= local.mean(axis=1, keepdims=True)
    covariance = np.einsum("nki,nkj->nij", local, local)
    _, axes = np.linalg.eigh(covariance)
    normals = axes[:, :, 0]
    if view_direction is not None:
        direction = np.asarray(view_direction, dtype=np.float64)
        if direction.shape != (3,) or not np.linalg.norm(direction) > 0:
            raise ValueError(f"view_direction must be a nonzero 3-vector, got {view_direction}")
        normals[normals @ direction > 0] *= -1.0
    return normals


@dataclass(frozen=True)
class FitnessTerms:
    """Per-candidate fitness terms (C,) (see the module docstring for their definitions).

    colliding: number of object points in the jaws' or palm's volume; clearance_m: the opening
    that clears every point in the pad strip not beyond the fingertips (2 max |s|; for a
    convex object the least opening free of jaw collisions); valid: the candidate is
    executable; fitness: the normalised weighted sum, 0 where not valid.
    """

    coverage: np.ndarray
    stability: np.ndarray
    centre: np.ndarray
    width: np.ndarray
    colliding: np.ndarray
    clearance_m: np.ndarray
    valid: np.ndarray
    fitness: np.ndarray


@dataclass(frozen=True)
class CandidateSet:
    """C grasp points on one cloud with the points near each, ready for repeated evaluation.

    The (thinned) points that can fall between the fingers or in a jaw (near enough in the image
    plane and not beyond the fingertips) are stored per candidate relative to its grasp point,
    padded to a common length with far-away entries; so are the points in front of the palm.
    strip_threshold is r^2 - (pad width / 2)^2 per stored point (+inf for padding);
    has_surface (C,) whether any point lies within Delta of the grasp point. Build it
    with ``prepare_candidates``; ``evaluate`` then costs only the orientation-dependent work.
    """

    centres: np.ndarray
    grasp_depth: np.ndarray
    has_surface: np.ndarray
    local_x: np.ndarray
    local_y: np.ndarray
    strip_threshold: np.ndarray
    local_nx: np.ndarray
    local_ny: np.ndarray
    in_pad_band: np.ndarray
    palm_xy: tuple[np.ndarray, np.ndarray]
    n_points: int
    centre_term: np.ndarray
    stroke_m: float
    pad_thickness_m: float
    half_palm_m: tuple[float, float]
    settings: FitnessSettings

    @property
    def count(self) -> int:
        return len(self.centres)

    @property
    def grasp_points(self) -> np.ndarray:
        """(C, 3) pads' centres in the camera frame (metres); NaN depth without a surface."""
        depth = self.grasp_depth + self.settings.grasp_depth_offset_m
        return np.column_stack([self.centres, depth])

    def evaluate(self, phi: np.ndarray, width_m: np.ndarray) -> FitnessTerms:
        """Fitness terms of the candidates at closing angles phi (C,) rad and openings (C,) m.

        Works in float32 on (C, M) arrays, with per-candidate values repeated into full rows
        rather than broadcast (faster in numpy). A point is in the pad strip when
        t^2 = r^2 - s^2 <= (pad width / 2)^2, r its distance from the grasp point.
        """
        phi = np.asarray(phi, dtype=np.float64).reshape(-1)
        width = np.asarray(width_m, dtype=np.float64).reshape(-1)
        if phi.shape != (self.count,) or width.shape != (self.count,):
            raise ValueError(f"evaluate: phi and width_m need {self.count} values each, got "
                             f"{phi.shape} and {width.shape}")
        m = self.local_x.shape[1]
        cos, sin = _rows(np.cos(phi), m), _rows(np.sin(phi), m)
        s = self.local_x * cos
        s += self.local_y * sin
        in_strip = s * s >= self.strip_threshold
        abs_s = np.abs(s)
        gap = abs_s - _rows(width / 2, m)
        inside = gap <= 0
        between = inside & in_strip & self.in_pad_band
        in_jaw = in_strip & ~inside & (gap <= self.pad_thickness_m)
        colliding = _row_counts(in_jaw) + self._palm_hits(phi)

        alignment = self.local_nx * cos
        alignment += self.local_ny * sin
        in_cone = np.abs(alignment) >= self.settings.friction_cone_cos
        plus = between & (s > 0)
        n_between, n_plus = _row_counts(between), _row_counts(plus)
        n_held = _row_counts(between & in_cone)
        n_held_plus = _row_counts(plus & in_cone)
        stability = np.sqrt(_mean(n_held_plus, n_plus)
                            * _mean(n_held - n_held_plus, n_between - n_plus))
        clearance = 2 * (abs_s * in_strip).max(axis=1).astype(np.float64)
        coverage = n_between / self.n_points
        width_term = np.maximum(1.0 - width / self.stroke_m, 0.0)
        valid = (self.has_surface & (width > 0) & (width <= self.stroke_m)
                 & (colliding <= self.settings.max_colliding_points) & (n_between > 0))
        st = self.settings
        total = (st.coverage_weight * coverage + st.stability_weight * stability
                 + st.centre_weight * self.centre_term + st.width_weight * width_term)
        fitness = np.where(valid, total / st.weight_sum, 0.0)
        return FitnessTerms(coverage=coverage, stability=stability, centre=self.centre_term,
                            width=width_term, colliding=colliding, clearance_m=clearance,
                            valid=valid, fitness=fitness)

    def _palm_hits(self, phi: np.ndarray) -> np.ndarray:
        """(C,) object points in front of the palm (few: those nearer the camera than its face)."""
        x, y = self.palm_xy
        if not np.any(x < _FAR_M):
            return np.zeros(self.count, dtype=np.int64)
        cos, sin = np.cos(phi)[:, None], np.sin(phi)[:, None]
        hits = (np.abs(x * cos + y * sin) <= self.half_palm_m[0]) & \
            (np.abs(y * cos - x * sin) <= self.half_palm_m[1])
        return np.count_nonzero(hits, axis=1)


def _rows(values: np.ndarray, width: int) -> np.ndarray:
    """(C,) values repeated into contiguous float32 rows (C, width)."""
    return np.repeat(np.asarray(values, dtype=np.float32), width).reshape(-1, width)


def _mean(total: np.ndarray, count: np.ndarray) -> np.ndarray:
    """total / count elementwise, 0 where count is 0."""
    return np.divide(total, count, out=np.zeros(len(count)), where=count > 0)


def _row_counts(mask: np.ndarray) -> np.ndarray:
    """(C,) number of True entries per row of a (C, M) mask (bytes summed; fast in numpy)."""
    dtype = np.uint16 if mask.shape[1] < 1 << 16 else np.int64
    return mask.view(np.uint8).sum(axis=1, dtype=dtype).astype(np.int64)


def _front_packed(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of mask (C, N): column indices (C, M) of its True entries first, and which are.

    M is the largest row count (at least 1); entries past a row's count are padding (False).
    """
    width = max(int(np.count_nonzero(mask, axis=1).max(initial=0)), 1)
    order = np.argsort(~mask, axis=1, kind="stable")[:, :width]
    return order, np.take_along_axis(mask, order, axis=1)


def _local_xy(points: np.ndarray, centres: np.ndarray, order: np.ndarray,
              keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Image-plane offsets (C, M) of the selected points from each centre; padding far away."""
    x = np.where(keep, points[order, 0] - centres[:, 0, None], _FAR_M)
    y = np.where(keep, points[order, 1] - centres[:, 1, None], _FAR_M)
    return x.astype(np.float32), y.astype(np.float32)


def thin_to_voxels(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """Sorted indices of the first point (N, 3) in each occupied cube of side voxel_m (metres)."""
    keys = np.floor(points / voxel_m).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    return np.sort(first)


def _grasp_depth(points: np.ndarray, centres: np.ndarray, radius_m: float) -> np.ndarray:
    """(C,) smallest camera Z of points within radius_m of each centre (C, 2) in the image plane;
    NaN where none is."""
    tree = cKDTree(points[:, :2])
    depth = np.full(len(centres), np.nan)
    for i, near in enumerate(tree.query_ball_point(centres, radius_m)):
        if near:
            depth[i] = points[near, 2].min()
    return depth


def prepare_candidates(points: np.ndarray, normals: np.ndarray, centres_xy: np.ndarray,
                       geometry: FingerGeometry,
                       settings: FitnessSettings | None = None) -> CandidateSet:
    """Grasp points (C, 2) (camera x, y metres) on a cloud (N, 3) with unit normals (N, 3).

    Finds each candidate's grasp depth (on the full cloud) and the thinned points that matter
    to it (vectorised over a (C, N) distance table: meant for tens to hundreds of candidates on
    a few thousand points).
    """
    settings = settings or FitnessSettings()
    pts = as_cloud(points, "points")
    nrm = as_cloud(normals, "normals")
    if len(nrm) != len(pts):
        raise ValueError(f"normals must match points: {len(nrm)} vs {len(pts)}")
    if len(pts) == 0:
        raise ValueError("points: the object cloud is empty")
    centres = np.asarray(centres_xy, dtype=np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(centres)):
        raise ValueError("centres_xy must be finite metres")
    half_pad_length = geometry.pad_length_m / 2
    half_palm = (geometry.palm_size_m[0] / 2, geometry.palm_size_m[1] / 2)

    grasp_depth = _grasp_depth(pts, centres, settings.surface_radius_m)
    if settings.voxel_m is not None:
        first = thin_to_voxels(pts, settings.voxel_m)
        pts, nrm = pts[first], nrm[first]
    distance_sq = ((pts[None, :, 0] - centres[:, 0, None]) ** 2
                   + (pts[None, :, 1] - centres[:, 1, None]) ** 2)
    pad_centre = (grasp_depth + settings.grasp_depth_offset_m)[:, None]
    tip = pad_centre + half_pad_length
    z = pts[None, :, 2]
    jaw_reach = np.hypot(geometry.stroke_m / 2 + geometry.pad_thickness_m,
                         geometry.pad_width_m / 2)
    with np.errstate(invalid="ignore"):
        local = (z <= tip) & (distance_sq <= jaw_reach ** 2)
        palm = (z <= tip - geometry.finger_depth_m) & (distance_sq <= np.hypot(*half_palm) ** 2)
        band = np.abs(z - pad_centre) <= half_pad_length

    order, keep = _front_packed(local)
    local_x, local_y = _local_xy(pts, centres, order, keep)
    strip_threshold = np.where(keep, np.take_along_axis(distance_sq, order, axis=1)
                               - (geometry.pad_width_m / 2) ** 2, np.inf).astype(np.float32)
    palm_order, palm_keep = _front_packed(palm)
    centre_term = np.clip(1.0 - np.linalg.norm(centres, axis=1) / (settings.view_side_m / 2),
                          0.0, 1.0)
    return CandidateSet(
        centres=centres, grasp_depth=grasp_depth, has_surface=np.isfinite(grasp_depth),
        local_x=local_x, local_y=local_y, strip_threshold=strip_threshold,
        local_nx=nrm[order, 0].astype(np.float32), local_ny=nrm[order, 1].astype(np.float32),
        in_pad_band=keep & np.take_along_axis(band, order, axis=1),
        palm_xy=_local_xy(pts, centres, palm_order, palm_keep), n_points=len(pts),
        centre_term=centre_term, stroke_m=float(geometry.stroke_m),
        pad_thickness_m=float(geometry.pad_thickness_m),
        half_palm_m=half_palm, settings=settings)


def evaluate_grasps(points: np.ndarray, normals: np.ndarray, centres_xy: np.ndarray,
                    phi: np.ndarray, width_m: np.ndarray, geometry: FingerGeometry,
                    settings: FitnessSettings | None = None) -> FitnessTerms:
    """Fitness terms of C grasps (centres (C, 2) m, phi (C,) rad, width_m (C,) m) on a cloud."""
    candidates = prepare_candidates(points, normals, centres_xy, geometry, settings)
    return candidates.evaluate(phi, width_m)
