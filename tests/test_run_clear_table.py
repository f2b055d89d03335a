"""task=clear_table through the Hydra app on a tiny dataset: live, replayed, reproducible."""

import json
import subprocess
import sys
from pathlib import Path

from mvlab.episodes.clear_table import rows_from_recording
from mvlab.record import Recording

TINY = ["task=clear_table", "task.objects=2", "task.categories=2", "seed=1",
        "dataset.categories=[apple,coffee_mug,cereal_box]", "dataset.instances_per_category=2",
        "dataset.views_per_instance=9", "dataset.image_size=64", "views=orthographic",
        "modality=rgb", "modality.rgb_encoder=histogram"]


def mvlab(run_dir: Path, cache: Path, *overrides: str) -> tuple[dict, str]:
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *TINY, *overrides, f"cache_dir={cache}",
         f"hydra.run.dir={run_dir}"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((run_dir / "summary.json").read_text()), result.stdout


def decisions(path: Path) -> list[dict]:
    """Every recorded decision and interaction, without the wall-time fields."""
    with Recording(path) as rec:
        events = [m.value for m in rec.messages(["/grasp/attempt", "/interaction"])]
        infos = [o.info for o in rec.objects()]
    return [{k: v for k, v in e.items() if k != "decision_ms"} for e in events] + infos


def test_clear_table_session_replays_and_reproduces(tmp_path):
    cache = tmp_path / "cache"
    live, stdout = mvlab(tmp_path / "live", cache)
    session = tmp_path / "live" / "session.mcap"
    [row] = live["rounds"]
    assert row["placed"] == 2 and row["attempts"] >= 1 and live["mean"]["placed"] == 2
    assert "taught" in stdout and f"mvlab-rec rerun {session}" in stdout
    with Recording(session) as rec:
        topics = set(rec.topics())
        teach = [m.value for m in rec.messages("/interaction") if m.value["action"] == "teach"]
        scene = next(m.value for m in rec.messages("/scene"))
        decided = {m.log_time for m in rec.messages("/grasp/attempt") if m.value["pose"]}
        grasp_views = {m.log_time for m in rec.messages("/grasp/view")}
        q_maps = {m.log_time for m in rec.messages("/grasp/quality")}
    assert grasp_views == q_maps == decided  # the network's view and Q map of each attempt
    assert {"/camera/rgb", "/camera/depth", "/objects/cloud", "/objects/info", "/interaction",
            "/grasp/attempt", "/scene", "/episode"} <= topics
    assert len(teach) == 3 * 2
    # the table holds held-out instances (index >= instances_per_category), taught with others
    table = {o["instance_id"] for o in scene["objects"]}
    assert all(int(i.rsplit("_", 1)[1]) >= 2 for i in table)
    assert not {v["view_id"].rsplit("_", 2)[0] for v in teach} & table
    again = rows_from_recording(session)
    assert again == [{k: row[k] for k in again[0]}]
    replay, _ = mvlab(tmp_path / "replay", cache, "source=replay", f"source.path={session}")
    assert decisions(tmp_path / "replay" / "session.mcap") == decisions(session)
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in live["rounds"]]
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in replay["rounds"]] == strip


def test_urdf_folder_set_is_taught_with_turntable_views_of_its_own_objects(tmp_path):
    import shutil

    import numpy as np
    import pybullet_data
    import pytest
    from omegaconf import OmegaConf

    from mvlab.run.tasks.clear_table import turntable_teach_views, urdf_objects

    for name, i in (("mug", 0), ("duck", 1)):
        shutil.copytree(Path(pybullet_data.getDataPath()) / "random_urdfs" / f"{i:03d}",
                        tmp_path / "set" / name)
    cfg = OmegaConf.create({"task": {"objects": 2, "categories": 2,
                                     "object_set": str(tmp_path / "set")},
                            "cache_dir": str(tmp_path / "cache"), "seed": 0})
    rng = np.random.default_rng(0)
    specs = urdf_objects(cfg, rng)
    assert sorted(s.category for s in specs) == ["duck", "mug"]
    views = turntable_teach_views(specs, 2, rng)
    assert [v.category for v in views] == ["duck", "duck", "mug", "mug"]
    assert all(len(v.points) > 50 and len(v.colors) == len(v.points) for v in views)
    cfg.task.objects = 3
    with pytest.raises(ValueError, match="one object per category"):
        urdf_objects(cfg, rng)


def test_the_table_gets_only_instances_the_gripper_can_hold() -> None:
    import numpy as np
    import pytest

    from mvlab.run.tasks.clear_table import fitting_draws
    from mvlab.sim.library.fit import Fit, instance_fit

    categories = ["apple", "comb", "lemon", "plate"]  # comb: too thin, plate: too wide
    draws = fitting_draws(categories, 6, 0, 0.14, 2, 2, np.random.default_rng(0))
    assert set(draws) == {"apple", "lemon"}
    for category, offsets in draws.items():
        assert len(set(offsets)) == 2
        assert all(instance_fit(category, 6 + k, 0, 0.14) == Fit.OK for k in offsets)
    with pytest.raises(ValueError, match="task.fit_gripper: only 2 categories"):
        fitting_draws(categories, 6, 0, 0.14, 3, 1, np.random.default_rng(0))
