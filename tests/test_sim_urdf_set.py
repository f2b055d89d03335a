"""URDF directories as object sets: naming, labels, ordering and errors."""

from pathlib import Path

import pytest
import trimesh

from mvlab.sim.urdf_set import urdf_object_set
from mvlab.sim.world import World

URDF = """<robot name="{name}"><link name="base">
<inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
</inertial>
<visual><geometry><mesh filename="box.obj"/></geometry></visual>
<collision><geometry><mesh filename="box.obj"/></geometry></collision>
</link></robot>"""


def write_box_object(folder: Path, extents: tuple[float, float, float], urdf: str = "model.urdf"
                     ) -> Path:
    """A trimesh box mesh and a URDF that loads it, in `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    trimesh.creation.box(extents=extents).export(folder / "box.obj")
    path = folder / urdf
    path.write_text(URDF.format(name=folder.name))
    return path


def test_folders_become_sorted_labelled_objects(tmp_path):
    for name in ["mug_2", "bowl_1", "mug_10"]:
        write_box_object(tmp_path / name, (0.05, 0.05, 0.08))
    objects = urdf_object_set(tmp_path)
    assert [o.instance_id for o in objects] == ["bowl_1", "mug_10", "mug_2"]
    assert [o.category for o in objects] == ["bowl_1", "mug_10", "mug_2"]
    assert all(Path(o.urdf).is_absolute() and Path(o.urdf).is_file() for o in objects)
    assert {o.source for o in objects} == {f"urdf_dir:{tmp_path.name}"}
    unlabelled = urdf_object_set(tmp_path, labelled=False, scale=0.5)
    assert all(o.category is None and o.scale == 0.5 for o in unlabelled)
    with World() as world:
        body = world.load_object(objects[0], (0.5, 0.0, 0.9))
        assert world.aabb(body)[1, 2] - world.aabb(body)[0, 2] == pytest.approx(0.08, abs=0.01)


def test_several_urdfs_per_folder_get_distinct_ids(tmp_path):
    write_box_object(tmp_path / "a", (0.05, 0.05, 0.05), "one.urdf")
    write_box_object(tmp_path / "a", (0.05, 0.05, 0.05), "two.urdf")
    assert [o.instance_id for o in urdf_object_set(tmp_path)] == ["a/one", "a/two"]


def test_pybullet_random_urdfs_are_an_object_set():
    import pybullet_data

    objects = urdf_object_set(Path(pybullet_data.getDataPath()) / "random_urdfs")
    assert len(objects) == 1000 and objects[0].instance_id == "000"


def test_bad_object_set_settings_name_the_problem(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing"):
        urdf_object_set(tmp_path / "missing")
    with pytest.raises(ValueError, match=r"no files match pattern '\*/\*\.urdf'"):
        urdf_object_set(tmp_path)
    write_box_object(tmp_path / "a", (0.05, 0.05, 0.05))
    with pytest.raises(ValueError, match="scale"):
        urdf_object_set(tmp_path, scale=0.0)
