"""The object views the robot was shown at each ask of an open-ended session, re-rendered.

An open-ended recording names its views by ``view_id`` only; the clouds live in the view source
the run read (its experiment start events carry ``views_source``, the recording of labelled
object clouds: the synthetic dataset or a replayed session); a clear_table session records the
asked objects' clouds itself (``/objects/info`` view_id = the ask's view_id). At conversion
the asked objects' clouds are read from there and projected again with the run's recorded
``views`` settings, which gives the same recognition views the encoders saw (projection is
deterministic). Each ask gets two mosaics, one tile per view: the RGB views and the normalised
depth views (grey, nearer brighter).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from mvlab.record.reader import Recording
from mvlab.record.schemas import EPISODE_TOPIC
from mvlab.views import ProjectionSettings, ViewpointSetup, object_views, viewpoint_setup


def setup_and_projection(config: dict) -> tuple[ViewpointSetup, ProjectionSettings]:
    """The viewpoint setup and projection settings of a run's recorded ``views`` config."""
    v = config.get("views") if isinstance(config, dict) else None
    if not isinstance(v, dict):
        raise ValueError("recorded config has no views settings, so the asked views cannot be "
                         "rendered; pass --no-views")
    params = {"orthographic": {},
              "orbit": {"azimuths": v.get("azimuths"), "elevation_deg": v.get("elevation_deg")},
              "sphere": {"azimuths": v.get("azimuths"), "elevations": v.get("elevations")}}
    if v.get("setup") not in params:
        raise ValueError(f"recorded config: views.setup={v.get('setup')!r} is not a view setup")
    projection = ProjectionSettings(
        recognition_resolution=int(v["recognition_resolution"]),
        grasp_resolution=int(v["grasp_resolution"]), grasp_side_m=float(v["grasp_side_m"]),
        hole_radius=int(v.get("hole_radius", 0)))
    return viewpoint_setup(v["setup"], **params[v["setup"]]), projection


def recorded_views_source(recording: Recording) -> Path | None:
    """The ``views_source`` recording named by the session's experiment start events."""
    for message in recording.messages(EPISODE_TOPIC):
        if message.value.get("event") == "start" and message.value.get("views_source"):
            return Path(message.value["views_source"])
    return None


def asked_clouds(source: Path, view_ids: Iterable[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(points, colours) of the wanted views, read from a recording of labelled object clouds."""
    wanted = set(view_ids)
    if not source.is_file():
        raise ValueError(f"views source {source} not found (the recording of object clouds the "
                         "run read); pass --views-source FILE.mcap or --no-views")
    found: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    with Recording(source) as rec:
        for obj in rec.objects():
            view_id = obj.view_id or obj.object_id
            if view_id in wanted and view_id not in found:
                colours = obj.colors if obj.colors is not None else np.zeros_like(
                    obj.points, dtype=np.uint8)
                found[view_id] = (obj.points, colours)
    missing = wanted - set(found)
    if missing:
        raise ValueError(f"views source {source} lacks {len(missing)} asked views "
                         f"(e.g. {sorted(missing)[0]!r}); is it the dataset this run read?")
    return found


def mosaic(tiles: np.ndarray, columns: int) -> np.ndarray:
    """Tiles (V, k, k[, 3]) side by side in rows of ``columns``, one pixel of gap between."""
    count, k = tiles.shape[0], tiles.shape[1]
    rows = -(-count // columns)
    out = np.zeros((rows * (k + 1) - 1, columns * (k + 1) - 1, *tiles.shape[3:]), tiles.dtype)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, columns)
        out[r * (k + 1): r * (k + 1) + k, c * (k + 1): c * (k + 1) + k] = tile
    return out


def view_mosaics(points: np.ndarray, colours: np.ndarray, setup: ViewpointSetup,
                 projection: ProjectionSettings) -> tuple[np.ndarray, np.ndarray]:
    """(RGB mosaic uint8 (H, W, 3), depth mosaic uint8 (H, W)) of an object's recognition views."""
    views = object_views(points, colours, setup, projection).recognition
    columns = int(np.ceil(np.sqrt(views.view_count)))
    depth = (np.clip(views.depth, 0.0, 1.0) * 255).astype(np.uint8)
    return mosaic(views.rgb, columns), mosaic(depth, columns)
