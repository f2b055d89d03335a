"""``mvlab-rec``: inspect, export and recover mvlab recordings (the console script adds rerun
conversion and viewing from ``mvlab.inspect.cli``)."""

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from mvlab.record.reader import RecordingInfo, read_info
from mvlab.record.recover import recover
from mvlab.record.table import export_topic

_NS_PER_S = 1e9


def format_info(info: RecordingInfo) -> str:
    """Human-readable summary of a recording, in the spirit of ``mcap info``."""
    lines = [
        f"file:        {info.path} ({info.size_bytes / 1e6:.3f} MB)",
        f"library:     {info.library}",
        f"profile:     {info.profile or '-'}",
        f"messages:    {info.message_count}",
    ]
    if info.start_time is not None and info.end_time is not None:
        duration = (info.end_time - info.start_time) / _NS_PER_S
        lines.append(
            f"time range:  {info.start_time} .. {info.end_time} ns "
            f"({info.start_time / _NS_PER_S:.3f} .. {info.end_time / _NS_PER_S:.3f} s, "
            f"{duration:.3f} s)"
        )
    compression = ", ".join(info.compression) or "-"
    lines.append(f"chunks:      {info.chunk_count} ({compression})")
    lines.append("channels:")
    width = max((len(c.topic) for c in info.channels), default=0)
    for c in info.channels:
        lines.append(
            f"  {c.topic:<{width}}  {c.message_count:>8} msgs  {c.schema} "
            f"[{c.schema_encoding or '-'}/{c.message_encoding}]"
        )
    lines.append("metadata:")
    for name, values in info.metadata.items():
        lines.append(f"  {name}:")
        lines.extend(f"    {key}: {value}" for key, value in values.items())
    lines.append("attachments:")
    lines.extend(f"  {a.name} ({a.media_type}, {a.size} bytes)" for a in info.attachments)
    return "\n".join(lines)


def _info(args: argparse.Namespace) -> str:
    return format_info(read_info(args.file))


def _export(args: argparse.Namespace) -> str:
    rows = export_topic(args.file, args.topic, args.output, overwrite=args.force)
    return f"wrote {rows} rows of {args.topic} to {args.output}"


def _recover(args: argparse.Namespace) -> str:
    report = recover(args.input, args.output, overwrite=args.force)
    ending = f"input was cut ({report.stopped_by})" if report.stopped_by else "input was complete"
    return (
        f"recovered {report.messages} messages on {report.channels} channels, "
        f"{report.metadata} metadata and {report.attachments} attachments "
        f"into {report.output}; {ending}"
    )


def build_parser(add_commands: Callable[[Any], None] | None = None) -> argparse.ArgumentParser:
    """Argument parser with the info / export / recover subcommands; ``add_commands(subparsers)``
    adds those of higher layers (``mvlab-rec`` is ``mvlab.inspect.cli``: rerun, view)."""
    parser = argparse.ArgumentParser(
        prog="mvlab-rec", description="Inspect, export, repair and convert mvlab recordings "
        "(MCAP files: session.mcap of a run, dataset and grasp-data recordings).",
        epilog="mvlab-rec COMMAND --help describes one command and its options.")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    info = commands.add_parser(
        "info", help="topics, schemas, counts, time range, metadata",
        description="Print a recording's topics with their schemas and message counts, its "
        "time range, metadata (mvlab.session: task, seed, versions) and attachments.")
    info.add_argument("file", type=Path)
    info.set_defaults(run=_info)

    export = commands.add_parser(
        "export", help="a JSON topic as a CSV or Parquet table",
        description="Write the events of one JSON topic (e.g. /interaction) as a table, one row "
        "per message, nested fields flattened with dots, plus log_time; the output's suffix "
        "(.csv or .parquet) picks the format.")
    export.add_argument("file", type=Path)
    export.add_argument("--topic", required=True, help="JSON topic, e.g. /interaction")
    export.add_argument("-o", "--output", type=Path, required=True, help="OUT.csv or OUT.parquet")
    export.add_argument("--force", action="store_true", help="replace an existing output")
    export.set_defaults(run=_export)

    rec = commands.add_parser(
        "recover", help="rewrite a truncated recording as a valid file",
        description="Copy every message, metadata record and attachment that can be read from "
        "a truncated or unfinished recording (a killed run) into a new, valid file.")
    rec.add_argument("input", type=Path)
    rec.add_argument("output", type=Path)
    rec.add_argument("--force", action="store_true", help="replace an existing output")
    rec.set_defaults(run=_recover)
    if add_commands is not None:
        add_commands(commands)
    return parser


def main(argv: Sequence[str] | None = None, parser: argparse.ArgumentParser | None = None) -> int:
    """Run one subcommand of ``parser`` (default :func:`build_parser`); bad input prints one
    error line and returns 1."""
    args = (parser or build_parser()).parse_args(argv)
    try:
        print(args.run(args))
    except (ValueError, OSError) as error:
        print(f"mvlab-rec {args.command}: error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
