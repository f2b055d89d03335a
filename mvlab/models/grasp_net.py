"""Grasp autoencoder (paper III-D): depth view -> reconstruction, grasp maps and a representation.

Encoder: eight 3x3 convolutions, decoder: seven transposed convolutions; batch norm and ReLU
after every layer except the seventh transposed convolution, "same" padding so the outputs have
the input's size. The seventh transposed convolution has five output channels, one per head:
reconstructed depth (sigmoid), Q (sigmoid), cos 2phi and sin 2phi (tanh), W (sigmoid). So the
heads are channels of the last deconvolution and the decoder has exactly seven layers.
The flattened output of the eighth convolution is the object's depth representation.

``angle_bins`` K > 0 (off in the paper's network) replaces the Q, cos 2phi, sin 2phi and W heads
by a Q and a W map per closing-angle bin (bin k centred on ``bin_angles(K)[k]``, as the labeller
samples its candidate angles), 1 + 2K channels in all: a pixel where several closing angles hold
(both sides of a box) then keeps each, where averaged cos / sin maps give an angle between them
that holds for none. The output still offers the paper's four maps, collapsed from the bins:
Q the best bin's quality, the angle its centre, W its width.

``skip_connections`` (off in the paper's network) feeds the encoder's feature map of a
resolution into the first decoder layer working at that resolution (U-Net style, by
concatenation; the bottleneck's own resolution excluded), so the maps are not limited to what
the 8x8 bottleneck can place: a bottleneck cell spans 8x8 pixels (56 mm of a grasp view).

``down_input`` (off in the paper's network) gives every decoder layer world down in the view's
camera frame as three more (constant) input channels: views are in the object's PCA frame, which
says nothing of where gravity points, and whether a grasp holds depends on it (a closing axis
near vertical rarely lifts the object). The encoder does not see it, so the depth
representation stays a function of the view alone.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, NamedTuple

import torch
from torch import nn

ENCODER_LAYERS = 8
DECODER_LAYERS = 7
OUTPUT_CHANNELS = 5
DOWN_CHANNELS = 3


@dataclass(frozen=True)
class GraspNetConfig:
    """Architecture hyper-parameters; ``max_width_px`` is the width (pixels) that W = 1 means.

    Default: total stride 8 (a 64x64 view gives an 8x8x16 bottleneck, d = 1024). Stride-1 layers
    sit at low resolution because small stride-1 convolutions are the slow ones on CPU.
    """

    encoder_channels: tuple[int, ...] = (16, 16, 32, 32, 32, 32, 16, 16)
    encoder_strides: tuple[int, ...] = (1, 2, 2, 1, 2, 1, 1, 1)
    decoder_channels: tuple[int, ...] = (16, 32, 32, 32, 16, 16)
    decoder_strides: tuple[int, ...] = (1, 1, 1, 2, 1, 2, 2)
    max_width_px: float = 40.0
    skip_connections: bool = False
    angle_bins: int = 0
    down_input: bool = False

    def __post_init__(self) -> None:
        checks = [
            (len(self.encoder_channels) == ENCODER_LAYERS, "encoder_channels needs 8 entries"),
            (len(self.encoder_strides) == ENCODER_LAYERS, "encoder_strides needs 8 entries"),
            (len(self.decoder_channels) == DECODER_LAYERS - 1, "decoder_channels needs 6 entries"),
            (len(self.decoder_strides) == DECODER_LAYERS, "decoder_strides needs 7 entries"),
            (all(c > 0 for c in self.encoder_channels + self.decoder_channels), "channels > 0"),
            (all(s in (1, 2) for s in self.encoder_strides + self.decoder_strides), "strides 1|2"),
            (
                math.prod(self.encoder_strides) == math.prod(self.decoder_strides),
                "encoder and decoder total strides must match",
            ),
            (self.max_width_px > 0, "max_width_px must be positive"),
            (self.angle_bins >= 0, "angle_bins must be >= 0 (0: the paper's cos / sin heads)"),
        ]
        problems = [message for ok, message in checks if not ok]
        if problems:
            raise ValueError(f"GraspNetConfig: {'; '.join(problems)}")

    @property
    def output_channels(self) -> int:
        """Channels of the last deconvolution: reconstruction plus the grasp heads."""
        return OUTPUT_CHANNELS if self.angle_bins == 0 else 1 + 2 * self.angle_bins

    @property
    def total_stride(self) -> int:
        """Down-sampling factor of the encoder; input sides must be multiples of it."""
        return math.prod(self.encoder_strides)

    def skip_sources(self) -> tuple[int | None, ...]:
        """Per decoder layer, the encoder layer whose output it also takes (None: none)."""
        last_at: dict[int, int] = {}  # down-sampling factor -> last encoder layer there
        factor = 1
        for i, s in enumerate(self.encoder_strides):
            factor *= s
            last_at[factor] = i
        sources: list[int | None] = []
        factor, used = self.total_stride, {self.total_stride}
        for s in self.decoder_strides:
            take = self.skip_connections and factor in last_at and factor not in used
            sources.append(last_at[factor] if take else None)
            used.add(factor)
            factor //= s
        return tuple(sources)

    def widened(self, scale: float) -> GraspNetConfig:
        """The same network with every layer's channels times ``scale`` (rounded, at least 1),
        except the eighth convolution's, so the depth representation keeps its size d."""
        if not scale > 0:
            raise ValueError(f"GraspNetConfig.widened: scale must be > 0, got {scale}")

        def times(channels: tuple[int, ...]) -> tuple[int, ...]:
            return tuple(max(1, round(c * scale)) for c in channels)

        return replace(self, encoder_channels=(*times(self.encoder_channels[:-1]),
                                               self.encoder_channels[-1]),
                       decoder_channels=times(self.decoder_channels))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (lists, numbers) for checkpoints and configs."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> GraspNetConfig:
        """Config from a plain dict; unknown keys are an error, missing keys take defaults."""
        names = {f.name for f in fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise ValueError(f"GraspNetConfig: unknown settings {sorted(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def bin_angles(bins: int) -> torch.Tensor:
    """Centres (K,) radians of ``bins`` closing-angle bins over [-pi/2, pi/2)."""
    return -math.pi / 2 + math.pi * torch.arange(bins, dtype=torch.float32) / bins


class GraspNetOutput(NamedTuple):
    """Network outputs, each (N, 1, H, W); with angle bins also bin_quality and bin_width
    (N, K, H, W), from which quality, cos2, sin2 and width are collapsed."""

    reconstruction: torch.Tensor
    quality: torch.Tensor
    cos2: torch.Tensor
    sin2: torch.Tensor
    width: torch.Tensor
    bin_quality: torch.Tensor | None = None
    bin_width: torch.Tensor | None = None

    def maps(self) -> torch.Tensor:
        """Grasp maps stacked as (N, 4, H, W) in the order Q, cos, sin, W."""
        return torch.cat([self.quality, self.cos2, self.sin2, self.width], dim=1)


def _conv(c_in: int, c_out: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


def _deconv(c_in: int, c_out: int, stride: int) -> nn.ConvTranspose2d:
    """Transposed convolution that keeps (stride 1) or doubles (stride 2) the size exactly."""
    kernel = 4 if stride == 2 else 3
    return nn.ConvTranspose2d(c_in, c_out, kernel, stride=stride, padding=1)


class GraspNet(nn.Module):
    """Grasp autoencoder over (N, 1, H, W) normalised depth views (0 = empty, nearer = larger)."""

    def __init__(self, config: GraspNetConfig | None = None) -> None:
        super().__init__()
        self.config = config or GraspNetConfig()
        cfg = self.config
        encoder_in = (1, *cfg.encoder_channels[:-1])
        self.encoder = nn.Sequential(
            *(
                _conv(c_in, c_out, s)
                for c_in, c_out, s in zip(
                    encoder_in, cfg.encoder_channels, cfg.encoder_strides, strict=True
                )
            )
        )
        self._skips = cfg.skip_sources()
        decoder_in = tuple(
            c + (0 if src is None else cfg.encoder_channels[src])
            + (DOWN_CHANNELS if cfg.down_input else 0)
            for c, src in zip((cfg.encoder_channels[-1], *cfg.decoder_channels), self._skips,
                              strict=True))
        decoder_out = (*cfg.decoder_channels, cfg.output_channels)
        layers: list[nn.Module] = []
        for i, (c_in, c_out, s) in enumerate(
            zip(decoder_in, decoder_out, cfg.decoder_strides, strict=True)
        ):
            layers.append(_deconv(c_in, c_out, s))
            if i < DECODER_LAYERS - 1:
                layers += [nn.BatchNorm2d(c_out), nn.ReLU(inplace=True)]
        self.decoder = nn.Sequential(*layers)
        if cfg.angle_bins:  # bin qualities start near the background's 0 (a prior of 1 %)
            with torch.no_grad():
                layers[-1].bias[1 : 1 + cfg.angle_bins] = math.log(0.01 / 0.99)
        # decoder modules per layer (the deconvolution, then its batch norm and ReLU if any)
        self._decoder_layers: list[list[int]] = []
        for index, module in enumerate(self.decoder):
            if isinstance(module, nn.ConvTranspose2d):
                self._decoder_layers.append([])
            self._decoder_layers[-1].append(index)

    def _check_input(self, x: torch.Tensor) -> None:
        stride = self.config.total_stride
        if x.ndim != 4 or x.shape[1] != 1:
            raise ValueError(f"GraspNet expects (N, 1, H, W) depth views, got {tuple(x.shape)}")
        if x.shape[2] % stride or x.shape[3] % stride:
            raise ValueError(
                f"GraspNet input sides must be multiples of {stride} pixels, got "
                f"{x.shape[2]}x{x.shape[3]}"
            )

    def bottleneck(self, x: torch.Tensor) -> torch.Tensor:
        """Output of the eighth convolution, (N, C, H / stride, W / stride)."""
        self._check_input(x)
        return self.encoder(x)

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """Depth representation of each view: the flattened bottleneck, (N, d)."""
        return self.bottleneck(x).flatten(1)

    def representation_size(self, height: int, width: int) -> int:
        """d of ``encode`` for (height, width) pixel inputs."""
        stride = self.config.total_stride
        return self.config.encoder_channels[-1] * (height // stride) * (width // stride)

    def _decode(self, x: torch.Tensor, down: torch.Tensor | None) -> torch.Tensor:
        self._check_input(x)
        features = []
        for layer in self.encoder:
            x = layer(x)
            features.append(x)
        for source, indices in zip(self._skips, self._decoder_layers, strict=True):
            if source is not None:
                x = torch.cat([x, features[source]], dim=1)
            if down is not None:
                x = torch.cat([x, down[:, :, None, None].expand(-1, -1, *x.shape[2:])], dim=1)
            for i in indices:
                x = self.decoder[i](x)
        return x

    def _check_down(self, x: torch.Tensor, down: torch.Tensor | None) -> torch.Tensor | None:
        if not self.config.down_input:
            return None
        if down is None:
            raise ValueError("this grasp network takes world down in each view's camera frame "
                             "(GraspNetConfig.down_input): pass down (N, 3)")
        if tuple(down.shape) != (x.shape[0], DOWN_CHANNELS):
            raise ValueError(f"down must be (N, 3) for {x.shape[0]} views, got "
                             f"{tuple(down.shape)}")
        return down.to(x.dtype)

    def forward(self, x: torch.Tensor, down: torch.Tensor | None = None) -> GraspNetOutput:
        """Outputs of (N, 1, H, W) views; ``down`` (N, 3) world down in each view's camera
        frame, read only by a ``down_input`` network (which needs it)."""
        raw = self._decode(x, self._check_down(x, down))
        bins = self.config.angle_bins
        if bins:
            bin_quality = torch.sigmoid(raw[:, 1 : 1 + bins])
            bin_width = torch.sigmoid(raw[:, 1 + bins :])
            quality, best = bin_quality.max(dim=1, keepdim=True)
            angle = bin_angles(bins).to(raw.device)[best]
            return GraspNetOutput(
                reconstruction=torch.sigmoid(raw[:, 0:1]), quality=quality,
                cos2=torch.cos(2 * angle), sin2=torch.sin(2 * angle),
                width=bin_width.gather(1, best), bin_quality=bin_quality, bin_width=bin_width)
        return GraspNetOutput(
            reconstruction=torch.sigmoid(raw[:, 0:1]),
            quality=torch.sigmoid(raw[:, 1:2]),
            cos2=torch.tanh(raw[:, 2:3]),
            sin2=torch.tanh(raw[:, 3:4]),
            width=torch.sigmoid(raw[:, 4:5]),
        )


def build_grasp_net(config: GraspNetConfig | None = None, seed: int = 0) -> GraspNet:
    """A freshly initialised network whose weights depend only on ``seed``."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return GraspNet(config)
