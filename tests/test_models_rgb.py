"""RGB encoders: EfficientNet-Lite0/1/2 offline, ViT through the real loading path, histogram."""

import json

import numpy as np
import pytest
import torch
from skimage import data

from mvlab.models.rgb import (
    ColorHistogramEncoder,
    EfficientNetLiteEncoder,
    ViTEncoder,
    make_rgb_encoder,
    to_normalised_tensor,
)

IMAGENET_CATS = range(281, 286)  # tabby, tiger cat, Persian, Siamese, Egyptian cat


@pytest.fixture(scope="module")
def effnet() -> EfficientNetLiteEncoder:
    return EfficientNetLiteEncoder(resolution=112, num_threads=2)


def _views(rng: np.random.Generator, n: int, size: int = 64) -> np.ndarray:
    return rng.integers(0, 256, size=(n, size, size, 3), dtype=np.uint8)


def test_efficientnet_batch_features_deterministic_and_distinct(effnet, rng):
    views = _views(rng, 3)
    views[2] = views[0]
    features = effnet(views)
    assert features.shape == (3, 1280) and features.dtype == np.float32
    assert np.all(features >= 0) and np.all(features <= 6)  # ReLU6 activations
    np.testing.assert_array_equal(features, effnet(views))
    np.testing.assert_allclose(features[2], features[0], rtol=1e-5, atol=1e-6)
    assert np.abs(features[1] - features[0]).max() > 1e-2


@pytest.mark.parametrize("variant", [0, 1, 2])
def test_efficientnet_weights_are_imagenet_pretrained(variant):
    """The penultimate features feed the shipped classifier: a photo of a cat is a cat."""
    encoder = EfficientNetLiteEncoder(variant, resolution=224, num_threads=2)
    features = encoder(data.chelsea()[None])
    logits = encoder.net._fc(torch.from_numpy(features))
    assert int(logits.argmax()) in IMAGENET_CATS
    other = EfficientNetLiteEncoder(variant, resolution=112).settings
    assert encoder.settings["weights"] == other["weights"] and encoder.settings != other
    assert encoder.settings["name"] == f"efficientnet_lite{variant}"


def test_efficientnet_bad_settings_raise(tmp_path):
    with pytest.raises(ValueError, match="resolution"):
        EfficientNetLiteEncoder(resolution=8)
    with pytest.raises(FileNotFoundError, match="missing.pth"):
        EfficientNetLiteEncoder(weights_path=tmp_path / "missing.pth")
    bad = tmp_path / "bad.pth"
    torch.save({"weight": torch.zeros(2)}, bad)
    with pytest.raises(ValueError, match="not an EfficientNet-Lite0 state dict"):
        EfficientNetLiteEncoder(weights_path=bad)
    with pytest.raises(ValueError, match="variant must be one of"):
        EfficientNetLiteEncoder(variant=4)
    lite0 = EfficientNetLiteEncoder(0).weights_path
    with pytest.raises(ValueError, match="not an EfficientNet-Lite2 state dict"):
        EfficientNetLiteEncoder(2, weights_path=lite0)  # Lite0 weights in a Lite2 network


def test_rgb_views_validated(effnet):
    with pytest.raises(ValueError, match="uint8"):
        effnet(np.zeros((1, 32, 32, 3), dtype=np.float32))
    with pytest.raises(ValueError, match=r"\(V, H, W, 3\)"):
        effnet(np.zeros((32, 32, 3), dtype=np.uint8))


def _tiny_vit(directory, with_pooler: bool = True, seed: int = 0):
    from transformers import ViTConfig, ViTModel

    config = ViTConfig(
        image_size=32,
        patch_size=8,
        hidden_size=16,
        num_hidden_layers=2,
        num_attention_heads=2,
        intermediate_size=32,
    )
    torch.manual_seed(seed)
    model = ViTModel(config, add_pooling_layer=with_pooler).eval()
    model.save_pretrained(directory)
    return model


