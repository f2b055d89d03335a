"""The holdable screen (``mvlab.sim.holdable``) on real pybullet bodies resting on a table."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from mvlab.sim.gripper import GripperGeometry
from mvlab.sim.holdable import holdable, top_down_candidates


@pytest.fixture
def client():
    client = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    table = p.createCollisionShape(p.GEOM_BOX, halfExtents=(1, 1, 0.05), physicsClientId=client)
    p.createMultiBody(0, table, basePosition=(0, 0, -0.05), physicsClientId=client)
    yield client
    p.disconnect(physicsClientId=client)


def _resting_box(client: int, size: tuple[float, float, float], yaw: float = 0.0) -> int:
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in size],
                                   physicsClientId=client)
    return p.createMultiBody(0.3, shape, basePosition=(0.1, -0.05, size[2] / 2),
                             baseOrientation=p.getQuaternionFromEuler((0, 0, yaw)),
                             physicsClientId=client)


@pytest.mark.parametrize(("size", "expected"), [
    ((0.213, 0.164, 0.072), False),  # a YCB cracker box lying flat: 16 cm against 14
    ((0.072, 0.164, 0.213), True),  # the same box standing on its end
    ((0.213, 0.072, 0.164), True),  # on its side
    ((0.06, 0.04, 0.006), False),  # 6 mm thin: the pads stop 5 mm above the table
    ((0.14, 0.07, 0.009), True),  # a phone: the pads' lower edge closes on it
    ((0.30, 0.133, 0.04), True),  # 133 mm wide: within the stroke, less than the 2 cm margin
    ((0.06, 0.04, 0.03), True),
])
def test_what_a_top_down_grasp_can_hold(client, size, expected):
    assert holdable(client, _resting_box(client, size, yaw=0.4), GripperGeometry(), 0.0) is expected


def test_a_wider_stroke_holds_the_flat_box(client):
    box = _resting_box(client, (0.213, 0.164, 0.072))
    assert holdable(client, box, GripperGeometry(stroke_m=0.2), 0.0)


def test_candidates_cover_the_footprint_pointing_down(client):
    box = _resting_box(client, (0.10, 0.05, 0.04))
    positions, rotations = top_down_candidates(client, box, GripperGeometry(), 0.0)
    assert positions[:, 0].min() < 0.06 and positions[:, 0].max() > 0.14
    np.testing.assert_allclose(rotations[:, :, 2], np.tile([0.0, 0.0, -1.0], (len(rotations), 1)))
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0)
    # 4 cm high: the pads' centre as low as the fingertips 5 mm above the table allow
    assert positions[0, 2] == pytest.approx(0.005 + GripperGeometry().fingertip_z_m)
