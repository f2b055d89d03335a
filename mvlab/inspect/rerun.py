"""A recording as a rerun ``.rrd``: camera images, depth, pinhole, transforms, object clouds,
grasp attempts as gripper shapes with their grasp views, interactions with the views shown at
each ask, time series, session info, and a blueprint for the task.

Frames of ``/tf`` become the entity tree under ``world`` (a child frame's entity sits below its
parent's and carries the parent-from-child transform); every message is placed at its MCAP
log_time on the ``session_time`` timeline, a duration since time zero (rerun reserves the name
``log_time`` for its own wall-clock timeline); interactions also carry the ``iteration``
timeline. Each session gets its own rerun recording id (a UUID derived from its
``mvlab.session`` metadata), and the application id names the task (``mvlab-<task>``).
"""

import json
import logging
import uuid
import zlib
from collections import defaultdict
from pathlib import Path

import numpy as np
import rerun as rr
import yaml
from matplotlib import colormaps

from mvlab.inspect import asked_views, grasps
from mvlab.inspect.blueprints import TIMELINE, Panels, blueprint
from mvlab.record.codec import Calibration, Cloud, Transform
from mvlab.record.paths import atomic_output, check_output
from mvlab.record.reader import RecordedMessage, Recording
from mvlab.record.schemas import (
    GRASP_ATTEMPT_TOPIC,
    GRASP_QUALITY_TOPIC,
    GRASP_VIEW_TOPIC,
    INTERACTION_TOPIC,
    OBJECT_CLOUD_TOPIC,
    OBJECT_INFO_TOPIC,
    SCENE_TOPIC,
    SESSION_METADATA,
)
from mvlab.sim.world import WorldConfig

WORLD = "world"
ITERATION = "iteration"
_GRASP_IMAGES = {GRASP_VIEW_TOPIC: "grasp/view", GRASP_QUALITY_TOPIC: "grasp/quality"}
_PALETTE = colormaps["tab20"]
_log = logging.getLogger(__name__)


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


def _camera_images(recording: Recording, frames: FrameTree) -> tuple[tuple[str, str], ...]:
    """(pinhole entity, image leaf) of each camera image topic, from its first message."""
    found = set()
    for channel in recording.channels():
        if (channel.schema == "foxglove.RawImage" and channel.message_count
                and channel.topic not in _GRASP_IMAGES):
            first = next(recording.messages(channel.topic))
            found.add((_image_entity(frames, first), _topic_leaf(channel.topic)))
    return tuple(sorted(found, key=lambda pair: (pair[0], pair[1] != "rgb", pair[1])))


def frame_tree(recording: Recording) -> FrameTree:
    """FrameTree from every FrameTransform message (first parent seen for each child)."""
    parents: dict[str, str] = {}
    tf_topics = [c.topic for c in recording.channels() if c.schema == "foxglove.FrameTransform"]
    for message in recording.messages(tf_topics):
        parents.setdefault(message.value.child, message.value.parent)
    return FrameTree(parents)


def recording_id(session: dict[str, str], fallback: str) -> str:
    """A UUID naming one session: derived from its ``mvlab.session`` metadata (task, seed,
    start time, commit, ...), so two sessions never merge and one session always gets the same
    id; ``fallback`` (the file name) when the recording has no session metadata."""
    if not session:
        return fallback
    blob = json.dumps(session, sort_keys=True)
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"mvlab.session:{blob}"))


def category_colour(name: str) -> tuple[int, int, int]:
    """A stable colour per category (or per object where the category is unknown)."""
    rgba = _PALETTE(zlib.crc32(name.encode()) % _PALETTE.N)
    return tuple(int(255 * c) for c in rgba[:3])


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


def _log_interaction(stream: rr.RecordingStream, event: dict) -> None:
    text = (
        f"experiment {event['experiment']} iteration {event['iteration']}: "
        f"{event['action']} {event['category']} (predicted {event['predicted']}, "
        f"correct {event['correct']}, view {event['view_id']})"
    )
    stream.set_time(ITERATION, sequence=int(event["iteration"]))
    level = "WARN" if event["action"] == "correct" else "INFO"
    stream.log("events/interaction", rr.TextLog(text, level=level))
    for key in ("window_accuracy", "known_categories", "stored_instances"):
        if event.get(key) is not None:
            series = f"metrics/{key}/experiment_{event['experiment']}"
            stream.log(series, rr.Scalars(float(event[key])))


