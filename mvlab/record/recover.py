"""Recovery of a truncated or unfinished recording into a valid, indexed MCAP file.

The input is read front to back with `mcap.stream_reader.StreamReader`, which stops at the cut;
every record before it (schemas, channels, metadata, attachments and the messages of every
complete, CRC-valid chunk) is rewritten through a fresh writer that adds the summary and index.
"""

import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import zstandard
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

from mvlab.record.errors import NotMcapError, RecordingError
from mvlab.record.paths import atomic_output, check_output

_CUT_ERRORS = (McapError, struct.error, ValueError, EOFError, zstandard.ZstdError)


@dataclass(frozen=True)
class RecoveryReport:
    """What was salvaged: counts of records, and why reading stopped ('' if the file was whole)."""

    source: Path
    output: Path
    messages: int
    channels: int
    metadata: int
    attachments: int
    stopped_by: str


def recover(source: str | Path, output: str | Path, *, overwrite: bool = False) -> RecoveryReport:
    """Rewrite ``source`` up to its cut as a finished MCAP file at ``output`` (never ``source``)."""
    source, output = Path(source), Path(output)
    if not source.is_file():
        raise FileNotFoundError(f"recording {source} does not exist")
    check_output(source, output, overwrite)
    with open(source, "rb") as stream:
        head = stream.read(len(MCAP0_MAGIC))
        if head != MCAP0_MAGIC:
            problem = "empty file" if not head else f"starts with {head!r}, no MCAP magic"
            raise NotMcapError(f"{source}: not an MCAP recording ({problem}); nothing to recover")
        stream.seek(0)
        with atomic_output(output) as partial, open(partial, "wb") as sink:
            report = _copy_records(source, output, StreamReader(stream, validate_crcs=True), sink)
    return report


def _copy_records(
    source: Path, output: Path, reader: StreamReader, sink: BinaryIO
) -> RecoveryReport:
    records = reader.records
    try:
        header = next(records)
    except _CUT_ERRORS as error:
        raise RecordingError(f"{source}: cut before its MCAP header ({error})") from error
    if not isinstance(header, Header):
        raise RecordingError(f"{source}: first record is {type(header).__name__}, not a Header")
    writer = Writer(sink, compression=CompressionType.ZSTD)
    writer.start(profile=header.profile, library=header.library)
    schema_ids: dict[int, int] = {0: 0}
    channel_ids: dict[int, int] = {}
    counts = {"messages": 0, "metadata": 0, "attachments": 0}
    stopped_by = ""
    try:
        for record in records:
            if isinstance(record, Schema) and record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(
                    record.name, record.encoding, record.data
                )
            elif isinstance(record, Channel) and record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic,
                    record.message_encoding,
                    schema_ids[record.schema_id],
                    dict(record.metadata),
                )
            elif isinstance(record, Message):
                writer.add_message(
                    channel_ids[record.channel_id],
                    record.log_time,
                    record.data,
                    record.publish_time,
                    record.sequence,
                )
                counts["messages"] += 1
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
                counts["metadata"] += 1
            elif isinstance(record, Attachment):
                writer.add_attachment(
                    record.create_time,
                    record.log_time,
                    record.name,
                    record.media_type,
                    record.data,
                )
                counts["attachments"] += 1
    except KeyError as error:
        raise RecordingError(f"{source}: record refers to undefined id {error}") from error
    except _CUT_ERRORS as error:
        stopped_by = type(error).__name__ + (f": {error}" if str(error) else "")
    writer.finish()
    return RecoveryReport(
        source=source,
        output=output,
        channels=len(channel_ids),
        stopped_by=stopped_by,
        **counts,
    )
