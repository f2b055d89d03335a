"""One set of object physics for every object set: mass from volume, computed inertia, friction.

URDFs from different sources state very different dynamics (pybullet's random_urdfs: 0.1 kg,
1 kg m^2 inertia, friction 1.0; the procedural library: its own density and friction 0.6), so
grasps learned on one set do not transfer to the other. When an object is loaded, its collision
shapes as pybullet holds them (meshes as their convex hulls, scaled; boxes, spheres, cylinders)
give its volume V (m^3) and inertia tensor; mass = density x V, the diagonal of the tensor about
the link's inertial frame becomes its inertia, and the contact friction is set, replacing
whatever the file says. The inertial frame itself (origin and axes) stays as the URDF puts it:
pybullet cannot move it after loading (the library puts it at the centre of mass).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pybullet as p
import trimesh
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class ObjectPhysics:
    """Dynamics applied to every loaded object.

    density_kg_m3: effective density of the enclosed volume (household goods are partly hollow:
    400 kg/m^3 gives a 1 l bottle 0.4 kg); lateral_friction: Coulomb coefficient of the object's
    surface (Bullet multiplies it with the other body's, the pads' 1.0); rolling_friction_m /
    spinning_friction_m: resistance lever arms in metres, which keep small lying cylinders from
    rolling away from rest.
    """

    density_kg_m3: float = 400.0
    lateral_friction: float = 0.6
    rolling_friction_m: float = 0.001
    spinning_friction_m: float = 0.001

    def __post_init__(self) -> None:
        if not (np.isfinite(self.density_kg_m3) and self.density_kg_m3 > 0):
            raise ValueError(f"ObjectPhysics.density_kg_m3 must be > 0, got {self.density_kg_m3}")
        for name in ("lateral_friction", "rolling_friction_m", "spinning_friction_m"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"ObjectPhysics.{name} must be >= 0, got {value}")


@lru_cache(maxsize=4096)
def _mesh_hull(filename: str, scale: tuple[float, float, float]) -> trimesh.Trimesh:
    """Convex hull of a scaled mesh file (what pybullet collides with for a convex mesh)."""
    mesh = trimesh.load(filename, force="mesh", process=False)
    return trimesh.Trimesh(np.asarray(mesh.vertices) * np.asarray(scale)).convex_hull


def _shape_mesh(geometry: int, dimensions: tuple, filename: bytes) -> trimesh.Trimesh:
    """The solid of one pybullet collision shape in its own frame (metres)."""
    if geometry == p.GEOM_MESH:
        return _mesh_hull(filename.decode(), tuple(float(d) for d in dimensions))
    if geometry == p.GEOM_BOX:
        return trimesh.creation.box(extents=np.asarray(dimensions, dtype=float))
    if geometry == p.GEOM_SPHERE:
        return trimesh.creation.icosphere(radius=float(dimensions[0]))
    if geometry in (p.GEOM_CYLINDER, p.GEOM_CAPSULE):
        height, radius = float(dimensions[0]), float(dimensions[1])
        if geometry == p.GEOM_CYLINDER:
            return trimesh.creation.cylinder(radius=radius, height=height)
        return trimesh.creation.capsule(height=height, radius=radius)
    raise ValueError(f"collision geometry type {geometry} has no volume (planes cannot be "
                     "simulated objects)")


def link_solids(client: int, body: int, link: int) -> list[trimesh.Trimesh]:
    """The collision solids of one link in the link's inertial frame (metres)."""
    solids = []
    for shape in p.getCollisionShapeData(body, link, physicsClientId=client):
        geometry, dimensions, filename, position, orientation = shape[2:7]
        solid = _shape_mesh(geometry, dimensions, filename).copy()
        transform = np.eye(4)
        transform[:3, :3] = Rotation.from_quat(orientation).as_matrix()
        transform[:3, 3] = position
        solid.apply_transform(transform)
        solids.append(solid)
    return solids


def mass_properties(solids: list[trimesh.Trimesh], density_kg_m3: float
                    ) -> tuple[float, np.ndarray]:
    """Mass (kg) and inertia diagonal (3,) kg m^2 about the frame origin of solids of a density.

    Overlapping pieces are counted twice (convex decompositions barely overlap).
    """
    mass, tensor = 0.0, np.zeros((3, 3))
    for solid in solids:
        volume = abs(float(solid.volume))
        if volume <= 0:
            continue
        m = density_kg_m3 * volume
        c = np.asarray(solid.center_mass)
        about_com = np.asarray(solid.moment_inertia) * (m / volume)
        tensor += about_com + m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
        mass += m
    return mass, np.abs(np.diag(tensor)).copy()


def apply_object_physics(client: int, body: int, physics: ObjectPhysics) -> float:
    """Set mass, inertia and friction of every link of a loaded body; returns its mass (kg)."""
    total = 0.0
    for link in range(-1, p.getNumJoints(body, physicsClientId=client)):
        mass, inertia = mass_properties(link_solids(client, body, link), physics.density_kg_m3)
        if mass <= 0:
            raise ValueError(f"body {body} link {link}: collision shapes enclose no volume")
        p.changeDynamics(body, link, mass=mass, localInertiaDiagonal=inertia.tolist(),
                         lateralFriction=physics.lateral_friction,
                         rollingFriction=physics.rolling_friction_m,
                         spinningFriction=physics.spinning_friction_m, physicsClientId=client)
        total += mass
    return total
