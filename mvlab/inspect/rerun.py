"""A recording as a rerun ``.rrd``: camera images, depth, pinhole, transforms, labelled object
clouds, interactions and grasp attempts (text logs and scalars), session info, and a blueprint.

Frames of ``/tf`` become the entity tree under ``world`` (a child frame's entity sits below its
parent's and carries the parent-from-child transform); every message is placed at its MCAP
log_time on the ``session_time`` timeline, a duration since time zero (rerun reserves the name
``log_time`` for its own wall-clock timeline).
"""

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from mvlab.record.codec import Calibration, Cloud, Transform
from mvlab.record.paths import atomic_output, check_output
from mvlab.record.reader import RecordedMessage, Recording
from mvlab.record.schemas import OBJECT_CLOUD_TOPIC, OBJECT_INFO_TOPIC, SESSION_METADATA

TIMELINE = "session_time"
WORLD = "world"
_IMAGE_SCHEMAS = ("foxglove.RawImage", "foxglove.CameraCalibration")
_SUCCESS_RGB = (40, 200, 60)
_FAILURE_RGB = (220, 50, 40)


class FrameTree:
    """Entity paths of coordinate frames, from the parent of each child in ``/tf``."""

    def __init__(self, parents: dict[str, str]) -> None:
        self._parents = parents

    def path(self, frame: str) -> str:
        """Entity path of ``frame``: its ancestors' names below ``world``."""
        chain = [frame]
        while chain[-1] in self._parents and self._parents[chain[-1]] not in chain:
            chain.append(self._parents[chain[-1]])
        if chain[-1] == WORLD:
            chain.pop()
        parts = [WORLD, *(rr.escape_entity_path_part(name) for name in reversed(chain))]
        return "/".join(parts)


def _time(log_time: int) -> np.timedelta64:
    return np.timedelta64(log_time, "ns")


def _image_entity(frames: FrameTree, message: RecordedMessage) -> str:
    """Pinhole entity of a camera frame; its images sit one level below."""
    return f"{frames.path(message.frame_id or 'camera')}/image"


def _topic_leaf(topic: str) -> str:
    return rr.escape_entity_path_part(topic.rstrip("/").rsplit("/", 1)[-1] or "root")


def _first_messages(recording: Recording) -> Iterator[RecordedMessage]:
    """The first message of each image or calibration topic (for the blueprint's views)."""
    for channel in recording.channels():
        if channel.schema in _IMAGE_SCHEMAS and channel.message_count:
            yield next(recording.messages(channel.topic))


def frame_tree(recording: Recording) -> FrameTree:
    """FrameTree from every FrameTransform message (first parent seen for each child)."""
    parents: dict[str, str] = {}
    tf_topics = [c.topic for c in recording.channels() if c.schema == "foxglove.FrameTransform"]
    for message in recording.messages(tf_topics):
        parents.setdefault(message.value.child, message.value.parent)
    return FrameTree(parents)


def blueprint(image_entities: list[str]) -> rrb.Blueprint:
    """3D world view, one 2D view per camera image, metrics and event log."""
    image_views = [
        rrb.Spatial2DView(name=path.rsplit("/", 1)[-1], origin=path) for path in image_entities
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="world", origin=WORLD),
            rrb.Vertical(*image_views) if image_views else rrb.TextDocumentView(origin="session"),
            rrb.Vertical(
                rrb.TimeSeriesView(name="metrics", origin="metrics"),
                rrb.TextLogView(name="events", origin="events"),
            ),
        ),
        collapse_panels=True,
    )


def _log_message(stream: rr.RecordingStream, frames: FrameTree, message: RecordedMessage) -> None:
    value = message.value
    if isinstance(value, np.ndarray):
        entity = f"{_image_entity(frames, message)}/{_topic_leaf(message.topic)}"
        if value.ndim == 3:
            stream.log(entity, rr.Image(value))
        elif value.dtype.kind == "f":
            stream.log(entity, rr.DepthImage(value, meter=1.0))
        elif value.dtype == np.uint16:
            stream.log(entity, rr.DepthImage(value, meter=1000.0))
        else:
            stream.log(entity, rr.Image(value))
    elif isinstance(value, Calibration):
        pinhole = rr.Pinhole(
            image_from_camera=value.K,
            resolution=[value.width, value.height],
            camera_xyz=rr.ViewCoordinates.RDF,
        )
        stream.log(_image_entity(frames, message), pinhole)
    elif isinstance(value, Transform):
        transform = rr.Transform3D(translation=value.T[:3, 3], mat3x3=value.T[:3, :3])
        stream.log(frames.path(value.child), transform)
    elif isinstance(value, Cloud):
        entity = f"{frames.path(value.frame_id or WORLD)}/clouds/{_topic_leaf(message.topic)}"
        stream.log(entity, rr.Points3D(value.points, colors=value.colors))
    else:
        _log_event(stream, message)


