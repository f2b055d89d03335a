"""Every view of a dataset through a recognition pipeline, with the feature cache.

``dataset_features`` turns every view of a ``ViewSource`` into one probability vector, through
the feature cache keyed by the pipeline's settings and the source's content key; for view
encoders the cache holds raw per-view outputs and ``Representations`` builds rows on demand.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from mvlab.models.feature_cache import FeatureCache
from mvlab.models.pooling import pool_views
from mvlab.models.recognition import RecognitionPipeline
from mvlab.models.representation import ObjectEncoder, fuse_modalities
from mvlab.progress import progress_bar


def dataset_features(source, pipeline: RecognitionPipeline, cache: FeatureCache | None = None,
                     progress: bool = True) -> np.ndarray | Representations:
    """(N, d) representations of every view of ``source``, in its order (rows on demand).

    For an ``ObjectEncoder`` the cache holds each modality's raw per-view encoder outputs;
    pooling, sharpening and the RGB-D fusion are applied to them, which is exactly what the
    encoder computes, so a sweep over modalities, poolings and sharpening exponents runs each
    encoder once per view. A cloud encoder's descriptors are cached as they are.
    """
    labels = source.labels()
    view_ids = [view_id for _, _, view_id in labels]
    if len(set(view_ids)) != len(view_ids):
        raise ValueError(f"dataset {source.key}: view ids are not unique")
    enc = pipeline.encoder
    if not isinstance(enc, ObjectEncoder):
        return _cached_rows(source, view_ids, pipeline.settings, cache, progress, "features",
                            lambda view: pipeline(view.points, view.colors))
    blocks = [view_feature_parts(source, pipeline, role, cache, progress) for role in enc.roles]
    return Representations(blocks, enc.pooling, enc.block_sharpen)


class Representations:
    """(N, d) object representations made on demand from raw per-view features.

    ``blocks`` are each modality's (N, V, d_m) float32 view features, or for a stacked encoder
    the list of its parts' (N, V, d_j) features, joined view by view only for the rows asked
    for; row i is the pooled, sharpened and fused probability vector that ``ObjectEncoder``
    computes for object i, exactly. An open-ended experiment reads only the views it presents
    (about a tenth of a dataset), so rows are built when indexed; ``np.asarray`` builds them
    all (offline cross-validation).
    """

    def __init__(self, blocks: list[np.ndarray | list[np.ndarray]], pooling: str,
                 sharpen: float | tuple[float, ...]) -> None:
        self.blocks = [b if isinstance(b, list) else [b] for b in blocks]
        sizes = {len(part) for parts in self.blocks for part in parts}
        if not self.blocks or not all(self.blocks) or len(sizes) != 1:
            raise ValueError("representation blocks must be non-empty and cover the same objects")
        self.pooling, self.sharpen = pooling, sharpen

    def __len__(self) -> int:
        return len(self.blocks[0][0])

    @property
    def shape(self) -> tuple[int, int]:
        return len(self), self._rows(slice(0, 1)).shape[1]

    def __getitem__(self, i: int) -> np.ndarray:
        i = range(len(self))[i]  # negative indices count from the end; IndexError past it
        return self._rows(slice(i, i + 1))[0]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        rows = self._rows(slice(None))
        return rows if dtype is None else rows.astype(dtype, copy=False)

    def _rows(self, which: slice) -> np.ndarray:
        views = [np.concatenate([part[which] for part in parts], axis=2) if len(parts) > 1
                 else parts[0][which] for parts in self.blocks]
        return fuse_modalities([pool_views(v, self.pooling) for v in views], self.sharpen)


def view_features(source, pipeline: RecognitionPipeline, role: str,
                  cache: FeatureCache | None = None, progress: bool = True) -> np.ndarray:
    """(N, V, d) float32 raw outputs of the pipeline's ``role`` (depth | rgb) view encoder;
    a stacked encoder's parts are concatenated per view."""
    parts = view_feature_parts(source, pipeline, role, cache, progress)
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=2)


def view_feature_parts(source, pipeline: RecognitionPipeline, role: str,
                       cache: FeatureCache | None = None, progress: bool = True
                       ) -> list[np.ndarray]:
    """[(N, V, d_j) float32] per part of the ``role`` encoder (one part unless it is stacked).

    A stacked encoder's parts are cached one by one, so a stack reuses, and leaves behind,
    the features each part has on its own.
    """
    enc = pipeline.encoder
    encoder = {"depth": enc.depth_encoder, "rgb": enc.rgb_encoder}[role]
    return [_view_features(source, pipeline, role, part, cache, progress)
            for part in getattr(encoder, "parts", [encoder])]


def _view_features(source, pipeline, role, encoder, cache, progress) -> np.ndarray:
    projection = dict(pipeline.settings["projection"])
    if role == "depth":
        projection.pop("hole_radius")  # hole filling only touches the RGB views
    settings = pipeline.encoder.encoder_settings(
        encoder, pipeline.encoder.depth_settings if role == "depth" else None, role)
    key = {"setup": pipeline.settings["setup"], "projection": projection,
           "views": role, "encoder": settings, "stage": "per-view"}

    def encode(view) -> np.ndarray:
        batch = pipeline.views(view.points, view.colors).recognition
        return np.asarray(encoder(batch.depth if role == "depth" else batch.rgb),
                          dtype=np.float32).reshape(-1)

    view_ids = [view_id for _, _, view_id in source.labels()]
    rows = _cached_rows(source, view_ids, key, cache, progress,
                        f"{role} views ({settings.get('name', role)})", encode)
    return rows.reshape(len(view_ids), pipeline.setup.view_count, -1)


def _cached_rows(source, view_ids, key, cache, progress, desc, compute_one) -> np.ndarray:
    if cache is None:
        with progress_bar(source, total=len(view_ids), desc=desc, unit="view",
                          enabled=progress) as bar:
            return np.concatenate([compute_one(view)[None] for view in bar])
    pack = f"ds-{source.key}"
    reader = _SequentialViews(source)
    bar = None

    def compute(positions: list[int]) -> Iterator[np.ndarray]:
        """Rows of the views at ``positions``, one (1, d) block each, as they are computed."""
        nonlocal bar
        if bar is None:  # the views still missing when this job starts computing
            known = cache.known_keys(key, pack)
            bar = progress_bar(total=sum(v not in known for v in view_ids), desc=desc,
                               unit="view", enabled=progress)
        for view in reader.views(positions):
            yield compute_one(view)[None]
            bar.update()

    try:
        return cache.get_or_compute_many(key, pack, view_ids, compute)
    finally:
        reader.close()
        if bar is not None:
            bar.close()


class _SequentialViews:
    """The views of ``source`` at increasing positions, asked for in several calls, read in
    one pass over the source (read again from its start only when asked for an earlier one)."""

    def __init__(self, source) -> None:
        self.source = source
        self._views: Iterator | None = None
        self._next = 0  # position of the view ``_views`` yields next

    def views(self, positions: list[int]) -> Iterator:
        for position in positions:
            if self._views is None or position < self._next:
                self.close()
                self._views, self._next = iter(self.source), 0
            for _ in range(position - self._next):
                next(self._views)
            self._next = position + 1
            yield next(self._views)

    def close(self) -> None:
        if self._views is not None and hasattr(self._views, "close"):
            self._views.close()
        self._views = None
