"""Grasp autoencoder: output and bottleneck shapes, input checks, one optimiser step learns."""

import numpy as np
import pytest
import torch

from mvlab.grasp.maps import draw_grasp_maps
from mvlab.grasp.samples import synthetic_blob_samples
from mvlab.grasp.training import grasp_loss
from mvlab.models.grasp_net import GraspNet, GraspNetConfig, bin_angles, build_grasp_net

torch.set_num_threads(2)


@pytest.mark.parametrize("height, width", [(64, 64), (96, 96), (32, 48)])
def test_output_and_bottleneck_shapes(height: int, width: int) -> None:
    model = build_grasp_net(seed=0).eval()
    x = torch.rand(2, 1, height, width)
    with torch.no_grad():
        out = model(x)
        code = model.encode(x)
    assert out.bin_quality is None and out.bin_width is None
    for tensor in out[:5]:
        assert tensor.shape == (2, 1, height, width)
    assert out.maps().shape == (2, 4, height, width)
    assert code.shape == (2, model.representation_size(height, width))
    assert model.bottleneck(x).shape == (2, 16, height // 8, width // 8)
    assert float(out.quality.min()) >= 0 and float(out.quality.max()) <= 1
    assert float(out.cos2.abs().max()) <= 1 and float(out.width.min()) >= 0


def test_architecture_has_eight_convolutions_and_seven_deconvolutions() -> None:
    model = GraspNet()
    convs = [m for m in model.encoder.modules() if isinstance(m, torch.nn.Conv2d)]
    deconvs = [m for m in model.decoder.modules() if isinstance(m, torch.nn.ConvTranspose2d)]
    norms = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert len(convs) == 8 and len(deconvs) == 7 and len(norms) == 14
    assert model.representation_size(64, 64) <= 1024


def test_bad_inputs_and_configs_are_rejected() -> None:
    model = GraspNet()
    with pytest.raises(ValueError, match="multiples of 8"):
        model(torch.rand(1, 1, 60, 64))
    with pytest.raises(ValueError, match=r"\(N, 1, H, W\)"):
        model(torch.rand(1, 3, 64, 64))
    with pytest.raises(ValueError, match="total strides"):
        GraspNetConfig(decoder_strides=(1, 1, 1, 1, 1, 2, 2))
    with pytest.raises(ValueError, match="unknown settings"):
        GraspNetConfig.from_dict({"filters": 3})


def test_same_seed_same_weights() -> None:
    a, b, c = build_grasp_net(seed=1), build_grasp_net(seed=1), build_grasp_net(seed=2)
    pa, pb, pc = (torch.cat([p.flatten() for p in m.parameters()]) for m in (a, b, c))
    assert torch.equal(pa, pb) and not torch.equal(pa, pc)


def test_gradient_step_changes_weights_and_lowers_loss() -> None:
    samples = synthetic_blob_samples(8, 32, np.random.default_rng(0))
    depth = torch.from_numpy(np.stack([s.depth for s in samples])[:, None])
    targets = torch.from_numpy(
        np.stack([draw_grasp_maps(s.grasps, (32, 32), 40.0).stack() for s in samples])
    )
    model = build_grasp_net(seed=0)
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3)
    before = [p.detach().clone() for p in model.parameters()]
    losses = []
    for _ in range(3):
        loss = grasp_loss(model(depth), targets, depth, reconstruction_weight=1.0)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    assert all(not torch.equal(b, p) for b, p in zip(before, model.parameters(), strict=True))
    assert losses[-1] < losses[0]


def test_reconstruction_weight_zero_switches_the_term_off() -> None:
    model = build_grasp_net(seed=0)
    depth = torch.rand(2, 1, 16, 16)
    out = model(depth)
    targets = out.maps().detach()
    assert grasp_loss(out, targets, depth, 0.0).item() == pytest.approx(0.0, abs=1e-12)
    # maps equal to the targets: what is left is the reconstruction term, linear in its weight
    one = grasp_loss(out, targets, depth, 1.0).item()
    assert one > 0.0 and grasp_loss(out, targets, depth, 2.5).item() == pytest.approx(2.5 * one)