def _log_grasp(stream: rr.RecordingStream, event: dict) -> None:
    success = event["outcome"] == "success"
    extra = ", ".join(f"{key} {event[key]}" for key in ("method", "scenario", "round", "lifted")
                      if event.get(key) is not None)
    text = (
        f"episode {event['episode']} attempt {event['attempt']}: {event['outcome']} on "
        f"{event['object_id']} ({event['category']}) [{extra}], "
        f"width {event['width_m']:.3f} m, quality {event['quality']:.3f}"
        + (f", {event['reason']}" if event.get("reason") else "")
    )
    stream.log("events/grasp", rr.TextLog(text, level="INFO" if success else "WARN"))
    if event["outcome"] in ("success", "failure"):
        stream.log("metrics/grasp_success", rr.Scalars(1.0 if success else 0.0))
    if event.get("pose") is None:  # the method found no grasp: nothing to draw
        stream.log(f"{WORLD}/grasp", rr.Clear(recursive=False))
    else:
        grasps.log_gripper(stream, f"{WORLD}/grasp", event)


def _log_event(stream: rr.RecordingStream, message: RecordedMessage) -> None:
    event = message.value
    if message.schema == "mvlab.Interaction":
        _log_interaction(stream, event)
    elif message.schema == "mvlab.GraspAttempt":
        _log_grasp(stream, event)
    elif message.schema == "mvlab.SceneSpec":
        stream.log("scene", rr.TextDocument(json.dumps(event, indent=2), media_type="text/plain"))
        _log_scene_objects(stream, event["objects"])
    else:
        text = json.dumps(event, separators=(", ", ": "))
        stream.log(f"events/{_topic_leaf(message.topic)}", rr.TextLog(text, level="INFO"))


def _log_scene_objects(stream: rr.RecordingStream, objects: list[dict]) -> None:
    """The scene spec's objects as labelled points at their placed positions (metres)."""
    names = [o.get("category") or o["instance_id"] for o in objects]
    stream.log(f"{WORLD}/scene_objects", rr.Points3D(
        [o["position"] for o in objects], colors=[category_colour(n) for n in names],
        labels=[f"{n} ({o['instance_id']})" for n, o in zip(names, objects, strict=True)],
        radii=0.01))


def _log_grasp_image(stream: rr.RecordingStream, message: RecordedMessage,
                     attempts: dict[str | None, list[dict]]) -> None:
    """A grasp view or Q map, with the rectangles of the attempts made on it."""
    entity = _GRASP_IMAGES[message.topic]
    if message.topic == GRASP_QUALITY_TOPIC:
        stream.log(entity, grasps.quality_image(message.value))
    else:
        grey = (np.clip(np.nan_to_num(message.value), 0.0, 1.0) * 255).astype(np.uint8)
        stream.log(entity, rr.Image(grey, color_model="L"))
    strips = grasps.rectangles(attempts.get(message.frame_id, []))
    stream.log(f"{entity}/rectangles", strips if strips is not None else rr.Clear(recursive=False))


def _log_table(stream: rr.RecordingStream) -> None:
    """The default work cell's table top as a box (static)."""
    world = WorldConfig()
    (cx, cy), (sx, sy) = world.table_center_xy, world.table_size_xy
    t = world.table_thickness
    stream.log(f"{WORLD}/table", rr.Boxes3D(
        centers=[(cx, cy, world.table_height - t / 2)], half_sizes=[(sx / 2, sy / 2, t / 2)],
        colors=[(184, 148, 107)], fill_mode="solid"), static=True)


def _log_objects(stream: rr.RecordingStream, frames: FrameTree, recording: Recording) -> None:
    """Object clouds, each in one colour: its category's, or its own where it has none."""
    for record in recording.objects():
        stream.set_time(TIMELINE, duration=_time(record.log_time))
        entity = f"{frames.path(record.frame_id or WORLD)}/objects/"
        entity += rr.escape_entity_path_part(record.object_id)
        label = f"{record.category or 'unknown'} ({record.object_id})"
        colour = category_colour(record.category or record.object_id)
        points = rr.Points3D(record.points, colors=[colour], labels=[label], show_labels=True)
        stream.log(entity, points)


def _config(rec: Recording) -> str | None:
    try:
        return rec.config()
    except ValueError:
        return None


