"""Write throughput of mvlab's Recorder against the bare ``mcap`` writer on the same payload.

A synthetic session (640x480 RGB + float32 depth at 30 Hz, a transform per frame, object clouds
and events) is written once through `mvlab.record.Recorder` and once through
`mcap.writer.Writer` with the same codec-encoded Foxglove protobuf messages, alternately,
``--reps`` times; the best time of each gives MB/s of message payload.

    .venv/bin/python bench/record.py --frames 150 --json recordings/bench/record.json
"""

import argparse
import json
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from mcap.writer import CompressionType, Writer

from mvlab.record import Recorder
from mvlab.record.codec import (
    encode_cloud,
    encode_depth,
    encode_rgb,
    encode_transform,
    register_protobuf_channel,
)

FRAME_NS = 33_333_333
CLOUD_EVERY = 10
EVENT_EVERY = 30
DISTINCT_FRAMES = 8


@dataclass
class Payload:
    """Pre-rendered frames, clouds and events of the synthetic session."""

    rgb: list[np.ndarray]
    depth: list[np.ndarray]
    clouds: list[tuple[np.ndarray, np.ndarray]]
    frames: int


def synthetic_payload(frames: int, width: int, height: int, seed: int) -> Payload:
    """Smooth shaded scenes with boxes and sensor noise (compressible like renders)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    rgb, depth = [], []
    for _ in range(DISTINCT_FRAMES):
        shade = (u / width)[..., None] * rng.uniform(60, 200, 3) + (v / height)[..., None] * 40
        plane = 0.8 + 0.3 * (v / height)
        for _box in range(4):
            x0, y0 = rng.integers(0, width - 120), rng.integers(0, height - 120)
            size = rng.integers(40, 120)
            shade[y0 : y0 + size, x0 : x0 + size] = rng.uniform(0, 255, 3)
            plane[y0 : y0 + size, x0 : x0 + size] -= rng.uniform(0.05, 0.3)
        noise = rng.normal(0, 2.0, shade.shape)
        rgb.append(np.clip(shade + noise, 0, 255).astype(np.uint8))
        depth.append((plane + rng.normal(0, 1e-3, plane.shape)).astype(np.float32))
    clouds = [
        (
            rng.normal(0, 0.05, (2000, 3)).astype(np.float32),
            rng.integers(0, 256, (2000, 3), dtype=np.uint8),
        )
        for _ in range(3)
    ]
    return Payload(rgb, depth, clouds, frames)


def _interaction(frame: int) -> dict:
    return {
        "experiment": 0,
        "iteration": frame,
        "action": "ask",
        "category": "mug",
        "predicted": "mug",
        "correct": True,
        "view_id": f"v{frame}",
        "known_categories": 3,
        "stored_instances": frame // EVENT_EVERY,
        "window_accuracy": 0.9,
    }


def write_mvlab(path: Path, payload: Payload) -> None:
    """The session through mvlab's Recorder."""
    K = np.array([[525.0, 0, 320], [0, 525.0, 240], [0, 0, 1]])
    T = np.eye(4)
    with Recorder(path, task="bench", seed=0, config_yaml="bench: true\n") as rec:
        rec.log_calibration(K, 640, 480, 0)
        for frame in range(payload.frames):
            t = frame * FRAME_NS
            rec.log_rgb(payload.rgb[frame % DISTINCT_FRAMES], t)
            rec.log_depth(payload.depth[frame % DISTINCT_FRAMES], t)
            T[0, 3] = frame * 1e-3
            rec.log_transform("world", "camera", T, t)
            if frame % CLOUD_EVERY == 0:
                for index, (points, colors) in enumerate(payload.clouds):
                    rec.log_object(points, colors, t, object_id=f"o{index}", category="mug")
            if frame % EVENT_EVERY == 0:
                rec.log_event("Interaction", _interaction(frame), t)


def write_bare(path: Path, payload: Payload) -> int:
    """The same messages, encoded by mvlab.record.codec, through the bare mcap writer (no
    Recorder: no validation, locking or periodic flushing); returns the payload bytes written."""
    total = 0
    T = np.eye(4)
    with open(path, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start()
        channels = {topic: register_protobuf_channel(writer, topic, cls) for topic, cls in (
            ("/camera/rgb", RawImage), ("/camera/depth", RawImage), ("/tf", FrameTransform),
            ("/objects/cloud", PointCloud))}
        for topic in ("/objects/info", "/interaction"):
            schema = writer.register_schema(topic, "jsonschema", b"{}")
            channels[topic] = writer.register_channel(topic, "json", schema)

        def add(topic: str, data: bytes, t: int) -> None:
            nonlocal total
            writer.add_message(channels[topic], t, data, t)
            total += len(data)

        for frame in range(payload.frames):
            t = frame * FRAME_NS
            add("/camera/rgb", encode_rgb(payload.rgb[frame % DISTINCT_FRAMES], t,
                                          "camera").SerializeToString(), t)
            add("/camera/depth", encode_depth(payload.depth[frame % DISTINCT_FRAMES], t,
                                              "camera").SerializeToString(), t)
            T[0, 3] = frame * 1e-3
            add("/tf", encode_transform("world", "camera", T, t).SerializeToString(), t)
            if frame % CLOUD_EVERY == 0:
                for index, (points, colors) in enumerate(payload.clouds):
                    cloud = encode_cloud(points, colors, t, "world")
                    add("/objects/cloud", cloud.SerializeToString(), t)
                    info = {"object_id": f"o{index}", "category": "mug"}
                    add("/objects/info", json.dumps(info).encode(), t)
            if frame % EVENT_EVERY == 0:
                add("/interaction", json.dumps(_interaction(frame)).encode(), t)
        writer.finish()
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=150, help="frames at 30 Hz")
    parser.add_argument("--reps", type=int, default=3, help="alternating runs of each writer")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, help="write the figures here as JSON")
    args = parser.parse_args()
    payload = synthetic_payload(args.frames, 640, 480, args.seed)
    times = {"mvlab": [], "bare": []}
    with tempfile.TemporaryDirectory() as tmp:
        mvlab_path, bare_path = Path(tmp) / "mvlab.mcap", Path(tmp) / "bare.mcap"
        for _ in range(args.reps):
            start = time.perf_counter()
            write_mvlab(mvlab_path, payload)
            times["mvlab"].append(time.perf_counter() - start)
            start = time.perf_counter()
            payload_bytes = write_bare(bare_path, payload)
            times["bare"].append(time.perf_counter() - start)
        sizes = {"mvlab": mvlab_path.stat().st_size, "bare": bare_path.stat().st_size}
    mb = payload_bytes / 1e6
    mvlab_mb_s, bare_mb_s = mb / min(times["mvlab"]), mb / min(times["bare"])
    result = {
        "frames": args.frames,
        "payload_mb": round(mb, 3),
        "mvlab_file_mb": round(sizes["mvlab"] / 1e6, 3),
        "bare_file_mb": round(sizes["bare"] / 1e6, 3),
        "mvlab_mb_s": round(mvlab_mb_s, 1),
        "bare_mb_s": round(bare_mb_s, 1),
        "ratio": round(mvlab_mb_s / bare_mb_s, 3),
    }
    for key, value in result.items():
        print(f"{key:>14}: {value}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
