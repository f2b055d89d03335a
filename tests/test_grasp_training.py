"""Training loop on synthetic blob views: losses fall, losses are masked, an easy box set is
learnt, split and results follow the seed."""

import numpy as np
import pytest
import torch
from torch.optim.optimizer import register_optimizer_step_pre_hook

from mvlab.grasp.inference import predict_grasp_maps, predict_grasps
from mvlab.grasp.maps import draw_binned_maps, draw_grasp_maps
from mvlab.grasp.representation import Grasp2D
from mvlab.grasp.samples import GraspSample, synthetic_blob_samples
from mvlab.grasp.training import (
    TrainingSettings,
    grasp_loss,
    split_indices,
    train_grasp_net,
    validate,
)
from mvlab.models.grasp_net import GraspNetConfig, GraspNetOutput, build_grasp_net

torch.set_num_threads(2)


def test_split_is_deterministic_and_disjoint() -> None:
    train, val, test = split_indices(100, 0.2, seed=5)
    again_train, again_val, _ = split_indices(100, 0.2, seed=5)
    assert len(train) == 80 and len(val) == 20 and len(test) == 0
    assert set(train).isdisjoint(val) and set(train) | set(val) == set(range(100))
    np.testing.assert_array_equal(train, again_train)
    assert not np.array_equal(val, split_indices(100, 0.2, seed=6)[1])
    with pytest.raises(ValueError, match="empty"):
        split_indices(2, 0.2, seed=0)
    with pytest.raises(ValueError, match="empty"):
        split_indices(6, 0.2, seed=0, test_fraction=0.05)  # 0.3 of a group rounds to none


def test_split_keeps_each_objects_views_together() -> None:
    # 20 objects with 1..4 views each: whole objects go to train, validation or test
    groups = [f"0:obj{k}" for k in range(20) for _ in range(1 + k % 4)]
    train, val, test = split_indices(groups, 0.2, seed=1, test_fraction=0.1)
    parts = [{groups[i] for i in part} for part in (train, val, test)]
    assert [len(p) for p in parts] == [14, 4, 2]
    assert parts[0].isdisjoint(parts[1]) and parts[0].isdisjoint(parts[2])
    assert parts[1].isdisjoint(parts[2])
    assert sorted(np.concatenate([train, val, test])) == list(range(len(groups)))


def test_two_epochs_lower_the_validation_loss() -> None:
    samples = synthetic_blob_samples(250, 32, np.random.default_rng(0))
    model = build_grasp_net(GraspNetConfig(max_width_px=24.0), seed=0)
    settings = TrainingSettings(epochs=2, seed=0, progress=False)
    metrics = train_grasp_net(model, samples, settings)
    assert metrics["train_size"] == 200 and metrics["val_size"] == 50
    assert len(metrics["val_loss"]) == 2 and len(metrics["val_success_rate"]) == 2
    assert metrics["val_loss"][1] < metrics["val_loss"][0]
    assert metrics["train_loss"][1] < metrics["train_loss"][0]
    # the model ends with the best epoch's weights: validating it again gives that epoch's figures
    _, val_idx, _ = split_indices(250, settings.val_fraction, settings.seed)
    best = metrics["best_epoch"]
    again = validate(model, [samples[i] for i in val_idx], settings)
    assert again == pytest.approx((metrics["val_loss"][best], metrics["val_success_rate"][best],
                                   metrics["val_strict_success_rate"][best]))
    maps, recon = predict_grasp_maps(model, np.stack([s.depth for s in samples[:3]]))
    assert len(maps) == 3 and recon.shape == (3, 32, 32)
    assert all(isinstance(g, Grasp2D) for g in predict_grasps(model, samples[0].depth))


def test_held_out_test_split_is_scored_once_with_the_best_weights() -> None:
    samples = synthetic_blob_samples(60, 32, np.random.default_rng(2))
    groups = [f"object{i // 3}" for i in range(60)]  # 20 objects, 3 views each
    settings = TrainingSettings(epochs=1, seed=0, test_fraction=0.2, progress=False)
    model = build_grasp_net(GraspNetConfig(max_width_px=24.0), seed=0)
    metrics = train_grasp_net(model, samples, settings, groups)
    assert (metrics["train_size"], metrics["val_size"], metrics["test_size"]) == (36, 12, 12)
    _, _, test_idx = split_indices(groups, 0.2, 0, 0.2)
    again = validate(model, [samples[i] for i in test_idx], settings)
    assert again == pytest.approx((metrics["test_loss"], metrics["test_success_rate"],
                                   metrics["test_strict_success_rate"]))


