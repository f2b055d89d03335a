"""Object library on disk: URDF files, cache, determinism, and behaviour in real pybullet."""

import json
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet as pb
import pytest

from mvlab.sim.library import CATEGORIES, build_instance, object_library

STEPS_PER_SECOND = 240


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    """Instance 0 of every category, built once for this module."""
    cache = tmp_path_factory.mktemp("objects")
    return {s.category: s for s in object_library(len(CATEGORIES), 1, 0, cache, progress=False)}


@pytest.fixture
def world():
    client = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -9.81, physicsClientId=client)
    plane = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client),
                               physicsClientId=client)
    yield client, plane
    pb.disconnect(client)


def _load(client, spec, position):
    return pb.loadURDF(spec.urdf, position, flags=pb.URDF_USE_INERTIA_FROM_FILE,
                       physicsClientId=client)


def _link_pose(client, body):
    """Pose of the URDF link frame (pybullet reports the centre-of-mass frame)."""
    pos, orn = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    local_pos, local_orn = pb.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]
    return pb.multiplyTransforms(pos, orn, *pb.invertTransform(local_pos, local_orn))


def _step(client, seconds):
    for _ in range(int(seconds * STEPS_PER_SECOND)):
        pb.stepSimulation(physicsClientId=client)


def test_specs_name_category_instance_and_existing_urdf(library):
    assert set(library) == set(CATEGORIES)
    for category, spec in library.items():
        assert spec.instance_id == f"{category}_0" and spec.scale == 1.0
        assert Path(spec.urdf).is_file()


def test_urdf_mass_and_inertia_are_physical(library):
    for category, spec in library.items():
        link = ET.parse(spec.urdf).getroot().find("link")
        mass = float(link.find("inertial/mass").get("value"))
        inertia = link.find("inertial/inertia")
        moments = sorted(float(inertia.get(k)) for k in ("ixx", "iyy", "izz"))
        meta = json.loads((Path(spec.urdf).parent / "meta.json").read_text())
        assert mass == pytest.approx(meta["mass_kg"]), category
        assert moments[0] > 0 and moments[0] + moments[1] >= moments[2] * (1 - 1e-6), category
        assert len(link.findall("visual")) == len(meta["parts"]) >= 1
        assert len(link.findall("collision")) == meta["collision_pieces"] >= 1


def test_every_object_rests_stably_on_a_plane(library, world):
    client, plane = world
    bodies = {}
    for i, (category, spec) in enumerate(sorted(library.items())):
        body = _load(client, spec, [0.6 * (i % 8), 0.6 * (i // 8), 0.001])
        bodies[category] = (body, _link_pose(client, body))
    _step(client, 1.0)
    for category, (body, (pos0, orn0)) in bodies.items():
        pos, orn = _link_pose(client, body)
        lin, ang = pb.getBaseVelocity(body, physicsClientId=client)
        up = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 2]
        up0 = np.array(pb.getMatrixFromQuaternion(orn0)).reshape(3, 3)[:, 2]
        contacts = pb.getContactPoints(body, plane, physicsClientId=client)
        assert contacts, category
        assert min(c[8] for c in contacts) > -0.002, category  # no sinking below the plane
        assert np.degrees(np.arccos(np.clip(up @ up0, -1, 1))) < 10.0, category
        assert np.linalg.norm(lin) < 0.01 and np.linalg.norm(ang) < 0.1, category
        assert np.hypot(pos[0] - pos0[0], pos[1] - pos0[1]) < 0.005, category


def _drop_ball_into(client, spec):
    """Rest a 1.5 cm marble dropped over the vessel's centre; its final (x, y, z), metres."""
    _load(client, spec, [0, 0, 0])
    meta = json.loads((Path(spec.urdf).parent / "meta.json").read_text())
    height = meta["extents_m"][2]
    ball = pb.createMultiBody(0.01, pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.0075,
                                                            physicsClientId=client),
                              basePosition=[0, 0, height + 0.03], physicsClientId=client)
    _step(client, 1.5)
    return np.array(pb.getBasePositionAndOrientation(ball, physicsClientId=client)[0]), height


@pytest.mark.parametrize("category", ["bowl", "coffee_mug", "pitcher"])
def test_vessels_keep_their_cavity(library, world, category):
    pos, height = _drop_ball_into(world[0], library[category])
    assert pos[2] < 0.5 * height, (category, pos)
    assert np.hypot(pos[0], pos[1]) < 0.05, (category, pos)


def test_coacd_collision_keeps_the_bowl_hollow(tmp_path, world):
    spec = build_instance("bowl", 0, 0, tmp_path, collision="coacd")
    meta = json.loads((Path(spec.urdf).parent / "meta.json").read_text())
    assert meta["collision_method"] == "coacd" and meta["collision_pieces"] > 1
    pos, height = _drop_ball_into(world[0], spec)
    assert pos[2] < 0.5 * height


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


def test_same_seed_gives_identical_files_and_second_call_is_cached(tmp_path):
    first = object_library(["mushroom", "scissors"], 2, 5, tmp_path / "a", progress=False)
    again = object_library(["mushroom", "scissors"], 2, 5, tmp_path / "b", progress=False)
    assert [s.instance_id for s in first] == [s.instance_id for s in again]
    assert _tree(tmp_path / "a") == _tree(tmp_path / "b")
    other = build_instance("mushroom", 0, 6, tmp_path / "a")
    assert Path(other.urdf).parent != Path(first[0].urdf).parent
    stamp = Path(first[0].urdf).stat().st_mtime_ns
    start = time.perf_counter()
    assert object_library(["mushroom", "scissors"], 2, 5, tmp_path / "a", progress=False) == first
    assert time.perf_counter() - start < 0.5
    assert Path(first[0].urdf).stat().st_mtime_ns == stamp
    assert not [p for p in (tmp_path / "a").iterdir() if p.name.startswith(".")]


def test_colours_show_in_the_tiny_renderer(library, world):
    client, _ = world
    spec = library["soda_can"]
    body = _load(client, spec, [0, 0, 0])
    meta = json.loads((Path(spec.urdf).parent / "meta.json").read_text())
    view = pb.computeViewMatrix([0.25, 0, 0.08], [0, 0, 0.06], [0, 0, 1])
    proj = pb.computeProjectionMatrixFOV(40, 1.0, 0.05, 2.0)
    _, _, rgb, _, seg = pb.getCameraImage(
        160, 160, view, proj, renderer=pb.ER_TINY_RENDERER, lightAmbientCoeff=1.0,
        lightDiffuseCoeff=0.0, lightSpecularCoeff=0.0, physicsClientId=client)
    pixels = np.reshape(rgb, (160, 160, 4))[..., :3][np.reshape(seg, (160, 160)) == body] / 255
    assert len(pixels) > 500
    palette = np.array([p["rgba"][:3] for p in meta["parts"]])
    distance = np.linalg.norm(pixels[:, None, :] - palette[None], axis=2)
    nearest = distance.argmin(axis=1)[distance.min(axis=1) < 0.08]
    assert len(nearest) > 0.8 * len(pixels)
    assert len(np.unique(nearest)) >= 2  # the can's metal and its label both show
