"""`mvlab-rec rerun` writes an .rrd whose entities, archetypes and blueprint rerun reads back."""

import re
import subprocess
import sys

import numpy as np
import pytest
import yaml
from rerun.chunk import RrdReader

from mvlab.inspect.cli import main
from mvlab.inspect.rerun import FrameTree, recording_id, write_rrd
from mvlab.record import Recorder, Recording

K = np.array([[50.0, 0.0, 8.0], [0.0, 50.0, 6.0], [0.0, 0.0, 1.0]])
CLEAR_TABLE_CONFIG = """task:
  name: clear_table
views:
  setup: orthographic
  recognition_resolution: 16
  grasp_resolution: 16
  grasp_side_m: 0.45
  hole_radius: 0
"""


def session(path, rng) -> None:
    T = np.eye(4)
    T[:3, 3] = (0.0, -0.5, 0.7)
    with Recorder(path, task="clear_table", seed=2, config_yaml=CLEAR_TABLE_CONFIG) as rec:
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
            rec.log_object(points, colors, 40_000_000, object_id=f"o{index}", category=category,
                           view_id=f"v{index + 1}")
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
    assert recording.application_id == "mvlab-clear_table"
    assert recording.recording_id == recording_id(Recording(path).session(), "clear")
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
        "/world/grasp": "Boxes3D:half_sizes",
        "/world/table": "Boxes3D:centers",
        "/events/interaction": "TextLog:text",
        "/events/grasp": "TextLog:text",
        "/events/episode": "TextLog:text",
        "/metrics/window_accuracy/experiment_0": "Scalars:scalars",
        "/metrics/grasp_success": "Scalars:scalars",
        "/scene": "TextDocument:text",
        "/session": "TextDocument:text",
        "/config": "TextDocument:text",
        "/views/rgb": "EncodedImage:blob",  # the ask's object, from the session's own clouds
        "/views/depth": "EncodedImage:blob",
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


def column(store, content: str, name: str) -> list:
    """Every row's value of one component column of the entities matching ``content``."""
    rows = []
    for chunk in store.stream().filter(content=content).to_chunks():
        batch = chunk.to_record_batch()
        if name in batch.schema.names:
            rows += batch.column(batch.schema.get_field_index(name)).to_pylist()
    return rows


def blueprint_views(reader: RrdReader) -> dict[str, tuple[str, str]]:
    """View name -> (view class, origin) of the .rrd's blueprint."""
    (entry,) = reader.blueprints()
    store = reader.store(store=entry)
    names = column(store, "/view/**", "ViewBlueprint:display_name")
    classes = column(store, "/view/**", "ViewBlueprint:class_identifier")
    origins = column(store, "/view/**", "ViewBlueprint:space_origin")
    return {n[0]: (c[0], o[0]) for n, c, o in zip(names, classes, origins, strict=True)}


def timeline_of(reader: RrdReader) -> str:
    (entry,) = reader.blueprints()
    return column(reader.store(store=entry), "/time_panel", "TimePanelBlueprint:timeline")[0][0]


def test_each_session_gets_its_own_recording_id(tmp_path, rng):
    ids = []
    for name in ("a", "b"):
        session(tmp_path / f"{name}.mcap", rng)
        write_rrd(tmp_path / f"{name}.mcap", tmp_path / f"{name}.rrd")
        ids.append(RrdReader(tmp_path / f"{name}.rrd").recordings()[0].recording_id)
    write_rrd(tmp_path / "a.mcap", tmp_path / "again.rrd")
    assert ids[0] != ids[1], "two sessions of the same task and seed would merge in the viewer"
    assert RrdReader(tmp_path / "again.rrd").recordings()[0].recording_id == ids[0]


def grasp_event(attempt: int, outcome: str, image_grasp: dict, **extra) -> dict:
    return {"episode": 0, "attempt": attempt, "object_id": "0:mug_0", "category": "mug",
            "method": "sphere-depth", "scenario": "pile", "round": 0,
            "lifted": outcome == "success",
            "view": {"setup": "sphere", "index": 3, "key": "0:mug_0:3"},
            "pose": {"position": [0.5, 0.0, 0.8], "orientation": [0.0, 0.0, 0.0, 1.0]},
            "width_m": 0.05, "quality": 0.8, "outcome": outcome,
            "reason": None if outcome == "success" else "slipped", **image_grasp, **extra}


