"""scene_capture with geometric segmentation: clusters above the table, one per object apart."""

import json
import subprocess
import sys

from mvlab.record import Recording


def test_geometric_segmentation_finds_each_isolated_object(tmp_path):
    counts = {}
    for method in ("mask", "geometric"):
        run_dir = tmp_path / method
        result = subprocess.run(
            [sys.executable, "-m", "mvlab.run.app", "task=scene_capture", "task.scene=isolated",
             "task.objects=3", "task.episodes=1", "task.object_set=random_urdfs", "seed=2",
             f"task.segmentation={method}", f"hydra.run.dir={run_dir}"],
            cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert result.returncode == 0, result.stderr[-2000:]
        with Recording(run_dir / "session.mcap") as rec:
            infos = [m.value for m in rec.messages(topics=["/objects/info"])]
        counts[method] = len(infos)
        if method == "geometric":
            assert all(i["category"] is None and i["object_id"].startswith("0:cluster")
                       for i in infos), infos
        summary = json.loads((run_dir / "summary.json").read_text())
        assert summary["object_clouds"] == len(infos)
    assert counts == {"mask": 3, "geometric": 3}


def test_unknown_segmentation_is_refused_before_the_run(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", "task=scene_capture", "task.segmentation=magic",
         f"hydra.run.dir={tmp_path / 'run'}"], cwd=tmp_path, capture_output=True, text=True,
        timeout=120)
    assert result.returncode != 0
    assert "segmentation" in result.stderr and "geometric" in result.stderr
    assert not (tmp_path / "run" / "session.mcap").exists()
