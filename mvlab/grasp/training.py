"""Training the grasp autoencoder on in-memory labelled views (paper V-B).

Loss: ``quality_weight`` times Huber (delta 1) on the quality map averaged over every pixel,
plus Huber on cos 2phi, sin 2phi (times ``angle_weight``) and width averaged over the positive
pixels only (quality target > 0: elsewhere there is no angle or width to learn, and a zero
target there would pull the widths to 0), plus ``reconstruction_weight`` times Huber on the
reconstructed depth. An angle-binned network
(``GraspNetConfig.angle_bins``) has a quality and a width map per closing-angle bin instead: the
quality loss summed over the bins (times ``quality_weight``), the width loss over the positive
(pixel, bin) pairs. Positives cover about 1.5 % of a grasp view's pixels, so with weight 1 the
quality term is some 100 times smaller than the angle terms and barely trained. Adam,
learning rate 1e-3, batch 16 by default. The train / validation (/ test) split keeps each
object's views on one side (``split_indices``); it, the shuffling, the augmentation and torch's
initial state all follow from one seed. Validation reports the loss and two top-1 rectangle-
metric success rates: against any positive rectangle of the view with jaw = width / 2 (GG-CNN,
GR-ConvNet) and the strict one with the fixed jaw ``jaw_px``. With ``ema_decay`` the weights
validated and kept are an exponential moving average of the trained ones (updated every step,
batch-norm statistics included), which swing less from epoch to epoch. The weights of the
epoch with the best validation success rate (jaw = width / 2; ties: the earlier) are kept, and
an optional held-out test split is scored once, with those weights.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from torch.nn import functional as F
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from mvlab.grasp.augment import AugmentSettings, random_augmentation
from mvlab.grasp.decode import DecodeSettings, decode_grasps
from mvlab.grasp.maps import GraspMaps, draw_binned_maps, draw_grasp_maps
from mvlab.grasp.metrics import success_rate
from mvlab.grasp.samples import GraspSample
from mvlab.models.grasp_net import GraspNet, GraspNetConfig, GraspNetOutput
from mvlab.progress import progress_bar

HUBER_DELTA = 1.0
LR_SCHEDULES = ("cosine", "constant")


@dataclass(frozen=True)
class TrainingSettings:
    """Optimisation and evaluation settings; ``augment=None`` trains on the views as they are,
    ``jaw_px`` is the rectangle jaw size of the targets and of the strict metric (None =
    width / 2), ``quality_floor`` the quality target of a positive of score 0
    (``mvlab.grasp.maps``; None: every positive is 1), ``spot_px`` the square marked around a
    positive's centre (None: the GG-CNN rectangle's centre third x jaw); ``lr_schedule``:
    "cosine" decays the learning rate to zero over the epochs (steadier late epochs for model
    selection), "constant" keeps it; ``quality_weight`` scales the quality loss (see the module
    docstring); ``angle_weight`` the cos / sin terms (an angle-binned network has none);
    ``ema_decay`` (None: off) the per-step decay of the averaged weights that are validated
    and kept."""

    epochs: int = 50
    batch_size: int = 16
    learning_rate: float = 1e-3
    lr_schedule: str = "constant"
    reconstruction_weight: float = 1.0
    quality_weight: float = 1.0
    angle_weight: float = 1.0
    ema_decay: float | None = None
    val_fraction: float = 0.2
    test_fraction: float = 0.0
    seed: int = 0
    jaw_px: float | None = None
    quality_floor: float | None = 0.5
    spot_px: float | None = None
    augment: AugmentSettings | None = field(default_factory=AugmentSettings)
    decode: DecodeSettings = field(default_factory=DecodeSettings)
    progress: bool = True

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1:
            raise ValueError("TrainingSettings: epochs and batch_size must be >= 1")
        if (self.learning_rate <= 0 or self.reconstruction_weight < 0 or self.quality_weight <= 0
                or self.angle_weight <= 0):
            raise ValueError("TrainingSettings: learning_rate > 0, reconstruction_weight >= 0, "
                             "quality_weight > 0 and angle_weight > 0")
        if self.ema_decay is not None and not 0 < self.ema_decay < 1:
            raise ValueError(f"TrainingSettings.ema_decay must be None or in (0, 1), got "
                             f"{self.ema_decay}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"TrainingSettings.lr_schedule must be one of {LR_SCHEDULES}, "
                             f"got {self.lr_schedule!r}")
        if not (0 < self.val_fraction < 1 and 0 <= self.test_fraction < 1
                and self.val_fraction + self.test_fraction < 1):
            raise ValueError(
                "TrainingSettings: val_fraction in (0, 1) and test_fraction in [0, 1) must sum "
                f"below 1, got {self.val_fraction} and {self.test_fraction}"
            )


def split_indices(groups: int | Sequence[str], val_fraction: float, seed: int,
                  test_fraction: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deterministic train / validation / test index split of the samples, whole groups at a
    time: ``groups`` names each sample's group (the object its view shows, so no object has
    views on both sides), or is a count (each sample its own group). About ``val_fraction`` and
    ``test_fraction`` of the groups go to validation and test."""
    names = np.arange(groups) if isinstance(groups, int) else np.asarray(groups, dtype=str)
    unique = np.unique(names)
    order = np.random.default_rng(seed).permutation(len(unique))
    n_val = int(round(len(unique) * val_fraction))
    n_test = int(round(len(unique) * test_fraction))
    if n_val < 1 or n_val + n_test >= len(unique) or (test_fraction > 0 and n_test < 1):
        raise ValueError(
            f"{len(unique)} groups of samples with val_fraction {val_fraction} and test_fraction "
            f"{test_fraction} leave an empty train, validation or test set"
        )
    part = np.zeros(len(unique), dtype=np.int64)
    part[order[:n_val]] = 1
    part[order[n_val:n_val + n_test]] = 2
    of_sample = part[np.searchsorted(unique, names)]
    return tuple(np.flatnonzero(of_sample == k) for k in range(3))


