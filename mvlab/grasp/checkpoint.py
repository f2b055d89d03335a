"""Grasp-network checkpoints: weights, model hyper-parameters and training metrics in one file.

The file is a ``torch.save`` of plain containers only (tensors, dicts, lists, str, numbers,
bool, None), so it loads with ``torch.load(..., weights_only=True)``: nothing in it is
unpickled as an arbitrary object.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from mvlab.models.grasp_net import GraspNet, GraspNetConfig

FORMAT = "mvlab.grasp_net"
VERSION = 1


class CheckpointError(ValueError):
    """A file is not a readable grasp-network checkpoint."""


def _check_plain(value: Any, where: str) -> None:
    """Raise ValueError unless ``value`` is built from dicts (str keys), lists and scalars."""
    if value is None or isinstance(value, bool | int | float | str):
        return
    if isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _check_plain(item, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for key, item in value.items():
            if not isinstance(key, str):
                raise ValueError(f"{where}: keys must be str, got {key!r}")
            _check_plain(item, f"{where}.{key}")
        return
    raise ValueError(f"{where}: {type(value).__name__} is not a plain value (dict/list/str/number)")


def _model_config(config: dict[str, Any]) -> GraspNetConfig:
    """The GraspNetConfig described by the hyper-parameter keys of a plain config dict."""
    names = GraspNetConfig().to_dict().keys()
    return GraspNetConfig.from_dict({k: config[k] for k in names if k in config})


def save_checkpoint(
    path: str | Path, model: GraspNet, config: dict[str, Any], metrics: dict[str, Any]
) -> Path:
    """Write ``model``'s weights with ``config`` and ``metrics`` to ``path``; returns the path.

    ``config`` is a plain dict holding the model hyper-parameters (``GraspNetConfig`` fields, as
    from ``model.config.to_dict()``), optionally extended by further plain settings under other
    keys; the hyper-parameters in it must describe ``model``.
    """
    _check_plain(config, "config")
    _check_plain(metrics, "metrics")
    if _model_config(config) != model.config:
        raise ValueError("config: its GraspNetConfig settings do not describe the saved model")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "state_dict": {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
        "config": config,
        "metrics": metrics,
    }
    torch.save(payload, path)
    return path


def load_checkpoint(path: str | Path) -> tuple[GraspNet, dict[str, Any], dict[str, Any]]:
    """Model (eval mode), config and metrics from a checkpoint written by ``save_checkpoint``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"grasp-net checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many exception types for foreign or corrupt files
        raise CheckpointError(f"{path} is not a grasp-net checkpoint: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a grasp-net checkpoint (no '{FORMAT}' header)")
    if payload.get("version") != VERSION:
        raise CheckpointError(
            f"{path}: checkpoint version {payload.get('version')!r}, this code reads {VERSION}"
        )
    config, metrics = payload.get("config"), payload.get("metrics")
    state = payload.get("state_dict")
    if not (isinstance(config, dict) and isinstance(metrics, dict) and isinstance(state, dict)):
        raise CheckpointError(f"{path}: checkpoint lacks config, metrics or state_dict")
    try:
        model = GraspNet(_model_config(config))
        model.load_state_dict(state)
    except (ValueError, TypeError, RuntimeError) as exc:
        raise CheckpointError(f"{path}: weights or config do not fit a GraspNet: {exc}") from exc
    return model.eval(), config, metrics
