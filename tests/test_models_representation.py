"""View pooling and the object representation as a probability vector."""

import numpy as np
import pytest
import torch

from mvlab.models.feature_cache import FeatureCache
from mvlab.models.pooling import pool_views
from mvlab.models.representation import (
    DepthNetEncoder,
    ObjectEncoder,
    fuse_modalities,
    to_probability,
)
from mvlab.models.rgb import ColorHistogramEncoder


class TinyDepthNet(torch.nn.Module):
    """A small random conv encoder with the grasp net's ``encode`` interface."""

    def __init__(self, seed: int = 0) -> None:
        super().__init__()
        torch.manual_seed(seed)
        self.conv = torch.nn.Conv2d(1, 4, kernel_size=3, stride=2)
        self.bn = torch.nn.BatchNorm2d(4)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.bn(self.conv(x))).flatten(1)


def test_pool_views_values():
    features = np.array([[1.0, 5.0, 2.0], [3.0, 1.0, 2.0]])
    np.testing.assert_array_equal(pool_views(features, "max"), [3.0, 5.0, 2.0])
    np.testing.assert_array_equal(pool_views(features, "avg"), [2.0, 3.0, 2.0])
    np.testing.assert_array_equal(pool_views(features, "append"), [1, 5, 2, 3, 1, 2])
    with pytest.raises(ValueError, match="unknown view pooling 'sum'"):
        pool_views(features, "sum")
    with pytest.raises(ValueError, match=r"\(V, d\)"):
        pool_views(features[0], "max")


def test_to_probability_shift_and_normalise():
    np.testing.assert_allclose(to_probability(np.array([1.0, 3.0])), [0.25, 0.75])
    np.testing.assert_allclose(to_probability(np.array([-1.0, 1.0, 3.0])), [0, 1 / 3, 2 / 3])
    np.testing.assert_allclose(to_probability(np.zeros(4)), np.full(4, 0.25))
    with pytest.raises(ValueError, match="NaN"):
        to_probability(np.array([np.nan, 1.0]))
    fused = fuse_modalities([np.array([1.0, 1.0]), np.array([0.0, 2.0, 6.0])])
    np.testing.assert_allclose(fused, [0.25, 0.25, 0.0, 0.125, 0.375])


def _object_views(rng: np.random.Generator, n_views: int = 3):
    depth = rng.uniform(0.0, 0.3, size=(n_views, 16, 16)).astype(np.float32)
    rgb = rng.integers(0, 256, size=(n_views, 16, 16, 3), dtype=np.uint8)
    return depth, rgb


@pytest.mark.parametrize("modality", ["depth", "rgb", "rgbd"])
@pytest.mark.parametrize("pooling", ["max", "avg", "append"])
def test_representation_is_probability_vector(modality, pooling, rng):
    depth_encoder = DepthNetEncoder(TinyDepthNet(), weights_id="tiny-0")
    rgb_encoder = ColorHistogramEncoder(bins=2)
    encoder = ObjectEncoder(modality, pooling, depth_encoder, rgb_encoder)
    depth, rgb = _object_views(rng)
    x = encoder(depth, rgb)
    depth_dim = 4 * 7 * 7 * (3 if pooling == "append" else 1)
    rgb_dim = 8 * (3 if pooling == "append" else 1)
    dims = {"depth": depth_dim, "rgb": rgb_dim, "rgbd": depth_dim + rgb_dim}
    assert x.shape == (dims[modality],) and x.dtype == np.float64
    assert np.all(x >= 0)
    np.testing.assert_allclose(x.sum(), 1.0)
    if modality == "rgbd":
        np.testing.assert_allclose(x[:depth_dim].sum(), 0.5)
    np.testing.assert_array_equal(x, encoder(depth, rgb))
    stages = {"depth", "rgb"} if modality == "rgbd" else {modality}
    assert set(encoder.last_timings_s) == stages | {"fuse"}


def test_append_keeps_view_order(rng):
    encoder = ObjectEncoder("rgb", "append", rgb_encoder=ColorHistogramEncoder(bins=2))
    _, rgb = _object_views(rng, 2)
    forward = encoder(None, rgb)
    backward = encoder(None, rgb[::-1])
    np.testing.assert_allclose(forward, np.concatenate([backward[8:], backward[:8]]))


def test_signed_features_become_probability(rng):
    """ViT-like signed features (a lambda depth encoder) are shifted, not clipped."""
    encoder = ObjectEncoder(
        "depth",
        "avg",
        depth_encoder=lambda v: v.reshape(len(v), -1) - 0.15,
        depth_settings={"name": "centred-depth"},
    )
    depth, _ = _object_views(rng)
    x = encoder(depth, None)
    assert np.all(x >= 0) and np.isclose(x.sum(), 1.0)
    assert np.count_nonzero(x == 0) == 1