def _log_event(stream: rr.RecordingStream, message: RecordedMessage) -> None:
    event = message.value
    if message.schema == "mvlab.Interaction":
        text = (
            f"experiment {event['experiment']} iteration {event['iteration']}: "
            f"{event['action']} {event['category']} (predicted {event['predicted']}, "
            f"correct {event['correct']}, view {event['view_id']})"
        )
        stream.log("events/interaction", rr.TextLog(text, level="INFO"))
        for key in ("window_accuracy", "known_categories", "stored_instances"):
            if event.get(key) is not None:
                stream.log(f"metrics/{key}", rr.Scalars(float(event[key])))
    elif message.schema == "mvlab.GraspAttempt":
        success = event["outcome"] == "success"
        text = (
            f"episode {event['episode']} attempt {event['attempt']}: {event['outcome']} on "
            f"{event['object_id']} ({event['category']}) by {event['method']}, "
            f"width {event['width_m']:.3f} m, quality {event['quality']:.3f}"
            + (f", {event['reason']}" if event.get("reason") else "")
        )
        stream.log("events/grasp", rr.TextLog(text, level="INFO" if success else "WARN"))
        stream.log("metrics/grasp_success", rr.Scalars(1.0 if success else 0.0))
        colour = _SUCCESS_RGB if success else _FAILURE_RGB
        grasp = rr.Points3D([event["pose"]["position"]], colors=[colour], labels=[event["outcome"]])
        stream.log(f"{WORLD}/grasps", grasp)
    elif message.schema == "mvlab.SceneSpec":
        stream.log("scene", rr.TextDocument(json.dumps(event, indent=2), media_type="text/plain"))
    else:
        text = json.dumps(event, separators=(", ", ": "))
        stream.log(f"events/{_topic_leaf(message.topic)}", rr.TextLog(text, level="INFO"))


def _log_objects(stream: rr.RecordingStream, frames: FrameTree, recording: Recording) -> None:
    for record in recording.objects():
        stream.set_time(TIMELINE, duration=_time(record.log_time))
        entity = f"{frames.path(record.frame_id or WORLD)}/objects/"
        entity += rr.escape_entity_path_part(record.object_id)
        label = f"{record.category or 'unknown'} ({record.object_id})"
        points = rr.Points3D(record.points, colors=record.colors, labels=[label], show_labels=True)
        stream.log(entity, points)


def write_rrd(
    recording: str | Path,
    output: str | Path,
    *,
    overwrite: bool = False,
    application_id: str = "mvlab",
) -> Path:
    """Convert an MCAP recording to a rerun ``.rrd`` file at ``output``; returns its path."""
    source, output = Path(recording), Path(output)
    if output.suffix != ".rrd":
        raise ValueError(f"rerun output {output} must end in .rrd")
    check_output(source, output, overwrite)
    with Recording(source) as rec:
        frames = frame_tree(rec)
        image_entities = sorted({_image_entity(frames, m) for m in _first_messages(rec)})
        session = rec.metadata().get(SESSION_METADATA, {})
        stream = rr.RecordingStream(application_id, recording_id=source.stem)
        with atomic_output(output) as partial:
            stream.save(partial, default_blueprint=blueprint(image_entities))
            session_text = "\n".join(f"{key}: {value}" for key, value in session.items())
            stream.log("session", rr.TextDocument(session_text), static=True)
            try:
                stream.log("config", rr.TextDocument(rec.config()), static=True)
            except ValueError:
                stream.log("config", rr.TextDocument("(no config.yaml attachment)"), static=True)
            topics = [t for t in rec.topics() if t not in (OBJECT_CLOUD_TOPIC, OBJECT_INFO_TOPIC)]
            for message in rec.messages(topics):
                stream.set_time(TIMELINE, duration=_time(message.log_time))
                _log_message(stream, frames, message)
            _log_objects(stream, frames, rec)
            stream.flush()
            stream.disconnect()
    return output
