"""From an RGB-D frame to per-object partial point clouds (world frame, metres, rgb uint8).

Two segmentations: the simulator's instance mask (exact, the default) and a geometric one
(table-plane removal, by known height or RANSAC, then Euclidean clustering) that needs no
simulator and suits isolated and sparse scenes. Both end in the same cloud filters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from mvlab.sim.camera import RGBDFrame


@dataclass(frozen=True)
class ObjectCloud:
    """A segmented object's partial cloud: points (N, 3) float32 metres, colors (N, 3) uint8.

    label is the pybullet body id (mask segmentation) or the rank by size (geometric, 0 = largest).
    """

    label: int
    points: np.ndarray
    colors: np.ndarray

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)


@dataclass(frozen=True)
class CloudFilter:
    """Post-segmentation clean-up: voxel size (metres, 0 = off), statistical outlier removal
    over `outlier_neighbors` neighbours at `outlier_std` standard deviations (0 neighbours = off),
    and the fewest points a cloud needs to be kept."""

    voxel_size: float = 0.0
    outlier_neighbors: int = 0
    outlier_std: float = 2.0
    min_points: int = 20

    def apply(self, points: np.ndarray, colors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.voxel_size > 0:
            points, colors = voxel_downsample(points, colors, self.voxel_size)
        if self.outlier_neighbors > 0:
            keep = statistical_inliers(points, self.outlier_neighbors, self.outlier_std)
            points, colors = points[keep], colors[keep]
        return points, colors


def voxel_downsample(points: np.ndarray, colors: np.ndarray, voxel_size: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """One point per occupied voxel (edge `voxel_size` metres): the mean point and mean colour."""
    if voxel_size <= 0:
        raise ValueError(f"voxel_size must be positive, got {voxel_size}")
    if len(points) == 0:
        return points.astype(np.float32), colors.astype(np.uint8)
    keys = np.floor(points / voxel_size).astype(np.int64)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((len(counts), 6))
    np.add.at(sums, inverse, np.hstack([points, colors.astype(np.float64)]))
    means = sums / counts[:, None]
    return means[:, :3].astype(np.float32), np.rint(means[:, 3:]).astype(np.uint8)


def statistical_inliers(points: np.ndarray, neighbors: int, std_ratio: float) -> np.ndarray:
    """Mask of points whose mean distance to their k nearest neighbours is at most
    mean + std_ratio * std over the cloud."""
    if len(points) <= neighbors:
        return np.ones(len(points), dtype=bool)
    dist, _ = cKDTree(points).query(points, k=neighbors + 1)
    mean_d = dist[:, 1:].mean(axis=1)
    return mean_d <= mean_d.mean() + std_ratio * mean_d.std()


def frame_cloud(frame: RGBDFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Valid pixels of a frame as world points (N, 3) float32, colours (N, 3) uint8 and their
    segmentation ids (N,)."""
    valid = frame.depth > 0
    pts = frame.points()[valid].astype(np.float32)
    return pts, frame.rgb[valid], frame.segmentation[valid]


def segment_by_mask(frame: RGBDFrame, body_ids: list[int] | None = None,
                    cloud_filter: CloudFilter | None = None) -> dict[int, ObjectCloud]:
    """Per-body clouds from the simulator's instance mask (body_ids: which bodies, None = all)."""
    filt = cloud_filter or CloudFilter()
    pts, rgb, seg = frame_cloud(frame)
    wanted = np.unique(seg[seg >= 0]) if body_ids is None else np.asarray(body_ids)
    order = np.argsort(seg, kind="stable")
    bounds = np.searchsorted(seg[order], np.stack([wanted, wanted + 1]))
    clouds: dict[int, ObjectCloud] = {}
    for body, start, stop in zip(wanted.tolist(), bounds[0], bounds[1], strict=True):
        idx = order[start:stop]
        cp, cc = filt.apply(pts[idx], rgb[idx])
        if len(cp) >= filt.min_points:
            clouds[body] = ObjectCloud(body, cp, cc)
    return clouds


