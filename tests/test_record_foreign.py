"""Files written without mvlab (plain mcap Writer + Foxglove protobuf) read and export correctly."""

import json

import numpy as np
import pandas as pd
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from mcap.writer import CompressionType, Writer

from mvlab.record import Recording, export_topic, iter_messages, topic_dataframe
from mvlab.record.codec import register_protobuf_channel

INTERACTIONS = [
    {
        "experiment": 0,
        "iteration": i,
        "action": "teach" if i == 0 else "ask",
        "category": "cup",
        "predicted": None if i == 0 else "cup",
        "correct": None if i == 0 else True,
        "view_id": f"v{i}",
        "known_categories": 1,
        "stored_instances": i + 1,
        "window_accuracy": None if i == 0 else 1.0,
    }
    for i in range(3)
]
GRASPS = [
    {
        "episode": 0,
        "attempt": i,
        "object_id": "o1",
        "category": "cup",
        "method": "top-down",
        "view": {"setup": "sphere", "index": i},
        "pose": {"position": [0.1 * i, 0.0, 0.02], "orientation": [0, 0, 0, 1]},
        "width_m": 0.05,
        "quality": 0.5 + 0.1 * i,
        "outcome": "success" if i else "failure",
        "reason": None if i else "collision",
    }
    for i in range(2)
]


def write_foreign(path, rgb, depth, xyz64, rgb_float):
    """Plain mcap writer: padded bgr8 rows, float64 cloud fields with a pose, JSON events."""
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.LZ4)
        writer.start(profile="", library="foreign-writer")
        channels = {}
        for topic, cls in (("/cam/color", RawImage), ("/cam/depth", RawImage),
                           ("/cam/info", CameraCalibration), ("/tf", FrameTransform),
                           ("/cloud", PointCloud)):
            channels[topic] = register_protobuf_channel(writer, topic, cls)
        for topic, name in (
            ("/interaction", "mvlab.Interaction"),
            ("/grasp", "mvlab.GraspAttempt"),
        ):
            schema = writer.register_schema(name, "jsonschema", b'{"type": "object"}')
            channels[topic] = writer.register_channel(topic, "json", schema)

        h, w = rgb.shape[:2]
        padded = np.zeros((h, w * 3 + 4), np.uint8)
        padded[:, : w * 3] = rgb[:, :, ::-1].reshape(h, w * 3)
        image = RawImage(
            frame_id="cam",
            width=w,
            height=h,
            encoding="bgr8",
            step=w * 3 + 4,
            data=padded.tobytes(),
        )
        writer.add_message(channels["/cam/color"], 10, image.SerializeToString(), 10)
        image = RawImage(
            frame_id="cam", width=w, height=h, encoding="32FC1", step=w * 4, data=depth.tobytes()
        )
        writer.add_message(channels["/cam/depth"], 10, image.SerializeToString(), 10)
        info = CameraCalibration(frame_id="cam", width=w, height=h, K=[2, 0, 1, 0, 2, 1, 0, 0, 1])
        writer.add_message(channels["/cam/info"], 5, info.SerializeToString(), 5)
        tf = FrameTransform(
            parent_frame_id="map",
            child_frame_id="cam",
            translation=Vector3(x=1.0, y=2.0, z=3.0),
            rotation=Quaternion(x=0.0, y=0.0, z=np.sqrt(0.5), w=np.sqrt(0.5)),
        )
        writer.add_message(channels["/tf"], 7, tf.SerializeToString(), 7)
        F = PackedElementField
        layout = [("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("pad", "u1")]
        layout += [("red", "<f4"), ("green", "<f4"), ("blue", "<f4")]
        packed = np.zeros(len(xyz64), layout)
        packed["x"], packed["y"], packed["z"] = xyz64.T
        packed["red"], packed["green"], packed["blue"] = rgb_float.T
        fields = [
            F(name=n, offset=packed.dtype.fields[n][1], type=F.FLOAT64 if n in "xyz" else F.FLOAT32)
            for n in ("x", "y", "z", "red", "green", "blue")
        ]
        cloud = PointCloud(
            frame_id="map",
            pose=Pose(position=Vector3(x=0.5), orientation=Quaternion(w=1.0)),
            point_stride=packed.dtype.itemsize,
            fields=fields,
            data=packed.tobytes(),
        )
        writer.add_message(channels["/cloud"], 20, cloud.SerializeToString(), 20)
        for i, event in enumerate(INTERACTIONS):
            writer.add_message(channels["/interaction"], 100 + i, json.dumps(event).encode(), 0)
        for i, event in enumerate(GRASPS):
            writer.add_message(channels["/grasp"], 200 + i, json.dumps(event).encode(), 0)
        writer.finish()


def test_foreign_file_reads_and_exports(tmp_path, rng):
    path = tmp_path / "foreign.mcap"
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    depth = rng.uniform(0.1, 3.0, (5, 7)).astype(np.float32)
    xyz = rng.normal(size=(30, 3))
    colours = rng.uniform(0, 1, (30, 3)).astype(np.float32)
    write_foreign(path, rgb, depth, xyz, colours)

    by_topic = {m.topic: m for m in iter_messages(path)}
    np.testing.assert_array_equal(by_topic["/cam/color"].value, rgb)
    np.testing.assert_array_equal(by_topic["/cam/depth"].value, depth)
    np.testing.assert_array_equal(by_topic["/cam/info"].value.K, [[2, 0, 1], [0, 2, 1], [0, 0, 1]])
    T = by_topic["/tf"].value.T
    np.testing.assert_allclose(T[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], [1, 2, 3])
    cloud = by_topic["/cloud"].value
    np.testing.assert_allclose(cloud.points, xyz + [0.5, 0, 0], atol=1e-5)
    np.testing.assert_array_equal(cloud.colors, np.rint(colours * 255).astype(np.uint8))
    assert cloud.frame_id == "map" and by_topic["/interaction"].publish_time == 0

    with Recording(path) as recording:
        assert recording.metadata() == {}
        info = recording.info()
    assert info.library == "foreign-writer" and info.compression == ("lz4",)
    assert info.message_count == 5 + len(INTERACTIONS) + len(GRASPS)

    table = topic_dataframe(path, "/grasp")
    assert list(table["log_time"]) == [200, 201]
    assert list(table["view.setup"]) == ["sphere", "sphere"]
    assert list(table["outcome"]) == ["failure", "success"]
    assert table["pose.position"].iloc[1] == [0.1, 0.0, 0.02]

    csv = tmp_path / "interaction.csv"
    assert export_topic(path, "/interaction", csv) == 3
    back = pd.read_csv(csv)
    assert list(back.columns) == ["log_time", *INTERACTIONS[0]]
    assert list(back["stored_instances"]) == [1, 2, 3]
    assert back["predicted"].isna().tolist() == [True, False, False]
