"""Round trip of every schema through Recorder and Recording, and the writer's input checks."""

import json

import numpy as np
import pytest
from mcap.reader import make_reader

from mvlab.record import (
    InvalidEventError,
    Recorder,
    Recording,
    UnknownEventTypeError,
    iter_messages,
    iter_objects,
    read_config,
    read_metadata,
    schemas,
)
from mvlab.record.codec import matrix_from_quaternion, quaternion_from_matrix
from mvlab.record.schemas import EVENT_SCHEMAS, SESSION_KEYS, TOPICS

CONFIG = "task: demo\nseed: 7\nviews:\n  setup: orbit\n"
K = np.array([[525.0, 0.0, 319.5], [0.0, 520.0, 239.5], [0.0, 0.0, 1.0]])

INTERACTION = {
    "experiment": 1,
    "iteration": 4,
    "action": "correct",
    "category": "mug",
    "predicted": "bowl",
    "correct": False,
    "view_id": "orbit-3",
    "known_categories": 2,
    "stored_instances": 5,
    "window_accuracy": None,
}
GRASP = {
    "episode": 3,
    "attempt": 0,
    "object_id": "obj-7",
    "category": None,
    "method": "ggcnn",
    "view": {"setup": "orbit", "index": 2},
    "pose": {"position": [0.1, -0.2, 0.05], "orientation": [0.0, 0.0, 0.0, 1.0]},
    "width_m": 0.041,
    "quality": 0.83,
    "outcome": "failure",
    "reason": "slipped",
    "lift_height_m": 0.0,
}
SCENE = {
    "seed": 11,
    "objects": [
        {
            "instance_id": "mug_1",
            "category": "mug",
            "urdf": "objects/mug.urdf",
            "scale": 1.0,
            "position": [0.0, 0.1, 0.02],
            "orientation_xyzw": [0.0, 0.0, 0.3826834, 0.9238795],
        }
    ],
}
EPISODE = {"episode": 3, "event": "summary", "success_rate": 0.5}


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return matrix_from_quaternion(q)


