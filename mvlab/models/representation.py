"""Object representation (paper Sec. III-D, IV): pooled view features as one probability vector.

Per modality the per-view features are pooled over views (:func:`pool_views`), then made a
probability vector by :func:`to_probability`: shifted by their minimum when any value is
negative (ReLU/ReLU6 features such as the grasp-net bottleneck and EfficientNet are untouched;
signed ViT features become non-negative), raised to the power ``sharpen`` and L1-normalised.
RGB-D is the concatenation of the depth and RGB blocks, each scaled by 1/2, so both modalities
weigh equally and the whole sums to 1, as the naive-Bayes category model expects.

Why ``sharpen``: the category model scores sum_i x_i log P(x_i | C), a cross-entropy. Dense
CNN features L1-normalised over ~1000 dimensions are close to uniform, so that term differs
little between categories and the prior log P(C) decides. Raising the features to a power p > 1
(a softmax of p log f) concentrates the mass on each object's strongest features; p = 1 is plain
L1 normalisation.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import torch

from mvlab.models.feature_cache import FeatureCache
from mvlab.models.pooling import POOLINGS, pool_views
from mvlab.models.rgb import torch_threads

MODALITIES = ("depth", "rgb", "rgbd")
REPRESENTATION_VERSION = "shift-min+l1/blocks-equal"

DepthEncoderFn = Callable[[np.ndarray], np.ndarray]


def probability_rows(rows: np.ndarray, sharpen: float = 1.0) -> np.ndarray:
    """(M, d) features -> (M, d) float64 probability vectors, row by row: shifted by the row
    minimum when it is negative, scaled by the row maximum and raised to ``sharpen`` (when it is
    not 1), then L1-normalised; an all-zero row becomes uniform."""
    v = np.array(rows, dtype=np.float64, ndmin=2)
    if v.ndim != 2 or v.shape[1] == 0:
        raise ValueError(f"cannot make probability vectors from features of shape {v.shape}")
    if not np.isfinite(v).all():
        raise ValueError("feature vector contains NaN or inf")
    if not sharpen > 0:
        raise ValueError(f"sharpen must be a positive exponent, got {sharpen}")
    lowest = v.min(axis=1, keepdims=True)
    v -= np.minimum(lowest, 0.0)
    if sharpen != 1.0:
        v /= np.maximum(v.max(axis=1, keepdims=True), np.finfo(float).tiny)
        v **= sharpen
    total = v.sum(axis=1, keepdims=True)
    empty = total[:, 0] <= 0
    v[empty] = 1.0 / v.shape[1]
    total[empty] = 1.0
    return v / total


def to_probability(vector: np.ndarray, sharpen: float = 1.0) -> np.ndarray:
    """Non-negative, L1-normalised float64 copy of ``vector`` (to the power ``sharpen``)."""
    v = np.asarray(vector).reshape(-1)
    if v.size == 0:
        raise ValueError("cannot make a probability vector from an empty feature vector")
    return probability_rows(v[None], sharpen)[0]


def fuse_modalities(blocks: list[np.ndarray], sharpen: float | Sequence[float] = 1.0
                    ) -> np.ndarray:
    """Concatenate per-modality pooled features, each as a probability vector weighted 1/len;
    ``blocks`` are (d_m,) vectors or (M, d_m) rows of M objects; ``sharpen`` one exponent for
    every block or one per block."""
    if not blocks:
        raise ValueError("no modality blocks to fuse")
    powers = [float(sharpen)] * len(blocks) if np.ndim(sharpen) == 0 else list(sharpen)
    if len(powers) != len(blocks):
        raise ValueError(f"{len(powers)} sharpening exponents for {len(blocks)} blocks")
    if np.ndim(blocks[0]) == 1:
        return np.concatenate([to_probability(b, p) / len(blocks)
                               for b, p in zip(blocks, powers, strict=True)])
    return np.concatenate([probability_rows(b, p) / len(blocks)
                           for b, p in zip(blocks, powers, strict=True)], axis=1)


def _check_features(features: np.ndarray, n_views: int, what: str) -> np.ndarray:
    features = np.asarray(features)
    if features.ndim != 2 or features.shape[0] != n_views:
        raise ValueError(f"{what} must return ({n_views}, d) features, got {features.shape}")
    return features.astype(np.float32, copy=False)  # as the feature cache stores them


class DepthNetEncoder:
    """Adapter from a torch network with ``encode(x: (N, 1, H, W)) -> (N, d)`` (the grasp
    autoencoder's bottleneck) to a depth view encoder on (V, H, W) float32 depth views, passed
    to the network unchanged (so in whatever units and scaling it was trained on)."""

    def __init__(
        self,
        net: torch.nn.Module,
        weights_id: str,
        name: str = "grasp_net",
        num_threads: int | None = None,
    ) -> None:
        if not callable(getattr(net, "encode", None)):
            raise ValueError(f"depth network {type(net).__name__} has no encode(x) method")
        self.net = net.eval()
        self.name = name
        self.weights_id = weights_id
        self.num_threads = num_threads

    @property
    def settings(self) -> dict[str, Any]:
        return {"name": self.name, "weights": self.weights_id}

    def __call__(self, views: np.ndarray) -> np.ndarray:
        views = np.asarray(views, dtype=np.float32)
        if views.ndim != 3:
            raise ValueError(f"depth views must have shape (V, H, W), got {views.shape}")
        with torch_threads(self.num_threads), torch.inference_mode():
            features = self.net.encode(torch.from_numpy(np.ascontiguousarray(views[:, None])))
        return features.reshape(views.shape[0], -1).numpy().astype(np.float32, copy=False)


class ObjectEncoder:
    """Multi-view object encoder: (depth views, RGB views) -> (d,) float64 probability vector.

    ``modality`` picks the blocks (``depth``, ``rgb`` or ``rgbd``); ``pooling`` fuses views
    (``max``, ``avg``, ``append``). A depth encoder without a ``settings`` dict needs
    ``depth_settings`` naming it and its weights, so cache keys change when it does. Which depth
    views to pass (all, or only the best-entropy view as in the paper's RGB-D setup) is the
    caller's choice. ``sharpen`` is the exponent of :func:`to_probability` for every block,
    ``depth_sharpen`` (None: ``sharpen``) the depth block's own: the grasp-net bottleneck is
    sparse, and its active units say more than their sizes (README "Recognition results").
    ``last_timings_s`` holds the seconds spent per stage by the latest call.
    """

    def __init__(
        self,
        modality: str,
        pooling: str = "max",
        depth_encoder: DepthEncoderFn | None = None,
        rgb_encoder: Callable[[np.ndarray], np.ndarray] | None = None,
        depth_settings: Mapping[str, Any] | None = None,
        sharpen: float = 1.0,
        depth_sharpen: float | None = None,
    ) -> None:
        if modality not in MODALITIES:
            raise ValueError(f"unknown modality {modality!r}; choose one of {MODALITIES}")
        if pooling not in POOLINGS:
            raise ValueError(f"unknown view pooling {pooling!r}; choose one of {POOLINGS}")
        if modality in ("depth", "rgbd") and depth_encoder is None:
            raise ValueError(f"modality {modality!r} needs a depth encoder")
        if modality in ("rgb", "rgbd") and rgb_encoder is None:
            raise ValueError(f"modality {modality!r} needs an rgb encoder")
        self.modality = modality
        self.pooling = pooling
        self.depth_encoder = depth_encoder if modality != "rgb" else None
        self.rgb_encoder = rgb_encoder if modality != "depth" else None
        self.depth_settings = dict(depth_settings) if depth_settings is not None else None
        for name, value in (("sharpen", sharpen), ("depth_sharpen", depth_sharpen)):
            if value is not None and not value > 0:
                raise ValueError(f"{name} must be a positive exponent, got {value}")
        self.sharpen = float(sharpen)
        self.depth_sharpen = None if depth_sharpen is None else float(depth_sharpen)
        self.last_timings_s: dict[str, float] = {}

    @property
    def settings(self) -> dict[str, Any]:
        """Everything that determines the output, as plain JSON values (the cache key)."""
        settings = {
            "modality": self.modality,
            "pooling": self.pooling,
            "sharpen": self.sharpen,
            "representation": REPRESENTATION_VERSION,
            "depth": self.encoder_settings(self.depth_encoder, self.depth_settings, "depth"),
            "rgb": self.encoder_settings(self.rgb_encoder, None, "rgb"),
        }
        if self.depth_encoder is not None and self.depth_sharpen is not None:
            settings["depth_sharpen"] = self.depth_sharpen
        return settings

    @property
    def block_sharpen(self) -> tuple[float, ...]:
        """The exponent of each block, in ``roles`` order."""
        depth = self.sharpen if self.depth_sharpen is None else self.depth_sharpen
        return tuple(depth if role == "depth" else self.sharpen for role in self.roles)

    @property
    def roles(self) -> tuple[str, ...]:
        """The view encoders this modality uses, in block order: depth, then rgb."""
        return {"depth": ("depth",), "rgb": ("rgb",), "rgbd": ("depth", "rgb")}[self.modality]

    @property
    def name(self) -> str:
        parts = [self.modality, self.pooling]
        for encoder in (self.depth_encoder, self.rgb_encoder):
            if encoder is not None:
                parts.append(str(getattr(encoder, "name", type(encoder).__name__)))
        return "-".join(parts)

    @staticmethod
    def encoder_settings(
        encoder: Callable | None, override: dict[str, Any] | None, role: str
    ) -> dict[str, Any] | None:
        if encoder is None:
            return None
        if override is not None:
            return override
        settings = getattr(encoder, "settings", None)
        if not isinstance(settings, Mapping):
            raise ValueError(
                f"{role} encoder {encoder!r} has no settings dict; pass {role}_settings "
                "naming it and its weights so cached features are keyed correctly"
            )
        return dict(settings)

    def __call__(self, depth_views: np.ndarray | None, rgb_views: np.ndarray | None) -> np.ndarray:
        blocks = []
        self.last_timings_s = {}
        if self.depth_encoder is not None:
            blocks.append(self._pooled("depth", self.depth_encoder, depth_views, 3))
        if self.rgb_encoder is not None:
            blocks.append(self._pooled("rgb", self.rgb_encoder, rgb_views, 4))
        start = time.perf_counter()
        representation = fuse_modalities(blocks, self.block_sharpen)
        self.last_timings_s["fuse"] = time.perf_counter() - start
        return representation

    def _pooled(
        self, role: str, encoder: Callable, views: np.ndarray | None, ndim: int
    ) -> np.ndarray:
        if views is None or np.ndim(views) != ndim or len(views) == 0:
            shape = None if views is None else np.shape(views)
            raise ValueError(
                f"modality {self.modality!r} needs {role} views of rank {ndim}, got shape {shape}"
            )
        start = time.perf_counter()
        features = _check_features(encoder(views), len(views), f"{role} encoder")
        self.last_timings_s[role] = time.perf_counter() - start
        return pool_views(features, self.pooling)

    def cached(
        self,
        cache: FeatureCache,
        depth_views: np.ndarray | None,
        rgb_views: np.ndarray | None,
    ) -> np.ndarray:
        """Like calling the encoder, but read from / stored in ``cache``, keyed by the settings
        and the bytes of the views this modality uses."""
        used = [
            v
            for v, enc in ((depth_views, self.depth_encoder), (rgb_views, self.rgb_encoder))
            if enc is not None
        ]
        if any(v is None for v in used):
            raise ValueError(f"modality {self.modality!r} needs its views to build a cache key")
        return cache.get_or_compute(self.settings, used, lambda: self(depth_views, rgb_views))
