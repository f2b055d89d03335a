"""Recorder: writes one session (perception data and events) to a crash-safe MCAP file.

Data reaches the file in zstd-compressed chunks. The recorder flushes the open chunk at every
``boundary()`` (episode or experiment end; an ``Episode`` end or summary event is one) and,
from a background thread, at least once every ``flush_interval_s`` seconds of wall time, so a
process killed with SIGKILL loses at most the messages of its last interval; `mvlab-rec recover`
turns such a file into a valid one.
"""

import json
import operator
import threading
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

import mvlab
from mvlab.record import codec
from mvlab.record.errors import InvalidEventError, UnknownEventTypeError
from mvlab.record.schemas import (
    CALIBRATION_TOPIC,
    CONFIG_ATTACHMENT,
    CONFIG_MEDIA_TYPE,
    DEPTH_TOPIC,
    EVENT_SCHEMAS,
    EVENT_TOPICS,
    FOXGLOVE_TYPES,
    JSON,
    JSONSCHEMA,
    OBJECT_CLOUD_TOPIC,
    OBJECT_INFO_TOPIC,
    PROTOBUF,
    RGB_TOPIC,
    SESSION_METADATA,
    TF_TOPIC,
    event_schema_name,
)
from mvlab.record.session import session_metadata
from mvlab.record.validation import validate

_MAX_TIME = 2**64
_MAX_SEQUENCE = 2**32
_BOUNDARY_EVENTS = ("end", "summary")
_JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


@dataclass
class _Channel:
    id: int
    schema: str
    count: int = 0


