"""Object cloud -> representation: virtual views (III-A..C) through the encoders (V).

A ``RecognitionPipeline`` fixes the viewpoint setup, the projection settings and an encoder
(``ObjectEncoder`` over the views, or ``GoodEncoder`` on the cloud, the hand-crafted baseline).
Whole datasets go through it, with the feature cache, in ``mvlab.data.features``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np

from mvlab.models.representation import ObjectEncoder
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
