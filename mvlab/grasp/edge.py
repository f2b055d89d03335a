"""Edge grasps of flat objects too wide for the stroke: slide to the table's edge, pinch there.

A parallel gripper cannot hold an object lying flat whose footprint is wider than its stroke in
every direction (a YCB cracker box on its face, 16 x 21 cm, against 14 cm): from above the jaws
do not span it, and from the side the lower jaw would have to pass through the table. People
slide such an object to the table's edge and pinch the part that overhangs (the "edge grasp" of
environment-constrained grasping, Eppner and Brock). From the object's observed cloud alone:

* ``needs_edge``: the footprint (the cloud's convex hull on the table plane) is wider than the
  stroke less ``fit_margin_m`` in every direction, the cloud fills most of that hull (a drill's
  L has a handle to grasp), and the height above the table fits within the stroke with the
  opening margin.
* ``plan_slide``: of the table's edges, the one with the shortest push whose swept path (the
  footprint carried out past the edge, and the pusher's run-up behind it) holds no obstacle
  (the baskets, other objects' points); the push runs square to that edge.
* ``overhang_strip`` / ``edge_grasp``: once the object reaches ``reach_m`` beyond the edge along
  a strip at least ``strip_m`` wide, a grasp approaching horizontally from beyond the edge and
  closing vertically across the object's thickness, the pads' centre at mid-height over the
  strip's middle and the fingertips ``clearance_m`` beyond the edge.

World frame metres; the table edges are axis-aligned lines (``TableEdge``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.transform import Rotation

from mvlab.bounds import require_non_negative
from mvlab.sim.gripper import GripperGeometry


@dataclass(frozen=True)
class TableEdge:
    """One side of the table top: the table is where ``normal . xy <= offset`` (normal a unit
    axis (2,), offset metres)."""

    name: str
    normal: tuple[float, float]
    offset: float


def table_edges(center_xy: tuple[float, float],
                size_xy: tuple[float, float]) -> tuple[TableEdge, ...]:
    """The four edges of a rectangular table top (centre and size, metres)."""
    (cx, cy), (sx, sy) = center_xy, size_xy
    return (TableEdge("+x", (1.0, 0.0), cx + sx / 2), TableEdge("-x", (-1.0, 0.0), -(cx - sx / 2)),
            TableEdge("+y", (0.0, 1.0), cy + sy / 2), TableEdge("-y", (0.0, -1.0), -(cy - sy / 2)))


@dataclass(frozen=True)
class EdgeSettings:
    """Metres. fit_margin_m: a footprint this much narrower than the stroke still fits a grasp
    from above (the labels' fit margin); min_solidity: the least share of its convex hull a
    footprint must fill (``footprint_solidity``: an L- or T-shaped object, a drill or a hammer,
    has a wide hull and a narrow part to grasp); opening_margin_m: the execution's width margin;
    clearance_m: the fingertips' distance beyond the edge; reach_m / strip_m: how far past the
    edge and along how wide a strip the object must overhang before it is grasped (the pads,
    38 mm long and 27 mm wide, fully on it 6 mm beyond the edge); overhang_m: how far past
    the edge a push aims the object's leading strip (``leading_strip``); swept_margin_m: the
    free margin either side of the swept path;
    nudge_m: the shortest push (a shorter one goes into turning the object flush with the
    palm); centroid_margin_m: no push carries the footprint's centre nearer the edge than this (the
    object would tip over it); max_pushes: pushes before giving up."""

    fit_margin_m: float = 0.005
    min_solidity: float = 0.8
    opening_margin_m: float = 0.02
    clearance_m: float = 0.006
    reach_m: float = 0.045
    strip_m: float = 0.045
    overhang_m: float = 0.065
    swept_margin_m: float = 0.02
    nudge_m: float = 0.015
    centroid_margin_m: float = 0.02
    max_pushes: int = 6

    def __post_init__(self) -> None:
        require_non_negative(self, "fit_margin_m", "opening_margin_m", "clearance_m", "reach_m",
                             "strip_m", "overhang_m", "swept_margin_m", "nudge_m",
                             "centroid_margin_m", "min_solidity")
        if self.overhang_m < self.reach_m:
            raise ValueError(f"EdgeSettings: overhang_m ({self.overhang_m}) must be at least "
                             f"reach_m ({self.reach_m})")
        if self.max_pushes < 1:
            raise ValueError(f"EdgeSettings.max_pushes must be >= 1, got {self.max_pushes}")


def footprint_min_width(points: np.ndarray) -> float:
    """Smallest width (metres) of a cloud's footprint, its xy convex hull, over all directions
    (rotating calipers: the minimum lies across one of the hull's edges); 0 for a degenerate
    footprint."""
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        return 0.0
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.column_stack([-edges[:, 1], edges[:, 0]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    spans = hull @ normals.T
    return float((spans.max(axis=0) - spans.min(axis=0)).min())


SOLIDITY_CELL_M = 0.005
"""Cell size (metres) of the footprint raster ``footprint_solidity`` counts."""


def footprint_solidity(points: np.ndarray, cell_m: float = SOLIDITY_CELL_M) -> float:
    """Share of the footprint's convex hull (xy) that the cloud's cells, seen from above on a
    raster of ``cell_m``, fill; 0 for a degenerate footprint."""
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    try:
        hull_area = ConvexHull(xy).volume  # the area, in two dimensions
    except (QhullError, ValueError):
        return 0.0
    cells = np.unique(np.floor(xy / cell_m).astype(np.int64), axis=0)
    return float(min(1.0, len(cells) * cell_m**2 / max(hull_area, 1e-12)))


def needs_edge(points: np.ndarray, table_z: float, geometry: GripperGeometry,
               settings: EdgeSettings | None = None) -> bool:
    """Whether an object (its observed cloud (N, 3)) is too wide for a grasp from above in
    every direction, fills its footprint's hull (no narrow part to grasp instead) and is thin
    enough to be pinched across its height."""
    settings = settings or EdgeSettings()
    height = float(np.asarray(points)[:, 2].max() - table_z)
    return (footprint_min_width(points) > geometry.stroke_m - settings.fit_margin_m
            and height + settings.opening_margin_m <= geometry.stroke_m
            and footprint_solidity(points) >= settings.min_solidity)


@dataclass(frozen=True)
class SlidePlan:
    """A push towards ``edge``: the palm's face starts at ``start_xy`` (the footprint's trailing
    extent, centred across the push) and moves the object ``distance_m`` along the edge's
    normal."""

    edge: TableEdge
    start_xy: np.ndarray
    distance_m: float

    @property
    def direction(self) -> np.ndarray:
        return np.asarray(self.edge.normal, dtype=np.float64)


def _frame(edge: TableEdge, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates along the edge's normal and along the edge of points (N, 2)."""
    n = np.asarray(edge.normal, dtype=np.float64)
    return xy @ n, xy @ np.array([-n[1], n[0]])


