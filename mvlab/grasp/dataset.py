"""The recorded grasp dataset: where its shards live and how they become training samples.

``task=grasp_data`` writes ``<cache_dir>/grasp_data/<settings-hash>/shard-NNNNN.mcap``, each
shard a recording of whole episodes: ``/scene`` per episode, ``/grasp/view`` (the normalised
grasp depth view, frame_id = its view key) and the ``/grasp/attempt`` events tried in it, at
the same log_time. A training sample is one view with its successful grasps as rectangles
(u, v pixels, angle radians, width pixels); failed attempts are not drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mvlab.grasp.representation import Grasp2D
from mvlab.grasp.samples import GraspSample
from mvlab.record import Recording
from mvlab.record.schemas import GRASP_ATTEMPT_TOPIC, GRASP_VIEW_TOPIC

GRASP_DATA_DIR = "grasp_data"
SHARD_GLOB = "shard-*.mcap"


def data_dir(cache_dir: str | Path, digest: str) -> Path:
    """Directory of the shards of one grasp_data settings hash."""
    return Path(cache_dir) / GRASP_DATA_DIR / digest


def shard_path(directory: str | Path, index: int) -> Path:
    """Path of shard ``index`` in a dataset directory."""
    return Path(directory) / f"shard-{int(index):05d}.mcap"


def shard_paths(source: str | Path) -> list[Path]:
    """The finished shards of a dataset directory (sorted), or a single recording file."""
    source = Path(source)
    if source.is_file():
        return [source]
    if not source.is_dir():
        raise FileNotFoundError(f"grasp dataset {source} is neither a shard directory nor a file")
    paths = sorted(source.glob(SHARD_GLOB))
    if not paths:
        raise ValueError(f"grasp dataset {source} holds no {SHARD_GLOB} files (run task=grasp_data"
                         " with the same settings first)")
    return paths


@dataclass(frozen=True)
class GraspDataset:
    """Training samples of a recorded grasp dataset and what they were read from.

    keys: each sample's view key; attempts / positives: attempts read and successful ones kept
    as rectangles; jaw_px: the recorded rectangle size across the closing direction (pixels);
    pixel_size_m: metres per view pixel.
    """

    samples: tuple[GraspSample, ...]
    keys: tuple[str, ...]
    attempts: int
    positives: int
    jaw_px: float
    pixel_size_m: float
    shards: tuple[Path, ...]


def read_grasp_dataset(paths: Sequence[str | Path], min_positives: int = 1) -> GraspDataset:
    """Views with at least ``min_positives`` successful grasps from shard recordings, in order.

    Every attempt must name a view logged at its own log_time in the same shard; the recorded
    jaw size and pixel size must agree over the dataset.
    """
    if min_positives < 0:
        raise ValueError(f"min_positives must be >= 0, got {min_positives}")
    samples: list[GraspSample] = []
    keys: list[str] = []
    attempts = positives = 0
    jaws: set[float] = set()
    pixel_sizes: set[float] = set()
    for path in map(Path, paths):
        views, grasps, count = _read_shard(path, jaws, pixel_sizes)
        attempts += count
        for key, depth in views.items():
            good = grasps.get(key, [])
            if len(good) >= min_positives:
                samples.append(GraspSample(depth, tuple(good)))
                keys.append(key)
                positives += len(good)
    if not samples:
        raise ValueError(f"grasp dataset ({len(paths)} shards, {attempts} attempts) has no view "
                         f"with at least {min_positives} successful grasps")
    if len(jaws) != 1 or len(pixel_sizes) != 1:
        raise ValueError(f"grasp dataset mixes jaw sizes {sorted(jaws)} px or pixel sizes "
                         f"{sorted(pixel_sizes)} m; read shards of one settings hash")
    return GraspDataset(tuple(samples), tuple(keys), attempts, positives, jaws.pop(),
                        pixel_sizes.pop(), tuple(map(Path, paths)))


def _read_shard(path: Path, jaws: set[float], pixel_sizes: set[float]
                ) -> tuple[dict[str, np.ndarray], dict[str, list[Grasp2D]], int]:
    """Views by key, successful grasps by view key, and the attempt count of one shard."""
    views: dict[str, np.ndarray] = {}
    times: dict[str, int] = {}
    events: list[tuple[int, dict]] = []
    with Recording(path) as recording:
        for message in recording.messages([GRASP_VIEW_TOPIC, GRASP_ATTEMPT_TOPIC]):
            if message.topic == GRASP_VIEW_TOPIC:
                views[message.frame_id] = np.asarray(message.value, dtype=np.float32)
                times[message.frame_id] = message.log_time
            else:
                events.append((message.log_time, message.value))
    grasps: dict[str, list[Grasp2D]] = {}
    for log_time, event in events:
        key = event["view"]["key"]
        if times.get(key) != log_time:
            raise ValueError(f"{path}: attempt {event['episode']}/{event['attempt']} names view "
                             f"{key!r}, which is not logged at its log_time {log_time}")
        jaws.add(float(event["jaw_px"]))
        pixel_sizes.add(float(event["pixel_size_m"]))
        if event["outcome"] == "success":
            grasps.setdefault(key, []).append(Grasp2D(
                u=float(event["u"]), v=float(event["v"]), angle=float(event["angle_rad"]),
                width=float(event["width_px"]), quality=float(event["quality"])))
    return views, grasps, len(events)
