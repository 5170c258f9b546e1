"""Image encoders g(o) = z, built by name: the paper's residual `resnet` and CFM's six-conv `cfm`.

Both take float NCHW images in [0, 1] (from `models.base.obs_to_float`) and return (B, z_dim)
float32 latents. Inputs are mapped to [-1, 1] first, as CFM feeds its encoder. The final linear
layer always runs in float32, outside any autocast: the convolutions are where the time goes, and
an 8-number latent rounded to bf16 (8 mantissa bits) would blur the small distances that the
contrastive loss and the planner compare.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ropelab.utils.errors import UserError

LEAKY_SLOPE = 0.2  # LeakyReLU negative slope: CFM's encoder (cfm/models.py) uses 0.2

# Channels: stem, then the output of each DownBlock (ours: the paper gives only the stem's 64).
RESNET_WIDTHS = (64, 64, 128, 256, 256)

# The paper's per-layer kernel sizes (§4.3), in module order; `ResNetEncoder` reproduces it.
PAPER_KERNELS = (7, 3, 1, 3, 3, 3, 3, 1, 3, 3, 3, 3, 1, 3, 3, 3, 3, 1)


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters (what papers call the parameter count)."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)


def conv_kernel_sizes(module: nn.Module) -> list[int]:
    """Kernel size of every Conv2d in module-registration order (compare with PAPER_KERNELS)."""
    return [m.kernel_size[0] for m in module.modules() if isinstance(m, nn.Conv2d)]


class _LatentHead(nn.Module):
    """Flatten -> linear to z, in float32 even under autocast (see the module docstring)."""

    def __init__(self, in_features: int, z_dim: int) -> None:
        super().__init__()
        self.fc = nn.Linear(in_features, z_dim)

    def forward(self, h: Tensor) -> Tensor:
        with torch.autocast(h.device.type, enabled=False):
            return self.fc(h.float().flatten(1))


class BasicBlock(nn.Module):
    """Two 3x3 convs with an identity shortcut (the paper's RestNetBasicBlock); shape-preserving."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, 1, 1)
        self.conv2 = nn.Conv2d(channels, channels, 3, 1, 1)
        self.act = nn.LeakyReLU(LEAKY_SLOPE)

    def forward(self, x: Tensor) -> Tensor:
        return self.act(x + self.conv2(self.act(self.conv1(x))))


class DownBlock(nn.Module):
    """Strided 3x3 conv(s) with a strided 1x1 conv shortcut (the paper's RestNetDownBlock).

    Halves the resolution and maps `c_in` to `c_out` channels. `n_convs` is 2 (conv1 stride 2,
    conv2 stride 1) or 1 (the last block, see `ResNetEncoder`). Submodules are created in the
    order conv1, shortcut, conv2 so that the module order reads as the paper's list: 3, 1, 3.
    """

    def __init__(self, c_in: int, c_out: int, n_convs: int = 2) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, 2, 1)
        self.shortcut = nn.Conv2d(c_in, c_out, 1, 2, 0)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1) if n_convs == 2 else None
        self.act = nn.LeakyReLU(LEAKY_SLOPE)

    def forward(self, x: Tensor) -> Tensor:
        h = self.conv1(x)
        if self.conv2 is not None:
            h = self.conv2(self.act(h))
        return self.act(h + self.shortcut(x))