def push_towards(points: np.ndarray, edge: TableEdge, settings: EdgeSettings) -> SlidePlan:
    """The next push of the cloud towards ``edge``: its leading strip (``leading_strip``, the
    ``strip_m``-wide part of its leading side that lies furthest out) carried ``overhang_m`` past
    the edge, at least ``nudge_m``; shortened so the footprint's centre (the middle of its extent
    along the push: the cloud's mean leans to the faces the camera sees) stays
    ``centroid_margin_m`` inside the edge (distance 0: no push left)."""
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    along, across = _frame(edge, xy)
    n = np.asarray(edge.normal, dtype=np.float64)
    t = np.array([-n[1], n[0]])
    middle = 0.5 * (across.min() + across.max())
    start = along.min() * n + middle * t
    distance = max(edge.offset + settings.overhang_m - leading_strip(points, edge, settings),
                   settings.nudge_m)
    limit = edge.offset - settings.centroid_margin_m - 0.5 * float(along.min() + along.max())
    return SlidePlan(edge, start, float(np.clip(distance, 0.0, max(limit, 0.0))))


def plan_slide(points: np.ndarray, edges: tuple[TableEdge, ...], obstacles_xy: list[np.ndarray],
               obstacle_points: np.ndarray | None, pusher_m: tuple[float, float],
               settings: EdgeSettings | None = None) -> SlidePlan | None:
    """The shortest clear push of the cloud (N, 3) to one of ``edges``, or None when every path
    is blocked. Blocked: an obstacle box (its xy AABB, (2, 2) [min, max]) or an obstacle point
    (M, 3) lies, ``swept_margin_m`` widened either side, ahead of the footprint (from its
    leading extent to the furthest its pushes may carry it: its centre ``centroid_margin_m``
    inside the edge; as wide as the footprint) or in the pusher's run-up behind it (as wide as
    the pusher); ``pusher_m``: the run-up (the pusher's depth and standoff) and the pusher's
    width. What touches the footprint where it lies already (a basket it leans on) blocks only
    what lies ahead of it or behind it."""
    settings = settings or EdgeSettings()
    xy = np.asarray(points, dtype=np.float64)[:, :2]
    boxes = [np.array([[b[i][0], b[j][1]] for i in (0, 1) for j in (0, 1)])
             for b in obstacles_xy]
    best: SlidePlan | None = None
    for edge in edges:
        plan = push_towards(points, edge, settings)
        along, across = _frame(edge, xy)
        middle, half = 0.5 * (across.min() + across.max()), 0.5 * pusher_m[1]
        furthest = edge.offset - settings.centroid_margin_m + 0.5 * (along.max() - along.min())
        m = settings.swept_margin_m
        ahead = (along.max(), max(furthest, along.max() + plan.distance_m),
                 across.min() - m, across.max() + m)
        run_up = (along.min() - pusher_m[0], along.min(), middle - half - m, middle + half + m)
        blocked = any(_meets(edge, c, r, every=False) for c in boxes for r in (ahead, run_up))
        if obstacle_points is not None and len(obstacle_points):
            others = np.asarray(obstacle_points)[:, :2]
            blocked = blocked or any(_meets(edge, others, r, every=True) for r in (ahead, run_up))
        if not blocked and (best is None or plan.distance_m < best.distance_m):
            best = plan
    return best


