"""A recording process killed with SIGKILL loses at most its last second; recover salvages it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mvlab.record import Recording, TruncatedRecordingError, read_config, read_metadata
from mvlab.record.cli import main

REPO = Path(__file__).resolve().parents[1]
LOGGING_S = 2.5
CHILD = """
import sys, time
import numpy as np
from mvlab.record import Recorder

rng = np.random.default_rng(0)
with open(sys.argv[2], "w") as side, Recorder(
    sys.argv[1], task="crash", seed=3, config_yaml="crash: true\\n", flush_interval_s=1.0
) as rec:
    i = 0
    while True:
        rec.log_rgb(rng.integers(0, 256, (24, 32, 3), dtype=np.uint8), i)
        rec.log_event("Episode", {"episode": i, "event": "start"}, i)
        side.write(f"{i} {time.time()}\\n")
        side.flush()
        i += 1
        time.sleep(0.02)
"""


def logged(side_file: Path) -> list[tuple[int, float]]:
    """(index, wall time) of every fully written side-file line."""
    lines = side_file.read_text().splitlines(keepends=True) if side_file.exists() else []
    return [(int(a), float(b)) for a, b in (ln.split() for ln in lines if ln.endswith("\n"))]


def test_sigkill_loses_at_most_the_last_second(tmp_path):
    path, side, out = tmp_path / "crash.mcap", tmp_path / "side.txt", tmp_path / "fixed.mcap"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path), str(side)], cwd=REPO)
    try:
        deadline = time.time() + 60
        while time.time() < deadline:
            entries = logged(side)
            if entries and entries[-1][1] - entries[0][1] >= LOGGING_S:
                break
            assert child.poll() is None, "recording child exited early"
            time.sleep(0.05)
        else:
            pytest.fail("recording child did not log for long enough")
        killed_at = time.time()
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.kill()
        child.wait()
    entries = logged(side)

    with pytest.raises(TruncatedRecordingError, match="mvlab-rec recover"):
        Recording(path)
    size_before = path.stat().st_size
    assert main(["recover", str(path), str(out)]) == 0
    assert path.stat().st_size == size_before

    with Recording(out) as recording:
        episodes = [m.value["episode"] for m in recording.messages("/episode")]
        images = [m.log_time for m in recording.messages("/camera/rgb")]
    assert episodes == list(range(len(episodes))), "recovered events are not a prefix"
    assert images == list(range(len(images))) and abs(len(episodes) - len(images)) <= 1
    old_enough = [i for i, wall in entries if wall < killed_at - 1.0]
    assert old_enough, "nothing was logged more than a second before the kill"
    assert set(old_enough) <= set(episodes)
    assert read_metadata(out)["task"] == "crash"
    assert read_config(out) == "crash: true\n"
