"""Edge-grasp geometry on hand-made clouds: footprint width, when a slide is needed, which edge
a push goes to, and the grasp of the part that overhangs."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mvlab.grasp.edge import (
    EdgeSettings,
    TableEdge,
    edge_grasp,
    footprint_min_width,
    footprint_solidity,
    needs_edge,
    overhang_strip,
    plan_slide,
    push_towards,
    table_edges,
)
from mvlab.sim.gripper import GripperGeometry

TABLE_Z = 0.70
EDGES = table_edges((0.55, 0.0), (1.0, 1.4))  # x in [0.05, 1.05], y in [-0.7, 0.7]


def box_cloud(centre_xy, size_xyz, yaw_deg=0.0, step=0.005) -> np.ndarray:
    """Points on the top face and upper sides of a box resting on the table (metres)."""
    sx, sy, sz = size_xyz
    xs, ys = np.meshgrid(np.arange(-sx / 2, sx / 2 + 1e-9, step),
                         np.arange(-sy / 2, sy / 2 + 1e-9, step))
    top = np.column_stack([xs.ravel(), ys.ravel(), np.full(xs.size, sz)])
    turn = Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()
    points = top @ turn.T
    points[:, :2] += centre_xy
    points[:, 2] += TABLE_Z
    return points


def test_footprint_width_is_the_narrowest_way_across_whatever_the_turn():
    for yaw in (0.0, 30.0, 45.0, 80.0):
        width = footprint_min_width(box_cloud((0.5, 0.0), (0.21, 0.16, 0.06), yaw))
        assert width == pytest.approx(0.16, abs=0.003)
    assert footprint_min_width(np.zeros((5, 3))) == 0.0  # degenerate: no hull


def test_a_slide_is_needed_only_where_nothing_from_above_fits():
    g = GripperGeometry()  # 14 cm stroke
    assert needs_edge(box_cloud((0.5, 0.0), (0.21, 0.16, 0.06), 25.0), TABLE_Z, g)
    assert not needs_edge(box_cloud((0.5, 0.0), (0.21, 0.12, 0.06)), TABLE_Z, g)  # 12 cm fits
    # a T (a hammer's head and handle): its hull is wide every way, its handle is 4 cm
    tee = np.concatenate([box_cloud((0.6, 0.0), (0.04, 0.25, 0.04)),
                          box_cloud((0.5, 0.0), (0.20, 0.04, 0.04))])
    assert footprint_min_width(tee) > 0.15
    assert footprint_solidity(tee) < EdgeSettings().min_solidity
    assert not needs_edge(tee, TABLE_Z, g)
    # a footprint too wide but also too tall to pinch across its height
    assert not needs_edge(box_cloud((0.5, 0.0), (0.21, 0.16, 0.13)), TABLE_Z, g)


def test_the_push_goes_to_the_nearest_clear_edge_square_to_it():
    settings = EdgeSettings()
    cloud = box_cloud((0.70, 0.0), (0.21, 0.16, 0.06))  # nearer the far edge (+x)
    sides = [np.array([[0.0, 0.3], [1.1, 0.5]]), np.array([[0.0, -0.5], [1.1, -0.3]])]
    plan = plan_slide(cloud, EDGES, sides, None, (0.12, 0.17), settings)
    assert plan.edge.name == "+x" and np.allclose(plan.direction, [1.0, 0.0])
    # its leading extent (0.805) is carried overhang_m past the edge (1.05)
    assert plan.distance_m == pytest.approx(1.05 + settings.overhang_m - 0.805, abs=1e-6)
    assert plan.start_xy == pytest.approx([0.595, 0.0], abs=1e-6)
    # an object in the way of that push sends it to the other edge
    blocker = box_cloud((1.0, 0.0), (0.05, 0.05, 0.05))
    assert plan_slide(cloud, EDGES, sides, blocker, (0.12, 0.17), settings).edge.name == "-x"
    # an object where the pusher runs up for the -x push blocks that one as well
    behind = box_cloud((0.86, 0.0), (0.04, 0.04, 0.05))
    assert plan_slide(cloud, EDGES, sides, np.concatenate([behind, blocker]), (0.12, 0.17),
                      settings) is None
    # a basket the box leans on from the side blocks nothing ahead of it or behind it
    leaned_on = [np.array([[0.62, -0.30], [0.78, -0.075]])]
    assert plan_slide(cloud, EDGES, leaned_on, None, (0.12, 0.17), settings).edge.name == "+x"
    # without the side walls the +y edge is clear too, and further than +x
    assert plan_slide(cloud, EDGES, [], None, (0.12, 0.17), settings).edge.name == "+x"


def test_a_push_nudges_a_corner_further_but_never_tips_the_object_over_the_edge():
    settings = EdgeSettings()
    edge = TableEdge("+x", (1.0, 0.0), 1.05)
    there = box_cloud((1.05 + settings.overhang_m - 0.15, 0.0), (0.30, 0.16, 0.06))
    assert push_towards(there, edge, settings).distance_m == pytest.approx(settings.nudge_m)
    # the footprint's centre 2.5 cm inside the edge: only 5 mm of push is left, then none
    near = box_cloud((1.025, 0.0), (0.21, 0.16, 0.06))
    assert push_towards(near, edge, settings).distance_m == pytest.approx(0.005, abs=1e-3)
    assert push_towards(box_cloud((1.04, 0.0), (0.21, 0.16, 0.06)), edge,
                        settings).distance_m == 0.0
    # a box turned 12 degrees arrives corner first: the push carries its best strip_m-wide
    # strip overhang_m out, further than its leading corner alone would need
    turned = box_cloud((0.90, 0.0), (0.16, 0.21, 0.07), 12.0)
    plan = push_towards(turned, edge, settings)
    assert plan.distance_m > 1.05 + settings.overhang_m - turned[:, 0].max() + 0.005
    assert overhang_strip(turned + [plan.distance_m, 0.0, 0.0], edge, settings) is not None


def test_the_edge_grasp_pinches_the_overhang_from_beyond_the_edge():
    g, settings = GripperGeometry(), EdgeSettings()
    edge = TableEdge("+x", (1.0, 0.0), 1.05)
    short = box_cloud((1.05 + 0.03 - 0.105, 0.02), (0.21, 0.16, 0.06))  # 3 cm over
    assert overhang_strip(short, edge, settings) is None
    assert edge_grasp(short, edge, TABLE_Z, g, settings) is None
    over = box_cloud((1.05 + 0.07 - 0.105, 0.02), (0.21, 0.16, 0.06))  # 7 cm over
    grasp = edge_grasp(over, edge, TABLE_Z, g, settings)
    axes = Rotation.from_quat(grasp.orientation).as_matrix()
    assert axes[:, 2] == pytest.approx([-1.0, 0.0, 0.0], abs=1e-9)  # approach towards the table
    assert axes[:, 0] == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)  # closing straight up
    fingertips_x = grasp.position[0] - g.fingertip_z_m
    assert fingertips_x == pytest.approx(1.05 + settings.clearance_m)
    assert grasp.position[1] == pytest.approx(0.02, abs=0.003)  # the strip's middle
    assert grasp.position[2] == pytest.approx(TABLE_Z + 0.03, abs=1e-6)
    assert grasp.width_m == pytest.approx(0.06, abs=1e-6)
    # a box arriving corner first overhangs along a strip too narrow for the pads
    corner = box_cloud((1.05 + 0.06 - 0.13, 0.0), (0.21, 0.16, 0.06), 45.0)
    assert overhang_strip(corner, edge, settings) is None


def test_settings_are_checked():
    with pytest.raises(ValueError, match="overhang_m"):
        EdgeSettings(reach_m=0.08, overhang_m=0.05)
    with pytest.raises(ValueError, match="max_pushes"):
        EdgeSettings(max_pushes=0)