def grasp_loss(
    output: GraspNetOutput,
    target_maps: torch.Tensor,
    target_depth: torch.Tensor,
    reconstruction_weight: float,
    quality_weight: float = 1.0,
    angle_weight: float = 1.0,
) -> torch.Tensor:
    """Weighted quality loss over all pixels + angle (times ``angle_weight``) and width losses
    over positive pixels (targets (N, 4, H, W); with angle bins (N, 2K, H, W) as
    ``draw_binned_maps`` stacks them: see the module docstring) + the weighted reconstruction
    term."""
    if output.bin_quality is not None:
        map_loss = _binned_map_loss(output, target_maps, quality_weight)
    else:
        maps = output.maps()
        positive = (target_maps[:, 0] > 0).to(maps.dtype)
        count = positive.sum().clamp(min=1.0)
        map_loss = quality_weight * F.huber_loss(maps[:, 0], target_maps[:, 0],
                                                 delta=HUBER_DELTA)
        for i, weight in ((1, angle_weight), (2, angle_weight), (3, 1.0)):
            error = F.huber_loss(maps[:, i], target_maps[:, i], delta=HUBER_DELTA,
                                 reduction="none")
            map_loss = map_loss + weight * (error * positive).sum() / count
    if reconstruction_weight == 0:
        return map_loss
    recon = F.huber_loss(output.reconstruction, target_depth, delta=HUBER_DELTA)
    return map_loss + reconstruction_weight * recon


