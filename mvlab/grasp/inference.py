"""Grasp-network inference on normalised depth views: maps, reconstructions, ranked grasps."""

from __future__ import annotations

import numpy as np
import torch

from mvlab.grasp.decode import DecodeSettings, decode_grasps
from mvlab.grasp.maps import GraspMaps
from mvlab.grasp.representation import Grasp2D
from mvlab.models.grasp_net import GraspNet


def predict_grasp_maps(
    model: GraspNet, views: np.ndarray, down: np.ndarray | None = None, batch_size: int = 64,
) -> tuple[list[GraspMaps], np.ndarray]:
    """Grasp maps and reconstructions (N, H, W) of depth views (N, H, W) in eval mode;
    ``down`` (N, 3) world down in their camera frames (``representation.view_down``), which a
    ``down_input`` network needs."""
    views = np.asarray(views, dtype=np.float32)
    if views.ndim != 3:
        raise ValueError(f"views must be (N, H, W), got shape {views.shape}")
    down = None if down is None else torch.from_numpy(np.asarray(down, dtype=np.float32))
    was_training = model.training
    model.eval()
    maps: list[GraspMaps] = []
    recons = []
    with torch.inference_mode():
        for start in range(0, len(views), batch_size):
            chunk = slice(start, start + batch_size)
            out = model(torch.from_numpy(views[chunk, None]),
                        None if down is None else down[chunk])
            maps += [GraspMaps.from_stack(m) for m in out.maps().numpy()]
            recons.append(out.reconstruction[:, 0].numpy())
    model.train(was_training)
    return maps, np.concatenate(recons)


def predict_grasps(
    model: GraspNet, view: np.ndarray, settings: DecodeSettings | None = None,
    down: np.ndarray | None = None,
) -> list[Grasp2D]:
    """Ranked grasps (pixels) of one normalised depth view (H, W); ``down`` (3,) as in
    ``predict_grasp_maps``."""
    maps, _ = predict_grasp_maps(model, np.asarray(view)[None],
                                 None if down is None else np.asarray(down)[None])
    return decode_grasps(maps[0], model.config.max_width_px, settings)
