"""Conv blocks shared by the pixel-predicting baselines, and the figure grid every method uses.

Design choices (each re-derived from CFM = wilson1yan/contrastive-forward-model, read not copied):
- Images enter these networks in [-1, 1] (`obs_to_signed`): CFM's data sets normalise every
  image with (x - 0.5) / 0.5 (cfm/dataset.py), so the baselines see what CFM's did, and
  zero-centred inputs suit convs without normalisation layers.
- `LatentDecoder` mirrors CFM's `Decoder` (cfm/models.py): a vector is read as a 1x1 map and
  four stride-2 transposed convs grow it 4 -> 8 -> 16 -> 32 -> 64, LeakyReLU(0.2), tanh output
  (targets are in [-1, 1]). About 1.7 M parameters at z_dim 8.
- `PixelForwardNet` mirrors CFM's `PixelForwardModel`: the 6-conv CFM encoder down to 4x4x256,
  transposed convs back up with additive skips at 8, 16 and 32 px (a U-Net, so the unchanged
  parts of the image need not pass the bottleneck), and the action injected *multiplicatively*
  at every decoder scale: a linear map of the action gives one gain per channel. We keep CFM's
  gating rather than tiling the action as input channels because (a) it is the baseline the paper
  reports, and (b) the action then modulates every scale, from where the rope is (4 px) to
  the fine edges (32 px), instead of having to survive six encoder convs.
- The PlaNet conv stacks (`PlanetEncoder`, `PlanetDecoder`) are the World Models / PlaNet ones
  that CFM's PlaNet baseline uses (cfm/baselines/planet_models.py): four stride-2 4x4 convs,
  32-64-128-256 channels, ReLU, flattened to a 1024-d embedding; the decoder reads a 1024-d
  vector as a 1x1 map and grows it with 5, 5, 6, 6 kernels to 64x64, with a linear output.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor, nn

from ropelab.models.base import obs_to_float
from ropelab.models.encoders import LEAKY_SLOPE
from ropelab.task import ACTION_DIM

FIGURE_COLUMNS = 8  # samples (or frames) per row of a method's training figure


def obs_to_signed(obs_uint8: Tensor) -> Tensor:
    """(B, 64, 64, 3) uint8 -> (B, 3, 64, 64) float in [-1, 1] (CFM's normalisation)."""
    return obs_to_float(obs_uint8).mul_(2.0).sub_(1.0)


def signed_to_uint8(x: Tensor) -> np.ndarray:
    """(B, 3, H, W) float in [-1, 1] -> (B, H, W, 3) uint8 numpy (clamped), for figures."""
    x = x.detach().float().clamp(-1.0, 1.0).add(1.0).mul(127.5).round()
    return x.to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()


def _act() -> nn.Module:
    return nn.LeakyReLU(LEAKY_SLOPE, inplace=True)


class LatentDecoder(nn.Module):
    """z (B, D) -> image (B, 3, 64, 64) in [-1, 1]; CFM's Decoder layout (see module doc)."""

    def __init__(self, z_dim: int) -> None:
        super().__init__()
        self.z_dim = z_dim
        self.net = nn.Sequential(
            nn.ConvTranspose2d(z_dim, 256, 4, 1),  # 1 -> 4 px
            _act(),
            nn.ConvTranspose2d(256, 256, 4, 2, 1),  # 4 -> 8
            _act(),
            nn.ConvTranspose2d(256, 128, 4, 2, 1),  # 8 -> 16
            _act(),
            nn.ConvTranspose2d(128, 64, 4, 2, 1),  # 16 -> 32
            _act(),
            nn.ConvTranspose2d(64, 3, 4, 2, 1),  # 32 -> 64
            nn.Tanh(),
        )

    def forward(self, z: Tensor) -> Tensor:
        return self.net(z.reshape(-1, self.z_dim, 1, 1))


class PixelForwardNet(nn.Module):
    """(image (B, 3, 64, 64) in [-1, 1], action (B, A)) -> predicted next image (B, 3, 64, 64).

    U-Net with per-scale multiplicative action gains (CFM's PixelForwardModel; module doc).
    The output is linear (not squashed), as in CFM: the MSE target is in [-1, 1]. One image
    (1, 3, 64, 64) with B actions gives B predictions: the action-free encoder runs once.
    """

    def __init__(self, action_dim: int = ACTION_DIM) -> None:
        super().__init__()
        conv = nn.Conv2d
        self.down = nn.ModuleList(
            [
                nn.Sequential(conv(3, 64, 3, 1, 1), _act(), conv(64, 64, 4, 2, 1), _act(),
                              conv(64, 64, 3, 1, 1), _act()),  # 64 -> 32 px, 64 ch
                nn.Sequential(conv(64, 128, 4, 2, 1), _act()),  # -> 16 px, 128 ch
                nn.Sequential(conv(128, 256, 4, 2, 1), _act()),  # -> 8 px, 256 ch
                nn.Sequential(conv(256, 256, 4, 2, 1), _act()),  # -> 4 px, 256 ch (bottleneck)
            ]
        )
        widths = [(256, 256), (256, 128), (128, 64), (64, 64)]  # 4->8, 8->16, 16->32, 32->64 px
        self.up = nn.ModuleList([nn.ConvTranspose2d(i, o, 4, 2, 1) for i, o in widths])
        self.gain = nn.ModuleList([nn.Linear(action_dim, o) for _, o in widths])
        self.act = _act()
        self.out = conv(64, 3, 3, 1, 1)

    def forward(self, image: Tensor, action: Tensor) -> Tensor:
        skips = []
        x = image
        for block in self.down:
            x = block(x)
            skips.append(x)
        skips = skips[:-1][::-1] + [None]  # 8, 16, 32 px skips; none at full resolution
        for up, gain, skip in zip(self.up, self.gain, skips):
            x = self.act(up(x) * gain(action)[:, :, None, None])
            if skip is not None:
                x = x + skip
        return self.out(x)


class PlanetEncoder(nn.Module):
    """image (B, 3, 64, 64) in [-1, 1] -> embedding (B, 1024) (PlaNet's conv encoder)."""

    embed_dim = 1024  # 256 channels x 2 x 2 px

    def __init__(self) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        for i, o in [(3, 32), (32, 64), (64, 128), (128, 256)]:  # 64 -> 31 -> 14 -> 6 -> 2 px
            layers += [nn.Conv2d(i, o, 4, 2), nn.ReLU(inplace=True)]
        self.net = nn.Sequential(*layers, nn.Flatten())

    def forward(self, image: Tensor) -> Tensor:
        return self.net(image)


class PlanetDecoder(nn.Module):
    """state (B, D) -> image (B, 3, 64, 64), linear output (PlaNet's observation model)."""

    def __init__(self, state_dim: int, embed_dim: int = 1024) -> None:
        super().__init__()
        self.embed_dim = embed_dim
        self.fc = nn.Linear(state_dim, embed_dim)  # no nonlinearity here (PlaNet)
        self.net = nn.Sequential(
            nn.ConvTranspose2d(embed_dim, 128, 5, 2),  # 1 -> 5 px
            nn.ReLU(inplace=True),
            nn.ConvTranspose2d(128, 64, 5, 2),  # 5 -> 13
            nn.ReLU(inplace=True),
            nn.ConvTranspose2d(64, 32, 6, 2),  # 13 -> 30
            nn.ReLU(inplace=True),
            nn.ConvTranspose2d(32, 3, 6, 2),  # 30 -> 64
        )

    def forward(self, state: Tensor) -> Tensor:
        return self.net(self.fc(state).reshape(-1, self.embed_dim, 1, 1))
