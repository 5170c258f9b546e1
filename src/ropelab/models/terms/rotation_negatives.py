"""Rotation negatives: the first N rows' next frames, turned 20°-160° about the table centre,
as hard negatives of every row, for "which way" (docs/training.md, "Rotation negatives")."""

from __future__ import annotations


import torch
import torch.nn.functional as F
from torch import Tensor

from ropelab.config.terms import RotationNegativesConfig
from ropelab.models.terms.base import Host, Term
from ropelab.utils.errors import UserError

ROTATION_DEG = (20.0, 160.0)  # |angle| of a rotation negative: never near 0 or 180 degrees,
# where a straight rope would look like itself


class RotationNegatives(Term):
    """Adds the turned frames to a transition batch's encoder call."""

    needs = ("next_obs",)
    cfg: RotationNegativesConfig

    def __init__(self, cfg: RotationNegativesConfig, model: Host) -> None:
        super().__init__(cfg, model)
        if cfg.count <= 0:
            raise UserError(f"model.terms.rotation_negatives.count must be > 0, got "
                            f"{cfg.count} (for none, leave the term out)")
        if model.cfg.encode_once:
            raise UserError("rotation_negatives needs transition batches: set encode_once=false")

    def extra_frames(self, batch: dict[str, Tensor]) -> Tensor:
        next_obs = batch["next_obs"]
        n = min(self.cfg.count, next_obs.shape[0])
        return rotate_images(next_obs[:n], rotation_angles(n))

    def negatives(self, z_extra: Tensor, rows: int) -> tuple[Tensor, Tensor]:
        """Every turned frame is a negative of every row."""
        return z_extra, torch.ones(rows, len(z_extra), dtype=torch.bool, device=z_extra.device)


def rotation_angles(n: int) -> Tensor:
    """(n,) angles in degrees for rotation negatives, |angle| uniform in ROTATION_DEG with a
    random sign, drawn from torch's global generator (signs first, then magnitudes)."""
    sign = torch.where(torch.rand(n) < 0.5, -1.0, 1.0)
    low, high = ROTATION_DEG
    return sign * (low + (high - low) * torch.rand(n))


def rotate_images(images: Tensor, degrees: Tensor) -> Tensor:
    """uint8 (N, H, W, C) images turned about their centre by `degrees` (N,), counter-clockwise
    as seen in the image (the goals' convention), bilinear, border pixels replicated into the
    corners (the table's colour); uint8 of the same shape and device."""
    x = images.permute(0, 3, 1, 2).float()
    theta = torch.deg2rad(degrees.to(x.device, torch.float32))
    cos, sin = torch.cos(theta), torch.sin(theta)
    zero = torch.zeros_like(cos)
    # output pixel (x, y) (y down) reads the input at R(-theta) (x, y) in y-up terms
    affine = torch.stack((torch.stack((cos, -sin, zero), -1),
                          torch.stack((sin, cos, zero), -1)), 1)
    grid = F.affine_grid(affine, list(x.shape), align_corners=False)
    out = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    return out.round_().clamp_(0, 255).to(torch.uint8).permute(0, 2, 3, 1).contiguous()
