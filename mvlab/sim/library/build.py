"""Object models -> URDF files on disk: visuals, mass and inertia, collision pieces, cache.

Each instance is written to its own directory under the cache directory, named after a hash of
(category, index, seed, library version); the directory is assembled in a temporary sibling and
renamed into place, so readers never see a half-written object and a second call is instant.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import zlib
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from mvlab.sim.library.categories import REGISTRY, generate
from mvlab.sim.library.collision import METHODS, collision_pieces
from mvlab.sim.library.model import ObjectModel
from mvlab.sim.objects import ObjectSpec

# Bump whenever generated geometry, colours or file layout change: it keys the cache.
LIBRARY_VERSION = "2"
DEFAULT_CACHE_DIR = Path("recordings/cache/objects")
URDF_NAME = "object.urdf"
# Rolling and spinning resistance, metres (lever arm of the contact's normal force). Without it
# pybullet's solver sets small lying cylinders (batteries, markers) rolling from rest.
ROLLING_FRICTION_M = 0.001

def instance_rng(category: str, index: int, seed: int) -> np.random.Generator:
    """Generator for one instance, independent of which other categories exist."""
    if category not in REGISTRY:
        raise ValueError(f"unknown object category {category!r}; known: {sorted(REGISTRY)}")
    if int(index) != index or index < 0:
        raise ValueError(f"instance index must be a non-negative integer, got {index!r}")
    if int(seed) != seed or seed < 0:
        raise ValueError(f"library seed must be a non-negative integer, got {seed!r}")
    return np.random.default_rng([int(seed), zlib.crc32(category.encode()), int(index)])


def generate_model(category: str, index: int, seed: int) -> ObjectModel:
    """The in-memory model of one instance (cheap: no decomposition, nothing written)."""
    return generate(category, instance_rng(category, index, seed))


def _fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def inertia_frame(model: ObjectModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre of mass (m), inertial-frame rpy (rad) and principal moments (kg m^2).

    When the tensor is diagonal in the object frame (to 0.1 %) the frame is not rotated, so
    pybullet's base orientation equals the object's; otherwise the principal axes are matched
    to the nearest object axes so that the rotation stays small.
    """
    solid = model.solid.copy()
    solid.density = model.density
    tensor = np.asarray(solid.moment_inertia)
    off = tensor - np.diag(np.diag(tensor))
    if np.abs(off).max() <= 1e-3 * np.abs(tensor).max():
        return np.asarray(solid.center_mass), np.zeros(3), np.diag(tensor).copy()
    moments, vectors = np.linalg.eigh(tensor)
    order = np.argmax(np.abs(vectors), axis=0)
    if len(set(order)) < 3:
        order = np.arange(3)
    axes = np.zeros((3, 3))
    principal = np.zeros(3)
    axes[:, order] = vectors * np.sign(vectors[order, np.arange(3)])
    principal[order] = moments
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    rpy = Rotation.from_matrix(axes).as_euler("xyz")
    return np.asarray(solid.center_mass), rpy, principal


def inertial_xml(model: ObjectModel) -> str:
    """URDF <inertial>: mass (kg), centre of mass, principal moments and their frame."""
    com, rpy, moments = inertia_frame(model)
    return (f'    <inertial>\n      <origin xyz="{_fmt(com)}" rpy="{_fmt(rpy)}"/>\n'
            f'      <mass value="{model.mass:.9g}"/>\n'
            f'      <inertia ixx="{moments[0]:.9g}" ixy="0" ixz="0" iyy="{moments[1]:.9g}" iyz="0"'
            f' izz="{moments[2]:.9g}"/>\n    </inertial>\n')


def _write_obj(mesh: trimesh.Trimesh, path: Path) -> None:
    path.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=True,
                                                    include_color=False, include_texture=False,
                                                    digits=6))


def write_object(model: ObjectModel, pieces: list[trimesh.Trimesh], directory: Path,
                 name: str) -> Path:
    """Write visual OBJs (one per coloured part), collision OBJs and the URDF into directory."""
    directory.mkdir(parents=True, exist_ok=True)
    link = [f'<?xml version="1.0"?>\n<robot name="{name}">\n  <link name="base">\n',
            f'    <contact>\n      <lateral_friction value="{model.friction:.9g}"/>\n'
            f'      <rolling_friction value="{ROLLING_FRICTION_M}"/>\n'
            f'      <spinning_friction value="{ROLLING_FRICTION_M}"/>\n'
            '    </contact>\n', inertial_xml(model)]
    for i, part in enumerate(model.parts):
        file = f"visual_{i:02d}_{part.name}.obj"
        _write_obj(part.mesh, directory / file)
        link.append(f'    <visual name="{part.name}">\n      <geometry><mesh filename="{file}"/>'
                    f'</geometry>\n      <material name="{name}_m{i}"><color rgba="'
                    f'{_fmt(part.rgba)}"/></material>\n    </visual>\n')
    for i, piece in enumerate(pieces):
        file = f"collision_{i:02d}.obj"
        _write_obj(piece, directory / file)
        link.append(f'    <collision>\n      <geometry><mesh filename="{file}"/></geometry>\n'
                    '    </collision>\n')
    link.append("  </link>\n</robot>\n")
    urdf = directory / URDF_NAME
    urdf.write_text("".join(link))
    return urdf


def _metadata(model: ObjectModel, category: str, index: int, seed: int, method: str,
              pieces: int) -> dict:
    return {"category": category, "index": index, "seed": seed, "version": LIBRARY_VERSION,
            "collision_method": method,
            "mass_kg": model.mass, "volume_m3": float(model.solid.volume),
            "extents_m": [float(v) for v in model.extents], "density_kg_m3": model.density,
            "collision_cells": model.cells, "collision_pieces": pieces,
            "parts": [{"name": p.name, "rgba": list(p.rgba)} for p in model.parts]}


def instance_key(category: str, index: int, seed: int, method: str = "grid") -> str:
    """Cache key: hash of what determines the instance's files."""
    text = json.dumps([category, int(index), int(seed), LIBRARY_VERSION, method])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_instance(category: str, index: int, seed: int,
                   cache_dir: str | Path = DEFAULT_CACHE_DIR,
                   collision: str = "grid") -> ObjectSpec:
    """Spec of instance ``index`` of ``category``, generating and caching its files if needed.

    collision: how concave objects are decomposed, "grid" (fast) or "coacd".
    """
    rng = instance_rng(category, index, seed)
    if collision not in METHODS:
        raise ValueError(f"collision must be one of {METHODS}, got {collision!r}")
    root = Path(cache_dir).resolve()
    key = instance_key(category, index, seed, collision)
    final = root / f"{category}_{int(index):03d}_{key}"
    spec = ObjectSpec(urdf=str(final / URDF_NAME), category=category,
                      instance_id=f"{category}_{int(index)}", scale=1.0, source="synthetic")
    if (final / URDF_NAME).is_file():
        return spec
    model = generate(category, rng)
    pieces = collision_pieces(model.solid, model.cells, collision, int(rng.integers(2**31 - 1)))
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=root))
    try:
        tmp.chmod(0o755)
        write_object(model, pieces, tmp, spec.instance_id)
        meta = _metadata(model, category, int(index), int(seed), collision, len(pieces))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
        os.rename(tmp, final)
    except OSError:
        if not (final / URDF_NAME).is_file():
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return spec