def _binned_map_loss(output: GraspNetOutput, target_maps: torch.Tensor,
                     quality_weight: float) -> torch.Tensor:
    """Weighted quality loss summed over the bins (averaged over pixels) + width loss over the
    positive (pixel, bin) pairs."""
    bins = output.bin_quality.shape[1]
    target_quality, target_width = target_maps[:, :bins], target_maps[:, bins:]
    quality = F.huber_loss(output.bin_quality, target_quality, delta=HUBER_DELTA,
                           reduction="none").sum(dim=1).mean()
    positive = (target_quality > 0).to(target_maps.dtype)
    width = F.huber_loss(output.bin_width, target_width, delta=HUBER_DELTA, reduction="none")
    return quality_weight * quality + (width * positive).sum() / positive.sum().clamp(min=1.0)


def _batch_tensors(
    samples: Sequence[GraspSample], config: GraspNetConfig, settings: TrainingSettings
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
    """Depth (N, 1, H, W), target maps (N, 4, H, W) ((N, 2 bins, H, W) for an angle-binned
    network) and, for a ``down_input`` network, down (N, 3) tensors of a batch."""
    depth = torch.from_numpy(np.stack([s.depth for s in samples]).astype(np.float32)[:, None])
    draw = {"jaw_px": settings.jaw_px, "quality_floor": settings.quality_floor,
            "spot_px": settings.spot_px}
    bins, max_width_px = config.angle_bins, config.max_width_px
    maps = np.stack([
        draw_binned_maps(s.grasps, s.depth.shape, max_width_px, bins, **draw) if bins
        else draw_grasp_maps(s.grasps, s.depth.shape, max_width_px, **draw).stack()
        for s in samples])
    down = None
    if config.down_input:
        if any(s.down is None for s in samples):
            raise ValueError("a down_input grasp network trains on views whose down vector is "
                             "known (GraspSample.down)")
        down = torch.from_numpy(np.stack([s.down for s in samples]).astype(np.float32))
    return depth, torch.from_numpy(maps), down


def validate(
    model: GraspNet, samples: Sequence[GraspSample], settings: TrainingSettings
) -> tuple[float, float, float]:
    """Loss and top-1 success rates (jaw = width / 2, and the strict fixed jaw) of ``samples``."""
    max_width = model.config.max_width_px
    truths = [s.grasps for s in samples]
    depth, targets, down = _batch_tensors(samples, model.config, settings)
    model.eval()
    loss_sum = 0.0
    maps: list[GraspMaps] = []
    with torch.inference_mode():
        for start in range(0, len(depth), settings.batch_size):
            chunk = slice(start, start + settings.batch_size)
            out = model(depth[chunk], None if down is None else down[chunk])
            loss = grasp_loss(out, targets[chunk], depth[chunk], settings.reconstruction_weight,
                              settings.quality_weight, settings.angle_weight)
            loss_sum += loss.item() * len(out.quality)
            maps += [GraspMaps.from_stack(m) for m in out.maps().numpy()]
    top1 = [next(iter(decode_grasps(m, max_width, settings.decode)), None) for m in maps]
    return (loss_sum / len(depth), success_rate(top1, truths, None),
            success_rate(top1, truths, settings.jaw_px))


def evaluate_split(
    model: GraspNet, samples: Sequence[GraspSample], settings: TrainingSettings,
    groups: Sequence[str] | None = None,
) -> dict[str, float | int]:
    """A trained ``model``'s loss and rates (``validate``) on the validation and test parts of
    the split ``train_grasp_net`` makes of ``samples`` with the same settings and groups, as
    ``val_*`` / ``test_*`` numbers: two networks compared on one dataset see the same views."""
    _, val_idx, test_idx = split_indices(
        len(samples) if groups is None else groups, settings.val_fraction, settings.seed,
        settings.test_fraction)
    result: dict[str, float | int] = {"val_size": len(val_idx), "test_size": len(test_idx)}
    for part, idx in (("val", val_idx), ("test", test_idx)):
        if len(idx):
            loss, rate, strict = validate(model, [samples[i] for i in idx], settings)
            result |= {f"{part}_loss": loss, f"{part}_success_rate": rate,
                       f"{part}_strict_success_rate": strict}
    return result


def train_grasp_net(
    model: GraspNet, samples: Sequence[GraspSample], settings: TrainingSettings,
    groups: Sequence[str] | None = None,
) -> dict[str, list[float] | int]:
    """Train ``model`` in place, ending with the best epoch's weights; returns per-epoch
    ``train_loss``, ``val_loss``, ``val_success_rate`` (jaw = width / 2),
    ``val_strict_success_rate`` (fixed jaw), ``best_epoch``, the split sizes and, with a test
    split, the best epoch's ``test_loss``, ``test_success_rate`` and
    ``test_strict_success_rate``, as plain lists and numbers. ``groups``: each sample's group
    for the split (``split_indices``; None: every sample its own)."""
    if not samples:
        raise ValueError("train_grasp_net needs at least one sample")
    shapes = {s.depth.shape for s in samples}
    if len(shapes) != 1:
        raise ValueError(f"all training views must share one shape, got {sorted(shapes)}")
    train_idx, val_idx, test_idx = split_indices(
        len(samples) if groups is None else groups, settings.val_fraction, settings.seed,
        settings.test_fraction)
    torch.manual_seed(settings.seed)
    shuffle = torch.Generator().manual_seed(settings.seed)
    rng = np.random.default_rng(settings.seed)
    optimiser = torch.optim.Adam(model.parameters(), lr=settings.learning_rate)
    schedule = (torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=settings.epochs)
                if settings.lr_schedule == "cosine" else None)
    averaged = None if settings.ema_decay is None else AveragedModel(
        model, multi_avg_fn=get_ema_multi_avg_fn(settings.ema_decay), use_buffers=True)
    kept = model if averaged is None else averaged.module  # the weights validated and kept
    val_samples = [samples[i] for i in val_idx]
    train_losses: list[float] = []
    val_losses: list[float] = []
    val_rates: list[float] = []
    strict_rates: list[float] = []
    best_epoch, best_state = -1, None
    epochs = progress_bar(range(settings.epochs), desc="grasp-net", unit="epoch",
                          enabled=settings.progress)
    for _ in epochs:
        model.train()
        order = train_idx[torch.randperm(len(train_idx), generator=shuffle).numpy()]
        total = 0.0
        for start in range(0, len(order), settings.batch_size):
            batch = [samples[i] for i in order[start : start + settings.batch_size]]
            if settings.augment is not None:
                batch = [random_augmentation(s, rng, settings.augment) for s in batch]
            depth, targets, down = _batch_tensors(batch, model.config, settings)
            loss = grasp_loss(model(depth, down), targets, depth, settings.reconstruction_weight,
                              settings.quality_weight, settings.angle_weight)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            if averaged is not None:
                averaged.update_parameters(model)
            total += loss.item() * len(batch)
        if schedule is not None:
            schedule.step()
        val_loss, val_rate, strict_rate = validate(kept, val_samples, settings)
        train_losses.append(total / len(order))
        val_losses.append(val_loss)
        val_rates.append(val_rate)
        strict_rates.append(strict_rate)
        if best_state is None or val_rate > val_rates[best_epoch]:
            best_epoch = len(val_rates) - 1
            best_state = {k: v.detach().clone() for k, v in kept.state_dict().items()}
        epochs.set_postfix(train=f"{train_losses[-1]:.4f}", val=f"{val_loss:.4f}", success=val_rate)
    model.load_state_dict(best_state)
    test: dict[str, float | int] = {"test_size": len(test_idx)}
    if len(test_idx):
        loss, rate, strict = validate(model, [samples[i] for i in test_idx], settings)
        test |= {"test_loss": loss, "test_success_rate": rate, "test_strict_success_rate": strict}
    return test | {
        "train_loss": train_losses,
        "val_loss": val_losses,
        "val_success_rate": val_rates,
        "val_strict_success_rate": strict_rates,
        "best_epoch": best_epoch,
        "train_size": len(train_idx),
        "val_size": len(val_idx),
    }
