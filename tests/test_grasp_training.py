"""Training loop on synthetic blob views: losses fall, split and results follow the seed."""

import numpy as np
import pytest
import torch

from mvlab.grasp.inference import predict_grasp_maps, predict_grasps
from mvlab.grasp.representation import Grasp2D
from mvlab.grasp.samples import GraspSample, synthetic_blob_samples
from mvlab.grasp.training import TrainingSettings, split_indices, train_grasp_net
from mvlab.models.grasp_net import GraspNetConfig, build_grasp_net

torch.set_num_threads(2)


def test_split_is_deterministic_and_disjoint() -> None:
    train, val = split_indices(100, 0.2, seed=5)
    again_train, again_val = split_indices(100, 0.2, seed=5)
    assert len(train) == 80 and len(val) == 20
    assert set(train).isdisjoint(val) and set(train) | set(val) == set(range(100))
    np.testing.assert_array_equal(train, again_train)
    assert not np.array_equal(val, split_indices(100, 0.2, seed=6)[1])
    with pytest.raises(ValueError, match="empty"):
        split_indices(2, 0.2, seed=0)


def test_two_epochs_lower_the_validation_loss() -> None:
    samples = synthetic_blob_samples(250, 32, np.random.default_rng(0))
    model = build_grasp_net(GraspNetConfig(max_width_px=24.0), seed=0)
    settings = TrainingSettings(epochs=2, seed=0, progress=False)
    metrics = train_grasp_net(model, samples, settings)
    assert metrics["train_size"] == 200 and metrics["val_size"] == 50
    assert len(metrics["val_loss"]) == 2 and len(metrics["val_success_rate"]) == 2
    assert metrics["val_loss"][1] < metrics["val_loss"][0]
    assert metrics["train_loss"][1] < metrics["train_loss"][0]
    assert all(0.0 <= r <= 1.0 for r in metrics["val_success_rate"])
    maps, recon = predict_grasp_maps(model, np.stack([s.depth for s in samples[:3]]))
    assert len(maps) == 3 and recon.shape == (3, 32, 32)
    assert all(isinstance(g, Grasp2D) for g in predict_grasps(model, samples[0].depth))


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
