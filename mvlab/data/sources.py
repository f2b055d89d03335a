"""One small interface for every recognition dataset: a sized, re-iterable list of object views.

A source yields ``ObjectView``s in a fixed order and names its content with ``key`` (a digest),
so feature caches and results can be keyed by what was actually seen. Implementations: a
recording's object clouds (the synthetic dataset, or any recorded session replayed), and the
PCD layouts of the Washington RGB-D and Restaurant object datasets.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from mvlab.data.pcd import DatasetError, PcdDataset, PcdError, PcdSample, unusable_view
from mvlab.record.digest import file_digest

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ObjectView:
    """One view of one object: points (N,3) float32 metres, colors (N,3) uint8, and its labels."""

    points: np.ndarray
    colors: np.ndarray
    category: str
    instance_id: str
    view_id: str


class ViewSource(Protocol):
    key: str
    skipped_views: dict[str, int]  # views left out, by reason

    def __len__(self) -> int: ...

    def __iter__(self) -> Iterator[ObjectView]: ...

    def labels(self) -> list[tuple[str, str, str]]:
        """(category, instance_id, view_id) of every view, in iteration order, without loading."""
        ...


class RecordedViews:
    """The labelled object clouds of an MCAP recording (``/objects/cloud`` + ``/objects/info``)."""

    def __init__(self, path: str | Path, key: str | None = None) -> None:
        from mvlab.record import Recording

        self.path = Path(path)
        self.key = key or file_digest(self.path)
        self.skipped_views: dict[str, int] = {}
        with Recording(self.path) as rec:
            self._labels = [self._label(info) for info in rec.messages("/objects/info")]
        if not self._labels:
            raise ValueError(f"{self.path}: recording holds no labelled object clouds "
                             "(/objects/info); record a dataset with task=make_dataset")

    def _label(self, message) -> tuple[str, str, str]:
        info = message.value
        if info.get("category") is None:
            raise ValueError(f"{self.path}: object {info['object_id']!r} has no category label; "
                             "recognition datasets need labelled objects")
        instance = info.get("instance") or info["object_id"]
        return info["category"], instance, info.get("view_id") or info["object_id"]

    def __len__(self) -> int:
        return len(self._labels)

    def labels(self) -> list[tuple[str, str, str]]:
        return list(self._labels)

    def __iter__(self) -> Iterator[ObjectView]:
        from mvlab.record import Recording

        with Recording(self.path) as rec:
            for obj, (category, instance, view_id) in zip(rec.objects(), self._labels,
                                                           strict=True):
                colors = obj.colors if obj.colors is not None else np.zeros_like(
                    obj.points, dtype=np.uint8)
                yield ObjectView(obj.points, colors, category, instance, view_id)


class PcdViews:
    """A PCD dataset (Washington RGB-D, Restaurant) as a view source; files load lazily.

    Every file is checked when the source is made: empty, all-NaN and too-small views (fewer
    than ``min_points`` finite points) are left out with one warning line each and counted by
    reason in ``skipped_views``; with ``strict`` the first of them is an error. A dataset
    without any usable view is a DatasetError. With ``cache_dir`` the check's findings are
    kept in ``<cache_dir>/datasets/`` under a digest of the file listing (names, sizes, mtimes),
    so a later run over the same files reads no file before it needs its points.
    """

    def __init__(self, dataset: PcdDataset, min_points: int = 3, strict: bool = False,
                 cache_dir: Path | None = None) -> None:
        self.dataset = dataset
        self.min_points = min_points
        self.skipped_views = {}
        problems = _unusable_views(dataset, min_points, cache_dir)
        usable = []
        for index, s in enumerate(dataset.samples):
            if index not in problems:
                usable.append(s)
                continue
            reason, message, line = problems[index]
            error = PcdError(s.path, message, line)
            if strict:
                raise error
            log.warning("skipped %s", error)
            self.skipped_views[reason] = self.skipped_views.get(reason, 0) + 1
        if not usable:
            counts = ", ".join(f"{n} {r}" for r, n in self.skipped_views.items())
            raise DatasetError(f"{type(dataset).__name__}: no usable view under {dataset.root} "
                               f"({counts}; dataset.min_points={min_points})")
        self.samples = tuple(usable)
        self.key = _listing_digest(dataset, self.samples)

    def __len__(self) -> int:
        return len(self.samples)

    def labels(self) -> list[tuple[str, str, str]]:
        return [(s.category, s.instance_id, s.view_id) for s in self.samples]

    def __iter__(self) -> Iterator[ObjectView]:
        for s in self.samples:
            points, colors = s.load()
            yield ObjectView(points, colors, s.category, s.instance_id, s.view_id)


def _listing_digest(dataset: PcdDataset, samples: tuple[PcdSample, ...]) -> str:
    """Digest of the dataset kind and of each file's relative path, size and mtime."""
    h = hashlib.sha256(type(dataset).__name__.encode())
    for s in samples:
        stat = s.path.stat()
        h.update(f"{s.path.relative_to(dataset.root)}:{stat.st_size}:{stat.st_mtime_ns}".encode())
    return h.hexdigest()[:32]


