"""Latent forward models f(z_t, a_t) ~ z_{t+1}, built by name (CFM's three rope variants).

Semantics follow CFM's cfm/models.py (`TransitionSimple`, `TransitionParam`):
- `linear`: z' = A [z; a], one bias-free linear map.
- `mlp`: z' = MLP([z; a]), two hidden ReLU layers of width `hidden`.
- `reparam_w_tanh`: a state-dependent linear map. An MLP of [z; a] (two hidden ReLU layers)
  outputs z_dim * z_dim numbers; W = tanh(MLP([z; a])) / sqrt(z_dim), reshaped (z_dim, z_dim),
  and z' = W z. The action enters only through W. tanh bounds each entry, and the 1/sqrt(z_dim)
  keeps the rows of W at norm <= 1, so one step cannot blow the latent up.

All three take z (B, z_dim) and a (B, action_dim) and return (B, z_dim).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from ropelab.task import ACTION_DIM
from ropelab.utils.errors import UserError


def _mlp(n_in: int, hidden: int, n_out: int) -> nn.Sequential:
    """n_in -> hidden -> hidden -> n_out with ReLU between (CFM's widths: hidden 64)."""
    return nn.Sequential(
        nn.Linear(n_in, hidden), nn.ReLU(),
        nn.Linear(hidden, hidden), nn.ReLU(),
        nn.Linear(hidden, n_out),
    )


class LinearDynamics(nn.Module):
    """z' = A [z; a] (CFM `linear`: no bias)."""

    def __init__(self, z_dim: int, action_dim: int) -> None:
        super().__init__()
        self.map = nn.Linear(z_dim + action_dim, z_dim, bias=False)

    def forward(self, z: Tensor, a: Tensor) -> Tensor:
        return self.map(torch.cat((z, a), dim=-1))


class MLPDynamics(nn.Module):
    """z' = MLP([z; a]) (CFM `mlp`)."""

    def __init__(self, z_dim: int, action_dim: int, hidden: int) -> None:
        super().__init__()
        self.net = _mlp(z_dim + action_dim, hidden, z_dim)

    def forward(self, z: Tensor, a: Tensor) -> Tensor:
        return self.net(torch.cat((z, a), dim=-1))


class TanhLinearDynamics(nn.Module):
    """z' = W(z, a) z with W = tanh(MLP([z; a])) / sqrt(z_dim) (CFM `reparam_w_tanh`)."""

    def __init__(self, z_dim: int, action_dim: int, hidden: int) -> None:
        super().__init__()
        self.z_dim = z_dim
        self.net = _mlp(z_dim + action_dim, hidden, z_dim * z_dim)

    def forward(self, z: Tensor, a: Tensor) -> Tensor:
        B, D = z.shape
        W = torch.tanh(self.net(torch.cat((z, a), dim=-1))).view(B, D, D) / math.sqrt(D)
        return torch.bmm(W, z.unsqueeze(-1)).squeeze(-1)  # (B, D)


DYNAMICS = ("linear", "mlp", "reparam_w_tanh")


def build_dynamics(name: str, z_dim: int, action_dim: int = ACTION_DIM,
                   hidden: int = 64) -> nn.Module:
    """Build forward model `name` (one of DYNAMICS) mapping (z, a) to the next latent."""
    if name == "linear":
        return LinearDynamics(z_dim, action_dim)
    if name == "mlp":
        return MLPDynamics(z_dim, action_dim, hidden)
    if name == "reparam_w_tanh":
        return TanhLinearDynamics(z_dim, action_dim, hidden)
    raise UserError(f"unknown dynamics {name!r}; known: {', '.join(DYNAMICS)}")  # model.dynamics
