"""JSON event topics as pandas tables, and their export to CSV or Parquet."""

from pathlib import Path

import pandas as pd

from mvlab.record.errors import RecordingError
from mvlab.record.paths import atomic_output, check_output
from mvlab.record.reader import Recording
from mvlab.record.schemas import JSON

EXPORT_FORMATS = (".csv", ".parquet")


def topic_dataframe(path: str | Path, topic: str) -> pd.DataFrame:
    """One row per message of a JSON topic: ``log_time`` (ns) then a column per field.

    Nested objects are flattened with dots (``pose.position``, ``view.setup``); lists stay lists.
    """
    with Recording(path) as recording:
        channels = {c.topic: c for c in recording.channels()}
        if topic not in channels:
            raise ValueError(f"{path}: no topic {topic!r}; topics: {sorted(channels)}")
        if channels[topic].message_encoding != JSON:
            raise ValueError(
                f"{path}: topic {topic} holds {channels[topic].schema} messages, "
                "not JSON events; only JSON topics make tables"
            )
        messages = list(recording.messages(topic))
    rows = [m.value for m in messages]
    bad = next((m for m in messages if not isinstance(m.value, dict)), None)
    if bad is not None:
        raise RecordingError(f"{path}: {topic} message at {bad.log_time} is not a JSON object")
    frame = pd.json_normalize(rows, sep=".") if rows else pd.DataFrame()
    frame.insert(0, "log_time", pd.Series([m.log_time for m in messages], dtype="int64"))
    return frame


def export_topic(
    path: str | Path, topic: str, output: str | Path, *, overwrite: bool = False
) -> int:
    """Write a JSON topic's table to ``output`` (.csv or .parquet); returns the row count."""
    source, output = Path(path), Path(output)
    if output.suffix not in EXPORT_FORMATS:
        raise ValueError(f"export {output}: unknown format {output.suffix!r}; use {EXPORT_FORMATS}")
    check_output(source, output, overwrite)
    frame = topic_dataframe(source, topic)
    with atomic_output(output) as partial:
        if output.suffix == ".csv":
            frame.to_csv(partial, index=False)
        else:
            frame.to_parquet(partial, index=False)
    return len(frame)
