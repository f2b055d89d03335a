"""MCAP recording layer: schemas and topic contract, writer, reader, recovery, table export."""

from mvlab.record.codec import Calibration, Cloud, Transform
from mvlab.record.errors import (
    InvalidEventError,
    NotMcapError,
    RecordingError,
    TruncatedRecordingError,
    UnknownEventTypeError,
    UnknownSchemaError,
)
from mvlab.record.reader import (
    ObjectRecord,
    RecordedMessage,
    Recording,
    RecordingInfo,
    iter_messages,
    iter_objects,
    read_config,
    read_info,
    read_metadata,
)
from mvlab.record.recover import RecoveryReport, recover
from mvlab.record.table import export_topic, topic_dataframe
from mvlab.record.writer import Recorder

__all__ = [
    "Calibration",
    "Cloud",
    "InvalidEventError",
    "NotMcapError",
    "ObjectRecord",
    "RecordedMessage",
    "Recorder",
    "Recording",
    "RecordingError",
    "RecordingInfo",
    "RecoveryReport",
    "Transform",
    "TruncatedRecordingError",
    "UnknownEventTypeError",
    "UnknownSchemaError",
    "export_topic",
    "iter_messages",
    "iter_objects",
    "read_config",
    "read_info",
    "read_metadata",
    "recover",
    "topic_dataframe",
]
