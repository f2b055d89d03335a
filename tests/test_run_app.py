"""The runner end to end: a live pybullet task writes its run directory; sweeps tabulate jobs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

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
    with Recording(runs[0] / "session.mcap") as rec:
        clouds = len(list(rec.messages("/objects/cloud")))
    # three objects in a pile (the default scene), each of them seen by the fixed camera
    assert summary["status"] == "ok" and summary["object_clouds"] == clouds == 3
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


SCENE = ["task=scene_capture", "task.object_set=random_urdfs", "task.episodes=1", "task.objects=2"]


def test_unknown_key_with_plus_fails_before_anything_runs(tmp_path):
    for override, message in (("+viewz=sphere", "viewz: unknown key; did you mean views?"),
                              ("+task.objectz=3", "task.objectz: unknown key; did you mean "
                                                  "task.objects")):
        run_dir = tmp_path / override[1:5]
        result = mvlab(*SCENE, override, f"hydra.run.dir={run_dir}", cwd=tmp_path)
        assert result.returncode == 2
        assert result.stderr.strip().startswith(f"mvlab: error: {message}")
        assert len(result.stderr.strip().splitlines()) == 1
        assert not (run_dir / "session.mcap").exists()
        assert json.loads((run_dir / "summary.json").read_text())["status"] == "error"


def test_runs_started_together_get_their_own_directories(tmp_path):
    from mvlab.record import Recorder

    runs = [subprocess.Popen([sys.executable, "-m", "mvlab.run.app", *SCENE, f"seed={seed}"],
                             cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True) for seed in (1, 2)]
    assert [run.wait(timeout=300) for run in runs] == [0, 0], runs[0].stderr.read()
    dirs = sorted((tmp_path / "recordings" / "scene_capture").glob("*/*"))
    assert len(dirs) == 2
    for run_dir in dirs:
        seed = json.loads((run_dir / "summary.json").read_text())["seed"]
        assert f"seed={seed}" in (run_dir / ".hydra" / "overrides.yaml").read_text()
        assert read_metadata(run_dir / "session.mcap")["seed"] == str(seed)
    # a directory that holds a run is refused, and nothing in it changes
    first = {p: p.read_bytes() for p in (dirs[0] / "session.mcap", dirs[0] / "summary.json")}
    again = mvlab(*SCENE, "seed=3", f"hydra.run.dir={dirs[0]}", cwd=tmp_path)
    assert again.returncode == 2
    assert again.stderr.strip() == (f"mvlab: error: hydra.run.dir={dirs[0]}: already holds a "
                                    "run (session.mcap); choose another directory")
    assert {p: p.read_bytes() for p in first} == first
    with pytest.raises(FileExistsError, match="a recording already exists there"):
        Recorder(dirs[0] / "session.mcap", task="t", seed=0, config_yaml="")
    assert {p: p.read_bytes() for p in first} == first


@pytest.mark.parametrize(("overrides", "message"), [
    (["dataset.categories=100"], "dataset.categories=100: must be 1..51"),
    (["experiments=0"], "experiments=0: must be >= 1"),
    (["dataset.views_per_instance=10"], "dataset.views_per_instance=10: must be a positive "
     "multiple of the 3 camera elevations (dataset.elevations_deg)"),
    (["dataset=washington", "dataset.root=no_such_dir"], "dataset.root=no_such_dir: no such "
     "directory"),
])
def test_bad_settings_fail_before_work_in_one_line_with_status_2(tmp_path, overrides, message):
    run_dir = tmp_path / "run"
    result = mvlab("task=open_ended", *overrides, f"hydra.run.dir={run_dir}",
                   f"cache_dir={tmp_path / 'cache'}", cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip() == f"mvlab: error: {message}"
    assert not (run_dir / "session.mcap").exists() and not (tmp_path / "cache").exists()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "error" and summary["error"] == f"SettingsError: {message}"
    assert "Traceback" in summary["traceback"] and "Traceback" not in result.stdout
    assert "Traceback" in (run_dir / "app.log").read_text()


def test_help_says_what_the_tool_does_its_tasks_and_examples(tmp_path):
    from mvlab.run.config import TASKS

    result = mvlab("--help", cwd=tmp_path)
    assert result.returncode == 0
    text = result.stdout
    assert text.startswith("mvlab: simultaneous multi-view object recognition and grasping")
    assert "Tasks (task=NAME" in text and "Examples:" in text
    examples = text.split("Examples:")[1].split("\n\n")[0].strip().splitlines()
    assert len(examples) == 3 and all(line.strip().startswith("mvlab") for line in examples)
    tasks = next(line for line in text.splitlines() if line.startswith("task: "))
    assert set(TASKS) <= set(tasks.removeprefix("task: ").split(", "))