def test_same_seed_same_metrics() -> None:
    samples = synthetic_blob_samples(40, 32, np.random.default_rng(1))
    settings = TrainingSettings(epochs=1, seed=3, progress=False)
    runs = [
        train_grasp_net(
            build_grasp_net(GraspNetConfig(max_width_px=20.0), seed=3), samples, settings
        )
        for _ in range(2)
    ]
    assert runs[0] == runs[1]


def test_mixed_view_shapes_are_rejected() -> None:
    samples = [
        GraspSample(np.zeros((32, 32), np.float32), ()),
        GraspSample(np.zeros((64, 64), np.float32), ()),
    ]
    with pytest.raises(ValueError, match="one shape"):
        train_grasp_net(build_grasp_net(), samples, TrainingSettings(epochs=1, progress=False))


def _output(maps: np.ndarray) -> GraspNetOutput:
    """A network output whose maps are the given (N, 4, H, W) and whose reconstruction is 0."""
    t = torch.from_numpy(maps.astype(np.float32))
    return GraspNetOutput(torch.zeros_like(t[:, :1]), t[:, 0:1], t[:, 1:2], t[:, 2:3], t[:, 3:4])


def test_width_and_angle_errors_off_the_positive_pixels_change_nothing() -> None:
    targets = draw_grasp_maps([Grasp2D(16.0, 16.0, 0.3, 12.0)], (32, 32), 24.0).stack()[None]
    depth = torch.zeros(1, 1, 32, 32)
    exact = grasp_loss(_output(targets), torch.from_numpy(targets), depth, 0.0).item()
    assert exact == pytest.approx(0.0, abs=1e-7)
    background = targets.copy()
    background[0, 1:, 0, 0] = [-1.0, 1.0, 0.9]  # angle and width on an empty pixel
    assert targets[0, 0, 0, 0] == 0
    assert grasp_loss(_output(background), torch.from_numpy(targets), depth, 0.0).item() == \
        pytest.approx(exact, abs=1e-7)
    on_grasp = targets.copy()
    on_grasp[0, 3, 16, 16] = 0.9  # a width error where the grasp is: penalised
    assert grasp_loss(_output(on_grasp), torch.from_numpy(targets), depth, 0.0).item() > 1e-3


def test_the_quality_weight_scales_the_quality_term_alone() -> None:
    targets = draw_grasp_maps([Grasp2D(16.0, 16.0, 0.3, 12.0)], (32, 32), 24.0).stack()[None]
    depth = torch.zeros(1, 1, 32, 32)
    quality_off, angle_off = targets.copy(), targets.copy()
    quality_off[0, 0, 3, 3] = 0.8  # a quality error on the background
    angle_off[0, 1, 16, 16] = -1.0  # an angle error on the grasp
    def loss(maps, weight):
        return grasp_loss(_output(maps), torch.from_numpy(targets), depth, 0.0, weight).item()
    assert loss(quality_off, 30.0) == pytest.approx(30.0 * loss(quality_off, 1.0), rel=1e-5)
    assert loss(quality_off, 1.0) > 0
    assert loss(angle_off, 30.0) == pytest.approx(loss(angle_off, 1.0), rel=1e-6)


def test_the_angle_weight_scales_the_angle_terms_alone() -> None:
    targets = draw_grasp_maps([Grasp2D(16.0, 16.0, 0.3, 12.0)], (32, 32), 24.0).stack()[None]
    depth = torch.zeros(1, 1, 32, 32)
    angle_off, width_off = targets.copy(), targets.copy()
    angle_off[0, 1:3, 16, 16] = [-1.0, 0.5]  # cos and sin errors on the grasp
    width_off[0, 3, 16, 16] = 0.9  # a width error on the grasp

    def loss(maps, weight):
        return grasp_loss(_output(maps), torch.from_numpy(targets), depth, 0.0, 1.0,
                          weight).item()
    assert loss(angle_off, 5.0) == pytest.approx(5.0 * loss(angle_off, 1.0), rel=1e-5)
    assert loss(angle_off, 1.0) > 0
    assert loss(width_off, 5.0) == pytest.approx(loss(width_off, 1.0), rel=1e-6)
    with pytest.raises(ValueError, match="angle_weight > 0"):
        TrainingSettings(angle_weight=0.0)


