"""`mvlab-rec rerun` writes an .rrd whose entities rerun reads back."""

import re

import numpy as np
import pytest
from rerun.chunk import RrdReader

from mvlab.inspect.rerun import FrameTree, write_rrd
from mvlab.record import Recorder
from mvlab.record.cli import main

K = np.array([[50.0, 0.0, 8.0], [0.0, 50.0, 6.0], [0.0, 0.0, 1.0]])


def session(path, rng) -> None:
    T = np.eye(4)
    T[:3, 3] = (0.0, -0.5, 0.7)
    with Recorder(path, task="clear_table", seed=2, config_yaml="scenario: clear_table\n") as rec:
        rec.log_event(
            "SceneSpec",
            {
                "seed": 2,
                "objects": [
                    {
                        "instance_id": "mug_0",
                        "category": "mug",
                        "urdf": "objects/mug.urdf",
                        "scale": 1.0,
                        "position": [0.0, 0.0, 0.0],
                        "orientation_xyzw": [0.0, 0.0, 0.0, 1.0],
                    }
                ],
            },
            0,
        )
        rec.log_calibration(K, 16, 12, 0)
        rec.log_transform("world", "camera", T, 0)
        for frame in range(3):
            t = frame * 33_000_000
            rec.log_rgb(rng.integers(0, 256, (12, 16, 3), dtype=np.uint8), t)
            rec.log_depth(rng.uniform(0.5, 1.0, (12, 16)).astype(np.float32), t)
        for index, category in enumerate(["mug", "bowl"]):
            points = rng.normal(size=(20, 3)).astype(np.float32)
            colors = rng.integers(0, 256, (20, 3), dtype=np.uint8)
            rec.log_object(points, colors, 40_000_000, object_id=f"o{index}", category=category)
        rec.log_event(
            "Interaction",
            {
                "experiment": 0,
                "iteration": 1,
                "action": "ask",
                "category": "mug",
                "predicted": "mug",
                "correct": True,
                "view_id": "v1",
                "known_categories": 2,
                "stored_instances": 2,
                "window_accuracy": 1.0,
            },
            50_000_000,
        )
        rec.log_event(
            "GraspAttempt",
            {
                "episode": 0,
                "attempt": 0,
                "object_id": "o0",
                "category": "mug",
                "method": "ggcnn",
                "view": {"setup": "orbit", "index": 0},
                "pose": {"position": [0.0, 0.0, 0.05], "orientation": [0, 0, 0, 1]},
                "width_m": 0.05,
                "quality": 0.9,
                "outcome": "success",
                "reason": None,
            },
            60_000_000,
        )
        rec.log_event("Episode", {"episode": 0, "event": "end"}, 70_000_000)


def entity_columns(summary: str) -> dict[str, set[str]]:
    """Entity path -> component columns, from LazyStore.summary() lines."""
    found: dict[str, set[str]] = {}
    for line in summary.splitlines():
        entity = line.split()[0]
        columns = re.search(r"cols=\[(.*)\]", line).group(1)
        found.setdefault(entity, set()).update(c.strip(" '") for c in columns.split(","))
    return found


def test_rrd_holds_expected_entities(tmp_path, rng):
    path, out = tmp_path / "clear.mcap", tmp_path / "clear.rrd"
    session(path, rng)
    assert main(["rerun", str(path), "-o", str(out)]) == 0
    reader = RrdReader(out)
    (recording,) = reader.recordings()
    assert recording.application_id == "mvlab" and recording.recording_id == "clear"
    assert reader.blueprints(), "no blueprint in the .rrd"
    store = reader.store()
    entities = entity_columns(store.summary())
    expected = {
        "/world/camera": "Transform3D:translation",
        "/world/camera/image": "Pinhole:image_from_camera",
        "/world/camera/image/rgb": "Image:buffer",
        "/world/camera/image/depth": "DepthImage:buffer",
        "/world/objects/o0": "Points3D:labels",
        "/world/objects/o1": "Points3D:positions",
        "/world/grasps": "Points3D:positions",
        "/events/interaction": "TextLog:text",
        "/events/grasp": "TextLog:text",
        "/events/episode": "TextLog:text",
        "/metrics/window_accuracy": "Scalars:scalars",
        "/metrics/grasp_success": "Scalars:scalars",
        "/scene": "TextDocument:text",
        "/session": "TextDocument:text",
        "/config": "TextDocument:text",
    }
    for entity, column in expected.items():
        assert column in entities.get(entity, set()), f"{entity} lacks {column}"
    labels = []
    for chunk in store.stream().filter(content="/world/objects/**").to_chunks():
        batch = chunk.to_record_batch()
        labels += batch.column(batch.schema.get_field_index("Points3D:labels")).to_pylist()
    assert sorted(label for row in labels for label in row) == ["bowl (o1)", "mug (o0)"]
    images = store.stream().filter(content="/world/camera/image/rgb").to_chunks()
    assert sum(chunk.num_rows for chunk in images) == 3


def test_rrd_output_checks(tmp_path, rng):
    path = tmp_path / "s.mcap"
    session(path, rng)
    with pytest.raises(ValueError, match=r"must end in \.rrd"):
        write_rrd(path, tmp_path / "s.txt")
    (tmp_path / "s.rrd").write_bytes(b"old")
    with pytest.raises(FileExistsError):
        write_rrd(path, tmp_path / "s.rrd")
    assert (tmp_path / "s.rrd").read_bytes() == b"old"


def test_frame_tree_nests_children_below_world():
    tree = FrameTree({"camera": "arm", "arm": "world", "gripper": "arm", "loop_a": "loop_b"})
    assert tree.path("world") == "world"
    assert tree.path("camera") == "world/arm/camera"
    assert tree.path("unknown frame") == r"world/unknown\ frame"
    tree = FrameTree({"a": "b", "b": "a"})
    assert tree.path("a") == "world/b/a"
