"""Numpy arrays to and from Foxglove protobuf messages (images, calibration, transforms, clouds).

Encoders check shapes and dtypes and build each message once; decoders accept any writer's
messages of the same schemas (row padding in images, any packed field layout in clouds, a cloud
pose). Units: metres for depth, translations and points; pixels for intrinsics.
"""

from dataclasses import dataclass

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp
from mcap_protobuf.schema import build_file_descriptor_set

from mvlab.record.schemas import DEPTH_ENCODING, PROTOBUF, RGB_ENCODING

_NS_PER_S = 1_000_000_000
_RIGID_TOLERANCE = 1e-5

CLOUD_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1")]
)
"""Packed point layout written to /objects/cloud: 15 bytes a point."""

_F = PackedElementField
_CLOUD_FIELDS = [
    _F(
        name=name,
        offset=CLOUD_DTYPE.fields[name][1],
        type=_F.FLOAT32 if name in "xyz" else _F.UINT8,
    )
    for name in CLOUD_DTYPE.names
]
_NUMERIC_DTYPES = {
    _F.UINT8: "u1",
    _F.INT8: "i1",
    _F.UINT16: "<u2",
    _F.INT16: "<i2",
    _F.UINT32: "<u4",
    _F.INT32: "<i4",
    _F.FLOAT32: "<f4",
    _F.FLOAT64: "<f8",
}
_IMAGE_LAYOUTS: dict[str, tuple[str, int, tuple[int, ...] | None]] = {
    "rgb8": ("u1", 3, (0, 1, 2)),
    "bgr8": ("u1", 3, (2, 1, 0)),
    "8UC3": ("u1", 3, (2, 1, 0)),
    "rgba8": ("u1", 4, (0, 1, 2)),
    "bgra8": ("u1", 4, (2, 1, 0)),
    "mono8": ("u1", 1, None),
    "8UC1": ("u1", 1, None),
    "mono16": ("<u2", 1, None),
    "16UC1": ("<u2", 1, None),
    "32FC1": ("<f4", 1, None),
}
"""RawImage encoding -> (pixel dtype, channels in data, channel order to RGB or None)."""


@dataclass(frozen=True)
class Calibration:
    """Pinhole camera intrinsics: K in pixels, image size in pixels."""

    K: np.ndarray
    width: int
    height: int
    frame_id: str
    distortion_model: str
    D: np.ndarray


@dataclass(frozen=True)
class Transform:
    """Rigid transform T (4x4, metres) taking points in ``child`` to ``parent`` coordinates."""

    parent: str
    child: str
    T: np.ndarray


@dataclass(frozen=True)
class Cloud:
    """Point cloud in ``frame_id``: points (N,3) float32 metres, colors (N,3) uint8 or None."""

    points: np.ndarray
    colors: np.ndarray | None
    frame_id: str


def register_protobuf_channel(writer, topic: str, message_class: type) -> int:
    """Register a protobuf schema (its FileDescriptorSet) and a channel on a bare
    ``mcap.writer.Writer``; returns the channel id."""
    data = build_file_descriptor_set(message_class).SerializeToString()
    schema_id = writer.register_schema(message_class.DESCRIPTOR.full_name, PROTOBUF, data)
    return writer.register_channel(topic, PROTOBUF, schema_id)


def timestamp(log_time: int) -> Timestamp:
    """Protobuf Timestamp for a time in nanoseconds."""
    seconds, nanos = divmod(log_time, _NS_PER_S)
    return Timestamp(seconds=seconds, nanos=nanos)


def encode_rgb(image: np.ndarray, log_time: int, frame_id: str) -> RawImage:
    """RawImage ``rgb8`` from an HxWx3 uint8 array."""
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"RGB image must be HxWx3 uint8, got shape {image.shape} {image.dtype}")
    return _raw_image(np.ascontiguousarray(image), log_time, frame_id, RGB_ENCODING)