def jsonable(value: Any) -> Any:
    """Plain JSON types for an event payload: numpy scalars and arrays become numbers and lists."""
    if isinstance(value, dict):
        return {key: jsonable(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def check_time(value: Any, name: str = "log_time") -> int:
    """An integer time in nanoseconds in the MCAP range, else ValueError."""
    try:
        t = operator.index(value)
    except TypeError:
        raise ValueError(
            f"{name} must be an integer number of nanoseconds, got {value!r}"
        ) from None
    if not 0 <= t < _MAX_TIME:
        raise ValueError(f"{name} must be in [0, 2**64) nanoseconds, got {t}")
    return t


class Recorder:
    """Writes one recording; thread-safe; use as a context manager so the index gets written."""

    def __init__(
        self,
        path: str | Path,
        *,
        task: str,
        seed: int,
        config_yaml: str,
        flush_interval_s: float = 1.0,
        chunk_size: int = 1 << 20,
    ) -> None:
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s must be positive seconds, got {flush_interval_s}")
        if not isinstance(config_yaml, str):
            raise ValueError(f"config_yaml must be the resolved config as a YAML string for {path}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:  # exclusive create: two processes can never write one file
            self._stream = open(self.path, "xb")
        except FileExistsError:
            raise FileExistsError(f"{self.path}: a recording already exists there; the recorder "
                                  "never overwrites one (two runs in one directory?)") from None
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(library=f"mvlab/{mvlab.__version__} {LIBRARY_IDENTIFIER}")
        self._writer.add_metadata(SESSION_METADATA, session_metadata(task, seed))
        self._writer.add_attachment(
            0, 0, CONFIG_ATTACHMENT, CONFIG_MEDIA_TYPE, config_yaml.encode()
        )
        self._writer.flush()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, _Channel] = {}
        self._objects = 0
        self._lock = threading.Lock()
        self._dirty = False
        self._closed = False
        self._flush_error: BaseException | None = None
        self._stop = threading.Event()
        self._flusher = threading.Thread(
            target=self._flush_periodically,
            args=(flush_interval_s,),
            name=f"mvlab-recorder-flush:{self.path.name}",
            daemon=True,
        )
        self._flusher.start()

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def log_rgb(
        self,
        image: np.ndarray,
        log_time: int,
        topic: str = RGB_TOPIC,
        frame_id: str = "camera",
        *,
        publish_time: int | None = None,
    ) -> None:
        """Log an HxWx3 uint8 RGB image as foxglove.RawImage ``rgb8``."""
        t = check_time(log_time)
        message = codec.encode_rgb(image, t, frame_id)
        self._write(topic, message, t, publish_time)

    def log_depth(
        self,
        depth_m: np.ndarray,
        log_time: int,
        topic: str = DEPTH_TOPIC,
        frame_id: str = "camera",
        *,
        publish_time: int | None = None,
    ) -> None:
        """Log an HxW depth image in metres as foxglove.RawImage ``32FC1``."""
        t = check_time(log_time)
        message = codec.encode_depth(depth_m, t, frame_id)
        self._write(topic, message, t, publish_time)

    def log_calibration(
        self,
        K: np.ndarray,
        width: int,
        height: int,
        log_time: int,
        topic: str = CALIBRATION_TOPIC,
        frame_id: str = "camera",
        *,
        publish_time: int | None = None,
    ) -> None:
        """Log pinhole intrinsics K (3x3, pixels) for a width x height image."""
        t = check_time(log_time)
        message = codec.encode_calibration(K, width, height, t, frame_id)
        self._write(topic, message, t, publish_time)

    def log_transform(
        self,
        parent: str,
        child: str,
        T: np.ndarray,
        log_time: int,
        topic: str = TF_TOPIC,
        *,
        publish_time: int | None = None,
    ) -> None:
        """Log a rigid 4x4 transform taking ``child`` coordinates to ``parent`` (metres)."""
        t = check_time(log_time)
        message = codec.encode_transform(parent, child, T, t)
        self._write(topic, message, t, publish_time)

    def log_object(
        self,
        points: np.ndarray,
        colors: np.ndarray,
        log_time: int,
        *,
        object_id: str,
        category: str | None,
        instance: str | None = None,
        view_id: str | None = None,
        frame_id: str = "world",
        publish_time: int | None = None,
        **extra: Any,
    ) -> None:
        """Log an object cloud (N,3 metres; N,3 uint8) with its identity (mvlab.ObjectInfo).

        ``extra`` (e.g. scene, episode) goes into the ObjectInfo message.
        """
        t = check_time(log_time)
        info = jsonable(
            {
                "object_id": object_id,
                "category": category,
                "instance": instance,
                "view_id": view_id,
                **extra,
            }
        )
        validate(info, "mvlab.ObjectInfo")
        info_data = _json_bytes(info, "mvlab.ObjectInfo")
        cloud = codec.encode_cloud(points, colors, t, frame_id).SerializeToString()
        publish = t if publish_time is None else check_time(publish_time, "publish_time")
        with self._lock:
            self._check_open()
            sequence = self._objects % _MAX_SEQUENCE
            cloud_channel = self._channel(OBJECT_CLOUD_TOPIC, "foxglove.PointCloud", PROTOBUF)
            info_channel = self._channel(OBJECT_INFO_TOPIC, "mvlab.ObjectInfo", JSON)
            self._writer.add_message(cloud_channel.id, t, cloud, publish, sequence)
            self._writer.add_message(info_channel.id, t, info_data, publish, sequence)
            cloud_channel.count += 1
            info_channel.count += 1
            self._objects += 1
            self._dirty = True

    def log_event(
        self,
        type_name: str,
        payload: dict,
        log_time: int,
        topic: str | None = None,
        *,
        publish_time: int | None = None,
    ) -> None:
        """Log a JSON event (``Interaction`` / ``mvlab.Interaction`` etc.), validated first.

        An ``Episode`` event ``end`` or ``summary`` is a boundary: the file is flushed after it.
        """
        t = check_time(log_time)
        schema_name = event_schema_name(type_name)
        if schema_name == "mvlab.ObjectInfo":
            raise InvalidEventError("mvlab.ObjectInfo is written with its cloud: use log_object()")
        if schema_name not in EVENT_SCHEMAS:
            known = sorted(name for name in EVENT_SCHEMAS if name != "mvlab.ObjectInfo")
            raise UnknownEventTypeError(f"unknown event type {type_name!r}; known: {known}")
        value = jsonable(payload)
        validate(value, schema_name)
        data = _json_bytes(value, schema_name)
        self._write_bytes(
            topic or EVENT_TOPICS[schema_name], schema_name, JSON, data, t, publish_time
        )
        if schema_name == "mvlab.Episode" and value["event"] in _BOUNDARY_EVENTS:
            self.boundary()

    def log_metadata(self, name: str, values: dict[str, str]) -> None:
        """Add an MCAP metadata record ``name`` of string keys and values."""
        record = {str(key): str(value) for key, value in values.items()}
        with self._lock:
            self._check_open()
            self._writer.add_metadata(name, record)
            self._dirty = True

    def boundary(self) -> None:
        """Flush now (episode / experiment boundary): everything logged so far reaches the file."""
        with self._lock:
            self._check_open()
            self._writer.flush()
            self._dirty = False

    def close(self) -> None:
        """Write the summary and index and close the file; safe to call twice."""
        if self._closed:
            return
        self._stop.set()
        self._flusher.join()
        with self._lock:
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._stream.close()

    def _write(self, topic: str, message: Any, log_time: int, publish_time: int | None) -> None:
        schema_name = type(message).DESCRIPTOR.full_name
        data = message.SerializeToString()
        self._write_bytes(topic, schema_name, PROTOBUF, data, log_time, publish_time)

    def _write_bytes(
        self,
        topic: str,
        schema_name: str,
        encoding: str,
        data: bytes,
        log_time: int,
        publish_time: int | None,
    ) -> None:
        publish = log_time if publish_time is None else check_time(publish_time, "publish_time")
        with self._lock:
            self._check_open()
            channel = self._channel(topic, schema_name, encoding)
            sequence = channel.count % _MAX_SEQUENCE
            self._writer.add_message(channel.id, log_time, data, publish, sequence)
            channel.count += 1
            self._dirty = True

    def _channel(self, topic: str, schema_name: str, encoding: str) -> _Channel:
        channel = self._channels.get(topic)
        if channel is None:
            channel_id = self._writer.register_channel(
                topic=topic,
                message_encoding=encoding,
                schema_id=self._schema(schema_name, encoding),
            )
            channel = self._channels[topic] = _Channel(channel_id, schema_name)
        elif channel.schema != schema_name:
            raise ValueError(
                f"{self.path}: topic {topic} holds {channel.schema}, cannot log {schema_name} on it"
            )
        return channel

    def _schema(self, schema_name: str, encoding: str) -> int:
        schema_id = self._schemas.get(schema_name)
        if schema_id is None:
            if encoding == PROTOBUF:
                cls = FOXGLOVE_TYPES[schema_name]
                data = build_file_descriptor_set(cls).SerializeToString()
                schema_id = self._writer.register_schema(schema_name, PROTOBUF, data)
            else:
                document = {
                    "$schema": _JSON_SCHEMA_DIALECT,
                    "title": schema_name,
                    **EVENT_SCHEMAS[schema_name],
                }
                data = json.dumps(document).encode()
                schema_id = self._writer.register_schema(schema_name, JSONSCHEMA, data)
            self._schemas[schema_name] = schema_id
        return schema_id

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"recorder for {self.path} is closed")
        if self._flush_error is not None:
            raise OSError(f"{self.path}: periodic flush failed") from self._flush_error

    def _flush_periodically(self, interval_s: float) -> None:
        """Flush twice per interval so scheduling delays cannot stretch it past interval_s."""
        while not self._stop.wait(interval_s / 2):
            with self._lock:
                if self._closed or not self._dirty:
                    continue
                try:
                    self._writer.flush()
                except OSError as error:
                    self._flush_error = error
                    return
                self._dirty = False


def _json_bytes(value: Any, schema_name: str) -> bytes:
    try:
        return json.dumps(value, allow_nan=False, separators=(",", ":")).encode()
    except (TypeError, ValueError) as error:
        raise InvalidEventError(f"{schema_name}: payload is not plain JSON: {error}") from error
