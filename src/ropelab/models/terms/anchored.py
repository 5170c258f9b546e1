"""The anchored planning cost (`plan.anchor_cost`): the image cost's exact descriptor of the
observed frames plus the change a part predicts (the change head's, or the descriptor
head's)."""

from __future__ import annotations

import torch
from torch import Tensor

from ropelab.models.base import WorldModel
from ropelab.models.terms.base import Host


class AnchoredCost(WorldModel):
    """A contrastive model planning with its cost anchored at the observed frames.

    A latent is [z, c]: the model's z and c, the descriptor of the image cost (in
    head_targets' units). For an observed frame c is the exact φ of the frame, so the current
    and goal frames enter the cost exactly (the goal's cost is the image cost's); a prediction
    moves z under the model's dynamics and adds the change the model predicts to c
    (`ContrastiveModel.predicted_change`), so a candidate scores φ(o_t) + Δ̂(z_t, a) −
    φ(goal), and the cost compares c alone. Only the change a drag makes is left to learn:
    without the anchor, the descriptor head's error on the current and goal frames (15% of
    the descriptors' spread, quick) sets where the planner believes the goal is.
    """

    def __init__(self, model: Host) -> None:
        super().__init__(model.cfg)
        self.model = model
        self.z_dim = model.cfg.z_dim

    def encode(self, obs_uint8: Tensor) -> Tensor:
        """(B, 64, 64, 3) uint8 -> (B, z_dim + D): z and the frame's descriptor, float32."""
        z = self.model.encode(obs_uint8).float()
        return torch.cat((z, self.model.head_targets(obs_uint8).to(z.device)), dim=-1)

    def _split(self, latent: Tensor) -> tuple[Tensor, Tensor]:
        return latent[..., :self.z_dim], latent[..., self.z_dim:]

    def predict(self, latent: Tensor, action: Tensor) -> Tensor:
        """z one step on under the model's dynamics; c plus the change the drag makes."""
        z, c = self._split(latent)
        z_next = self.model.predict(z, action)
        change = self.model.predicted_change(z, action, z_next)
        return torch.cat((z_next, c.float() + change), dim=-1)

    def project(self, latent: Tensor) -> Tensor:
        """The model's projection of z; the descriptor unchanged."""
        z, c = self._split(latent)
        return torch.cat((self.model.project(z).float(), c.float()), dim=-1)

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        """Squared distance of the descriptors c of latents (B, ...) and a goal (1 or B)."""
        return (self._split(latent)[1].float() - self._split(goal)[1].float()).pow(2).sum(-1)
