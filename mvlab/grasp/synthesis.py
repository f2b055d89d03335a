"""Grasp label synthesis for one grasp view (paper Sec. V-A): sample, anneal, keep the valid.

Grasp points are drawn uniformly from the view's object pixels (the bins the object's points
project to), with random starting angles and the gripper fully open (the opening least likely
to collide; a random one often starts a chain in a collision it never leaves); simulated annealing
(``mvlab.grasp.annealing``) refines each one's angle and opening, and candidates that stay
invalid (colliding, or nothing between the fingers) are dropped. Pixel convention (shared with
``mvlab.views``): column u, row v; camera x = (u + 0.5 - k/2) * pixel size, likewise y from v.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mvlab.grasp.annealing import AnnealingSettings, anneal
from mvlab.grasp.fitness import FingerGeometry, as_cloud, estimate_normals, prepare_candidates
from mvlab.grasp.representation import Grasp2D

CAMERA_VIEW_DIRECTION = np.array([0.0, 0.0, 1.0])
"""Camera +Z in the camera frame: normals are oriented against it, towards the camera."""


@dataclass(frozen=True)
class SynthesizedGrasp:
    """A refined grasp label and how it scored.

    grasp: image grasp (u, v pixels, angle rad, width pixels, quality = fitness in [0, 1]);
    width_m: opening in metres; grasp_point_cam: (3,) pads' centre in the camera frame (metres),
    what the grasp is executed at; coverage, stability, centre: the fitness terms.
    """

    grasp: Grasp2D
    width_m: float
    grasp_point_cam: np.ndarray
    coverage: float
    stability: float
    centre: float


def _check_view(pixel_size_m: float, k: int) -> None:
    if not (np.isfinite(pixel_size_m) and pixel_size_m > 0):
        raise ValueError(f"pixel_size_m must be > 0 metres, got {pixel_size_m}")
    if int(k) != k or k < 1:
        raise ValueError(f"view resolution k must be a positive integer, got {k}")


def object_pixels(points_cam: np.ndarray, pixel_size_m: float, k: int) -> np.ndarray:
    """Distinct (u, v) pixels (P, 2), ints, that camera-frame points (N, 3) fall in, in the view."""
    _check_view(pixel_size_m, k)
    pts = as_cloud(points_cam, "points_cam")
    uv = np.floor(pts[:, :2] / pixel_size_m + k / 2).astype(np.int64)
    inside = np.all((uv >= 0) & (uv < k), axis=1)
    return np.unique(uv[inside], axis=0)


def pixel_centres_m(pixels: np.ndarray, pixel_size_m: float, k: int) -> np.ndarray:
    """Camera (x, y) metres (P, 2) of pixel centres given as (u, v) (P, 2)."""
    _check_view(pixel_size_m, k)
    return (np.asarray(pixels, dtype=np.float64) + 0.5 - k / 2) * pixel_size_m


def synthesize_grasps(points_cam: np.ndarray, pixel_size_m: float, k: int,
                      geometry: FingerGeometry, rng: np.random.Generator,
                      n_candidates: int = 64, settings: AnnealingSettings | None = None,
                      normals: np.ndarray | None = None,
                      normal_neighbours: int = 16) -> list[SynthesizedGrasp]:
    """Refined, valid grasps for an object cloud (N, 3) in a k x k view's camera frame.

    Samples up to n_candidates distinct object pixels, anneals each, and returns the valid ones
    sorted by fitness, best first. normals (N, 3) default to PCA normals over normal_neighbours
    points, oriented towards the camera. settings.fitness.view_side_m must equal
    pixel_size_m * k (the centre term is measured against the view's half side).
    """
    settings = settings or AnnealingSettings()
    _check_view(pixel_size_m, k)
    side = pixel_size_m * k
    if not np.isclose(settings.fitness.view_side_m, side, rtol=1e-6, atol=0.0):
        raise ValueError(f"settings.fitness.view_side_m ({settings.fitness.view_side_m} m) "
                         f"differs from the view's side pixel_size_m * k ({side} m)")
    if n_candidates < 1:
        raise ValueError(f"n_candidates must be >= 1, got {n_candidates}")
    points = as_cloud(points_cam, "points_cam")
    if normals is None:
        normals = estimate_normals(points, min(normal_neighbours, len(points)),
                                   CAMERA_VIEW_DIRECTION)
    pixels = object_pixels(points, pixel_size_m, k)
    if len(pixels) == 0:
        return []
    chosen = pixels[rng.choice(len(pixels), size=min(n_candidates, len(pixels)), replace=False)]
    candidates = prepare_candidates(points, normals, pixel_centres_m(chosen, pixel_size_m, k),
                                    geometry, settings.fitness)
    phi0 = rng.uniform(-np.pi / 2, np.pi / 2, size=candidates.count)
    result = anneal(candidates, phi0, np.full(candidates.count, geometry.stroke_m), settings, rng)
    terms = result.terms
    grasp_points = candidates.grasp_points
    order = np.argsort(-terms.fitness, kind="stable")
    return [
        SynthesizedGrasp(
            grasp=Grasp2D(u=float(chosen[i, 0]), v=float(chosen[i, 1]),
                          angle=float(result.phi[i]),
                          width=float(result.width_m[i] / pixel_size_m),
                          quality=float(terms.fitness[i])),
            width_m=float(result.width_m[i]), grasp_point_cam=grasp_points[i],
            coverage=float(terms.coverage[i]), stability=float(terms.stability[i]),
            centre=float(terms.centre[i]))
        for i in order if terms.valid[i]
    ]