def encode_depth(depth_m: np.ndarray, log_time: int, frame_id: str) -> RawImage:
    """RawImage ``32FC1`` from an HxW depth array in metres (float32, or float64 converted)."""
    if depth_m.ndim != 2 or depth_m.dtype.kind != "f":
        raise ValueError(
            f"depth must be HxW float metres, got shape {depth_m.shape} {depth_m.dtype}"
        )
    return _raw_image(np.ascontiguousarray(depth_m, dtype="<f4"), log_time, frame_id,
                      DEPTH_ENCODING)


def _raw_image(pixels: np.ndarray, log_time: int, frame_id: str, encoding: str) -> RawImage:
    """RawImage of a C-contiguous HxW(xC) array; one row is width x pixel bytes."""
    height, width = pixels.shape[:2]
    return RawImage(
        timestamp=timestamp(log_time),
        frame_id=frame_id,
        width=width,
        height=height,
        encoding=encoding,
        step=pixels.nbytes // height,
        data=pixels.tobytes(),
    )


def decode_image(message: RawImage) -> np.ndarray:
    """HxWx3 uint8 RGB for colour encodings, HxW for single-channel ones (32FC1 -> float32)."""
    layout = _IMAGE_LAYOUTS.get(message.encoding)
    if layout is None:
        raise ValueError(
            f"unsupported RawImage encoding {message.encoding!r}; known: {sorted(_IMAGE_LAYOUTS)}"
        )
    dtype, channels, order = layout
    itemsize = np.dtype(dtype).itemsize
    row_bytes = message.width * channels * itemsize
    if message.step < row_bytes or len(message.data) < message.step * message.height:
        raise ValueError(
            f"RawImage {message.width}x{message.height} {message.encoding} step {message.step} "
            f"does not fit its {len(message.data)} data bytes"
        )
    rows = np.frombuffer(message.data, np.uint8, message.step * message.height)
    pixels = rows.reshape(message.height, message.step)[:, :row_bytes].view(dtype)
    if order is None:
        native = pixels.dtype.newbyteorder("=")
        return pixels.reshape(message.height, message.width).astype(native, copy=True)
    return pixels.reshape(message.height, message.width, channels)[:, :, list(order)]