def fit_plane_ransac(points: np.ndarray, threshold: float, rng: np.random.Generator,
                     iterations: int = 200, sample: int = 4000) -> np.ndarray:
    """Dominant plane (a, b, c, d) with unit normal, a*x + b*y + c*z + d = 0, by RANSAC.

    Hypotheses from random point triples are scored together on a random subset of `sample`
    points (inliers within `threshold` metres); the best is refined by least squares.
    """
    if len(points) < 3:
        raise ValueError(f"RANSAC plane fit needs at least 3 points, got {len(points)}")
    pts = points.astype(np.float64)
    tri = pts[rng.integers(0, len(pts), size=(iterations, 3))]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-12
    if not np.any(ok):
        raise ValueError("RANSAC plane fit: all sampled point triples are degenerate")
    normals = normals[ok] / norm[ok, None]
    offsets = -np.einsum("ij,ij->i", normals, tri[ok, 0])
    subset = pts[rng.integers(0, len(pts), size=min(sample, len(pts)))]
    scores = (np.abs(subset @ normals.T + offsets) < threshold).sum(axis=0)
    best = int(np.argmax(scores))
    inliers = pts[np.abs(pts @ normals[best] + offsets[best]) < threshold]
    centre = inliers.mean(axis=0)
    normal = np.linalg.svd(inliers - centre, full_matrices=False)[2][-1]
    return np.append(normal, -normal @ centre)


def euclidean_clusters(points: np.ndarray, radius: float) -> np.ndarray:
    """Connected-component labels (N,) of points linked when closer than `radius` metres."""
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


@dataclass(frozen=True)
class GeometricSegmentation:
    """Settings of the geometric segmentation (metres).

    table_height: known table-top z, or None to find the table plane by RANSAC;
    plane_threshold: points this close to the plane (or below it) are table;
    crop: optional AABB (2, 3) the objects must lie in (e.g. the workspace);
    voxel_size: down-sampling before clustering (0 = off); cluster_radius: linking distance.
    """

    table_height: float | None = None
    plane_threshold: float = 0.01
    crop: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    voxel_size: float = 0.005
    cluster_radius: float = 0.02
    ransac_iterations: int = 200


def segment_geometric(frame: RGBDFrame, settings: GeometricSegmentation | None = None,
                      rng: np.random.Generator | None = None,
                      cloud_filter: CloudFilter | None = None) -> list[ObjectCloud]:
    """Object clouds above the table plane, one per Euclidean cluster, largest first.

    rng drives RANSAC and is required when the table height is not given.
    """
    cfg = settings or GeometricSegmentation()
    filt = cloud_filter or CloudFilter()
    pts, rgb, _ = frame_cloud(frame)
    if cfg.table_height is not None:
        above = pts[:, 2] > cfg.table_height + cfg.plane_threshold
    else:
        if rng is None:
            raise ValueError("segment_geometric: RANSAC table fit (table_height=None) needs an rng")
        plane = fit_plane_ransac(pts, cfg.plane_threshold, rng, cfg.ransac_iterations)
        if plane[2] < 0:
            plane = -plane
        above = pts @ plane[:3] + plane[3] > cfg.plane_threshold
    if cfg.crop is not None:
        lo, hi = np.asarray(cfg.crop)
        above &= np.all((pts >= lo) & (pts <= hi), axis=1)
    pts, rgb = pts[above], rgb[above]
    if cfg.voxel_size > 0:
        pts, rgb = voxel_downsample(pts, rgb, cfg.voxel_size)
    labels = euclidean_clusters(pts, cfg.cluster_radius)
    sizes = np.bincount(labels) if len(labels) else np.zeros(0, dtype=np.int64)
    clouds = []
    for rank, label in enumerate(np.argsort(-sizes, kind="stable")):
        if sizes[label] < filt.min_points:
            break
        cp, cc = filt.apply(pts[labels == label], rgb[labels == label])
        if len(cp) >= filt.min_points:
            clouds.append(ObjectCloud(rank, cp, cc))
    return clouds
