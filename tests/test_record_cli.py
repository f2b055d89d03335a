"""`mvlab-rec info` and `export` (CSV and Parquet) on a real recording."""

import argparse
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mvlab.record import Recorder, topic_dataframe
from mvlab.record.cli import main

REPO = Path(__file__).resolve().parents[1]


def grasp(attempt: int, outcome: str) -> dict:
    return {
        "episode": 2,
        "attempt": attempt,
        "object_id": f"o{attempt}",
        "category": "can",
        "method": "ggcnn",
        "view": {"setup": "orthographic", "index": attempt},
        "pose": {"position": [0.0, 0.01 * attempt, 0.1], "orientation": [0, 0, 0, 1]},
        "width_m": 0.06,
        "quality": 0.7,
        "outcome": outcome,
        "reason": None,
        "seconds": 1.5,
    }


@pytest.fixture
def recording(tmp_path, rng):
    path = tmp_path / "grasp.mcap"
    with Recorder(path, task="grasp_eval", seed=5, config_yaml="task: grasp_eval\n") as rec:
        rec.log_rgb(rng.integers(0, 256, (4, 4, 3), dtype=np.uint8), 1_000_000_000)
        for attempt, outcome in enumerate(["success", "failure", "success"]):
            rec.log_event("GraspAttempt", grasp(attempt, outcome), 2_000_000_000 + attempt)
    return path


def test_info_lists_topics_counts_time_and_metadata(recording, capsys):
    assert main(["info", str(recording)]) == 0
    out = capsys.readouterr().out
    assert "messages:    4" in out
    assert "1000000000 .. 2000000002 ns" in out
    assert "/grasp/attempt" in out and "mvlab.GraspAttempt [jsonschema/json]" in out
    assert "/camera/rgb" in out and "foxglove.RawImage [protobuf/protobuf]" in out
    assert "task: grasp_eval" in out and "seed: 5" in out and "torch_version:" in out
    assert "config.yaml (application/yaml, 17 bytes)" in out
    assert "(zstd)" in out


def test_export_csv_and_parquet(recording, tmp_path, capsys):
    expected = topic_dataframe(recording, "/grasp/attempt")
    assert list(expected.columns[:2]) == ["log_time", "episode"]
    assert {"view.setup", "view.index", "pose.position", "pose.orientation"} <= set(expected)
    assert "seconds" in expected and list(expected["outcome"]) == ["success", "failure", "success"]

    csv, parquet = tmp_path / "g.csv", tmp_path / "g.parquet"
    for out in (csv, parquet):
        assert main(["export", str(recording), "--topic", "/grasp/attempt", "-o", str(out)]) == 0
        assert f"wrote 3 rows of /grasp/attempt to {out}" in capsys.readouterr().out
    from_csv = pd.read_csv(csv)
    assert list(from_csv.columns) == list(expected.columns)
    assert list(from_csv["log_time"]) == [2_000_000_000, 2_000_000_001, 2_000_000_002]
    assert list(from_csv["view.index"]) == [0, 1, 2]
    from_parquet = pd.read_parquet(parquet)
    assert list(from_parquet.columns) == list(expected.columns)
    assert list(from_parquet["pose.position"].iloc[2]) == [0.0, 0.02, 0.1]
    assert from_parquet["log_time"].dtype == np.int64

    assert main(["export", str(recording), "--topic", "/grasp/attempt", "-o", str(csv)]) == 1
    assert "--force" in capsys.readouterr().err
    args = ["export", str(recording), "--topic", "/camera/rgb", "-o", str(tmp_path / "x.csv")]
    assert main(args) == 1
    assert "not JSON events" in capsys.readouterr().err
    args = ["export", str(recording), "--topic", "/nope", "-o", str(tmp_path / "x.csv")]
    assert main(args) == 1
    assert "no topic '/nope'" in capsys.readouterr().err
    assert main(["export", str(recording), "--topic", "/scene", "-o", str(tmp_path / "x.xlsx")])
    assert not (tmp_path / "x.csv").exists()


def test_module_entry_point_runs(recording):
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.record.cli", "info", str(recording)],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert "/grasp/attempt" in result.stdout


def test_outputs_follow_the_umask(recording, tmp_path):
    old = os.umask(0o022)
    try:
        assert main(["export", str(recording), "--topic", "/grasp/attempt",
                     "-o", str(tmp_path / "a.csv")]) == 0
        assert main(["recover", str(recording), str(tmp_path / "r.mcap")]) == 0
        os.umask(0o027)
        assert main(["export", str(recording), "--topic", "/grasp/attempt",
                     "-o", str(tmp_path / "b.parquet")]) == 0
    finally:
        os.umask(old)
    modes = {name: stat.S_IMODE((tmp_path / name).stat().st_mode)
             for name in ("a.csv", "r.mcap", "b.parquet")}
    assert modes == {"a.csv": 0o644, "r.mcap": 0o644, "b.parquet": 0o640}
    assert len(pd.read_csv(tmp_path / "a.csv")) == 3  # what was written is all there


def test_help_has_no_markup_and_describes_every_command():
    from mvlab.inspect.cli import add_inspect_commands
    from mvlab.record.cli import build_parser

    parser = build_parser(add_inspect_commands)
    text = parser.format_help()
    assert "``" not in text and "`" not in text
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(commands.choices) == {"info", "export", "recover", "rerun", "view"}
    for name, sub in commands.choices.items():
        assert sub.description and "`" not in sub.format_help(), name
        assert f"    {name} " in text  # listed with its one-line help


def test_console_script_adds_the_inspect_subcommands_above_record(recording, capsys):
    from importlib.metadata import entry_points

    from mvlab.inspect.cli import main as mvlab_rec
    from mvlab.record.cli import build_parser

    (script,) = [e for e in entry_points(group="console_scripts") if e.name == "mvlab-rec"]
    assert script.value == "mvlab.inspect.cli:main"
    assert mvlab_rec(["info", str(recording)]) == 0
    assert "/grasp/attempt" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # record's own parser knows nothing of rerun
        build_parser().parse_args(["rerun", str(recording), "-o", "x.rrd"])
