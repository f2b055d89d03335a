"""rerun blueprints: one layout per kind of session, from what its recording holds.

A grasp session (``/grasp/attempt``) shows the 3D scene with the gripper, the camera images,
the grasp view with its rectangles (and the Q map where recorded) and the attempt log; a
recognition session (``/interaction``) shows the views at each ask, the protocol's time series
and the interaction log; a session with both (``clear_table``) stacks the two rows. The time
panel starts on the ``session_time`` timeline.
"""

from __future__ import annotations

from dataclasses import dataclass

import rerun.blueprint as rrb

TIMELINE = "session_time"
PROTOCOL_SERIES = ("known_categories", "window_accuracy", "stored_instances")


@dataclass(frozen=True)
class Panels:
    """What a recording holds that a blueprint lays out (entity paths)."""

    task: str
    camera_images: tuple[tuple[str, str], ...] = ()
    """(pinhole entity, image leaf such as ``rgb`` / ``depth``) of every camera image topic."""
    grasps: bool = False
    grasp_view: bool = False
    quality_map: bool = False
    interactions: bool = False
    asked_views: bool = False


def _camera_column(panels: Panels) -> list:
    return [rrb.Spatial2DView(name=f"camera {leaf}", origin=pinhole, contents=f"$origin/{leaf}")
            for pinhole, leaf in panels.camera_images]


def _grasp_row(panels: Panels) -> rrb.Horizontal:
    columns: list = [rrb.Spatial3DView(name="scene and grasps", origin="world")]
    cameras = _camera_column(panels)
    if cameras:
        columns.append(rrb.Vertical(*cameras, name="camera"))
    images = []
    if panels.grasp_view:
        images.append(rrb.Spatial2DView(name="grasp view", origin="grasp/view"))
    if panels.quality_map:
        images.append(rrb.Spatial2DView(name="Q map", origin="grasp/quality"))
    if images:
        columns.append(rrb.Vertical(*images, name="grasp view"))
    columns.append(rrb.Vertical(
        rrb.TextLogView(name="grasp attempts", origin="events/grasp"),
        rrb.TimeSeriesView(name="grasp success", origin="metrics/grasp_success"),
    ))
    return rrb.Horizontal(*columns, column_shares=[2] + [1] * (len(columns) - 1))


def _recognition_row(panels: Panels) -> rrb.Horizontal:
    columns: list = []
    if panels.asked_views:
        columns.append(rrb.Vertical(
            rrb.Spatial2DView(name="asked views, RGB", origin="views/rgb"),
            rrb.Spatial2DView(name="asked views, depth", origin="views/depth"),
            name="views at the ask"))
    columns.append(rrb.Vertical(*(rrb.TimeSeriesView(name=name.replace("_", " "),
                                                     origin=f"metrics/{name}")
                                  for name in PROTOCOL_SERIES)))
    columns.append(rrb.TextLogView(name="interactions", origin="events/interaction"))
    return rrb.Horizontal(*columns)


def _generic_row(panels: Panels) -> rrb.Horizontal:
    cameras = _camera_column(panels)
    return rrb.Horizontal(
        rrb.Spatial3DView(name="world", origin="world"),
        rrb.Vertical(*cameras) if cameras else rrb.TextDocumentView(origin="session"),
        rrb.Vertical(rrb.TimeSeriesView(name="metrics", origin="metrics"),
                     rrb.TextLogView(name="events", origin="events")),
    )


def blueprint(panels: Panels) -> rrb.Blueprint:
    """The layout of a recording's panels; the time cursor on ``session_time``."""
    rows = []
    if panels.grasps:
        rows.append(_grasp_row(panels))
    if panels.interactions:
        rows.append(_recognition_row(panels))
    if not rows:
        rows.append(_generic_row(panels))
    layout = rows[0] if len(rows) == 1 else rrb.Vertical(*rows)
    return rrb.Blueprint(layout, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"), rrb.TimePanel(timeline=TIMELINE))