def test_skip_connections_feed_fine_encoder_features_into_the_decoder() -> None:
    config = GraspNetConfig(skip_connections=True)
    # decoder layer 4 (first at 1/4 resolution) takes encoder layer 3, layer 6 (1/2) layer 1
    assert config.skip_sources() == (None, None, None, None, 3, None, 1)
    assert GraspNetConfig().skip_sources() == (None,) * 7
    model = build_grasp_net(config, seed=0).eval()
    plain = build_grasp_net(seed=0).eval()
    x = torch.rand(2, 1, 64, 64)
    with torch.no_grad():
        out = model(x)
        assert out.maps().shape == (2, 4, 64, 64)
        assert model.encode(x).shape == plain.encode(x).shape  # the same representation
    deconvs = [m for m in model.decoder if isinstance(m, torch.nn.ConvTranspose2d)]
    assert len(deconvs) == 7
    # ConvTranspose2d weights are (in, out, k, k): decoder channels + the encoder's
    assert deconvs[4].weight.shape[0] == 32 + 32 and deconvs[6].weight.shape[0] == 16 + 16
    assert deconvs[5].weight.shape[0] == 16
    assert GraspNetConfig.from_dict(GraspNetConfig().to_dict() | {"skip_connections": True}) \
        == config


def test_a_widened_network_keeps_its_representation_size() -> None:
    config = GraspNetConfig(skip_connections=True).widened(2.0)
    assert config.encoder_channels == (32, 32, 64, 64, 64, 64, 32, 16)
    assert config.decoder_channels == (32, 64, 64, 64, 32, 32)
    assert GraspNetConfig().widened(1.0) == GraspNetConfig()
    wide, plain = build_grasp_net(config, seed=0).eval(), build_grasp_net(seed=0).eval()
    assert sum(p.numel() for p in wide.parameters()) > 3 * sum(
        p.numel() for p in plain.parameters())
    x = torch.rand(2, 1, 64, 64)
    with torch.no_grad():
        assert wide.encode(x).shape == plain.encode(x).shape == (2, 1024)
        assert wide(x).maps().shape == (2, 4, 64, 64)
    assert GraspNetConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="scale must be > 0"):
        GraspNetConfig().widened(0.0)


def test_a_down_input_network_needs_the_down_vector_and_keeps_it_out_of_the_encoder() -> None:
    model = build_grasp_net(GraspNetConfig(skip_connections=True, down_input=True), seed=0).eval()
    plain = build_grasp_net(GraspNetConfig(skip_connections=True), seed=0).eval()
    x = torch.rand(2, 1, 64, 64)
    down = torch.tensor([[0.0, 0.6, 0.8], [0.6, 0.0, 0.8]])
    with torch.no_grad():
        out = model(x, down)
        turned = model(x, down.flip(1))
        assert out.maps().shape == (2, 4, 64, 64)
        assert not torch.allclose(out.maps(), turned.maps())  # the heads read it
        assert model.encode(x).shape == plain.encode(x).shape
        assert torch.equal(plain(x, down).maps(), plain(x).maps())  # others ignore it
    with pytest.raises(ValueError, match="down_input"):
        model(x)
    with pytest.raises(ValueError, match=r"down must be \(N, 3\)"):
        model(x, down[:1])


def test_angle_bins_collapse_to_the_best_bins_quality_angle_and_width() -> None:
    model = build_grasp_net(GraspNetConfig(angle_bins=8), seed=0).eval()
    assert model.decoder[-1].out_channels == 17
    with torch.no_grad():
        out = model(torch.rand(2, 1, 32, 32))
    assert out.bin_quality.shape == out.bin_width.shape == (2, 8, 32, 32)
    assert out.maps().shape == (2, 4, 32, 32)
    best = out.bin_quality.argmax(dim=1, keepdim=True)
    torch.testing.assert_close(out.quality, out.bin_quality.max(dim=1, keepdim=True).values)
    angle = bin_angles(8)[best]
    torch.testing.assert_close(out.cos2, torch.cos(2 * angle))
    torch.testing.assert_close(out.sin2, torch.sin(2 * angle))
    torch.testing.assert_close(out.width, out.bin_width.gather(1, best))
    assert build_grasp_net(seed=0)(torch.rand(1, 1, 32, 32)).bin_quality is None
    with pytest.raises(ValueError, match="angle_bins"):
        GraspNetConfig(angle_bins=-1)
