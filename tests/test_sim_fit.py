"""The gripper-fit screen of loaded bodies in their current pose (``mvlab.sim.fit``), real
pybullet bodies."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from mvlab.sim.fit import Fit, body_fit, body_vertices, hull_extent


@pytest.fixture
def client():
    client = p.connect(p.DIRECT)
    yield client
    p.disconnect(physicsClientId=client)


def _box(client: int, size: tuple[float, float, float], euler=(0.0, 0.0, 0.0)) -> int:
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[s / 2 for s in size],
                                   physicsClientId=client)
    return p.createMultiBody(0.2, shape, basePosition=(0.3, 0.1, 0.5),
                             baseOrientation=p.getQuaternionFromEuler(euler),
                             physicsClientId=client)


def test_a_cracker_box_lying_flat_is_too_wide_standing_it_fits(client):
    flat = _box(client, (0.213, 0.164, 0.072))  # a YCB cracker box's size, lying flat
    standing = _box(client, (0.213, 0.164, 0.072), euler=(0.0, np.pi / 2, 0.3))
    on_side = _box(client, (0.213, 0.164, 0.072), euler=(np.pi / 2, 0.0, 1.0))
    assert body_fit(client, flat, stroke_m=0.14) == Fit.TOO_WIDE
    assert body_fit(client, standing, stroke_m=0.14) == Fit.OK
    assert body_fit(client, on_side, stroke_m=0.14) == Fit.OK
    assert body_fit(client, flat, stroke_m=0.2) == Fit.OK
    assert body_fit(client, _box(client, (0.05, 0.03, 0.008)), stroke_m=0.14) == Fit.TOO_THIN


def test_the_extent_is_the_narrowest_horizontal_width_of_the_turned_body(client):
    # a 10 x 4 x 3 cm box turned 30 degrees about z: still 4 cm at its narrowest, 3 cm high
    body = _box(client, (0.10, 0.04, 0.03), euler=(0.0, 0.0, np.pi / 6))
    width, height = hull_extent(body_vertices(client, body))
    assert width == pytest.approx(0.04, abs=1e-3) and height == pytest.approx(0.03, abs=1e-6)
    centre = body_vertices(client, body).mean(axis=0)
    np.testing.assert_allclose(centre, (0.3, 0.1, 0.5), atol=1e-6)  # in the world frame
