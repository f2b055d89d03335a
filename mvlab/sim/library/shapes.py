"""Parametric solid primitives for procedural objects (all lengths in metres).

Every function returns a watertight, outward-oriented ``trimesh.Trimesh``: revolved profiles,
star-shaped (radially deformed) blobs, rounded boxes, swept tubes, extruded 2D outlines, and
manifold booleans to combine them.
"""

from __future__ import annotations

import numpy as np
import trimesh
from shapely.geometry import Polygon

# Angular resolution of revolved and swept surfaces (segments per full turn).
SECTIONS = 40


def _oriented(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Drop unused vertices and flip the winding if the enclosed volume came out negative."""
    mesh.remove_unreferenced_vertices()
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def revolved(profile: np.ndarray, sections: int = SECTIONS) -> trimesh.Trimesh:
    """Solid of revolution about +z of a (radius, height) polyline that starts and ends on the axis.

    A hollow object (bowl, mug) is one profile that runs up the outside, over the lip and back
    down the inside to the axis.
    """
    profile = np.asarray(profile, dtype=float)
    if profile.ndim != 2 or profile.shape[1] != 2 or len(profile) < 3:
        raise ValueError(f"revolved profile must be (n>=3, 2) [radius, z], got {profile.shape}")
    if profile[0, 0] != 0.0 or profile[-1, 0] != 0.0 or np.any(profile[1:-1, 0] <= 0.0):
        raise ValueError("revolved profile must start and end on the axis (radius 0) "
                         "with positive radii between")
    mesh = trimesh.creation.revolve(profile, sections=sections)
    return _oriented(mesh)


def directions(subdivisions: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions (n, 3) of an icosphere and its triangles, the grid for star-shaped solids."""
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(sphere.vertices), np.asarray(sphere.faces)


def star_solid(radii: np.ndarray, dirs: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """Star-shaped solid: vertex i sits at ``radii[i] * dirs[i]``; radii (n,) or per axis (n, 3)."""
    radii = np.asarray(radii, dtype=float)
    if np.any(radii <= 0):
        raise ValueError("star_solid radii must be positive")
    verts = dirs * (radii[:, None] if radii.ndim == 1 else radii)
    return _oriented(trimesh.Trimesh(verts, faces, process=False))


def bumps(dirs: np.ndarray, rng: np.random.Generator, count: int, amplitude: float,
          width: float) -> np.ndarray:
    """Smooth random radial modulation (n,): sum of ``count`` Gaussian bumps on the sphere.

    amplitude: relative height of each bump (signed at random); width: angular width, radians.
    """
    centres = rng.normal(size=(count, 3))
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    heights = amplitude * rng.uniform(-1.0, 1.0, size=count)
    angle = np.arccos(np.clip(dirs @ centres.T, -1.0, 1.0))
    return (heights * np.exp(-0.5 * (angle / width) ** 2)).sum(axis=1)


def rounded_box(extents: np.ndarray | tuple, radius: float, segments: int = 4) -> trimesh.Trimesh:
    """Box of full ``extents`` (x, y, z) centred at the origin with edges rounded by ``radius``."""
    extents = np.asarray(extents, dtype=float)
    radius = float(min(radius, 0.49 * extents.min()))
    if radius <= 0:
        return trimesh.creation.box(extents=extents)
    corner = trimesh.creation.uv_sphere(radius=radius, count=[segments * 2 + 1, segments * 4])
    half = extents / 2 - radius
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    points = (signs[:, None, :] * half + corner.vertices[None, :, :]).reshape(-1, 3)
    return _oriented(trimesh.convex.convex_hull(points))


def tube(path: np.ndarray, rx: np.ndarray, ry: np.ndarray, normal: np.ndarray | tuple,
         section: np.ndarray | None = None, sides: int = 24) -> trimesh.Trimesh:
    """Closed tube swept along a planar polyline ``path`` (n, 3) with elliptic rings.

    rx (n,): ring half-width in the path's plane; ry (n,): half-height along ``normal`` (the
    plane's normal); section (sides,): optional radial multiplier around each ring (ridges).
    The two ends are closed by flat caps.
    """
    path = np.asarray(path, dtype=float)
    n = len(path)
    rx = np.broadcast_to(np.asarray(rx, dtype=float), (n,))
    ry = np.broadcast_to(np.asarray(ry, dtype=float), (n,))
    if n < 2 or np.any(rx <= 0) or np.any(ry <= 0):
        raise ValueError("tube needs >= 2 path points and positive ring radii")
    up = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    side = np.cross(tangent, up)
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    phi = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    mult = np.ones(sides) if section is None else np.asarray(section, dtype=float)
    ring = (path[:, None, :]
            + (rx[:, None] * np.cos(phi) * mult)[..., None] * side[:, None, :]
            + (ry[:, None] * np.sin(phi) * mult)[..., None] * up[None, None, :])
    verts = np.vstack([ring.reshape(-1, 3), path[0], path[-1]])
    i = np.arange(n - 1)[:, None] * sides
    j = np.arange(sides)[None, :]
    a, b = i + j, i + (j + 1) % sides
    c, d = a + sides, b + sides
    wall = np.concatenate([np.stack([a, b, d], -1), np.stack([a, d, c], -1)]).reshape(-1, 3)
    start, end = n * sides, n * sides + 1
    cap0 = np.stack([np.full(sides, start), (j[0] + 1) % sides, j[0]], -1)
    cap1 = np.stack([np.full(sides, end), (n - 1) * sides + j[0],
                     (n - 1) * sides + (j[0] + 1) % sides], -1)
    faces = np.vstack([wall, cap0, cap1])
    return _oriented(trimesh.Trimesh(verts, faces, process=False))


def arc(radius: float, angle: float, count: int, centre: tuple = (0.0, 0.0, 0.0),
        start: float = 0.0) -> np.ndarray:
    """Points (count, 3) on a circular arc in the xz plane, from angle ``start`` (radians)."""
    t = start + np.linspace(0.0, angle, count)
    return np.asarray(centre) + radius * np.stack([np.cos(t), np.zeros_like(t), np.sin(t)], -1)


def extruded(outline: Polygon, height: float, z0: float = 0.0) -> trimesh.Trimesh:
    """Prism of a shapely outline (holes allowed) from z0 to z0 + height."""
    if outline.is_empty or not outline.is_valid or outline.geom_type != "Polygon":
        raise ValueError(f"extruded needs one valid polygon, got {outline.geom_type}")
    mesh = trimesh.creation.extrude_polygon(outline, height, engine="manifold")
    mesh.apply_translation([0.0, 0.0, z0])
    return _oriented(mesh)


def cylinder(radius: float, height: float, z0: float = 0.0,
             sections: int = SECTIONS) -> trimesh.Trimesh:
    """Upright cylinder from z0 to z0 + height."""
    return revolved(np.array([[0, z0], [radius, z0], [radius, z0 + height], [0, z0 + height]]),
                    sections)


def union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Boolean union (manifold engine); a single mesh is returned unchanged."""
    if len(meshes) == 1:
        return meshes[0]
    return _oriented(trimesh.boolean.union(meshes, engine="manifold"))


def difference(mesh: trimesh.Trimesh, cutters: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    """Boolean difference ``mesh - cutters`` (manifold engine)."""
    return _oriented(trimesh.boolean.difference([mesh, *cutters], engine="manifold"))


def band(body: trimesh.Trimesh, axis: np.ndarray | tuple, lo: float, hi: float,
         grow: float = 0.004, gap: float = 0.0004) -> trimesh.Trimesh:
    """A painted band of ``body``: its slab lo <= p . axis <= hi, inflated about the body's
    bounding-box centre by ``grow`` (relative) but at least ``gap`` metres per axis, so that it
    covers the body's surface there without depth fighting.

    Used for labels, stripes, blushes and caps drawn in a second colour.
    """
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    centre = body.bounds.mean(axis=0)
    half = np.ptp(body.bounds, axis=0) / 2
    scale = np.eye(4)
    scale[:3, :3] = np.diag(1.0 + np.maximum(grow, gap / half))
    shell = body.copy()
    shell.apply_translation(-centre)
    shell.apply_transform(scale)
    shell.apply_translation(centre)
    size = 8.0 * float(half.max()) + 1.0
    slab = trimesh.creation.box(extents=[size, size, hi - lo])
    slab.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], axis))
    slab.apply_translation(axis * (lo + hi) / 2)
    out = trimesh.boolean.intersection([shell, slab], engine="manifold")
    if out.is_empty or out.volume <= 0:
        raise ValueError(f"band [{lo}, {hi}] along {axis} misses the body")
    return _oriented(out)


def lay_on_side(mesh: trimesh.Trimesh, sections: int = SECTIONS) -> trimesh.Trimesh:
    """Turn a solid of revolution about z so that its axis lies along x with a flat facet down."""
    out = mesh.copy()
    out.apply_transform(trimesh.transformations.rotation_matrix(np.pi / sections, [0, 0, 1]))
    out.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return out


def rotated(mesh: trimesh.Trimesh, angle: float, axis: tuple) -> trimesh.Trimesh:
    """Copy of ``mesh`` rotated by ``angle`` radians about ``axis`` through the origin."""
    out = mesh.copy()
    out.apply_transform(trimesh.transformations.rotation_matrix(angle, axis))
    return out


def moved(mesh: trimesh.Trimesh, offset: tuple | np.ndarray) -> trimesh.Trimesh:
    """Copy of ``mesh`` translated by ``offset`` metres."""
    out = mesh.copy()
    out.apply_translation(offset)
    return out


def superquadric_radius(dirs: np.ndarray, semi_axes: tuple, p: float, q: float) -> np.ndarray:
    """Radius (n,) along unit ``dirs`` of the surface |x/a|^p + |y/b|^p + |z/c|^q = 1.

    p shapes the horizontal outline (2 ellipse, large = box), q the vertical one (pillows, slabs).
    Solved by vectorised bisection since mixed exponents have no closed form.
    """
    a, b, c = semi_axes
    lo = np.zeros(len(dirs))
    hi = np.full(len(dirs), 2.0 * max(a, b, c))
    for _ in range(40):
        r = (lo + hi) / 2
        f = (np.abs(r * dirs[:, 0] / a) ** p + np.abs(r * dirs[:, 1] / b) ** p
             + np.abs(r * dirs[:, 2] / c) ** q)
        inside = f < 1.0
        lo = np.where(inside, r, lo)
        hi = np.where(inside, hi, r)
    return (lo + hi) / 2


def flattened_bottom(mesh: trimesh.Trimesh, depth: float) -> trimesh.Trimesh:
    """Copy whose lowest ``depth`` metres are pressed flat: a resting facet for round solids."""
    verts = np.array(mesh.vertices)
    floor = verts[:, 2].min() + depth
    verts[:, 2] = np.maximum(verts[:, 2], floor)
    return trimesh.Trimesh(verts, np.array(mesh.faces), process=False)
