"""Object cloud -> representation: virtual views (III-A..C) through the encoders (V).

A ``RecognitionPipeline`` fixes the viewpoint setup, the projection settings and an encoder
(``ObjectEncoder`` over the views, or ``GoodEncoder`` on the cloud, the hand-crafted baseline);
``dataset_features`` turns every view of a ``ViewSource`` into one probability vector, through
the feature cache keyed by the pipeline's settings and the source's content key.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np
from tqdm import tqdm

from mvlab.models.feature_cache import FeatureCache
from mvlab.models.representation import ObjectEncoder, sharpen_rows
from mvlab.views import ObjectViews, ProjectionSettings, ViewpointSetup, object_views


class CloudEncoder(Protocol):
    settings: dict[str, Any]

    def __call__(self, points: np.ndarray, colors: np.ndarray) -> np.ndarray: ...


class GoodEncoder:
    """The GOOD-like hand-crafted descriptor of the cloud (three orthographic histograms)."""

    def __init__(self, bins: int = 15) -> None:
        self.bins = bins
        self.settings = {"name": "good", "bins": bins}

    def __call__(self, points: np.ndarray, colors: np.ndarray) -> np.ndarray:
        from mvlab.models.good import good_descriptor

        return good_descriptor(points, bins=self.bins)


@dataclass
class RecognitionPipeline:
    """Cloud (N,3 metres; N,3 uint8) -> (d,) float64 probability vector."""

    setup: ViewpointSetup
    projection: ProjectionSettings
    encoder: ObjectEncoder | CloudEncoder

    @property
    def settings(self) -> dict[str, Any]:
        return {"setup": {"name": type(self.setup).__name__, **asdict(self.setup)},
                "projection": asdict(self.projection), "encoder": self.encoder.settings}

    def views(self, points: np.ndarray, colors: np.ndarray | None) -> ObjectViews:
        return object_views(points, colors, self.setup, self.projection)

    def __call__(self, points: np.ndarray, colors: np.ndarray) -> np.ndarray:
        if not isinstance(self.encoder, ObjectEncoder):
            return self.encoder(points, colors)
        views = self.views(points, colors).recognition
        return self.encoder(views.depth, views.rgb)

    def timed(self, points: np.ndarray, colors: np.ndarray) -> tuple[np.ndarray, dict]:
        """The representation and the seconds spent in views / encoders / total."""
        start = time.perf_counter()
        if not isinstance(self.encoder, ObjectEncoder):
            x = self.encoder(points, colors)
            return x, {"encode": time.perf_counter() - start, "total": time.perf_counter() - start}
        views = self.views(points, colors).recognition
        t_views = time.perf_counter() - start
        x = self.encoder(views.depth, views.rgb)
        timings = {"views": t_views, **self.encoder.last_timings_s,
                   "total": time.perf_counter() - start}
        return x, timings


def single_modality(pipeline: RecognitionPipeline, modality: str,
                    sharpen: float = 1.0) -> RecognitionPipeline:
    """The same pipeline restricted to one modality block of its encoder."""
    enc = pipeline.encoder
    encoder = ObjectEncoder(modality, enc.pooling, depth_encoder=enc.depth_encoder,
                            rgb_encoder=enc.rgb_encoder, depth_settings=enc.depth_settings,
                            sharpen=sharpen)
    return RecognitionPipeline(pipeline.setup, pipeline.projection, encoder)


def dataset_features(source, pipeline: RecognitionPipeline, cache: FeatureCache | None = None,
                     progress: bool = True) -> np.ndarray:
    """(N, d) representations of every view of ``source``, in its order.

    The cache holds each modality's plain (unsharpened) block; sharpening and the RGB-D fusion
    are applied to it, which is exactly what the encoder computes, so a sweep over modalities
    and sharpening exponents encodes each view once per block.
    """
    enc = pipeline.encoder
    if isinstance(enc, ObjectEncoder) and (enc.modality == "rgbd" or enc.sharpen != 1.0):
        modalities = ("depth", "rgb") if enc.modality == "rgbd" else (enc.modality,)
        blocks = [sharpen_rows(dataset_features(source, single_modality(pipeline, m), cache,
                                                progress), enc.sharpen) for m in modalities]
        return np.concatenate([b / len(blocks) for b in blocks], axis=1)
    labels = source.labels()
    view_ids = [view_id for _, _, view_id in labels]
    if len(set(view_ids)) != len(view_ids):
        raise ValueError(f"dataset {source.key}: view ids are not unique")

    def compute(positions: list[int]) -> np.ndarray:
        wanted = set(positions)
        rows = []
        bar = tqdm(total=len(positions), desc="features", unit="view", disable=not progress)
        for i, view in enumerate(source):
            if i in wanted:
                rows.append(pipeline(view.points, view.colors))
                bar.update()
        bar.close()
        return np.stack(rows)

    if cache is None:
        return compute(list(range(len(labels))))
    return cache.get_or_compute_many(pipeline.settings, f"ds-{source.key}", view_ids, compute)