def _meets(edge: TableEdge, xy: np.ndarray, rect: tuple[float, ...], every: bool) -> bool:
    """Whether points (N, 2) lie in the swept rectangle (lo_n, hi_n, lo_t, hi_t, in the edge's
    coordinates), each on its own (``every``) or as the corners of one axis-aligned box (the
    edges are axis-aligned, so such a box stays a box in those coordinates)."""
    a, c = _frame(edge, np.asarray(xy, dtype=np.float64))
    lo_n, hi_n, lo_t, hi_t = rect
    if every:
        return bool(np.any((a >= lo_n) & (a <= hi_n) & (c >= lo_t) & (c <= hi_t)))
    return bool(a.max() >= lo_n and a.min() <= hi_n and c.max() >= lo_t and c.min() <= hi_t)


PROFILE_CELL_M = 0.005
"""Width (metres) of the cells along an edge in which ``leading_profile`` takes a cloud's lead."""


def leading_profile(points: np.ndarray, edge: TableEdge) -> tuple[np.ndarray, np.ndarray]:
    """The cloud's leading side towards ``edge``: the left ends of ``PROFILE_CELL_M`` cells
    along the edge (metres, the edge's across coordinate) and, per cell, the furthest the
    cloud reaches along the edge's normal (-inf where a cell holds no point), as the median
    of the cell and its two neighbours (a depth pixel spans about 7 mm at the table: one
    cell's reach can fall a pixel short of its neighbours')."""
    along, across = _frame(edge, np.asarray(points, dtype=np.float64)[:, :2])
    cells = np.floor((across - across.min()) / PROFILE_CELL_M).astype(np.int64)
    lead = np.full(int(cells.max()) + 1, -np.inf)
    np.maximum.at(lead, cells, along)
    return across.min() + PROFILE_CELL_M * np.arange(len(lead)), median_filter(lead, 3,
                                                                                mode="nearest")


