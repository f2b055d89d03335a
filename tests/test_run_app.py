"""The runner end to end: a live pybullet task writes its run directory; sweeps tabulate jobs."""

import json
import subprocess
import sys
from pathlib import Path

from mvlab.record import Recording, read_config, read_metadata


def mvlab(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *args], cwd=cwd, capture_output=True,
        text=True, timeout=300,
    )


def scene_payloads(path: Path) -> list[str]:
    with Recording(path) as rec:
        return [json.dumps(m.value) for m in rec.messages(topics=["/scene", "/objects/info"])]


def test_scene_capture_run_dir_and_determinism(tmp_path):
    runs = []
    for name in ("a", "b"):
        run_dir = tmp_path / name
        result = mvlab("task=scene_capture", "task.object_set=random_urdfs", "task.episodes=1",
                       "task.objects=3", "seed=4", f"hydra.run.dir={run_dir}", cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        assert {"session.mcap", "summary.json", ".hydra"} <= {p.name for p in run_dir.iterdir()}
        runs.append(run_dir)
    summary = json.loads((runs[0] / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["object_clouds"] >= 1
    meta = read_metadata(runs[0] / "session.mcap")
    assert meta["task"] == "scene_capture" and str(meta["seed"]) == "4"
    assert "object_set: random_urdfs" in read_config(runs[0] / "session.mcap")
    assert scene_payloads(runs[0] / "session.mcap") == scene_payloads(runs[1] / "session.mcap")


def test_sweep_records_failed_job_and_tabulates(tmp_path):
    sweep = tmp_path / "sweep"
    result = mvlab("-m", "task=scene_capture", "task.episodes=1", "task.objects=2",
                   "task.object_set=random_urdfs,does_not_exist",
                   f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert result.returncode == 1, result.stderr  # after the table, naming the failed job
    assert "job 1 (" in result.stderr and "does_not_exist" in result.stderr.splitlines()[-1]
    statuses = [json.loads((sweep / str(i) / "summary.json").read_text())["status"]
                for i in (0, 1)]
    assert statuses == ["ok", "error"]
    table = (sweep / "summary.csv").read_text()
    assert "does_not_exist" in table and "object_clouds" in table
    failed = json.loads((sweep / "1" / "summary.json").read_text())
    assert "does_not_exist" in failed["error"]
