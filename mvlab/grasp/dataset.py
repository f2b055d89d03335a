"""The recorded grasp dataset: its one owner (layout, version, settings hash, writer and reader).

``task=grasp_data`` writes ``<cache_dir>/grasp_data/<settings-hash>/shard-NNNNN.mcap`` with a
``ShardWriter``: each shard a recording of whole episodes, ``/scene`` per episode,
``/grasp/view`` (the normalised grasp depth view, frame_id = its view key) and the
``/grasp/attempt`` events of that view at the same log_time. An attempt event
(``mvlab.GraspAttempt``) carries what training reads: the image grasp (u, v pixels, angle_rad,
width_px), outcome (success / failure of an executed verification, or not_executed for a scored
candidate that was not), quality (the labeller's score), jaw_px, pixel_size_m and stroke_m.

``read_grasp_dataset`` turns shards into training samples: each view with its positive
rectangles, which are the executed successes plus, while the score's precision on the executed
attempts at ``min_score`` is at least ``min_precision``, the unexecuted candidates scoring at
least ``min_score``. Executed failures are counted as negatives (quality 0 in the maps).
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from mvlab.grasp.representation import Grasp2D, view_down
from mvlab.grasp.samples import GraspSample
from mvlab.record import Recorder, Recording
from mvlab.record.digest import settings_digest
from mvlab.record.schemas import GRASP_ATTEMPT_TOPIC, GRASP_VIEW_TOPIC, SCENE_TOPIC

GRASP_DATA_DIR = "grasp_data"
SHARD_GLOB = "shard-*.mcap"
SETTINGS_NAME = "settings.json"
DATASET_VERSION = 2
"""Version of the shard layout and attempt fields; part of every settings hash."""
NOT_EXECUTED = "not_executed"
EPISODE_NS = 1_000_000_000  # logical time between episodes in a shard
VIEW_NS = 1_000_000  # logical time between the grasp views of an episode


def dataset_digest(settings: dict) -> str:
    """16 hex digits naming a dataset: the digest of everything that decides its content."""
    return settings_digest({"dataset_version": DATASET_VERSION, **settings}, digits=16)


def data_dir(cache_dir: str | Path, digest: str) -> Path:
    """Directory of the shards of one grasp_data settings hash."""
    return Path(cache_dir) / GRASP_DATA_DIR / digest


def write_settings(directory: str | Path, settings: dict) -> Path:
    """Create a dataset directory and its ``settings.json`` (atomically, once: a file already
    there is kept, as concurrent writers of one hash write the same settings); returns it."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / SETTINGS_NAME
    if not path.exists():
        tmp = path.with_name(f".{SETTINGS_NAME}.tmp{os.getpid()}")
        tmp.write_text(json.dumps(settings, indent=2, default=list))
        os.replace(tmp, path)
    return path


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


class ShardWriter:
    """Writes one shard under a temporary name; it appears at ``path`` only when closed cleanly.

    Use as a context manager; per episode: ``start_episode``, ``views`` (returns each view's
    log_time), ``attempt`` per event, ``end_episode``.
    """

    def __init__(self, path: str | Path, seed: int, config_text: str) -> None:
        self.path = Path(path)
        self._tmp = self.path.with_name(f".{self.path.name}.tmp{os.getpid()}")
        self._tmp.unlink(missing_ok=True)  # left by a killed process that had this process id
        self._recorder = Recorder(self._tmp, task="grasp_data", seed=seed,
                                  config_yaml=config_text)
        self._view_time: dict[str, int] = {}

    def __enter__(self) -> ShardWriter:
        self._recorder.__enter__()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._recorder.__exit__(exc_type, exc, tb)
        if exc_type is None:
            os.replace(self._tmp, self.path)

    def start_episode(self, episode: int, scene: dict) -> None:
        t0 = episode * EPISODE_NS
        self._recorder.log_event("Episode", {"episode": episode, "event": "start"}, t0)
        self._recorder.log_event("SceneSpec", {"episode": episode, **scene}, t0)

    def views(self, episode: int, views: Sequence[tuple[str, np.ndarray]]) -> None:
        """Log an episode's grasp views (key, normalised depth (k, k))."""
        if (len(views) + 1) * VIEW_NS >= EPISODE_NS:
            raise ValueError(f"episode {episode}: {len(views)} grasp views overflow the "
                             "episode's logical time span")
        for j, (key, depth) in enumerate(views):
            log_time = episode * EPISODE_NS + (j + 1) * VIEW_NS
            self._view_time[key] = log_time
            self._recorder.log_depth(depth, log_time, topic=GRASP_VIEW_TOPIC, frame_id=key)

    def attempt(self, event: dict) -> None:
        """Log a ``mvlab.GraspAttempt`` event at its view's log_time."""
        self._recorder.log_event("GraspAttempt", event, self._view_time[event["view"]["key"]])

    def end_episode(self, episode: int, stats: dict) -> None:
        self._recorder.log_event("Episode", {"episode": episode, "event": "end", **stats},
                                 (episode + 1) * EPISODE_NS - 1)