def _strip_cells(settings: EdgeSettings) -> int:
    return max(1, int(np.ceil(settings.strip_m / PROFILE_CELL_M - 1e-9)))


def leading_strip(points: np.ndarray, edge: TableEdge, settings: EdgeSettings) -> float:
    """How far along the edge's normal (metres) the cloud reaches over the whole of its best
    ``strip_m``-wide strip: its leading extent for an object square to the edge, less for one
    arriving corner first (-inf for a cloud narrower than the strip)."""
    _, lead = leading_profile(points, edge)
    k = _strip_cells(settings)
    if len(lead) < k:
        return -np.inf
    return float(np.lib.stride_tricks.sliding_window_view(lead, k).min(axis=1).max())


def overhang_strip(points: np.ndarray, edge: TableEdge,
                   settings: EdgeSettings | None = None) -> tuple[float, float] | None:
    """The range along the edge (metres, the edge's across coordinate) where the cloud reaches
    ``reach_m`` beyond it without a break, when at least ``strip_m`` wide (of several, the one
    nearest the footprint's middle); else None."""
    settings = settings or EdgeSettings()
    left, lead = leading_profile(points, edge)
    far = np.concatenate([[False], lead >= edge.offset + settings.reach_m, [False]])
    changes = np.flatnonzero(np.diff(far.astype(np.int8)))
    runs = [(a, b) for a, b in zip(changes[::2], changes[1::2], strict=True)
            if b - a >= _strip_cells(settings)]
    if not runs:
        return None
    middle = 0.5 * (left[0] + left[-1] + PROFILE_CELL_M)
    a, b = min(runs, key=lambda r: abs(left[r[0]] + 0.5 * PROFILE_CELL_M * (r[1] - r[0]) - middle))
    return float(left[a]), float(left[b - 1] + PROFILE_CELL_M)


@dataclass(frozen=True)
class EdgeGrasp:
    """A grasp of the overhang: the pads' centre (3,), quaternion [x, y, z, w] (approach +Z
    horizontal towards the table, closing +X straight up) and the opening (metres)."""

    position: np.ndarray
    orientation: np.ndarray
    width_m: float


def edge_grasp(points: np.ndarray, edge: TableEdge, table_z: float, geometry: GripperGeometry,
               settings: EdgeSettings | None = None) -> EdgeGrasp | None:
    """The edge grasp of a cloud (N, 3) overhanging ``edge`` (None: it does not overhang
    enough, ``overhang_strip``)."""
    settings = settings or EdgeSettings()
    strip = overhang_strip(points, edge, settings)
    if strip is None:
        return None
    pts = np.asarray(points, dtype=np.float64)
    along, across = _frame(edge, pts[:, :2])
    beyond = along >= edge.offset
    top = float(pts[beyond, 2].max())
    n = np.asarray(edge.normal, dtype=np.float64)
    t = np.array([-n[1], n[0]])
    depth = edge.offset + settings.clearance_m + geometry.fingertip_z_m
    xy = depth * n + 0.5 * (strip[0] + strip[1]) * t
    approach = np.array([-n[0], -n[1], 0.0])
    closing = np.array([0.0, 0.0, 1.0])
    rotation = np.column_stack([closing, np.cross(approach, closing), approach])
    return EdgeGrasp(np.array([xy[0], xy[1], 0.5 * (table_z + top)]),
                     Rotation.from_matrix(rotation).as_quat(), top - table_z)
