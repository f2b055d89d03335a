"""Turntable dataset renderer: counts, ids, determinism, geometry of the views."""

from pathlib import Path

import numpy as np
import pybullet_data
import pytest

from mvlab.data.synthetic import Turntable, TurntableSettings, turntable_dataset, turntable_views
from mvlab.sim.objects import ObjectSpec
from mvlab.sim.urdf_set import urdf_object_set


@pytest.fixture(scope="module")
def objects() -> list[ObjectSpec]:
    return urdf_object_set(Path(pybullet_data.getDataPath()) / "random_urdfs")[:2]


def test_views_have_the_requested_count_ids_and_content(objects):
    views = list(turntable_views(objects[0], (30, 45, 60), 4, np.random.default_rng(0)))
    assert len(views) == 12
    assert [v.view_id for v in views[:5]] == ["000_30_0", "000_30_1", "000_30_2", "000_30_3",
                                              "000_45_0"]
    assert len({v.view_id for v in views}) == 12
    for v in views:
        assert v.points.dtype == np.float32 and v.points.shape[1] == 3
        assert v.colors.dtype == np.uint8 and v.colors.shape == v.points.shape
        assert len(v.points) > 300
        assert v.category == "000" and v.instance_id == "000"
        # the object stands on the turntable at the origin
        assert np.all(np.abs(v.points[:, :2].mean(axis=0)) < 0.03)
        assert v.points[:, 2].min() > -0.01
        rows, cols = np.nonzero(v.frame.segmentation >= 0)
        assert max(np.ptp(rows), np.ptp(cols)) > 0.5 * 160  # zoomed to fill the frame
        background = v.frame.segmentation < 0
        assert np.all(v.frame.depth[background] == 0)
    # the camera rises with the elevation
    eye_z = [v.frame.cam_to_world[2, 3] for v in views[::4]]
    assert eye_z[0] < eye_z[1] < eye_z[2]


def test_views_are_deterministic_for_the_same_seed(objects):
    settings = TurntableSettings(image_size=96)
    with Turntable(settings) as turntable:
        a = list(turntable.views(objects[1], (45,), 3, np.random.default_rng(5)))
        b = list(turntable.views(objects[1], (45,), 3, np.random.default_rng(5)))
        c = list(turntable.views(objects[1], (45,), 3, np.random.default_rng(6)))
    for va, vb in zip(a, b, strict=True):
        assert np.array_equal(va.points, vb.points) and np.array_equal(va.colors, vb.colors)
    assert not all(np.array_equal(va.points, vc.points) for va, vc in zip(a, c, strict=True))


def test_turntable_rotation_turns_the_cloud(objects):
    settings = TurntableSettings(noise=None)
    with Turntable(settings) as turntable:
        v0, v1 = list(turntable.views(objects[0], (90.0,), 2, np.random.default_rng(0)))
    # seen from straight above, half a turn mirrors the footprint through the axis
    assert v1.azimuth_deg == 180.0
    assert np.allclose(v0.points[:, :2].mean(axis=0), -v1.points[:, :2].mean(axis=0), atol=0.003)


def test_dataset_reuses_one_client_and_rejects_bad_settings(objects):
    views = list(turntable_dataset(objects, np.random.default_rng(0), (30,), 2))
    assert [v.view_id for v in views] == ["000_30_0", "000_30_1", "001_30_0", "001_30_1"]
    with pytest.raises(ValueError, match="azimuths"):
        next(turntable_views(objects[0], (30,), 0, np.random.default_rng(0)))
    with pytest.raises(ValueError, match="fill"):
        TurntableSettings(fill=1.5)
