"""Checkpoint round trip under weights_only=True, and clear errors for files that are not one."""

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from mvlab.grasp.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from mvlab.models.grasp_net import GraspNetConfig, build_grasp_net

torch.set_num_threads(2)


class _Plain:
    """Any non-container object: weights_only loading must refuse it."""

    value = 3


@pytest.mark.parametrize("angle_bins", [0, 8])
def test_round_trip_restores_weights_config_and_metrics(tmp_path: Path, angle_bins: int) -> None:
    config = GraspNetConfig(max_width_px=30.0, angle_bins=angle_bins)
    model = build_grasp_net(config, seed=4)
    with torch.no_grad():  # move batch-norm statistics off their defaults
        model.train()(torch.rand(4, 1, 32, 32))
    model.eval()
    settings = {**config.to_dict(), "training": {"epochs": 2, "seed": 0, "jaw_px": None}}
    metrics = {"train_loss": [0.5, 0.25], "val_success_rate": [0.0, 0.5], "val_size": 10}
    path = save_checkpoint(tmp_path / "nets" / "grasp.pt", model, settings, metrics)
    raw = torch.load(path, weights_only=True)
    assert raw["format"] == "mvlab.grasp_net"
    loaded, loaded_config, loaded_metrics = load_checkpoint(path)
    assert loaded_config == settings and loaded_metrics == metrics
    assert loaded.config == config and not loaded.training
    x = torch.rand(2, 1, 32, 32)
    with torch.no_grad():
        torch.testing.assert_close(loaded(x).maps(), model(x).maps())
    assert path.stat().st_size < 10 * 1024 * 1024


def test_config_must_describe_the_model_and_be_plain(tmp_path: Path) -> None:
    model = build_grasp_net(seed=0)
    with pytest.raises(ValueError, match="do not describe"):
        save_checkpoint(tmp_path / "a.pt", model, {"max_width_px": 12.0}, {})
    with pytest.raises(ValueError, match="metrics.curve"):
        save_checkpoint(tmp_path / "b.pt", model, {}, {"curve": np.zeros(3)})


def test_random_bytes_raise_checkpoint_error_naming_the_file(tmp_path: Path) -> None:
    path = tmp_path / "noise.pt"
    path.write_bytes(np.random.default_rng(0).bytes(2048))
    with pytest.raises(CheckpointError, match="noise.pt"):
        load_checkpoint(path)


@pytest.mark.filterwarnings("ignore:Detected pickle protocol")
def test_pickled_object_is_refused_without_being_unpickled(tmp_path: Path) -> None:
    path = tmp_path / "object.pt"
    path.write_bytes(pickle.dumps(_Plain()))
    with pytest.raises(CheckpointError, match="object.pt"):
        load_checkpoint(path)
    saved = tmp_path / "torch_object.pt"
    torch.save({"format": "mvlab.grasp_net", "thing": _Plain()}, saved)
    with pytest.raises(CheckpointError, match="torch_object.pt"):
        load_checkpoint(saved)


def test_foreign_torch_file_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, path)
    with pytest.raises(CheckpointError, match="other.pt.*header"):
        load_checkpoint(path)
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        load_checkpoint(tmp_path / "missing.pt")