def test_vit_loads_tiny_checkpoint_through_real_path(tmp_path, rng):
    model = _tiny_vit(tmp_path)
    (tmp_path / "preprocessor_config.json").write_text(
        json.dumps({"image_mean": [0.4, 0.5, 0.6], "image_std": [0.2, 0.3, 0.4]})
    )
    encoder = ViTEncoder(tmp_path, num_threads=2)
    views = _views(rng, 4, size=48)
    features = encoder(views)
    assert features.shape == (4, 16) and features.dtype == np.float32
    with torch.inference_mode():
        x = to_normalised_tensor(views, (32, 32), [0.4, 0.5, 0.6], [0.2, 0.3, 0.4])
        expected = model(pixel_values=x)
    np.testing.assert_allclose(features, expected.last_hidden_state[:, 0].numpy(), atol=1e-5)
    pooled = ViTEncoder(tmp_path, feature="pooler")(views)
    np.testing.assert_allclose(pooled, expected.pooler_output.numpy(), atol=1e-5)
    np.testing.assert_array_equal(features, encoder(views))
    assert encoder.settings["resolution"] == [32, 32]


def test_vit_weights_identity_changes_with_checkpoint(tmp_path):
    _tiny_vit(tmp_path / "a", seed=0)
    _tiny_vit(tmp_path / "b", seed=1)
    a = ViTEncoder(tmp_path / "a").settings
    b = ViTEncoder(tmp_path / "b").settings
    assert a["weights"] != b["weights"]


def test_vit_model_id_from_hf_cache(tmp_path, rng):
    """A model id resolves to its snapshot in a Hugging Face cache, with no network."""
    revision = "0" * 40
    repo = tmp_path / "hub" / "models--acme--tiny-vit"
    _tiny_vit(repo / "snapshots" / revision)
    (repo / "refs").mkdir()
    (repo / "refs" / "main").write_text(revision)
    encoder = ViTEncoder("acme/tiny-vit", cache_dir=tmp_path / "hub")
    assert encoder(_views(rng, 2)).shape == (2, 16)


def test_vit_missing_checkpoint_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="no-such-org/no-such-vit.*save_pretrained"):
        ViTEncoder("no-such-org/no-such-vit", cache_dir=tmp_path)
    with pytest.raises(FileNotFoundError, match="not-a-dir"):
        ViTEncoder(tmp_path / "not-a-dir")


def test_vit_pooler_requested_but_absent(tmp_path):
    _tiny_vit(tmp_path, with_pooler=False)
    with pytest.raises(ValueError, match="pooler"):
        ViTEncoder(tmp_path, feature="pooler")
    assert ViTEncoder(tmp_path).dim == 16


def test_histogram_exact_on_hand_made_image():
    view = np.zeros((2, 2, 2, 3), dtype=np.uint8)  # view 0: 3 filled pixels, view 1 empty
    view[0, 0, 0] = (255, 0, 0)  # r bin 1 -> index 1*4 = 4
    view[0, 0, 1] = (255, 0, 0)
    view[0, 1, 0] = (10, 200, 130)  # bins (0, 1, 1) -> index 0 + 2 + 1 = 3
    hist = ColorHistogramEncoder(bins=2)(view)
    expected = np.zeros((2, 8), dtype=np.float32)
    expected[0, 4] = 2 / 3
    expected[0, 3] = 1 / 3
    np.testing.assert_allclose(hist, expected, rtol=1e-6)


def test_histogram_non_power_of_two_bins_cover_range():
    values = np.arange(256, dtype=np.uint8)
    view = np.stack([values, values, values], axis=-1).reshape(1, 16, 16, 3)
    hist = ColorHistogramEncoder(bins=3)(view)
    diagonal = hist[0, [0, 13, 26]]  # (i, i, i) bins
    np.testing.assert_allclose(diagonal.sum(), 1.0, rtol=1e-6)
    np.testing.assert_allclose(diagonal * 255, [85, 85, 85], atol=1)  # black pixel excluded


def test_make_rgb_encoder_by_name():
    assert make_rgb_encoder("histogram", bins=4).dim == 64
    assert make_rgb_encoder("efficientnet_lite2", resolution=64).name == "efficientnet_lite2"
    with pytest.raises(ValueError, match="unknown rgb encoder 'resnet'"):
        make_rgb_encoder("resnet")