def _asks(rec: Recording, experiment: int) -> list[RecordedMessage]:
    return [m for m in rec.messages(INTERACTION_TOPIC)
            if m.value["action"] == "ask" and m.value["experiment"] == experiment]


def _log_asked_views(stream: rr.RecordingStream, rec: Recording, config: str | None,
                     source: Path | None, experiment: int) -> bool:
    """The views of every ask of one experiment as RGB and depth mosaics; False if none."""
    asks = _asks(rec, experiment)
    if not asks:
        return False
    source = source or asked_views.recorded_views_source(rec)
    if source is None and OBJECT_INFO_TOPIC in rec.topics():
        source = rec.path  # clear_table: the asked objects' clouds are in the session itself
    if source is None:
        _log.warning("%s: no views at the asks: its experiments name no views_source (a PCD "
                     "dataset, or recorded before it existed); pass --views-source FILE.mcap",
                     rec.path)
        return False
    if config is None:
        raise ValueError(f"{rec.path}: no config.yaml attachment, so its views settings are "
                         "unknown; pass --no-views")
    setup, projection = asked_views.setup_and_projection(yaml.safe_load(config))
    clouds = asked_views.asked_clouds(source, (m.value["view_id"] for m in asks))
    for message in asks:
        stream.set_time(TIMELINE, duration=_time(message.log_time))
        stream.set_time(ITERATION, sequence=int(message.value["iteration"]))
        rgb, depth = asked_views.view_mosaics(*clouds[message.value["view_id"]], setup, projection)
        stream.log("views/rgb", rr.Image(rgb).compress(jpeg_quality=90))
        stream.log("views/depth", rr.Image(depth, color_model="L").compress(jpeg_quality=90))
    return True


def write_rrd(
    recording: str | Path,
    output: str | Path,
    *,
    overwrite: bool = False,
    views: bool = True,
    views_source: str | Path | None = None,
    views_experiment: int = 0,
) -> Path:
    """Convert an MCAP recording to a rerun ``.rrd`` file at ``output``; returns its path.

    ``views``: draw the object views of each ask of experiment ``views_experiment`` (read from
    ``views_source``, default the recording's own ``views_source``).
    """
    source, output = Path(recording), Path(output)
    if output.suffix != ".rrd":
        raise ValueError(f"rerun output {output} must end in .rrd")
    check_output(source, output, overwrite)
    with Recording(source) as rec:
        frames = frame_tree(rec)
        topics = set(rec.topics())
        session = rec.metadata().get(SESSION_METADATA, {})
        task = session.get("task", "unknown")
        attempts: dict[str | None, list[dict]] = defaultdict(list)
        for message in rec.messages(GRASP_ATTEMPT_TOPIC):
            attempts[grasps.view_key(message.value)].append(message.value)
        config = _config(rec)
        stream = rr.RecordingStream(f"mvlab-{task}",
                                    recording_id=recording_id(session, source.stem))
        with atomic_output(output) as partial:
            stream.save(partial)
            session_text = "\n".join(f"{key}: {value}" for key, value in session.items())
            stream.log("session", rr.TextDocument(session_text), static=True)
            stream.log("config", rr.TextDocument(config or "(no config.yaml attachment)"),
                       static=True)
            if SCENE_TOPIC in topics:
                _log_table(stream)
            plain = [t for t in rec.topics() if t not in (OBJECT_CLOUD_TOPIC, OBJECT_INFO_TOPIC)]
            for message in rec.messages(plain):
                stream.reset_time()
                stream.set_time(TIMELINE, duration=_time(message.log_time))
                if message.topic in _GRASP_IMAGES:
                    _log_grasp_image(stream, message, attempts)
                else:
                    _log_message(stream, frames, message)
            stream.reset_time()
            _log_objects(stream, frames, rec)
            drew_views = views and _log_asked_views(
                stream, rec, config, None if views_source is None else Path(views_source),
                views_experiment)
            panels = Panels(
                task=task,
                camera_images=_camera_images(rec, frames),
                grasps=GRASP_ATTEMPT_TOPIC in topics, grasp_view=GRASP_VIEW_TOPIC in topics,
                quality_map=GRASP_QUALITY_TOPIC in topics,
                interactions=INTERACTION_TOPIC in topics, asked_views=drew_views)
            stream.send_blueprint(blueprint(panels), make_active=True, make_default=True)
            stream.flush()
            stream.disconnect()
    return output
