"""A contrastive method with an MLP encoder, from a package of its own (a ropelab plugin)."""

from dataclasses import dataclass

from torch import nn

from ropelab.models.contrastive import ContrastiveConfig, ContrastiveModel


@dataclass
class MLPContrastiveConfig(ContrastiveConfig):
    """The contrastive settings (z_dim, dynamics, negatives, ...) plus the MLP's own."""

    pooled_px: int = 16  # images are average-pooled to pooled_px x pooled_px first
    width: int = 256  # units of each of the two hidden layers


class MLPContrastive(ContrastiveModel):
    """ours' InfoNCE loss, latent dynamics and planner interface; an MLP as the encoder."""

    config_class = MLPContrastiveConfig

    def build_encoder(self) -> nn.Module:
        """(B, 3, 64, 64) floats in [0, 1] -> (B, z_dim) latents, like every encoder."""
        px, width = self.cfg.pooled_px, self.cfg.width
        return nn.Sequential(
            nn.AdaptiveAvgPool2d(px), nn.Flatten(),
            nn.Linear(3 * px * px, width), nn.ReLU(),
            nn.Linear(width, width), nn.ReLU(),
            nn.Linear(width, self.cfg.z_dim))