class ResNetEncoder(nn.Module):
    """The paper's encoder: 7x7 stem, max-pool, residual Down/Basic blocks, flatten, linear.

    Layers, with the paper's kernel list [7, 3,1,3, 3,3, 3,1,3, 3,3, 3,1,3, 3,3, 3,1] beside them
    (`conv_kernel_sizes(ResNetEncoder())` equals it, tested):

    ====  ==========================================  =============  ============
    list  layer                                       channels       resolution
    ====  ==========================================  =============  ============
    7     stem conv 7x7, stride 1, padding 3 (§3.3)   3 -> 64        64
    --    max-pool 3x3, stride 2 (ResNet's)           64             64 -> 32
    3,1,3 DownBlock (conv1, 1x1 shortcut, conv2)      64 -> 64       32 -> 16
    3,3   BasicBlock                                  64             16
    3,1,3 DownBlock                                   64 -> 128      16 -> 8
    3,3   BasicBlock                                  128            8
    3,1,3 DownBlock                                   128 -> 256     8 -> 4
    3,3   BasicBlock                                  256            4
    3,1   DownBlock with a single strided 3x3 conv    256 -> 256     4 -> 2
    --    flatten 256*2*2, linear to z                1024 -> z      --
    ====  ==========================================  =============  ============

    Why this reading: the 1s (1x1 shortcuts, docs/paper.md §3) sit at positions 2, 7, 12, 17, a
    period of 5 = one DownBlock (3, 1, 3) + one BasicBlock (3, 3), after the 7x7 stem. A 1 right
    after a 3 is a DownBlock listing conv1 then its shortcut then conv2. The list has 18 entries,
    so after three (Down, Basic) pairs only "3, 1" remain: a last DownBlock with one strided 3x3
    conv and its 1x1 shortcut. That reading also lands on the paper's size: 3,448,776 parameters
    at z_dim 8 (abstract: "3 million"; §3.3: 3.8 M), against ~11 M for ResNet-18.

    The paper names no normalisation layer, and none is used: BatchNorm would couple the samples
    of a batch, which are each other's InfoNCE negatives, and would behave differently in the
    planner's eval mode. Weights keep PyTorch's default init, as CFM's encoder does. (Tried: He
    init spreads the initial latents of rope images 10^3-10^4 times further apart, but with the
    cfm encoder it neither shortened the loss plateau at chance nor avoided spikes in a 120-step
    trial; the start is handled by the latent LayerNorm, `ContrastiveConfig.latent_norm`.)
    """

    def __init__(self, z_dim: int = 8) -> None:
        super().__init__()
        w0, w1, w2, w3, w4 = RESNET_WIDTHS
        self.stem = nn.Sequential(
            nn.Conv2d(3, w0, 7, 1, 3),  # §3.3: kernel 7, stride 1, padding 3, 64 channels
            nn.LeakyReLU(LEAKY_SLOPE),
            nn.MaxPool2d(3, 2, 1),
        )
        self.blocks = nn.Sequential(
            DownBlock(w0, w1), BasicBlock(w1),
            DownBlock(w1, w2), BasicBlock(w2),
            DownBlock(w2, w3), BasicBlock(w3),
            DownBlock(w3, w4, n_convs=1),
        )
        self.head = _LatentHead(w4 * 2 * 2, z_dim)  # 64 px / 2 (pool) / 2**4 (down blocks) = 2

    def forward(self, x: Tensor) -> Tensor:
        """(B, 3, 64, 64) float in [0, 1] -> (B, z_dim) float32."""
        return self.head(self.blocks(self.stem(x * 2.0 - 1.0)))


class CFMEncoder(nn.Module):
    """CFM's encoder (cfm/models.py `Encoder`): six convs with LeakyReLU(0.2), then a linear.

    Convs (kernel, stride, channels): (3, 1, 64), (4, 2, 64), (3, 1, 64), (4, 2, 128),
    (4, 2, 256), (4, 2, 256), all padding 1: 64 px -> 4 px; flatten 256*4*4 -> linear to z.
    """

    def __init__(self, z_dim: int = 8) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 3
        for kernel, stride, c_out in ((3, 1, 64), (4, 2, 64), (3, 1, 64), (4, 2, 128),
                                      (4, 2, 256), (4, 2, 256)):
            layers += [nn.Conv2d(c_in, c_out, kernel, stride, 1), nn.LeakyReLU(LEAKY_SLOPE)]
            c_in = c_out
        self.convs = nn.Sequential(*layers)
        self.head = _LatentHead(256 * 4 * 4, z_dim)

    def forward(self, x: Tensor) -> Tensor:
        """(B, 3, 64, 64) float in [0, 1] -> (B, z_dim) float32."""
        return self.head(self.convs(x * 2.0 - 1.0))


ENCODERS = {"resnet": ResNetEncoder, "cfm": CFMEncoder}


def build_encoder(name: str, z_dim: int = 8) -> nn.Module:
    """Build encoder `name` ("resnet" or "cfm") with a `z_dim`-dimensional output."""
    if name not in ENCODERS:  # a name users type (model.encoder)
        raise UserError(f"unknown encoder {name!r}; known: {', '.join(ENCODERS)}")
    return ENCODERS[name](z_dim)