def _unusable_views(dataset: PcdDataset, min_points: int, cache_dir: Path | None
                    ) -> dict[int, tuple[str, str, int | None]]:
    """Sample index -> (reason, message, line) of every unusable view (``unusable_view``)."""
    cached = None if cache_dir is None else Path(cache_dir) / "datasets" / (
        f"pcd-check-{_listing_digest(dataset, dataset.samples)}-{min_points}.json")
    if cached is not None and cached.is_file():
        return {int(i): tuple(v) for i, v in json.loads(cached.read_text()).items()}
    problems = {}
    for index, s in enumerate(dataset.samples):
        found = unusable_view(s.path, min_points)
        if found is not None:
            problems[index] = (found[0], found[1].message, found[1].line)
    if cached is not None:
        cached.parent.mkdir(parents=True, exist_ok=True)
        partial = cached.with_suffix(f".tmp{os.getpid()}")
        partial.write_text(json.dumps(problems))
        os.replace(partial, cached)
    return problems


def dataset_reference(source: RecordedViews | PcdViews) -> dict[str, str]:
    """What a session records (metadata ``mvlab.dataset``) about the dataset it read: enough
    for ``replayed_views`` to find it again and to notice that it changed."""
    if isinstance(source, RecordedViews):
        return {"kind": "recording", "path": str(source.path.resolve()), "key": source.key,
                "sha256": file_digest(source.path)}
    dataset = source.dataset
    return {"kind": type(dataset).__name__, "root": str(dataset.root.resolve()),
            "key": source.key, "frame_stride": str(getattr(dataset, "frame_stride", 1)),
            "min_points": str(source.min_points)}


def replayed_views(path: str | Path, cache_dir: Path | None = None) -> RecordedViews | PcdViews:
    """The views of a recording: its own labelled object clouds, or, for a session that holds
    none, the dataset its ``mvlab.dataset`` metadata names (checked against its digest);
    ``cache_dir`` as for ``PcdViews``."""
    from mvlab.record import Recording
    from mvlab.record.schemas import DATASET_METADATA, OBJECT_INFO_TOPIC

    path = Path(path)
    with Recording(path) as rec:
        if OBJECT_INFO_TOPIC in rec.topics():
            return RecordedViews(path)
        ref = rec.metadata().get(DATASET_METADATA)
    if ref is None:
        raise DatasetError(f"{path}: holds no labelled object clouds (/objects/info) and names no "
                           f"dataset ({DATASET_METADATA} metadata); nothing to replay")
    where = ref.get("path") or ref.get("root")
    if ref["kind"] == "recording":
        dataset = Path(where)
        if not dataset.is_file():
            raise DatasetError(f"{path}: its dataset {dataset} is gone")
        if file_digest(dataset) != ref["sha256"]:
            raise DatasetError(f"{path}: its dataset {dataset} changed since the session was "
                               "recorded (content digest differs)")
        return RecordedViews(dataset, key=ref["key"])
    from mvlab.data.restaurant import RestaurantDataset
    from mvlab.data.washington import WashingtonDataset

    if not Path(where).is_dir():
        raise DatasetError(f"{path}: its dataset directory {where} is gone")
    layout = {"WashingtonDataset": lambda: WashingtonDataset(
        where, frame_stride=int(ref["frame_stride"])), "RestaurantDataset": lambda: (
        RestaurantDataset(where))}[ref["kind"]]
    views = PcdViews(layout(), min_points=int(ref["min_points"]), cache_dir=cache_dir)
    if views.key != ref["key"]:
        raise DatasetError(f"{path}: its dataset {where} changed since the session was recorded "
                           "(files added, removed or modified)")
    return views