def test_object_encoder_bad_configuration():
    with pytest.raises(ValueError, match="unknown modality 'ir'"):
        ObjectEncoder("ir")
    with pytest.raises(ValueError, match="needs a depth encoder"):
        ObjectEncoder("rgbd", rgb_encoder=ColorHistogramEncoder())
    encoder = ObjectEncoder("depth", depth_encoder=lambda v: v.reshape(len(v), -1))
    with pytest.raises(ValueError, match="depth_settings"):
        _ = encoder.settings
    with pytest.raises(ValueError, match="depth views of rank 3"):
        encoder(None, None)


def test_settings_name_every_choice():
    depth = DepthNetEncoder(TinyDepthNet(), weights_id="tiny-0")
    a = ObjectEncoder("rgbd", "max", depth, ColorHistogramEncoder(bins=4))
    b = ObjectEncoder("rgbd", "avg", depth, ColorHistogramEncoder(bins=4))
    c = ObjectEncoder("rgbd", "max", depth, ColorHistogramEncoder(bins=8))
    d = ObjectEncoder(
        "rgbd",
        "max",
        DepthNetEncoder(TinyDepthNet(1), weights_id="tiny-1"),
        ColorHistogramEncoder(bins=4),
    )
    keys = {repr(sorted(e.settings.items())) for e in (a, b, c, d)}
    assert len(keys) == 4
    assert a.name == "rgbd-max-grasp_net-histogram"


def test_cached_representation(tmp_path, rng):
    calls = []

    def depth_encoder(views):
        calls.append(len(views))
        return views.reshape(len(views), -1)

    encoder = ObjectEncoder("depth", "max", depth_encoder, depth_settings={"name": "flat"})
    cache = FeatureCache(tmp_path)
    depth, _ = _object_views(rng)
    first = encoder.cached(cache, depth, None)
    second = encoder.cached(cache, depth, None)
    np.testing.assert_array_equal(first, second)
    assert calls == [3]
    encoder.cached(cache, depth + 0.01, None)
    assert calls == [3, 3]


def test_sharpening_concentrates_mass_and_commutes_with_normalisation():
    from mvlab.models.representation import probability_rows

    features = np.array([1.0, 2.0, 4.0])
    sharp = to_probability(features, sharpen=2.0)
    np.testing.assert_allclose(sharp, np.array([1.0, 4.0, 16.0]) / 21.0)
    np.testing.assert_allclose(probability_rows(to_probability(features)[None], 2.0)[0], sharp)
    with pytest.raises(ValueError, match="sharpen"):
        to_probability(features, sharpen=0.0)


def test_the_depth_block_takes_its_own_exponent(rng):
    depth = np.abs(rng.normal(size=(3, 8, 8))).astype(np.float32)
    rgb = rng.integers(0, 256, size=(3, 8, 8, 3)).astype(np.uint8)
    flat = {"name": "flat"}
    histogram = ColorHistogramEncoder(bins=2)
    same = ObjectEncoder("rgbd", "max", lambda v: v.reshape(len(v), -1), histogram,
                         depth_settings=flat, sharpen=3.0)
    own = ObjectEncoder("rgbd", "max", lambda v: v.reshape(len(v), -1), histogram,
                        depth_settings=flat, sharpen=3.0, depth_sharpen=0.5)
    assert same.block_sharpen == (3.0, 3.0) and own.block_sharpen == (0.5, 3.0)
    a, b = same(depth, rgb), own(depth, rgb)
    d = depth.shape[1] * depth.shape[2]
    np.testing.assert_allclose(b[d:], a[d:])  # the RGB block is as it was
    np.testing.assert_allclose(b[:d], to_probability(depth.reshape(3, -1).max(0), 0.5) / 2)
    assert "depth_sharpen" not in same.settings and own.settings["depth_sharpen"] == 0.5
    rgb_only = ObjectEncoder("rgb", "max", rgb_encoder=histogram, depth_sharpen=0.5)
    assert "depth_sharpen" not in rgb_only.settings  # RGB caches keep their keys
    with pytest.raises(ValueError, match="depth_sharpen"):
        ObjectEncoder("rgb", "max", rgb_encoder=histogram, depth_sharpen=0.0)
    with pytest.raises(ValueError, match="2 sharpening exponents for 1 blocks"):
        fuse_modalities([np.ones(3)], (1.0, 2.0))
