"""Analytic grasp quality on the simulated geometry, by ray casts against the collision shapes.

A labelling-time test (the simulator knows every body's full collision geometry and pose, which
a camera never sees). For a parallel-jaw grasp pose (grasp frame of ``mvlab.sim.gripper``: origin
at the pads' centre, +X closing, +Y along the pad, +Z approach) it casts, in one batch:

- closing rays: from each jaw's fully open position (x = -/+ stroke/2) across to the other, at
  a 3 x 3 grid over the pad face (y in {-1/3, 0, 1/3} pad width, z likewise over the pad length);
  the first body hit must be the target. The jaw's contact is its nearest hit; rays hitting within
  ``contact_band_m`` of it are the contact rays, with the surface normals there;
- sweep rays: along +Z through each finger's inner and outer face (3 rays across the pad width)
  and a 3 x 3 grid over the palm face, from ``pregrasp_distance_m`` back to the final pose. Any
  hit (target, table, basket, neighbour) means the gripper collides on approach.

The opening that clears the object symmetrically is w = 2 max(|x_left|, |x_right|); the grasp is
valid when both jaws touch the target, w + fit_margin_m fits the stroke, the opened fingers and
the palm sweep free, on each side at least one contact normal lies in the friction cone
(|n . x| >= 1 / sqrt(1 + mu^2), n against the closing direction), and gravity's lever arm about
the closing line (the centre of mass's offset from it across gravity) is at most
max_com_distance_m (longer arms twist the object out of the pads: lift tests on library objects
succeed 97 % of the time within 3 cm of the centre of mass, 68 % over all distances).
The score of a valid grasp, in (0, 1], is the mean of three terms: alignment (how far the
worse side's mean contact normal lies inside the cone), support (the smaller share of pad rays
that are contact rays) and centring (1 - d / com_scale_m, clipped, d that lever arm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from mvlab.bounds import require_non_negative, require_positive
from mvlab.sim.gripper import GripperGeometry

MAX_RAYS_PER_BATCH = 16_000
"""pybullet.rayTestBatch takes at most 16,384 rays per call."""

_PAD_GRID = np.array([(t, z) for t in (-1 / 3, 0.0, 1 / 3) for z in (-1 / 3, 0.0, 1 / 3)])
_ACROSS = np.array([-0.5, 0.0, 0.5])


@dataclass(frozen=True)
class AnalyticSettings:
    """Sizes in metres. width_margin_m: extra opening on approach (GraspSettings'; the opening is
    clipped to the stroke); fit_margin_m: the clearance the stroke must leave beyond the clearing
    width for a valid grasp (at most width_margin_m; below it, an object nearly the stroke wide
    is approached fully open, and the sweep checks that opening); mu: friction
    coefficient the cone test assumes (below the simulated 0.6 x 1.0, for margin);
    contact_band_m: hits this close to a jaw's first contact count as touching it;
    pregrasp_distance_m: how far back along the approach the sweep starts; max_com_distance_m:
    longest lever arm of gravity about the closing line of a valid grasp; com_scale_m: the arm
    at which the centring term reaches 0."""

    width_margin_m: float = 0.02
    fit_margin_m: float = 0.02
    mu: float = 0.4
    contact_band_m: float = 0.004
    pregrasp_distance_m: float = 0.10
    max_com_distance_m: float = 0.03
    com_scale_m: float = 0.05

    def __post_init__(self) -> None:
        require_positive(self, "mu", "contact_band_m", "pregrasp_distance_m",
                         "max_com_distance_m", "com_scale_m")
        require_non_negative(self, "width_margin_m")
        if not 0 <= self.fit_margin_m <= self.width_margin_m:
            raise ValueError(f"AnalyticSettings.fit_margin_m must be in [0, width_margin_m = "
                             f"{self.width_margin_m}], got {self.fit_margin_m}")

    @property
    def cone_cos(self) -> float:
        return 1.0 / float(np.hypot(1.0, self.mu))


@dataclass(frozen=True)
class AnalyticGrasps:
    """Per candidate (N,): valid, score (0 where invalid), width_m (symmetric clearing opening;
    NaN without contacts on both sides), collides (a sweep ray hit something; swept only where
    both jaws touch the target and the opening fits the stroke), contacts (both
    jaws' first hits are the target), the score's terms alignment, support, centring and
    com_distance_m (gravity's lever arm about the closing line, metres), fits (the opening
    fits the stroke) and in_cone (a contact normal in the friction cone on both sides)."""

    valid: np.ndarray
    score: np.ndarray
    width_m: np.ndarray
    collides: np.ndarray
    contacts: np.ndarray
    alignment: np.ndarray
    support: np.ndarray
    centring: np.ndarray
    com_distance_m: np.ndarray
    fits: np.ndarray
    in_cone: np.ndarray

    def failing_only(self, settings: AnalyticSettings) -> dict[str, np.ndarray]:
        """Candidates whose jaws both touch the target and that fail exactly one of the other
        checks, by check: fit (opening beyond the stroke), sweep (the gripper collides on
        approach; swept only where the opening fits), cone (no contact normal in the friction
        cone on a side), lever (gravity's lever arm beyond ``max_com_distance_m``)."""
        passes = {"fit": self.fits, "sweep": ~self.collides, "cone": self.in_cone,
                  "lever": self.com_distance_m <= settings.max_com_distance_m}
        return {name: self.contacts & ~ok & np.all(
            [other for key, other in passes.items() if key != name], axis=0)
            for name, ok in passes.items()}


def _cast(client: int, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                        np.ndarray, np.ndarray]:
    """Body id (-1 none), hit fraction, hit position (3,) and normal (3,) of each ray."""
    ids, fractions, positions, normals = [], [], [], []
    for start in range(0, len(starts), MAX_RAYS_PER_BATCH):
        chunk = slice(start, start + MAX_RAYS_PER_BATCH)
        hits = p.rayTestBatch(starts[chunk].tolist(), ends[chunk].tolist(),
                              physicsClientId=client)
        ids += [h[0] for h in hits]
        fractions += [h[2] for h in hits]
        positions += [h[3] for h in hits]
        normals += [h[4] for h in hits]
    return (np.array(ids, dtype=np.int64), np.array(fractions), np.array(positions),
            np.array(normals))


def _to_world(positions: np.ndarray, rotations: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Grasp-frame points local (N, R, 3) -> world (N, R, 3)."""
    return positions[:, None] + np.einsum("nij,nrj->nri", rotations, local)


def analyse_grasps(client: int, target: int, positions: np.ndarray, rotations: np.ndarray,
                   geometry: GripperGeometry, settings: AnalyticSettings | None = None
                   ) -> AnalyticGrasps:
    """Analytic test of N grasp poses (positions (N, 3) metres, rotations (N, 3, 3) grasp frame
    to world) on body ``target`` in its current pose; see the module docstring."""
    settings = settings or AnalyticSettings()
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    rotations = np.asarray(rotations, dtype=np.float64).reshape(-1, 3, 3)
    n = len(positions)
    g = geometry
    half_stroke = g.stroke_m / 2
    pad = np.column_stack([np.zeros(len(_PAD_GRID)), _PAD_GRID[:, 0] * g.pad_width_m,
                           _PAD_GRID[:, 1] * g.pad_length_m])
    rays = len(pad)
    left_start = pad + [-half_stroke, 0, 0]
    left_end = pad + [half_stroke, 0, 0]
    closing_start = np.concatenate([left_start, left_end])  # left jaw's rays, then right's
    closing_end = np.concatenate([left_end, left_start])
    ids, frac, _, normals = _cast(
        client, _to_world(positions, rotations, np.broadcast_to(closing_start, (n, 2 * rays, 3))
                          ).reshape(-1, 3),
        _to_world(positions, rotations, np.broadcast_to(closing_end, (n, 2 * rays, 3))
                  ).reshape(-1, 3))
    ids, frac = ids.reshape(n, 2, rays), frac.reshape(n, 2, rays)
    normals = normals.reshape(n, 2, rays, 3)
    on_target = ids == target
    other_first = (ids >= 0) & ~on_target
    # Distance each jaw travels from fully open to its hit (inf where it hits nothing).
    travel = np.where(on_target, frac * g.stroke_m, np.inf)
    first = travel.min(axis=2)
    contacts = np.all(np.isfinite(first), axis=1) & ~other_first.any(axis=(1, 2))
    reach = np.where(np.isfinite(first), half_stroke - first, np.nan)  # |x| of each contact
    width = np.where(contacts, 2 * np.fmax(reach[:, 0], reach[:, 1]), np.nan)

    band = on_target & (travel <= first[:, :, None] + settings.contact_band_m)
    closing_axis = rotations[:, :, 0]  # (N, 3)
    # A jaw's contact normal points back towards it: -x for the left jaw, +x for the right.
    facing = np.einsum("nsrk,nk->nsr", normals, closing_axis) * np.array([-1.0, 1.0])[:, None]
    in_cone = band & (facing >= settings.cone_cos)
    mean_normal = np.where(band[..., None], normals, 0.0).sum(axis=2)
    norm = np.linalg.norm(mean_normal, axis=2)
    mean_facing = np.einsum("nsk,nk->ns", mean_normal, closing_axis) * np.array([-1.0, 1.0])
    mean_facing = np.where(norm > 0, mean_facing / np.maximum(norm, 1e-12), 0.0)
    alignment = np.clip((mean_facing.min(axis=1) - settings.cone_cos)
                        / (1 - settings.cone_cos), 0.0, 1.0)
    support = band.sum(axis=2).min(axis=1) / rays

    fits = np.nan_to_num(width, nan=np.inf) + settings.fit_margin_m <= g.stroke_m + 1e-9
    open_half = np.minimum(np.nan_to_num(width, nan=0.0) + settings.width_margin_m,
                           g.stroke_m) / 2
    # Sweeps only where the jaws could hold the target (the others are invalid anyway).
    swept = contacts & fits
    collides = np.zeros(n, dtype=bool)
    collides[swept] = _sweep_hits(client, positions[swept], rotations[swept], open_half[swept],
                                  g, settings)

    com = np.asarray(p.getBasePositionAndOrientation(target, physicsClientId=client)[0])
    mid = positions + closing_axis * (
        np.nan_to_num(reach[:, 1] - reach[:, 0], nan=0.0) / 2)[:, None]
    # Lever arm of gravity about the closing line: only the horizontal offset twists.
    twist = np.cross(com - mid, [0.0, 0.0, -1.0])
    com_distance = np.abs(np.einsum("nk,nk->n", twist, closing_axis))
    centring = np.clip(1 - com_distance / settings.com_scale_m, 0.0, 1.0)

    cone = in_cone.any(axis=2).all(axis=1)
    valid = contacts & fits & ~collides & cone & (com_distance <= settings.max_com_distance_m)
    score = np.where(valid, (alignment + support + centring) / 3, 0.0)
    return AnalyticGrasps(valid, score, width, collides, contacts, alignment, support, centring,
                          com_distance, fits, cone)


def _sweep_hits(client: int, positions: np.ndarray, rotations: np.ndarray, open_half: np.ndarray,
                g: GripperGeometry, settings: AnalyticSettings) -> np.ndarray:
    """(N,) whether the fingers opened to +-open_half or the palm hit anything on approach."""
    n = len(positions)
    if n == 0:
        return np.zeros(0, dtype=bool)
    back = settings.pregrasp_distance_m
    faces = []
    for side in (-1.0, 1.0):
        for depth in (0.0, g.pad_thickness_m):
            x = side * (open_half + depth)
            for y in _ACROSS * g.pad_width_m:
                faces.append(np.column_stack([x, np.full(n, y)]))
    fingers = np.stack(faces, axis=1)  # (N, 12, 2)
    palm_xy = np.array([(x, y) for x in _ACROSS * g.palm_size_m[0]
                        for y in _ACROSS * g.palm_size_m[1]])
    tip, face = g.fingertip_z_m, g.palm_face_z_m
    finger_end = np.concatenate([fingers, np.full((n, fingers.shape[1], 1), tip)], axis=2)
    palm_end = np.concatenate([np.broadcast_to(palm_xy, (n, len(palm_xy), 2)),
                               np.full((n, len(palm_xy), 1), face)], axis=2)
    ends = np.concatenate([finger_end, palm_end], axis=1)
    starts = ends - np.array([0.0, 0.0, back])
    ids, _, _, _ = _cast(client, _to_world(positions, rotations, starts).reshape(-1, 3),
                         _to_world(positions, rotations, ends).reshape(-1, 3))
    return (ids.reshape(n, -1) >= 0).any(axis=1)
