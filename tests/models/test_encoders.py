"""Encoders: the paper's ResNet layer list and size, CFM's six convs, shapes and precision."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from ropelab.models import build_encoder
from ropelab.models.base import obs_to_float
from ropelab.models.encoders import PAPER_KERNELS, conv_kernel_sizes, count_parameters
from ropelab.utils.errors import UserError

# CFM's encoder convs (cfm/models.py): (kernel, c_in, c_out); then linear 256*4*4 -> z.
CFM_CONVS = ((3, 3, 64), (4, 64, 64), (3, 64, 64), (4, 64, 128), (4, 128, 256), (4, 256, 256))


def _images(n: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (n, 64, 64, 3), dtype=torch.uint8, generator=g)


def test_resnet_follows_the_paper_kernel_list_and_size():
    enc = build_encoder("resnet")
    assert conv_kernel_sizes(enc) == list(PAPER_KERNELS)
    stem = next(m for m in enc.modules() if isinstance(m, nn.Conv2d))
    assert (stem.kernel_size, stem.stride, stem.padding, stem.out_channels) == (
        (7, 7), (1, 1), (3, 3), 64)  # §3.3
    assert any(isinstance(m, nn.MaxPool2d) for m in enc.modules())
    assert any(isinstance(m, nn.LeakyReLU) for m in enc.modules())
    n = count_parameters(enc)
    print(f"resnet encoder parameters (z_dim 8): {n:,}")
    assert 2_500_000 <= n <= 4_000_000  # abstract: 3 M; §3.3: 3.8 M


def test_cfm_encoder_matches_cfm_layer_list():
    enc = build_encoder("cfm")
    assert conv_kernel_sizes(enc) == [k for k, _, _ in CFM_CONVS]
    expected = sum(k * k * ci * co + co for k, ci, co in CFM_CONVS) + (256 * 16 * 8 + 8)
    assert count_parameters(enc) == expected
    print(f"cfm encoder parameters (z_dim 8): {expected:,}")


@pytest.mark.parametrize("name", ["resnet", "cfm"])
@pytest.mark.parametrize("z_dim", [8, 3])
def test_encoder_shapes_and_bf16_autocast(name, z_dim):
    torch.manual_seed(0)
    enc = build_encoder(name, z_dim=z_dim)
    x = obs_to_float(_images(3))  # channels_last float NCHW
    z = enc(x)
    assert z.shape == (3, z_dim) and z.dtype == torch.float32
    with torch.autocast("cpu", dtype=torch.bfloat16):
        zb = enc(x)
    assert zb.dtype == torch.float32  # the latent head runs in float32
    assert torch.isfinite(zb).all()
    # bf16 convs change the latent a little, not wholesale
    assert (zb - z).norm() <= 0.1 * z.norm() + 1e-6


def test_unknown_encoder_is_an_error():
    with pytest.raises(UserError, match="resnet"):  # users type it: model.encoder
        build_encoder("vgg")
