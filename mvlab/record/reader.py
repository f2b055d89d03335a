"""Reading recordings: messages by topic and time range through the MCAP index, decoded to numpy.

Images decode to HxWx3 uint8 (colour) or HxW float32 (depth, metres), clouds to `codec.Cloud`,
calibration and transforms to `codec.Calibration` / `codec.Transform`, JSON events to dicts. Any
MCAP writer's file with the same schemas reads the same way; chunk CRCs are checked. A file that
is empty, not MCAP, truncated, corrupt, or holds a schema this reader cannot decode raises a
`RecordingError` naming it.
"""

import io
import json
import struct
from collections import defaultdict, deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.reader import FOOTER_SIZE, SeekingReader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC

from mvlab.record import codec
from mvlab.record.errors import (
    NotMcapError,
    RecordingError,
    TruncatedRecordingError,
    UnknownSchemaError,
)
from mvlab.record.schemas import (
    CONFIG_ATTACHMENT,
    EVENT_SCHEMAS,
    FOXGLOVE_TYPES,
    JSON,
    JSONSCHEMA,
    OBJECT_CLOUD_TOPIC,
    OBJECT_INFO_TOPIC,
    PROTOBUF,
    SESSION_METADATA,
)

_READ_ERRORS = (McapError, struct.error, ValueError, EOFError)
_PROTOBUF_CONVERTERS: dict[str, tuple[Callable[[Any], Any], Callable[[Any], str]]] = {
    "foxglove.RawImage": (codec.decode_image, lambda m: m.frame_id),
    "foxglove.CameraCalibration": (codec.decode_calibration, lambda m: m.frame_id),
    "foxglove.FrameTransform": (codec.decode_transform, lambda m: m.parent_frame_id),
    "foxglove.PointCloud": (codec.decode_cloud, lambda m: m.frame_id),
}
Decoder = Callable[[bytes], tuple[Any, str | None]]


@dataclass(frozen=True)
class RecordedMessage:
    """One decoded message; ``value`` is an array, Calibration, Transform, Cloud or dict."""

    topic: str
    schema: str
    log_time: int
    publish_time: int
    sequence: int
    frame_id: str | None
    value: Any


@dataclass(frozen=True)
class ObjectRecord:
    """An object cloud joined with its identity: points (N,3) float32 metres, colors (N,3) uint8."""

    points: np.ndarray
    colors: np.ndarray | None
    object_id: str
    category: str | None
    instance: str | None
    view_id: str | None
    log_time: int
    frame_id: str
    info: dict


@dataclass(frozen=True)
class ChannelInfo:
    """A topic of a recording with its schema and message count."""

    topic: str
    schema: str
    schema_encoding: str
    message_encoding: str
    message_count: int


@dataclass(frozen=True)
class AttachmentInfo:
    """An attachment's name, media type and size in bytes."""

    name: str
    media_type: str
    size: int


@dataclass(frozen=True)
class RecordingInfo:
    """What `mvlab-rec info` shows: topics, counts, time range (ns), metadata, attachments."""

    path: Path
    size_bytes: int
    library: str
    profile: str
    message_count: int
    start_time: int | None
    end_time: int | None
    chunk_count: int
    compression: tuple[str, ...]
    channels: tuple[ChannelInfo, ...]
    metadata: dict[str, dict[str, str]]
    attachments: tuple[AttachmentInfo, ...]


def check_container(path: Path) -> None:
    """Raise NotMcapError / TruncatedRecordingError unless ``path`` is a finished MCAP file."""
    if path.is_dir():
        raise NotMcapError(f"{path}: is a directory, not an MCAP recording")
    size = path.stat().st_size
    if size == 0:
        raise NotMcapError(f"{path}: empty file, not an MCAP recording")
    with open(path, "rb") as stream:
        head = stream.read(len(MCAP0_MAGIC))
        if head != MCAP0_MAGIC:
            raise NotMcapError(f"{path}: not an MCAP file (starts with {head!r}, no MCAP magic)")
        minimum = 2 * len(MCAP0_MAGIC) + FOOTER_SIZE
        stream.seek(max(size - len(MCAP0_MAGIC), 0))
        if size < minimum or stream.read() != MCAP0_MAGIC:
            raise TruncatedRecordingError(truncation_message(path))


