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

import coacd
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from mvlab.sim.library.categories import REGISTRY, generate
from mvlab.sim.library.model import ObjectModel
from mvlab.sim.objects import ObjectSpec

# Bump whenever generated geometry, colours or file layout change: it keys the cache.
LIBRARY_VERSION = "1"
DEFAULT_CACHE_DIR = Path("recordings/cache/objects")
URDF_NAME = "object.urdf"

# Convex decomposition settings for concave objects: coarse but fast (about 2 s an object).
COACD_SETTINGS = dict(threshold=0.08, max_convex_hull=8, preprocess_mode="off", resolution=1000,
                      mcts_iterations=40, mcts_nodes=10, mcts_max_depth=2)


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


def collision_pieces(model: ObjectModel, rng: np.random.Generator) -> list[trimesh.Trimesh]:
    """Convex collision pieces: the convex hull, or a coacd decomposition for concave objects."""
    if not model.concave:
        return [model.solid.convex_hull]
    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.asarray(model.solid.vertices), np.asarray(model.solid.faces))
    parts = coacd.run_coacd(mesh, seed=int(rng.integers(2**31 - 1)), **COACD_SETTINGS)
    hulls = [trimesh.Trimesh(v, f).convex_hull for v, f in parts]
    return [h for h in hulls if h.volume > 0]


def _fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def inertial_xml(model: ObjectModel) -> str:
    """URDF <inertial>: mass (kg), centre of mass, principal moments (kg m^2) and their axes."""
    solid = model.solid.copy()
    solid.density = model.density
    moments = solid.principal_inertia_components
    axes = np.array(solid.principal_inertia_vectors).T
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    rpy = Rotation.from_matrix(axes).as_euler("xyz")
    return (f'    <inertial>\n      <origin xyz="{_fmt(solid.center_mass)}" rpy="{_fmt(rpy)}"/>\n'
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


def _metadata(model: ObjectModel, category: str, index: int, seed: int, pieces: int) -> dict:
    return {"category": category, "index": index, "seed": seed, "version": LIBRARY_VERSION,
            "mass_kg": model.mass, "volume_m3": float(model.solid.volume),
            "extents_m": [float(v) for v in model.extents], "density_kg_m3": model.density,
            "concave": model.concave, "collision_pieces": pieces,
            "parts": [{"name": p.name, "rgba": list(p.rgba)} for p in model.parts]}


def instance_key(category: str, index: int, seed: int) -> str:
    """Cache key: hash of what determines the instance's files."""
    text = json.dumps([category, int(index), int(seed), LIBRARY_VERSION])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_instance(category: str, index: int, seed: int,
                   cache_dir: str | Path = DEFAULT_CACHE_DIR) -> ObjectSpec:
    """Spec of instance ``index`` of ``category``, generating and caching its files if needed."""
    rng = instance_rng(category, index, seed)
    root = Path(cache_dir).resolve()
    final = root / f"{category}_{int(index):03d}_{instance_key(category, index, seed)}"
    spec = ObjectSpec(urdf=str(final / URDF_NAME), category=category,
                      instance_id=f"{category}_{int(index)}", scale=1.0, source="synthetic")
    if (final / URDF_NAME).is_file():
        return spec
    model = generate(category, rng)
    pieces = collision_pieces(model, rng)
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=root))
    try:
        tmp.chmod(0o755)
        write_object(model, pieces, tmp, spec.instance_id)
        meta = _metadata(model, category, int(index), int(seed), len(pieces))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=1))
        os.rename(tmp, final)
    except OSError:
        if not (final / URDF_NAME).is_file():
            raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return spec
