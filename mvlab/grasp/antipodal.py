"""Analytic antipodal grasps of an object cloud, no learning (the Dex-Net 2.0 / GPD family).

Two samplers. ``antipodal_grasps`` (top-down, the ``antipodal`` baseline) is described below.
``antipodal_3d_grasps`` (``antipodal_3d``) samples contact pairs on the cloud itself with
normals estimated from each point's neighbours (PCA, oriented away from the cloud's centroid),
keeps pairs whose connecting line lies in both friction cones and whose distance fits the
stroke, and approaches each pair from the direction perpendicular to its closing line that is
closest to straight down, with the pads' centre at the pair's midpoint.

A single camera rarely sees two opposite faces of an object, so contacts are sampled where a
top-down gripper touches it: on the boundary of the cloud's silhouette on the table plane (the
cloud seen from above, rasterised at ``cell_m``). Each boundary cell's outward normal is the
gradient of the smoothed silhouette. A pair of boundary points is antipodal when the line
between them lies inside both contacts' friction cones (half-angle atan(mu)) and the segment
between them crosses the silhouette; it is scored by its friction-cone alignment and its width
against the stroke. The gripper closes along the pair, approaching straight down, with its pad
centre ``depth_m`` below the object's top there, and its fingertips above ``floor_z``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import binary_closing, binary_erosion, gaussian_filter
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class AntipodalSettings:
    """Sampling and scoring (metres, radians-free): silhouette cell size, friction coefficient
    mu, contacts sampled, largest width as a fraction of the stroke, weight of the alignment
    term (the rest is the width term), depth of the pads below the top, fingertip clearance
    above the floor, fraction of the segment that must cross the silhouette."""

    cell_m: float = 0.004
    friction: float = 0.5
    contacts: int = 64
    max_width_fraction: float = 0.85
    alignment_weight: float = 0.7
    depth_m: float = 0.03
    floor_clearance_m: float = 0.005
    min_fill: float = 0.9

    def __post_init__(self) -> None:
        if not (self.cell_m > 0 and self.friction > 0 and self.contacts >= 1):
            raise ValueError("AntipodalSettings: cell_m and friction must be > 0, contacts >= 1")
        if not (0 < self.max_width_fraction <= 1 and 0 <= self.alignment_weight <= 1
                and 0 < self.min_fill <= 1):
            raise ValueError("AntipodalSettings: max_width_fraction and min_fill must lie in "
                             "(0, 1], alignment_weight in [0, 1]")


@dataclass(frozen=True)
class AntipodalGrasp:
    """A top-down antipodal grasp: centre (3,) metres (pad centre), closing axis (3,) unit and
    horizontal, width (metres between the contacts), quality in [0, 1], contacts (2, 3)."""

    centre: np.ndarray
    closing: np.ndarray
    width: float
    quality: float
    contacts: np.ndarray
    approach: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))

    @property
    def rotation(self) -> np.ndarray:
        """Gripper frame (3, 3), columns X (closing), Y = Z x X, Z (approach, unit, at right
        angles to the closing axis; straight down for the top-down sampler)."""
        z = self.approach
        return np.stack([self.closing, np.cross(z, self.closing), z], axis=1)


def silhouette(points: np.ndarray, cell_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Top-down occupancy (H, W) bool of an (N, 3) cloud, its top z per cell (NaN where empty),
    and the world xy (2,) of cell (0, 0)'s centre; one empty cell of border on every side."""
    xy = points[:, :2]
    origin = xy.min(axis=0) - 2 * cell_m
    cells = np.floor((xy - origin) / cell_m).astype(np.int64)
    shape = tuple(cells.max(axis=0) + 3)
    top = np.full(shape, -np.inf)
    np.maximum.at(top, (cells[:, 0], cells[:, 1]), points[:, 2])
    occupied = binary_closing(np.isfinite(top), iterations=1)
    top = np.where(np.isfinite(top), top, np.nan)
    return occupied, top, origin + cell_m / 2


def best_partner(where: np.ndarray, normals: np.ndarray, i: int, stroke_m: float,
                 s: AntipodalSettings) -> tuple[int, float, np.ndarray, float] | None:
    """The best antipodal partner of contact i among contacts ``where`` (N, D) metres with
    outward unit ``normals`` (N, D): its index, score (friction-cone alignment and width
    against the stroke), the unit closing direction i -> j and the width (metres); None when
    no contact lies in both friction cones within (2 cells, max_width_fraction x stroke]."""
    d = where - where[i]
    width = np.linalg.norm(d, axis=1)
    direction = d / np.where(width > 0, width, 1.0)[:, None]
    align_i = -(direction @ normals[i])
    align_j = np.einsum("ij,ij->i", direction, normals)
    cos_cone = np.cos(np.arctan(s.friction))
    ok = ((width > 2 * s.cell_m) & (width <= s.max_width_fraction * stroke_m)
          & (align_i >= cos_cone) & (align_j >= cos_cone))
    if not np.any(ok):
        return None
    score = np.where(ok, s.alignment_weight * (np.minimum(align_i, align_j) - cos_cone)
                     / (1 - cos_cone) + (1 - s.alignment_weight) * (1 - width / stroke_m),
                     -np.inf)
    j = int(np.argmax(score))
    return j, float(score[j]), direction[j], float(width[j])


