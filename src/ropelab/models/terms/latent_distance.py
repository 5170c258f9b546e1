"""The planning cost of a contrastive model: squared L2 between latents, or between their
images under the planning cost's head (a part's `cost_head`: the metric head), the cost it
learned."""

from __future__ import annotations

from torch import Tensor

from ropelab.models.terms.base import Host


def latent_distance(model: Host, latent: Tensor, goal: Tensor) -> Tensor:
    """Latents (B, D) against a goal (1, D) or (B, D) -> (B,) float32."""
    return (model.cost_features(latent) - model.cost_features(goal)).pow(2).sum(-1)