@dataclass(frozen=True)
class GraspDataset:
    """Training samples of a recorded grasp dataset and what they were read from.

    keys: each sample's view key; approach_up: the world z of each sample's approach direction
    (the view camera's +Z, read from its attempts' poses; -1 is straight down); executed /
    executed_successes: verified attempts read and their successes; precision: success rate of
    the executed attempts scoring >= min_score (None without any); unexecuted_used: whether
    unexecuted candidates became positives; positives: rectangles kept; negatives: executed
    failures; jaw_px: rectangle size across the closing direction (pixels); pixel_size_m: metres
    per view pixel; stroke_m: the gripper's stroke.
    """

    samples: tuple[GraspSample, ...]
    keys: tuple[str, ...]
    approach_up: tuple[float, ...]
    executed: int
    executed_successes: int
    precision: float | None
    unexecuted_used: bool
    positives: int
    negatives: int
    jaw_px: float
    pixel_size_m: float
    stroke_m: float
    shards: tuple[Path, ...]

    @property
    def positives_per_view(self) -> float:
        return self.positives / len(self.samples)

    @property
    def objects(self) -> list[str]:
        """Each sample's object ("episode:instance" of its "episode:instance:view" key): the
        groups of the training split."""
        return [key.rsplit(":", 1)[0] for key in self.keys]


def read_grasp_dataset(paths: Sequence[str | Path], min_positives: int = 1,
                       min_score: float = 0.5, min_precision: float = 0.9,
                       max_approach_up: float | None = None) -> GraspDataset:
    """Views with at least ``min_positives`` positive rectangles from shard recordings, in order;
    with ``max_approach_up``, only views whose approach has a world z at most that (-1: straight
    down; the grasp method then uses views of the same range).

    Every attempt must name a view logged at its own log_time in the same shard; the recorded
    jaw size, pixel size and stroke must agree over the dataset.
    """
    if min_positives < 0:
        raise ValueError(f"min_positives must be >= 0, got {min_positives}")
    shards = [_read_shard(Path(path)) for path in paths]
    constants = {name: {c[name] for _, _, c in shards} - {None}
                 for name in ("jaw_px", "pixel_size_m", "stroke_m")}
    if any(len(values) != 1 for values in constants.values()):
        raise ValueError(f"grasp dataset mixes or lacks jaw sizes, pixel sizes or strokes "
                         f"{ {k: sorted(v) for k, v in constants.items()} }; read shards of "
                         "one settings hash")
    executed = [(e["quality"], e["outcome"] == "success") for _, events, _ in shards
                for e in events if e["outcome"] != NOT_EXECUTED]
    above = [ok for score, ok in executed if score >= min_score]
    precision = float(np.mean(above)) if above else None
    use_unexecuted = precision is not None and precision >= min_precision
    samples: list[GraspSample] = []
    keys: list[str] = []
    approach: list[float] = []
    positives = negatives = 0
    for views, events, _ in shards:
        grasps: dict[str, list[Grasp2D]] = {}
        up = {e["view"]["key"]: _approach_up(e["pose"]["orientation"]) for e in events}
        downs: dict[str, np.ndarray] = {}  # one finite pose per view decides its camera
        for e in events:
            key = e["view"]["key"]
            if key not in downs and (down := _view_down(e["pose"]["orientation"],
                                                        e["angle_rad"])) is not None:
                downs[key] = down
        for event in events:
            outcome = event["outcome"]
            negatives += outcome == "failure"
            keep = outcome == "success" or (
                use_unexecuted and outcome == NOT_EXECUTED and event["quality"] >= min_score)
            if keep:
                grasps.setdefault(event["view"]["key"], []).append(Grasp2D(
                    u=float(event["u"]), v=float(event["v"]), angle=float(event["angle_rad"]),
                    width=float(event["width_px"]), quality=float(event["quality"])))
        for key, depth in views.items():
            good = grasps.get(key, [])
            if max_approach_up is not None and up.get(key, np.inf) > max_approach_up:
                continue
            if len(good) >= min_positives:
                samples.append(GraspSample(depth, tuple(good), downs.get(key)))
                keys.append(key)
                approach.append(up[key])
                positives += len(good)
    if not samples:
        raise ValueError(f"grasp dataset ({len(paths)} shards, {len(executed)} executed attempts)"
                         f" has no view with at least {min_positives} positive grasps")
    return GraspDataset(
        tuple(samples), tuple(keys), tuple(approach), len(executed),
        sum(ok for _, ok in executed), precision,
        use_unexecuted, positives, negatives, *(constants[n].pop() for n in
                                                ("jaw_px", "pixel_size_m", "stroke_m")),
        tuple(map(Path, paths)))


