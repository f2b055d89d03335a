"""task=grasp_data writes resumable shards of verified grasps; task=train_grasp trains on them."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from mvlab.grasp.checkpoint import load_checkpoint
from mvlab.record import Recording
from mvlab.run.app import CONF_DIR, run_task
from mvlab.run.config import register_configs

TINY = ["task=grasp_data", "task.object_sets=[random_urdfs]", "task.scene_weights.packed=0",
        "task.scene_weights.pile=0", "task.shards=2", "task.episodes_per_shard=2",
        "task.pixel_step=3", "task.angles=4", "task.executed_valid=2",
        "task.executed_invalid=1", "task.progress=false", "seed=3",
        "views=orthographic"]  # the grasp views the shipped network was labelled on
ATTEMPT_FIELDS = {"episode", "attempt", "object_id", "category", "method", "view", "pose",
                  "width_m", "quality", "outcome", "reason", "u", "v", "angle_rad", "width_px",
                  "jaw_px", "pixel_size_m", "stroke_m"}


def compose_config(*overrides: str):
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def in_process(run_dir: Path, *overrides: str) -> dict:
    return run_task(compose_config(*overrides), run_dir)


def payloads(path: Path) -> list:
    with Recording(path) as rec:
        return [(m.topic, m.log_time, m.frame_id,
                 m.value.tobytes() if isinstance(m.value, np.ndarray) else json.dumps(m.value))
                for m in rec.messages()]


@pytest.fixture(scope="module")
def grasp_data(tmp_path_factory) -> tuple[Path, dict]:
    """A tiny dataset made through the Hydra app in a subprocess."""
    root = tmp_path_factory.mktemp("grasp_data")
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *TINY, f"hydra.run.dir={root / 'run'}",
         f"cache_dir={root / 'cache'}"], cwd=root, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return root, json.loads((root / "run" / "summary.json").read_text())


def test_grasp_data_records_attempts_joined_with_their_views(grasp_data):
    root, summary = grasp_data
    assert summary["status"] == "ok" and summary["shards"]["written"] == 2
    assert summary["attempts"] > 0 and summary["by_scene"]["isolated"]["episodes"] == 4
    shards = sorted(Path(summary["data_dir"]).glob("shard-*.mcap"))
    assert [p.name for p in shards] == ["shard-00000.mcap", "shard-00001.mcap"]
    attempts, views = [], {}
    for shard in shards:
        with Recording(shard) as rec:
            assert len(list(rec.messages("/scene"))) == 2
            views.update({(m.frame_id, m.log_time): m.value for m in rec.messages("/grasp/view")})
            attempts += [(m.log_time, m.value) for m in rec.messages("/grasp/attempt")]
    executed = [e for _, e in attempts if e["outcome"] != "not_executed"]
    assert len(executed) == summary["attempts"] and len(attempts) == summary["labels"]
    for log_time, event in attempts:
        assert ATTEMPT_FIELDS <= set(event) and event["method"] == "analytic"
        assert event["outcome"] in ("success", "failure", "not_executed")
        view = views[(event["view"]["key"], log_time)]
        assert view.shape == (64, 64) and view.max() <= 1.0
        assert view[int(round(event["v"])), int(round(event["u"]))] > 0  # grasp on the object
    successes = sum(e["outcome"] == "success" for _, e in attempts)
    assert successes == summary["successes"]
    with Recording(root / "run" / "session.mcap") as rec:
        shard_events = [m.value for m in rec.messages("/episode") if m.value["event"] == "end"]
    assert [e["status"] for e in shard_events] == ["written", "written"]


def test_resume_rewrites_only_the_missing_shard_identically(grasp_data, tmp_path):
    root, summary = grasp_data
    data_dir = Path(summary["data_dir"])
    last = data_dir / "shard-00001.mcap"
    before = payloads(last)
    shutil.copy(data_dir / "shard-00000.mcap", tmp_path / "first.mcap")
    last.unlink()
    resumed = in_process(tmp_path / "run", *TINY, f"cache_dir={root / 'cache'}")
    assert resumed["shards"]["written"] == 1 and resumed["shards"]["cached"] == 1
    assert payloads(last) == before
    assert (data_dir / "shard-00000.mcap").read_bytes() == (tmp_path / "first.mcap").read_bytes()
    assert {k: resumed[k] for k in ("attempts", "successes", "by_scene", "settings_hash")} == {
        k: summary[k] for k in ("attempts", "successes", "by_scene", "settings_hash")}


def test_train_grasp_writes_a_loadable_checkpoint_and_summary(grasp_data, tmp_path):
    root, summary = grasp_data
    output = tmp_path / "weights" / "grasp_net.pt"
    result = in_process(tmp_path / "run", "task=train_grasp", f"task.data={summary['data_dir']}",
                        "task.epochs=1", "task.min_positives=0", "task.progress=false",
                        "task.min_score=0.0", "task.test_fraction=0.25",  # 1 of the 4 objects
                        f"task.output={output}", f"cache_dir={root / 'cache'}")
    written = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert written["status"] == "ok"
    assert written["val_success_rate"] == written["val_success_rate_per_epoch"][0]
    hits = written["val_success_rate"] * written["val_size"]  # top-1 per validation view
    assert hits == pytest.approx(round(hits))
    assert written["dataset"]["views"] == (written["train_size"] + written["val_size"]
                                           + written["test_size"])
    assert written["test_size"] >= 1 and "test_success_rate" in written
    assert len(written["train_loss"]) == len(written["val_loss"]) == 1
    model, config, metrics = load_checkpoint(output)
    assert metrics["val_success_rate"] == result["val_success_rate"]
    # the rectangle jaw is the pad width (27 mm) in pixels of the 0.45 m, 64-pixel grasp view
    assert config["grasp_resolution"] == 64
    assert config["jaw_px"] == pytest.approx(0.027 / (0.45 / 64))
    assert model.config.max_width_px == pytest.approx(0.14 / (0.45 / 64))
    assert output.stat().st_size < 10 * 2**20
    assert load_checkpoint(tmp_path / "run" / "grasp_net.pt")[2] == metrics
    # scoring the checkpoint on the same data and seed gives its split and numbers back
    scored = in_process(tmp_path / "scored", "task=train_grasp",
                        f"task.data={summary['data_dir']}", "task.min_positives=0",
                        "task.min_score=0.0", "task.test_fraction=0.25", f"task.evaluate={output}",
                        f"cache_dir={root / 'cache'}")
    assert not (tmp_path / "scored" / "grasp_net.pt").exists()
    for key in ("val_size", "test_size", "val_success_rate", "val_strict_success_rate",
                "test_success_rate", "test_strict_success_rate"):
        assert scored[key] == pytest.approx(written[key]), key


def test_train_grasp_defaults_to_the_default_grasp_data_settings(tmp_path):
    from mvlab.grasp.dataset import data_dir, dataset_digest
    from mvlab.run.context import RunContext
    from mvlab.run.grasping import dataset_settings
    from mvlab.run.tasks.train_grasp import data_source

    ctx = RunContext(tmp_path, None, tmp_path / "cache", 0)
    for views in ("orthographic", "sphere"):
        expected = data_dir(ctx.cache_dir, dataset_digest(dataset_settings(
            compose_config("task=grasp_data", f"views={views}"))))
        assert data_source(compose_config("task=train_grasp", f"views={views}"), ctx) == expected
    other = dataset_digest(dataset_settings(compose_config("task=grasp_data", "seed=1")))
    assert other != expected.name


def test_grasp_data_refuses_the_evaluation_object_set(tmp_path):
    ycb = tmp_path / "shared" / "ycb"
    ycb.mkdir(parents=True)
    with pytest.raises(ValueError, match="evaluation-only"):
        in_process(tmp_path / "run", "task=grasp_data", f"task.object_sets=[{ycb}]",
                   "task.shards=1", f"cache_dir={tmp_path / 'cache'}")