def test_with_a_weight_average_the_averaged_weights_are_kept() -> None:
    samples = synthetic_blob_samples(60, 32, np.random.default_rng(3))
    config = GraspNetConfig(max_width_px=24.0)
    initial = build_grasp_net(config, seed=0).state_dict()
    moved = {}
    for decay in (None, 0.999999):
        model = build_grasp_net(config, seed=0)
        train_grasp_net(model, samples, TrainingSettings(epochs=2, batch_size=4, augment=None,
                                                         ema_decay=decay, progress=False))
        weight = "encoder.0.0.weight"
        moved[decay] = (model.state_dict()[weight] - initial[weight]).abs().max().item()
    # 24 Adam steps of at most ~1e-3 each; the average starts at the first step's weights and
    # hardly leaves them
    assert moved[None] > 5e-3
    assert moved[0.999999] < 1.5e-3
    with pytest.raises(ValueError, match="ema_decay"):
        TrainingSettings(ema_decay=1.0)


def _binned_output(targets: np.ndarray) -> GraspNetOutput:
    """An angle-binned network output whose bin maps are the given (N, 2K, H, W)."""
    t = torch.from_numpy(targets.astype(np.float32))
    bins = t.shape[1] // 2
    zero = torch.zeros_like(t[:, :1])
    return GraspNetOutput(zero, zero, zero, zero, zero, t[:, :bins], t[:, bins:])


def test_binned_width_errors_off_the_positive_bins_change_nothing() -> None:
    targets = draw_binned_maps([Grasp2D(16.0, 16.0, 0.0, 12.0)], (32, 32), 24.0, 4)[None]
    depth = torch.zeros(1, 1, 32, 32)
    exact = grasp_loss(_binned_output(targets), torch.from_numpy(targets), depth, 0.0).item()
    assert exact == pytest.approx(0.0, abs=1e-7)
    other_bin = targets.copy()
    other_bin[0, 4 + 1, 16, 16] = 0.9  # a width in bin 1, where no positive is: not trained
    assert grasp_loss(_binned_output(other_bin), torch.from_numpy(targets), depth,
                      0.0).item() == pytest.approx(exact, abs=1e-7)
    on_grasp = targets.copy()
    on_grasp[0, 4 + 2, 16, 16] = 0.9  # bin 2 holds the grasp (angle 0): penalised
    assert grasp_loss(_binned_output(on_grasp), torch.from_numpy(targets), depth, 0.0).item() \
        > 1e-3
    wrong_bin = targets.copy()
    wrong_bin[0, 1, 16, 16] = 1.0  # quality in a bin without a positive: penalised
    assert grasp_loss(_binned_output(wrong_bin), torch.from_numpy(targets), depth, 0.0).item() \
        > 1e-4


def _box_views(count: int, rng: np.random.Generator) -> list[GraspSample]:
    """32 x 32 top views of boxes (8-12 px wide, 16-22 px long, any orientation), each with
    positives across the short side along the centre line."""
    rows, cols = np.mgrid[0:32, 0:32].astype(float)
    samples = []
    for _ in range(count):
        short, long_ = rng.uniform(8, 12), rng.uniform(16, 22)
        theta = rng.uniform(-np.pi / 2, np.pi / 2)
        cu, cv = 15.5 + rng.uniform(-2, 2, size=2)
        along = (cols - cu) * np.cos(theta) + (rows - cv) * np.sin(theta)
        across = -(cols - cu) * np.sin(theta) + (rows - cv) * np.cos(theta)
        depth = np.where((np.abs(along) <= long_ / 2) & (np.abs(across) <= short / 2), 0.6, 0.0)
        angle = float(np.mod(theta + np.pi, np.pi) - np.pi / 2)  # closing across the long axis
        grasps = [Grasp2D(cu + t * np.cos(theta), cv + t * np.sin(theta), angle, short + 4)
                  for t in np.linspace(-long_ / 3, long_ / 3, 5)]
        samples.append(GraspSample(depth.astype(np.float32), grasps))
    return samples


