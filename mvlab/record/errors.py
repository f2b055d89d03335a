"""Errors of the recording layer; all are ValueErrors so callers can treat bad input alike."""


class RecordingError(ValueError):
    """A recording file cannot be read as an mvlab/Foxglove MCAP recording."""


class NotMcapError(RecordingError):
    """The file is empty or does not start with the MCAP magic bytes."""


class TruncatedRecordingError(RecordingError):
    """The file was cut short (crashed or unfinished writer); `mvlab-rec recover` can repair it."""


class UnknownSchemaError(RecordingError):
    """A channel uses a schema name or encoding this reader cannot decode."""


class InvalidEventError(ValueError):
    """An outgoing event does not match its JSON Schema."""


class UnknownEventTypeError(InvalidEventError):
    """An event type name is not in the topic table of `mvlab.record.schemas`."""