def sampled_pairs(where: np.ndarray, normals: np.ndarray, stroke_m: float,
                  rng: np.random.Generator, s: AntipodalSettings):
    """For ``s.contacts`` contacts drawn from ``where`` without replacement, each one's
    ``best_partner``: yields (i, j, score, closing direction, width) where a partner exists."""
    for i in rng.choice(len(where), size=min(s.contacts, len(where)), replace=False):
        partner = best_partner(where, normals, int(i), stroke_m, s)
        if partner is not None:
            yield (int(i), *partner)


def antipodal_grasps(points: np.ndarray, stroke_m: float, floor_z: float, fingertip_m: float,
                     rng: np.random.Generator,
                     settings: AntipodalSettings | None = None) -> list[AntipodalGrasp]:
    """Antipodal top-down grasps of an (N, 3) world cloud (metres), best first.

    stroke_m: the gripper's largest opening; floor_z: the table top's world z; fingertip_m:
    how far the fingertips reach below the pad centre. Empty when no pair qualifies.
    """
    s = settings or AntipodalSettings()
    pts = np.asarray(points, dtype=np.float64)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 3:
        return []
    occupied, top, origin = silhouette(pts, s.cell_m)
    boundary = occupied & ~binary_erosion(occupied)
    rows, cols = np.nonzero(boundary)
    if len(rows) < 2:
        return []
    gx, gy = np.gradient(gaussian_filter(occupied.astype(np.float64), 1.0))
    normals = -np.stack([gx[rows, cols], gy[rows, cols]], axis=1)
    norm = np.linalg.norm(normals, axis=1)
    keep = norm > 1e-9
    rows, cols, normals = rows[keep], cols[keep], normals[keep] / norm[keep, None]
    where = origin + s.cell_m * np.stack([rows, cols], axis=1)
    grasps: list[AntipodalGrasp] = []
    for i, j, score, _, _ in sampled_pairs(where, normals, stroke_m, rng, s):
        grasp = _grasp(where[i], where[j], score, occupied, top, origin, pts,
                       floor_z, fingertip_m, s)
        if grasp is not None:
            grasps.append(grasp)
    grasps.sort(key=lambda g: -g.quality)
    return grasps


def _grasp(a: np.ndarray, b: np.ndarray, quality: float, occupied: np.ndarray, top: np.ndarray,
           origin: np.ndarray, pts: np.ndarray, floor_z: float, fingertip_m: float,
           s: AntipodalSettings) -> AntipodalGrasp | None:
    """The grasp between boundary points a and b (xy metres), None when the segment leaves the
    silhouette (the pair would pinch two parts across a gap)."""
    steps = np.linspace(0.0, 1.0, max(3, int(np.linalg.norm(b - a) / s.cell_m) + 1))
    line = a + steps[:, None] * (b - a)
    cells = np.rint((line - origin) / s.cell_m).astype(np.int64)
    if occupied[cells[:, 0], cells[:, 1]].mean() < s.min_fill:
        return None
    heights = top[cells[:, 0], cells[:, 1]]
    finite = np.isfinite(heights)
    local_top = float(heights[finite].max()) if finite.any() else float(pts[:, 2].max())
    z = max(local_top - s.depth_m, floor_z + fingertip_m + s.floor_clearance_m)
    closing = np.append((b - a) / np.linalg.norm(b - a), 0.0)
    centre = np.append((a + b) / 2, z)
    contacts = np.array([np.append(a, z), np.append(b, z)])
    width = float(np.linalg.norm(b - a)) + s.cell_m  # cell centres lie half a cell inside
    return AntipodalGrasp(centre, closing, width, float(np.clip(quality, 0.0, 1.0)), contacts)


def estimate_normals(points: np.ndarray, neighbours: int = 12) -> np.ndarray:
    """Unit normals (N, 3) of an (N, 3) cloud: the least-variance axis of each point's
    ``neighbours`` nearest points, turned away from the cloud's centroid."""
    k = min(neighbours, len(points))
    _, index = cKDTree(points).query(points, k=k)
    local = points[index] - points[index].mean(axis=1, keepdims=True)
    _, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", local, local))
    normals = vectors[:, :, 0]
    outward = np.einsum("ni,ni->n", normals, points - points.mean(axis=0)) < 0
    normals[outward] *= -1
    return normals


def antipodal_3d_grasps(points: np.ndarray, stroke_m: float, floor_z: float, fingertip_m: float,
                        rng: np.random.Generator,
                        settings: AntipodalSettings | None = None) -> list[AntipodalGrasp]:
    """Antipodal grasps of an (N, 3) world cloud (metres) from contact pairs with estimated
    normals (module docstring), best first; arguments as ``antipodal_grasps``. Empty when no
    pair qualifies (a single camera often sees no two opposite faces)."""
    s = settings or AntipodalSettings()
    pts = np.asarray(points, dtype=np.float64)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 3:
        return []
    normals = estimate_normals(pts)
    down = np.array([0.0, 0.0, -1.0])
    grasps: list[AntipodalGrasp] = []
    for i, j, score, closing, width in sampled_pairs(pts, normals, stroke_m, rng, s):
        approach = down - (down @ closing) * closing
        if np.linalg.norm(approach) < 0.1:  # a vertical closing line: no approach from above
            continue
        approach /= np.linalg.norm(approach)
        centre = (pts[i] + pts[j]) / 2
        if centre[2] + fingertip_m * approach[2] < floor_z + s.floor_clearance_m:
            continue
        grasps.append(AntipodalGrasp(centre, closing, width, float(np.clip(score, 0.0, 1.0)),
                                     np.stack([pts[i], pts[j]]), approach))
    grasps.sort(key=lambda g: -g.quality)
    return grasps