def grasp_session(path, rng) -> None:
    """A grasp_eval-like session: camera, scene, one grasp view with its Q map, two attempts
    (one with ``image_grasp``, one with grasp_data's flat image grasp)."""
    with Recorder(path, task="grasp_eval", seed=1, config_yaml="task: grasp_eval\n") as rec:
        rec.log_event("SceneSpec", {"seed": 1, "objects": []}, 0)
        rec.log_calibration(K, 16, 12, 0)
        rec.log_transform("world", "camera", np.eye(4), 0)
        rec.log_rgb(rng.integers(0, 256, (12, 16, 3), dtype=np.uint8), 0)
        rec.log_depth(rng.uniform(0.5, 1.0, (12, 16)).astype(np.float32), 0)
        rec.log_object(rng.normal(size=(30, 3)).astype(np.float32),
                       rng.integers(0, 256, (30, 3), dtype=np.uint8), 0, object_id="0:mug_0",
                       category="mug")
        t = 1_000_000
        view = rng.uniform(0, 1, (64, 64)).astype(np.float32)
        rec.log_depth(view, t, topic="/grasp/view", frame_id="0:mug_0:3")
        rec.log_depth(view ** 2, t, topic="/grasp/quality", frame_id="0:mug_0:3")
        rec.log_event("GraspAttempt", grasp_event(
            0, "failure", {"image_grasp": {"u": 32, "v": 30, "angle": 0.0, "width": 20}},
            open_width_m=0.08), t)
        rec.log_event("GraspAttempt", grasp_event(
            1, "success", {"u": 10, "v": 12, "angle_rad": np.pi / 2, "width_px": 8,
                           "jaw_px": 4}), t + 1)
        rec.log_event("GraspAttempt", {**grasp_event(2, "failure", {}), "pose": None,
                                       "reason": "no_grasp"}, t + 2)


def test_grasp_session_draws_grippers_rectangles_and_q_map(tmp_path, rng):
    path, out = tmp_path / "eval.mcap", tmp_path / "eval.rrd"
    grasp_session(path, rng)
    assert main(["rerun", str(path), "-o", str(out)]) == 0
    reader = RrdReader(out)
    assert reader.recordings()[0].application_id == "mvlab-grasp_eval"
    store = reader.store()
    centres = column(store, "/world/grasp", "Boxes3D:centers")
    assert len(centres) == 2 and all(len(boxes) == 3 for boxes in centres)
    # fingers at +-(opening / 2 + pad thickness / 2): the executed opening, else width_m
    assert sorted(c[0] for c in centres[0][1:]) == pytest.approx([-0.044, 0.044])
    assert sorted(c[0] for c in centres[1][1:]) == pytest.approx([-0.029, 0.029])
    labels = column(store, "/world/grasp", "Boxes3D:labels")
    assert [row[0] for row in labels] == ["slipped", "success"]
    colours = column(store, "/world/grasp", "Boxes3D:colors")
    assert colours[0][0] != colours[1][0]
    assert len(column(store, "/world/grasp", "Clear:is_recursive")) == 1  # pose null: no grasp
    translations = column(store, "/world/grasp", "Transform3D:translation")
    assert translations[0][0] == pytest.approx([0.5, 0.0, 0.8])
    (strips,) = column(store, "/grasp/view/rectangles", "LineStrips2D:strips")
    assert len(strips) == 2
    first = np.array(strips[0])
    assert first.shape == (5, 2) and (first[0] == first[-1]).all()
    assert sorted({round(u) for u in first[:, 0]}) == [22, 42]
    assert sorted({round(v) for v in first[:, 1]}) == [25, 35]
    second = np.array(strips[1])  # angle pi/2: closing along v, jaw 4 px across
    assert sorted({round(u) for u in second[:, 0]}) == [8, 12]
    assert sorted({round(v) for v in second[:, 1]}) == [8, 16]
    assert len(column(store, "/grasp/quality/rectangles", "LineStrips2D:strips")) == 1
    assert len(column(store, "/grasp/view", "Image:buffer")) == 1
    assert len(column(store, "/grasp/quality", "Image:buffer")) == 1
    text = column(store, "/events/grasp", "TextLog:text")
    assert "scenario pile" in text[0][0] and "slipped" in text[0][0]
    views = blueprint_views(reader)
    assert views["scene and grasps"] == ("3D", "world")
    assert views["grasp view"] == ("2D", "grasp/view")
    assert views["Q map"] == ("2D", "grasp/quality")
    assert views["camera rgb"] == views["camera depth"] == ("2D", "world/camera/image")
    assert "interactions" not in views
    assert timeline_of(reader) == "session_time"


