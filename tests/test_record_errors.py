"""Bad inputs give clear errors naming the file, and no tool overwrites or touches its input."""

import hashlib

import numpy as np
import pytest
from mcap.writer import Writer

from mvlab.record import (
    NotMcapError,
    Recorder,
    Recording,
    RecordingError,
    TruncatedRecordingError,
    UnknownSchemaError,
    iter_messages,
    recover,
)
from mvlab.record.cli import main


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def small_recording(path, rng) -> None:
    with Recorder(path, task="t", seed=1, config_yaml="a: 1\n") as rec:
        for i in range(20):
            rec.log_rgb(rng.integers(0, 256, (32, 32, 3), dtype=np.uint8), i)
            rec.log_event("Episode", {"episode": i, "event": "start"}, i)
            if i % 5 == 4:
                rec.boundary()


def unknown_schema_recording(path) -> None:
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        schema = writer.register_schema("std_msgs/String", "ros1msg", b"string data")
        channel = writer.register_channel("/chatter", "ros1", schema)
        writer.add_message(channel, 1, b"\x02\x00\x00\x00hi", 1)
        writer.finish()


@pytest.fixture
def bad_files(tmp_path, rng):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    noise = tmp_path / "noise.mcap"
    noise.write_bytes(rng.integers(0, 256, 4096, dtype=np.uint8).tobytes())
    whole = tmp_path / "whole.mcap"
    small_recording(whole, rng)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size * 2 // 3])
    unknown = tmp_path / "unknown.mcap"
    unknown_schema_recording(unknown)
    return {"empty": empty, "noise": noise, "cut": cut, "unknown": unknown, "whole": whole}


def test_reader_errors_name_file_and_problem(bad_files):
    with pytest.raises(NotMcapError, match=r"empty\.mcap: empty file"):
        Recording(bad_files["empty"])
    with pytest.raises(NotMcapError, match=r"noise\.mcap: not an MCAP file"):
        Recording(bad_files["noise"])
    with pytest.raises(TruncatedRecordingError, match=r"cut\.mcap: truncated.*mvlab-rec recover"):
        Recording(bad_files["cut"])
    with Recording(bad_files["unknown"]) as recording:
        assert recording.topics() == ("/chatter",)
        with pytest.raises(UnknownSchemaError, match=r"unknown\.mcap: topic /chatter.*ros1msg"):
            next(recording.messages())
    assert issubclass(UnknownSchemaError, ValueError)
    with pytest.raises(FileNotFoundError):
        list(iter_messages(bad_files["whole"].with_name("missing.mcap")))


@pytest.mark.parametrize("name", ["empty", "noise", "cut", "unknown"])
def test_cli_reports_bad_input_and_leaves_it_alone(bad_files, tmp_path, capsys, name):
    path = bad_files[name]
    before = digest(path)
    out = tmp_path / f"{name}.csv"
    assert main(["info", str(path)]) == (0 if name == "unknown" else 1)
    assert main(["export", str(path), "--topic", "/chatter", "-o", str(out)]) == 1
    error = capsys.readouterr().err
    assert str(path) in error and "error" in error
    assert not out.exists()
    assert digest(path) == before


def test_recover_refuses_its_input_and_existing_outputs(bad_files, tmp_path):
    cut = bad_files["cut"]
    before = digest(cut)
    same = tmp_path / "sub" / ".." / cut.name
    (tmp_path / "sub").mkdir()
    for output in (cut, same):
        with pytest.raises(ValueError, match="is the input"):
            recover(cut, output, overwrite=True)
        assert main(["recover", str(cut), str(output), "--force"]) == 1
    link = tmp_path / "link.mcap"
    link.hardlink_to(cut)
    with pytest.raises(ValueError, match="is the input"):
        recover(cut, link, overwrite=True)
    existing = tmp_path / "existing.mcap"
    existing.write_bytes(b"keep me")
    with pytest.raises(FileExistsError, match="--force"):
        recover(cut, existing)
    assert existing.read_bytes() == b"keep me"
    with pytest.raises(NotMcapError, match="nothing to recover"):
        recover(bad_files["noise"], tmp_path / "from_noise.mcap")
    assert not (tmp_path / "from_noise.mcap").exists()
    assert digest(cut) == before
    assert main(["export", str(cut), "--topic", "/episode", "-o", str(cut)]) == 1
    assert digest(cut) == before


def test_recover_keeps_every_complete_chunk(bad_files, tmp_path):
    fixed = tmp_path / "fixed.mcap"
    report = recover(bad_files["cut"], fixed)
    assert report.stopped_by and report.metadata == 1 and report.attachments == 1
    episodes = [m.value["episode"] for m in iter_messages(fixed, "/episode")]
    assert episodes == list(range(len(episodes)))
    assert len(episodes) >= 5, "the chunks flushed at boundary() must survive the cut"
    whole = recover(bad_files["whole"], tmp_path / "again.mcap")
    assert whole.stopped_by == "" and whole.messages == 40


def test_corrupt_chunk_is_a_recording_error(bad_files, tmp_path):
    data = bytearray(bad_files["whole"].read_bytes())
    middle = len(data) // 2
    data[middle : middle + 64] = bytes(64)
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=r"broken\.mcap"):
        with Recording(broken) as recording:
            list(recording.messages())


def test_boundaries_reach_the_file_before_close(tmp_path):
    path = tmp_path / "open.mcap"
    snapshots = []
    with Recorder(path, task="t", seed=0, config_yaml="", flush_interval_s=3600) as rec:
        rec.log_event("Episode", {"episode": 0, "event": "start"}, 0)
        rec.log_event("Episode", {"episode": 0, "event": "end"}, 1)
        rec.log_event("Episode", {"episode": 1, "event": "start"}, 2)
        snapshots.append(path.read_bytes())
        rec.boundary()
        snapshots.append(path.read_bytes())
    counts = []
    for index, data in enumerate(snapshots):
        cut = tmp_path / f"snapshot{index}.mcap"
        cut.write_bytes(data)
        with pytest.raises(TruncatedRecordingError):
            Recording(cut)
        counts.append(recover(cut, tmp_path / f"fixed{index}.mcap").messages)
    assert counts == [2, 3]