@pytest.mark.parametrize("angle_bins, epochs", [(0, 40), (8, 80)])
def test_training_fits_an_easy_box_set_on_held_in_views(angle_bins: int, epochs: int) -> None:
    samples = _box_views(48, np.random.default_rng(0))
    model = build_grasp_net(GraspNetConfig(max_width_px=24.0, angle_bins=angle_bins), seed=0)
    # the quality weight of train_grasp (30): with 1 the fit hangs on float rounding (0.58 on an
    # AMD EPYC, >= 0.8 on the machines before)
    settings = TrainingSettings(epochs=epochs, seed=0, progress=False, augment=None,
                                reconstruction_weight=0.0, learning_rate=3e-3, quality_weight=30.0)
    before = validate(model, samples, settings)[1]
    metrics = train_grasp_net(model, samples, settings)
    held_in = validate(model, samples, settings)
    assert held_in[1] >= 0.8 > before  # jaw = width / 2 against any positive of the view
    rates = metrics["val_success_rate"]
    assert metrics["best_epoch"] == rates.index(max(rates))  # the first epoch at the best rate


def test_the_cosine_schedule_decays_the_rate_and_an_unknown_schedule_is_rejected() -> None:
    samples = synthetic_blob_samples(8, 32, np.random.default_rng(0))
    model = build_grasp_net(GraspNetConfig(max_width_px=20.0), seed=0)
    seen: list[float] = []

    def record(optimiser, *args, **kwargs):  # an optimiser step hook: the rate it stepped with
        seen.append(optimiser.param_groups[0]["lr"])

    hook = register_optimizer_step_pre_hook(record)
    try:
        train_grasp_net(model, samples, TrainingSettings(epochs=4, batch_size=8, augment=None,
                                                         lr_schedule="cosine", progress=False))
    finally:
        hook.remove()
    assert seen[0] == pytest.approx(1e-3) and seen[-1] < seen[0] / 2
    assert all(a >= b for a, b in zip(seen[:-1], seen[1:], strict=True))
    with pytest.raises(ValueError, match="lr_schedule"):
        TrainingSettings(lr_schedule="step")


def _disc_views(count: int, rng: np.random.Generator) -> list[GraspSample]:
    """32 px views of a centred flat disc, which looks the same whatever way gravity points,
    and one positive across it whose closing axis is horizontal: only the down vector says
    which angle that is."""
    rows, cols = np.mgrid[0:32, 0:32]
    depth = np.where((rows - 15.5) ** 2 + (cols - 15.5) ** 2 <= 36, 0.7, 0.0).astype(np.float32)
    samples = []
    for _ in range(count):
        tilt, heading = rng.uniform(0.3, 0.9), rng.uniform(-np.pi, np.pi)
        down = np.array([np.sin(tilt) * np.cos(heading), np.sin(tilt) * np.sin(heading),
                         np.cos(tilt)])
        grasp = Grasp2D(15.5, 15.5, heading + np.pi / 2, 14.0, 1.0)  # closing _|_ image down
        samples.append(GraspSample(depth, [grasp], down))
    return samples


def test_a_down_input_network_learns_what_the_view_alone_cannot_show() -> None:
    samples = _disc_views(64, np.random.default_rng(0))
    settings = TrainingSettings(epochs=30, seed=0, progress=False, augment=None, batch_size=16,
                                reconstruction_weight=0.0, learning_rate=3e-3, quality_weight=30.0)
    rates = {}
    for down_input in (False, True):
        model = build_grasp_net(GraspNetConfig(max_width_px=20.0, down_input=down_input), seed=0)
        train_grasp_net(model, samples, settings)
        rates[down_input] = validate(model, samples, settings)[1]
    # without it the network can only guess: a 60-degree window of 180 (about 1 / 3)
    assert rates[True] >= 0.8 and rates[False] <= 0.65
    with pytest.raises(ValueError, match="down_input"):  # a view without its down vector
        validate(model, [GraspSample(s.depth, s.grasps) for s in samples[:2]], settings)