def test_a_real_grasp_data_shard_shows_its_grippers_and_rectangles(tmp_path):
    """A tiny grasp_data run (two isolated episodes) through the Hydra app, its shard converted."""
    args = ["task=grasp_data", "task.object_sets=[random_urdfs]", "task.scene_weights.packed=0",
            "task.scene_weights.pile=0", "task.shards=1", "task.episodes_per_shard=2",
            "task.pixel_step=3", "task.angles=4", "task.executed_valid=2",
            "task.executed_invalid=1", "task.progress=false", "seed=3", "views=orthographic"]
    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *args, f"hydra.run.dir={tmp_path / 'run'}",
         f"cache_dir={tmp_path / 'cache'}"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    (shard,) = (tmp_path / "cache").rglob("shard-00000.mcap")
    with Recording(shard) as rec:
        attempts = [m.value for m in rec.messages("/grasp/attempt")]
        views = {m.frame_id for m in rec.messages("/grasp/view")}
    assert attempts, "the tiny run made no attempt; pick another seed"
    assert main(["rerun", str(shard), "-o", str(tmp_path / "shard.rrd")]) == 0
    reader = RrdReader(tmp_path / "shard.rrd")
    assert reader.recordings()[0].application_id == "mvlab-grasp_data"
    store = reader.store()
    labels = column(store, "/world/grasp", "Boxes3D:labels")
    assert [row[0] for row in labels] == [
        {"success": "success", "failure": a["reason"] or "failure"}.get(a["outcome"],
                                                                        "not executed")
        for a in attempts]
    executed = [a for a in attempts if a["outcome"] in ("success", "failure")]
    assert len(column(store, "/metrics/grasp_success", "Scalars:scalars")) == len(executed)
    strips = column(store, "/grasp/view/rectangles", "LineStrips2D:strips")
    assert sum(len(row) for row in strips) == len(attempts)
    assert len(column(store, "/grasp/view", "Image:buffer")) == len(views)
    scene = column(store, "/world/scene_objects", "Points3D:positions")
    assert len(scene) == 2 and all(len(row) == 1 for row in scene)


OPEN_ENDED = ["task=open_ended", "experiments=2", "views=sphere",
              "dataset.categories=[apple,coffee_mug,cereal_box]",
              "dataset.instances_per_category=2", "dataset.views_per_instance=9",
              "dataset.image_size=64", "modality=rgb", "modality.rgb_encoder=histogram"]


def test_open_ended_session_shows_the_views_of_each_ask(tmp_path):
    from hydra import compose, initialize_config_dir

    from mvlab.inspect.asked_views import setup_and_projection
    from mvlab.run.app import CONF_DIR
    from mvlab.run.config import register_configs
    from mvlab.run.recognition import projection_of, viewpoint_setup_of

    result = subprocess.run(
        [sys.executable, "-m", "mvlab.run.app", *OPEN_ENDED, f"hydra.run.dir={tmp_path / 'run'}",
         f"cache_dir={tmp_path / 'cache'}"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    path = tmp_path / "run" / "session.mcap"
    with Recording(path) as rec:
        events = [m.value for m in rec.messages("/interaction")]
        config = rec.config()
    asks = [e for e in events if e["action"] == "ask"]
    assert main(["rerun", str(path), "-o", str(tmp_path / "oe.rrd"), "--views-experiment",
                 "1"]) == 0
    reader = RrdReader(tmp_path / "oe.rrd")
    assert reader.recordings()[0].application_id == "mvlab-open_ended"
    store = reader.store()
    asked = len([e for e in asks if e["experiment"] == 1])
    assert len(column(store, "/views/rgb", "EncodedImage:blob")) == asked
    assert len(column(store, "/views/depth", "EncodedImage:blob")) == asked
    assert len(column(store, "/events/interaction", "TextLog:text")) == len(events)
    for experiment in (0, 1):
        series = column(store, f"/metrics/known_categories/experiment_{experiment}",
                        "Scalars:scalars")
        expected = [e["known_categories"] for e in events if e["experiment"] == experiment]
        assert [row[0] for row in series] == expected
    views = blueprint_views(reader)
    assert views["asked views, RGB"] == ("2D", "views/rgb")
    assert views["known categories"] == ("TimeSeries", "metrics/known_categories")
    assert views["interactions"] == ("TextLog", "events/interaction")
    assert "scene and grasps" not in views and timeline_of(reader) == "session_time"
    # the views re-rendered at conversion use the run's own view setup and projection
    register_configs()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=OPEN_ENDED)
    assert setup_and_projection(yaml.safe_load(config)) == (viewpoint_setup_of(cfg),
                                                            projection_of(cfg))
    assert main(["rerun", str(path), "-o", str(tmp_path / "x.rrd"), "--views-source",
                 str(tmp_path / "none.mcap")]) == 1
    assert not (tmp_path / "x.rrd").exists()


def test_view_without_a_display_asks_for_the_web_viewer(tmp_path, rng, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    session(tmp_path / "s.mcap", rng)
    assert main(["view", str(tmp_path / "s.mcap")]) == 1
    assert "use --web" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "missing.mcap"), "--web"]) == 1
    assert "no recording at" in capsys.readouterr().err