def truncation_message(path: Path) -> str:
    """Error text for a cut recording, pointing to `mvlab-rec recover`."""
    return (
        f"{path}: truncated or unfinished MCAP recording (no footer: the writer was killed or "
        f"never closed); salvage its complete chunks with `mvlab-rec recover {path} OUT.mcap`"
    )


def message_decoder(path: Path, schema: Schema | None, channel: Channel) -> Decoder:
    """Decoder of one channel's message bytes, or UnknownSchemaError naming file and topic."""
    name = schema.name if schema is not None else ""
    encoding = schema.encoding if schema is not None else ""
    if encoding == PROTOBUF and channel.message_encoding == PROTOBUF and name in FOXGLOVE_TYPES:
        cls = FOXGLOVE_TYPES[name]
        convert, frame_of = _PROTOBUF_CONVERTERS[name]

        def decode_protobuf(data: bytes) -> tuple[Any, str | None]:
            message = cls.FromString(data)
            return convert(message), frame_of(message)

        return decode_protobuf
    if encoding == JSONSCHEMA and channel.message_encoding == JSON and name in EVENT_SCHEMAS:
        return lambda data: (json.loads(data), None)
    known = sorted(FOXGLOVE_TYPES) + sorted(EVENT_SCHEMAS)
    raise UnknownSchemaError(
        f"{path}: topic {channel.topic} uses schema {name!r} (schema encoding {encoding!r}, "
        f"message encoding {channel.message_encoding!r}), which mvlab cannot decode; "
        f"known schemas: {known}"
    )


