"""Object physics: one density, friction and computed inertia for every object set."""

from pathlib import Path

import numpy as np
import pybullet as p
import pybullet_data
import pytest
import trimesh

from mvlab.run.objects import resolve_object_set
from mvlab.sim.physics import ObjectPhysics
from mvlab.sim.world import World, WorldConfig

PHYSICS = ObjectPhysics(density_kg_m3=500.0, lateral_friction=0.7)


def _library_object(tmp_path: Path):
    return resolve_object_set("synthetic", cache_dir=tmp_path, seed=0, categories=["apple"],
                              instances_per_category=1)[0]


def _random_urdf():
    return resolve_object_set("random_urdfs", cache_dir=Path("."), seed=0)[0]


def _dynamics(world: World, spec) -> dict:
    body = world.load_object(spec, (0.5, 0.0, 0.9))
    info = p.getDynamicsInfo(body, -1, physicsClientId=world.client)
    return {"mass": info[0], "friction": info[1], "inertia": np.array(info[2]),
            "rolling": info[6], "spinning": info[7]}


def test_mass_is_hull_volume_times_density_and_inertia_is_computed():
    spec = _random_urdf()
    with World(WorldConfig(physics=PHYSICS)) as world:
        got = _dynamics(world, spec)
    mesh = trimesh.load(Path(pybullet_data.getDataPath()) / "random_urdfs/000/000.obj",
                        force="mesh")
    volume = trimesh.Trimesh(mesh.vertices * 0.015).convex_hull.volume  # the URDF's scale
    assert got["mass"] == pytest.approx(500.0 * volume, rel=1e-6)
    # The URDF states 0.1 kg and inertia (1, 1, 0) kg m^2; neither survives.
    assert got["mass"] != pytest.approx(0.1)
    assert np.all(got["inertia"] > 0) and np.all(got["inertia"] < 1e-3)
    assert got["friction"] == pytest.approx(0.7)


def test_physics_settings_are_the_same_for_every_object_set(tmp_path):
    library, random_urdf = _library_object(tmp_path), _random_urdf()
    with World(WorldConfig(physics=PHYSICS)) as world:
        a, b = _dynamics(world, library), _dynamics(world, random_urdf)
    volume = __import__("json").loads((Path(library.urdf).parent / "meta.json").read_text())[
        "volume_m3"]
    assert a["mass"] == pytest.approx(500.0 * volume, rel=0.02)
    for key in ("friction", "rolling", "spinning"):
        assert a[key] == pytest.approx(b[key])
    assert a["friction"] == pytest.approx(PHYSICS.lateral_friction)
    assert a["rolling"] == pytest.approx(PHYSICS.rolling_friction_m)


def test_physics_none_keeps_the_urdf_values():
    with World(WorldConfig(physics=None)) as world:
        got = _dynamics(world, _random_urdf())
    assert got["mass"] == pytest.approx(0.1)
    assert got["friction"] == pytest.approx(1.0)


def test_bad_density_is_refused():
    with pytest.raises(ValueError, match="density_kg_m3"):
        ObjectPhysics(density_kg_m3=0.0)