def encode_calibration(
    K: np.ndarray, width: int, height: int, log_time: int, frame_id: str
) -> CameraCalibration:
    """CameraCalibration of an undistorted pinhole camera with intrinsics K (pixels)."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or not np.allclose(K[2], (0, 0, 1)):
        raise ValueError(f"K must be a finite 3x3 intrinsics matrix with last row 0 0 1, got {K}")
    if width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive, got {width}x{height} pixels")
    P = np.hstack([K, np.zeros((3, 1))])
    return CameraCalibration(
        timestamp=timestamp(log_time),
        frame_id=frame_id,
        width=int(width),
        height=int(height),
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=K.ravel().tolist(),
        R=np.eye(3).ravel().tolist(),
        P=P.ravel().tolist(),
    )


def decode_calibration(message: CameraCalibration) -> Calibration:
    """Calibration with K as a 3x3 float64 array."""
    if len(message.K) != 9:
        raise ValueError(f"CameraCalibration K must hold 9 values, got {len(message.K)}")
    return Calibration(
        K=np.array(message.K, dtype=np.float64).reshape(3, 3),
        width=message.width,
        height=message.height,
        frame_id=message.frame_id,
        distortion_model=message.distortion_model,
        D=np.array(message.D, dtype=np.float64),
    )


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) with w >= 0 of a 3x3 rotation matrix."""
    trace = np.trace(R)
    candidates = np.array([R[0, 0], R[1, 1], R[2, 2], trace])
    k = int(np.argmax(candidates))
    if k == 3:
        q = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1], 1.0 + trace])
    else:
        i, j, m = k, (k + 1) % 3, (k + 2) % 3
        q = np.empty(4)
        q[i] = 1.0 + 2.0 * R[i, i] - trace
        q[j] = R[j, i] + R[i, j]
        q[m] = R[m, i] + R[i, m]
        q[3] = R[m, j] - R[j, m]
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix of a quaternion (x, y, z, w); normalised first."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def encode_transform(parent: str, child: str, T: np.ndarray, log_time: int) -> FrameTransform:
    """FrameTransform from a rigid 4x4 matrix taking child coordinates to parent (metres)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"transform {parent}->{child} must be a finite 4x4 matrix, got {T.shape}")
    R = T[:3, :3]
    rigid = np.allclose(R @ R.T, np.eye(3), atol=_RIGID_TOLERANCE) and np.linalg.det(R) > 0
    if not rigid or not np.allclose(T[3], (0, 0, 0, 1)):
        raise ValueError(f"transform {parent}->{child} is not rigid (rotation + translation)")
    qx, qy, qz, qw = quaternion_from_matrix(R)
    tx, ty, tz = T[:3, 3]
    return FrameTransform(
        timestamp=timestamp(log_time),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=Vector3(x=tx, y=ty, z=tz),
        rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
    )


def decode_transform(message: FrameTransform) -> Transform:
    """Transform with T as a 4x4 float64 array; an unset rotation reads as identity."""
    r, t = message.rotation, message.translation
    q = np.array([r.x, r.y, r.z, r.w])
    T = np.eye(4)
    if np.any(q):
        T[:3, :3] = matrix_from_quaternion(q)
    T[:3, 3] = (t.x, t.y, t.z)
    return Transform(parent=message.parent_frame_id, child=message.child_frame_id, T=T)


def encode_cloud(
    points: np.ndarray, colors: np.ndarray, log_time: int, frame_id: str
) -> PointCloud:
    """PointCloud with float32 x, y, z (metres) and uint8 red, green, blue per point."""
    points = np.asarray(points)
    colors = np.asarray(colors)
    if points.ndim != 2 or points.shape[1] != 3 or points.dtype.kind not in "fiu":
        raise ValueError(f"cloud points must be (N,3) numbers, got {points.shape} {points.dtype}")
    if colors.shape != points.shape or colors.dtype != np.uint8:
        raise ValueError(
            f"cloud colors must be (N,3) uint8 matching points {points.shape}, "
            f"got {colors.shape} {colors.dtype}"
        )
    packed = np.empty(len(points), CLOUD_DTYPE)
    packed["x"], packed["y"], packed["z"] = points.T
    packed["red"], packed["green"], packed["blue"] = colors.T
    return PointCloud(
        timestamp=timestamp(log_time),
        frame_id=frame_id,
        pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
        point_stride=CLOUD_DTYPE.itemsize,
        fields=_CLOUD_FIELDS,
        data=packed.tobytes(),
    )


def decode_cloud(message: PointCloud) -> Cloud:
    """Cloud from any packed layout; points are moved by the message pose into ``frame_id``."""
    fields = {f.name: f for f in message.fields}
    missing = [axis for axis in "xyz" if axis not in fields]
    if missing:
        raise ValueError(f"PointCloud lacks coordinate field(s) {missing}")
    unknown = [f.name for f in message.fields if f.type not in _NUMERIC_DTYPES]
    if unknown or message.point_stride <= 0:
        raise ValueError(f"PointCloud has bad stride {message.point_stride} or fields {unknown}")
    dtype = np.dtype(
        {
            "names": list(fields),
            "formats": [_NUMERIC_DTYPES[f.type] for f in fields.values()],
            "offsets": [f.offset for f in fields.values()],
            "itemsize": message.point_stride,
        }
    )
    count = len(message.data) // message.point_stride
    packed = np.frombuffer(message.data, dtype, count)
    points = np.stack([packed[a] for a in "xyz"], axis=1).astype(np.float32)
    pose = message.pose
    q = np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w])
    t = np.array([pose.position.x, pose.position.y, pose.position.z])
    if np.any(q) and not np.allclose(q, (0, 0, 0, 1)):
        points = (points @ matrix_from_quaternion(q).T.astype(np.float32)).astype(np.float32)
    if np.any(t):
        points += t.astype(np.float32)
    colors = None
    if all(c in fields for c in ("red", "green", "blue")):
        channels = np.stack([packed[c] for c in ("red", "green", "blue")], axis=1)
        if channels.dtype.kind == "f":
            channels = np.clip(np.rint(channels * 255.0), 0, 255)
        colors = channels.astype(np.uint8)
    return Cloud(points=points, colors=colors, frame_id=message.frame_id)