class Recording:
    """An open recording: indexed reads by topic and time, metadata, attachments, info."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        check_container(self.path)
        self._stream = open(self.path, "rb")
        try:
            self._reader = SeekingReader(self._stream, validate_crcs=True)
            self._summary = self._reader.get_summary()
        except _READ_ERRORS as error:
            self._stream.close()
            raise RecordingError(
                f"{self.path}: corrupt MCAP summary ({error}); try `mvlab-rec recover`"
            ) from error
        self._decoders: dict[int, Decoder] = {}

    def __enter__(self) -> "Recording":
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        self._stream.close()

    def channels(self) -> tuple[ChannelInfo, ...]:
        """Every topic with its schema and message count, sorted by topic."""
        return self._scan_channels() if self._summary is None else self._summary_channels()

    def topics(self) -> tuple[str, ...]:
        """Topic names in this recording, sorted."""
        return tuple(c.topic for c in self.channels())

    def messages(
        self,
        topics: str | Iterable[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[RecordedMessage]:
        """Decoded messages of ``topics`` (all if None) with start_ns <= log_time < end_ns."""
        wanted = [topics] if isinstance(topics, str) else None if topics is None else list(topics)
        if self._summary is not None:
            for channel in self._summary.channels.values():
                if wanted is None or channel.topic in wanted:
                    self._decoder(self._summary.schemas.get(channel.schema_id), channel)
        records = self._reader.iter_messages(
            topics=wanted, starting_at=start_ns, ending_before=end_ns, log_time_order=True
        )
        try:
            for schema, channel, message in records:
                yield self._decode(schema, channel, message)
        except _READ_ERRORS as error:
            if isinstance(error, RecordingError):
                raise
            raise RecordingError(f"{self.path}: cannot read messages: {error}") from error

    def objects(
        self, start_ns: int | None = None, end_ns: int | None = None
    ) -> Iterator[ObjectRecord]:
        """Object clouds joined with their /objects/info (same log_time and sequence number).

        A cloud or info without its partner can only occur at the cut of a recovered recording,
        as the last log_time read; it is skipped there and is an error anywhere else.
        """
        group: list[RecordedMessage] = []
        for message in self.messages([OBJECT_CLOUD_TOPIC, OBJECT_INFO_TOPIC], start_ns, end_ns):
            if group and message.log_time != group[0].log_time:
                yield from self._join_objects(group, last=False)
                group = []
            group.append(message)
        yield from self._join_objects(group, last=True)

    def metadata(self) -> dict[str, dict[str, str]]:
        """Every metadata record, by name."""
        try:
            return {record.name: dict(record.metadata) for record in self._reader.iter_metadata()}
        except _READ_ERRORS as error:
            raise RecordingError(f"{self.path}: cannot read metadata: {error}") from error

    def session(self) -> dict[str, str]:
        """The ``mvlab.session`` metadata (strings, keys of schemas.SESSION_KEYS)."""
        metadata = self.metadata()
        if SESSION_METADATA not in metadata:
            raise RecordingError(
                f"{self.path}: no {SESSION_METADATA} metadata record (found {sorted(metadata)})"
            )
        return metadata[SESSION_METADATA]

    def attachment(self, name: str) -> bytes:
        """Data of the attachment called ``name``."""
        try:
            for record in self._reader.iter_attachments():
                if record.name == name:
                    return bytes(record.data)
        except _READ_ERRORS as error:
            raise RecordingError(f"{self.path}: cannot read attachments: {error}") from error
        raise RecordingError(f"{self.path}: no attachment named {name!r}")

    def config(self) -> str:
        """The resolved run configuration (YAML text) attached as config.yaml."""
        return self.attachment(CONFIG_ATTACHMENT).decode("utf-8")

    def info(self) -> RecordingInfo:
        """Summary of the file for people (`mvlab-rec info`)."""
        header = self._reader.get_header()
        channels = self.channels()
        summary = self._summary
        stats = summary.statistics if summary is not None else None
        count = sum(c.message_count for c in channels)
        if stats is not None and stats.message_count:
            start, end = stats.message_start_time, stats.message_end_time
        else:
            times = [m.log_time for _, _, m in self._reader.iter_messages(log_time_order=False)]
            start, end = (min(times), max(times)) if times else (None, None)
        chunks = summary.chunk_indexes if summary is not None else []
        attachments = self._attachment_infos()
        return RecordingInfo(
            path=self.path,
            size_bytes=self.path.stat().st_size,
            library=header.library,
            profile=header.profile,
            message_count=count,
            start_time=start,
            end_time=end,
            chunk_count=len(chunks),
            compression=tuple(sorted({c.compression or "none" for c in chunks})),
            channels=channels,
            metadata=self.metadata(),
            attachments=attachments,
        )

    def _attachment_infos(self) -> tuple[AttachmentInfo, ...]:
        if self._summary is not None and self._summary.attachment_indexes:
            return tuple(
                AttachmentInfo(a.name, a.media_type, a.data_size)
                for a in self._summary.attachment_indexes
            )
        return tuple(
            AttachmentInfo(a.name, a.media_type, len(a.data))
            for a in self._reader.iter_attachments()
        )

    def _summary_channels(self) -> tuple[ChannelInfo, ...]:
        summary = self._summary
        stats = summary.statistics
        counts = stats.channel_message_counts if stats is not None else self._count_messages()
        return tuple(
            sorted(
                (
                    _channel_info(summary.schemas.get(c.schema_id), c, counts.get(c.id, 0))
                    for c in summary.channels.values()
                ),
                key=lambda c: c.topic,
            )
        )

    def _count_messages(self) -> dict[int, int]:
        counts: dict[int, int] = defaultdict(int)
        for _, channel, _ in self._reader.iter_messages(log_time_order=False):
            counts[channel.id] += 1
        return counts

    def _scan_channels(self) -> tuple[ChannelInfo, ...]:
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] = defaultdict(int)
        self._stream.seek(0, io.SEEK_SET)
        try:
            for record in StreamReader(self._stream).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    counts[record.channel_id] += 1
        except _READ_ERRORS as error:
            raise RecordingError(f"{self.path}: cannot scan records: {error}") from error
        infos = (
            _channel_info(schemas.get(c.schema_id), c, counts[c.id]) for c in channels.values()
        )
        return tuple(sorted(infos, key=lambda c: c.topic))

    def _decoder(self, schema: Schema | None, channel: Channel) -> Decoder:
        decoder = self._decoders.get(channel.id)
        if decoder is None:
            decoder = self._decoders[channel.id] = message_decoder(self.path, schema, channel)
        return decoder

    def _decode(self, schema: Schema | None, channel: Channel, message: Message) -> RecordedMessage:
        decoder = self._decoder(schema, channel)
        try:
            value, frame_id = decoder(message.data)
        except (DecodeError, ValueError) as error:
            raise RecordingError(
                f"{self.path}: cannot decode {channel.topic} message at log_time "
                f"{message.log_time}: {error}"
            ) from error
        return RecordedMessage(
            topic=channel.topic,
            schema=schema.name if schema is not None else "",
            log_time=message.log_time,
            publish_time=message.publish_time,
            sequence=message.sequence,
            frame_id=frame_id,
            value=value,
        )

    def _join_objects(self, group: list[RecordedMessage], last: bool) -> Iterator[ObjectRecord]:
        infos: dict[int, deque[RecordedMessage]] = defaultdict(deque)
        for message in group:
            if message.topic == OBJECT_INFO_TOPIC:
                infos[message.sequence].append(message)
        for message in group:
            if message.topic != OBJECT_CLOUD_TOPIC:
                continue
            partners = infos.get(message.sequence)
            if not partners:
                if last:
                    continue
                raise RecordingError(self._unpaired(message))
            yield _object_record(message, partners.popleft())
        leftover = [m for queue in infos.values() for m in queue]
        if leftover and not last:
            raise RecordingError(self._unpaired(leftover[0]))

    def _unpaired(self, message: RecordedMessage) -> str:
        return (
            f"{self.path}: {message.topic} message at log_time {message.log_time} sequence "
            f"{message.sequence} has no partner on /objects/cloud or /objects/info"
        )


def _channel_info(schema: Schema | None, channel: Channel, count: int) -> ChannelInfo:
    return ChannelInfo(
        topic=channel.topic,
        schema=schema.name if schema is not None else "",
        schema_encoding=schema.encoding if schema is not None else "",
        message_encoding=channel.message_encoding,
        message_count=count,
    )


def _object_record(cloud: RecordedMessage, info: RecordedMessage) -> ObjectRecord:
    fields = info.value
    return ObjectRecord(
        points=cloud.value.points,
        colors=cloud.value.colors,
        object_id=fields["object_id"],
        category=fields.get("category"),
        instance=fields.get("instance"),
        view_id=fields.get("view_id"),
        log_time=cloud.log_time,
        frame_id=cloud.value.frame_id,
        info=fields,
    )


def iter_messages(
    path: str | Path,
    topics: str | Iterable[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> Iterator[RecordedMessage]:
    """Decoded messages of a recording file (see `Recording.messages`)."""
    with Recording(path) as recording:
        yield from recording.messages(topics, start_ns, end_ns)


def iter_objects(
    path: str | Path, start_ns: int | None = None, end_ns: int | None = None
) -> Iterator[ObjectRecord]:
    """Object clouds with identity of a recording file (see `Recording.objects`)."""
    with Recording(path) as recording:
        yield from recording.objects(start_ns, end_ns)


def read_metadata(path: str | Path) -> dict[str, str]:
    """The ``mvlab.session`` metadata of a recording file."""
    with Recording(path) as recording:
        return recording.session()


def read_config(path: str | Path) -> str:
    """The resolved configuration (YAML text) of a recording file."""
    with Recording(path) as recording:
        return recording.config()


def read_info(path: str | Path) -> RecordingInfo:
    """Topics, counts, time range, metadata and attachments of a recording file."""
    with Recording(path) as recording:
        return recording.info()