def _view_down(quaternion: Sequence[float], angle_rad: float) -> np.ndarray | None:
    """World down in the camera frame of the view an attempt was made in (None if its pose is
    not finite): the gripper frame is the camera frame turned by the grasp angle about +Z."""
    if not np.all(np.isfinite(quaternion)) or not np.isfinite(angle_rad):
        return None
    gripper = Rotation.from_quat(quaternion).as_matrix()
    camera = gripper @ Rotation.from_rotvec([0.0, 0.0, -float(angle_rad)]).as_matrix()
    return view_down(camera)


def _approach_up(quaternion: Sequence[float]) -> float:
    """World z of the approach (+Z of a grasp frame given as an [x, y, z, w] quaternion)."""
    x, y, z, w = (float(q) for q in quaternion)
    return 1.0 - 2.0 * (x * x + y * y) / (x * x + y * y + z * z + w * w)


def shard_episodes(path: str | Path) -> list[tuple[int, dict, list[dict]]]:
    """(episode, SceneSpec dict, attempt events) of each episode of one shard, in order (for
    datasets derived from the recorded attempts, e.g. ``mvlab.episodes.scene_grasp_labels``)."""
    scenes: dict[int, dict] = {}
    events: dict[int, list[dict]] = {}
    with Recording(path) as recording:
        for message in recording.messages([SCENE_TOPIC, GRASP_ATTEMPT_TOPIC]):
            value = dict(message.value)
            episode = int(value.pop("episode")) if message.topic == SCENE_TOPIC else int(
                value["episode"])
            if message.topic == SCENE_TOPIC:
                scenes[episode] = value
            else:
                events.setdefault(episode, []).append(value)
    orphans = sorted(set(events) - set(scenes))
    if orphans:
        raise ValueError(f"{path}: attempts of episodes {orphans} have no /scene")
    return [(e, scenes[e], events.get(e, [])) for e in sorted(scenes)]


def _read_shard(path: Path) -> tuple[dict[str, np.ndarray], list[dict], dict]:
    """Views by key, the attempt events and the recorded constants of one shard."""
    views: dict[str, np.ndarray] = {}
    times: dict[str, int] = {}
    events: list[dict] = []
    constants: dict[str, float | None] = {"jaw_px": None, "pixel_size_m": None, "stroke_m": None}
    with Recording(path) as recording:
        for message in recording.messages([GRASP_VIEW_TOPIC, GRASP_ATTEMPT_TOPIC]):
            if message.topic == GRASP_VIEW_TOPIC:
                views[message.frame_id] = np.asarray(message.value, dtype=np.float32)
                times[message.frame_id] = message.log_time
                continue
            event = message.value
            key = event["view"]["key"]
            if times.get(key) != message.log_time:
                raise ValueError(f"{path}: attempt {event['episode']}/{event['attempt']} names "
                                 f"view {key!r}, which is not logged at its log_time "
                                 f"{message.log_time}")
            missing = {"u", "v", "angle_rad", "width_px", *constants} - set(event)
            if missing:
                raise ValueError(f"{path}: attempt {event['episode']}/{event['attempt']} lacks "
                                 f"{sorted(missing)} (a shard of an older grasp_data version?)")
            for name in constants:
                value = float(event[name])
                if constants[name] not in (None, value):
                    raise ValueError(f"{path}: attempts disagree on {name}")
                constants[name] = value
            events.append(event)
    return views, events, constants