def test_every_schema_round_trips(tmp_path, rng):
    path = tmp_path / "run" / "session.mcap"
    rgb = rng.integers(0, 256, (6, 8, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 2.0, (6, 8)).astype(np.float32)
    depth[0, 0] = np.nan
    T = np.eye(4)
    T[:3, :3] = random_rotation(rng)
    T[:3, 3] = (0.5, -0.25, 1.5)
    points = rng.normal(size=(50, 3)).astype(np.float32)
    colors = rng.integers(0, 256, (50, 3), dtype=np.uint8)
    with Recorder(path, task="demo", seed=7, config_yaml=CONFIG) as rec:
        rec.log_calibration(K, 8, 6, 0)
        rec.log_rgb(rgb, 1_000)
        rec.log_depth(depth, 1_000, publish_time=999)
        rec.log_transform("world", "camera", T, 1_000)
        rec.log_object(
            points, colors, 2_000, object_id="obj-7", category="mug", view_id="v0", scene=4
        )
        rec.log_event("Interaction", INTERACTION, 3_000)
        rec.log_event("mvlab.GraspAttempt", GRASP, 4_000)
        rec.log_depth(depth, 4_000, topic="/grasp/view", frame_id="ep3/obj1/view0")
        quality = rng.uniform(0.0, 1.0, (6, 8)).astype(np.float32)
        rec.log_depth(quality, 4_000, topic="/grasp/quality", frame_id="ep3/obj1/view0")
        rec.log_event("SceneSpec", SCENE, 500)
        rec.log_event("Episode", EPISODE, 5_000, topic="/episode/summary")

    messages = list(iter_messages(path))
    assert [m.log_time for m in messages] == sorted(m.log_time for m in messages)
    by_topic = {m.topic: m for m in messages}
    assert set(by_topic) == set(TOPICS) - {"/episode"} | {"/episode/summary"}

    calibration = by_topic["/camera/calibration"].value
    np.testing.assert_array_equal(calibration.K, K)
    assert (calibration.width, calibration.height, calibration.frame_id) == (8, 6, "camera")
    image = by_topic["/camera/rgb"]
    np.testing.assert_array_equal(image.value, rgb)
    assert image.value.flags.writeable and image.frame_id == "camera"
    assert by_topic["/camera/rgb"].publish_time == 1_000
    decoded_depth = by_topic["/camera/depth"]
    assert decoded_depth.value.dtype == np.float32 and decoded_depth.publish_time == 999
    np.testing.assert_array_equal(decoded_depth.value, depth)
    transform = by_topic["/tf"].value
    assert (transform.parent, transform.child) == ("world", "camera")
    np.testing.assert_allclose(transform.T, T, atol=1e-12)
    cloud = by_topic["/objects/cloud"].value
    np.testing.assert_array_equal(cloud.points, points)
    np.testing.assert_array_equal(cloud.colors, colors)
    assert by_topic["/objects/info"].value == {
        "object_id": "obj-7",
        "category": "mug",
        "instance": None,
        "view_id": "v0",
        "scene": 4,
    }
    assert by_topic["/interaction"].value == INTERACTION
    assert by_topic["/grasp/attempt"].value == GRASP
    assert by_topic["/scene"].value == SCENE
    np.testing.assert_array_equal(by_topic["/grasp/quality"].value, quality)
    assert by_topic["/grasp/quality"].frame_id == "ep3/obj1/view0"
    assert by_topic["/episode/summary"].value == EPISODE
    assert by_topic["/episode/summary"].schema == "mvlab.Episode"

    session = read_metadata(path)
    assert tuple(session) == SESSION_KEYS
    assert session["task"] == "demo" and session["seed"] == "7"
    assert session["mvlab_version"] and session["torch_version"]
    assert read_config(path) == CONFIG


def test_time_range_and_topic_selection(tmp_path, rng):
    path = tmp_path / "t.mcap"
    with Recorder(path, task="t", seed=0, config_yaml="") as rec:
        for i in range(10):
            rec.log_rgb(rng.integers(0, 256, (2, 2, 3), dtype=np.uint8), i * 100)
            rec.log_event("Episode", {"episode": i, "event": "start"}, i * 100 + 1)
    with Recording(path) as recording:
        window = list(recording.messages("/episode", start_ns=301, end_ns=701))
        assert [m.value["episode"] for m in window] == [3, 4, 5, 6]
        images = list(recording.messages(["/camera/rgb"], start_ns=900))
        assert [m.log_time for m in images] == [900]
        assert list(recording.messages("/no/such/topic")) == []
        assert [m.sequence for m in recording.messages("/camera/rgb")] == list(range(10))


def test_objects_join_cloud_and_identity(tmp_path, rng):
    path = tmp_path / "o.mcap"
    clouds = [rng.normal(size=(n, 3)).astype(np.float32) for n in (5, 9, 1, 4)]
    with Recorder(path, task="t", seed=0, config_yaml="") as rec:
        for index, points in enumerate(clouds):
            colors = np.full((len(points), 3), index, dtype=np.uint8)
            rec.log_object(
                points,
                colors,
                10 * (index // 2),
                object_id=f"o{index}",
                category=None if index == 3 else "cat",
                instance=f"i{index}",
                view_id="v",
                episode=index // 2,
            )
    records = list(iter_objects(path))
    assert [r.object_id for r in records] == ["o0", "o1", "o2", "o3"]
    assert [r.log_time for r in records] == [0, 0, 10, 10]
    for index, record in enumerate(records):
        np.testing.assert_array_equal(record.points, clouds[index])
        assert np.all(record.colors == index)
        assert record.instance == f"i{index}" and record.info["episode"] == index // 2
    assert records[3].category is None and records[0].frame_id == "world"


def test_events_are_validated(tmp_path):
    with Recorder(tmp_path / "e.mcap", task="t", seed=0, config_yaml="") as rec:
        with pytest.raises(UnknownEventTypeError, match="Teach"):
            rec.log_event("Teach", {}, 0)
        with pytest.raises(InvalidEventError, match=r"\$: 'window_accuracy' is a required prop"):
            rec.log_event("Interaction", {k: v for k, v in INTERACTION.items() if k[0] != "w"}, 0)
        with pytest.raises(InvalidEventError, match=r"\$.action: 'guess' is not one of"):
            rec.log_event("Interaction", {**INTERACTION, "action": "guess"}, 0)
        with pytest.raises(InvalidEventError, match=r"\('typo' was unexpected\)"):
            rec.log_event("Interaction", {**INTERACTION, "typo": 1}, 0)
        with pytest.raises(InvalidEventError, match=r"\$.iteration: True is not of type 'integ"):
            rec.log_event("Interaction", {**INTERACTION, "iteration": True}, 0)
        bad_pose = {**GRASP, "pose": {"position": [0, 0], "orientation": [0, 0, 0, 1]}}
        with pytest.raises(InvalidEventError, match=r"\$.pose.position: \[0, 0\] is too short"):
            rec.log_event("GraspAttempt", bad_pose, 0)
        with pytest.raises(InvalidEventError, match="not plain JSON"):
            rec.log_event("Interaction", {**INTERACTION, "window_accuracy": float("nan")}, 0)
        with pytest.raises(InvalidEventError, match="use log_object"):
            rec.log_event("ObjectInfo", {"object_id": "a"}, 0)
        numpy_values = {
            **INTERACTION,
            "iteration": np.int64(5),
            "window_accuracy": np.float32(0.5),
        }
        rec.log_event("Interaction", numpy_values, 1)
    (event,) = iter_messages(tmp_path / "e.mcap", "/interaction")
    assert event.value["iteration"] == 5 and event.value["window_accuracy"] == 0.5


def test_writer_rejects_bad_arrays_and_times(tmp_path):
    with Recorder(tmp_path / "b.mcap", task="t", seed=0, config_yaml="") as rec:
        with pytest.raises(ValueError, match="HxWx3 uint8"):
            rec.log_rgb(np.zeros((4, 4, 3), np.float32), 0)
        with pytest.raises(ValueError, match="HxW float"):
            rec.log_depth(np.zeros((4, 4), np.uint16), 0)
        with pytest.raises(ValueError, match="not rigid"):
            rec.log_transform("world", "camera", np.diag([2.0, 1, 1, 1]), 0)
        with pytest.raises(ValueError, match="log_time must be in"):
            rec.log_rgb(np.zeros((2, 2, 3), np.uint8), -1)
        with pytest.raises(ValueError, match="integer number of nanoseconds"):
            rec.log_rgb(np.zeros((2, 2, 3), np.uint8), 1.5)
        with pytest.raises(ValueError, match="colors must be"):
            rec.log_object(np.zeros((3, 3)), np.zeros((3, 3)), 0, object_id="a", category=None)
        rec.log_rgb(np.zeros((2, 2, 3), np.uint8), 0, topic="/x")
        with pytest.raises(ValueError, match="topic /x holds foxglove.RawImage"):
            rec.log_event("Episode", {"episode": 0, "event": "end"}, 0, topic="/x")
    with pytest.raises(ValueError, match="is closed"):
        rec.log_rgb(np.zeros((2, 2, 3), np.uint8), 0)


def test_event_schemas_are_valid_json_schema_documents(tmp_path):
    with Recorder(tmp_path / "s.mcap", task="t", seed=0, config_yaml="") as rec:
        rec.log_event("Episode", {"episode": 0, "event": "start"}, 0)
    with open(tmp_path / "s.mcap", "rb") as stream:
        summary = make_reader(stream).get_summary()
    (schema,) = [s for s in summary.schemas.values() if s.name == "mvlab.Episode"]
    assert schema.encoding == "jsonschema"
    document = json.loads(schema.data)
    assert document["title"] == "mvlab.Episode" and document["type"] == "object"
    assert document["properties"] == EVENT_SCHEMAS["mvlab.Episode"]["properties"]


def test_quaternion_conversion_is_inverse(rng):
    for _ in range(20):
        R = random_rotation(rng)
        np.testing.assert_allclose(matrix_from_quaternion(quaternion_from_matrix(R)), R, atol=1e-12)
    R = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(quaternion_from_matrix(R), [1, 0, 0, 0], atol=1e-12)


def test_schema_docstring_documents_every_field():
    doc = schemas.__doc__
    for name, schema in EVENT_SCHEMAS.items():
        line = next(ln for ln in doc.splitlines() if ln.startswith(f"- {name}"))
        block = doc[doc.index(line) :].split("\n- ")[0]
        for field in schema["properties"]:
            assert field in block, f"{name}.{field} missing from the schemas docstring"
    for topic in TOPICS.values():
        assert f"{topic.name} " in doc and topic.schema in doc
