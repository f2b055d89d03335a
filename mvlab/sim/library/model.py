"""An object model in memory: coloured solid parts, before it is written as a URDF."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from mvlab.sim.library import shapes

RGBA = tuple[float, float, float, float]


@dataclass(frozen=True)
class Part:
    """One visual piece of an object: a watertight mesh (metres) drawn in one colour."""

    name: str
    mesh: trimesh.Trimesh
    rgba: RGBA


@dataclass(frozen=True)
class ObjectModel:
    """A generated object: its parts in the object frame plus physical material properties.

    Object frame: z up, origin at the centre of the bottom face of the axis-aligned bounding box,
    and the object rests stably on the plane z = 0 in this pose.
    solid: union of all parts, the body used for mass, inertia and collision.
    density: effective density of the enclosed solid, kg/m^3 (hollow goods count their contents).
    cells: collision grid (cells along x, y, z) for a concave object, None for its convex hull.
    friction: lateral friction coefficient of the surface material.
    """

    category: str
    parts: tuple[Part, ...]
    solid: trimesh.Trimesh
    density: float
    cells: tuple[int, int, int] | None
    friction: float

    @property
    def extents(self) -> np.ndarray:
        """Bounding-box size (x, y, z), metres."""
        return np.ptp(self.solid.bounds, axis=0)

    @property
    def mass(self) -> float:
        """Mass in kilograms: density times enclosed volume."""
        return float(self.density * self.solid.volume)


def resting_rotation(solid: trimesh.Trimesh) -> np.ndarray:
    """4x4 rotation (no yaw) onto the statically stable resting facet nearest the current pose.

    A pose is stable when the centre of mass projects inside the supporting hull facet;
    the nearest one is the facet whose outward normal is closest to straight down.
    """
    down = np.array([0.0, 0.0, -1.0])
    hull = solid.convex_hull
    com = solid.center_mass
    normals = hull.face_normals
    tri = hull.triangles
    # Project the centre of mass onto each facet's plane and test it against the facet polygon
    # (coplanar triangles of a facet share the plane, so testing triangles suffices).
    offset = np.einsum("ij,ij->i", tri[:, 0] - com, normals)
    foot = com + offset[:, None] * normals
    edges = np.roll(tri, -1, axis=1) - tri
    rel = foot[:, None, :] - tri
    inside = np.all(np.einsum("ij,ikj->ik", normals, np.cross(edges, rel)) >= -1e-12, axis=1)
    if not inside.any():
        raise ValueError("solid has no stable resting facet")
    candidates = normals[inside]
    best = candidates[np.argmax(candidates @ down)]
    return trimesh.geometry.align_vectors(best, down)


def placed(category: str, parts: list[Part], density: float,
           cells: tuple[int, int, int] | None, friction: float) -> ObjectModel:
    """Model turned onto its nearest stable resting facet, bounding-box bottom centre at origin."""
    solid = shapes.union([p.mesh for p in parts])
    turn = resting_rotation(solid)
    solid = solid.copy()
    solid.apply_transform(turn)
    lo, hi = solid.bounds
    offset = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    solid.apply_translation(offset)
    moved = []
    for p in parts:
        mesh = p.mesh.copy()
        mesh.apply_transform(turn)
        mesh.apply_translation(offset)
        moved.append(Part(p.name, mesh, p.rgba))
    return ObjectModel(category, tuple(moved), solid, float(density), cells, float(friction))


def colour(rng: np.random.Generator, palette: list[tuple[float, float, float]],
           jitter: float = 0.05) -> RGBA:
    """Opaque RGBA: one palette entry (RGB in [0, 1]) chosen at random, each channel jittered."""
    base = np.asarray(palette[int(rng.integers(len(palette)))], dtype=float)
    rgb = np.clip(base + rng.uniform(-jitter, jitter, size=3), 0.0, 1.0)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def shade(rgba: RGBA, factor: float) -> RGBA:
    """Same hue, brightness times ``factor`` (clipped to [0, 1])."""
    rgb = np.clip(np.asarray(rgba[:3]) * factor, 0.0, 1.0)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), rgba[3])
