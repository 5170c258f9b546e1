"""The goal critic: a learned goal distance with no label anywhere (contrastive goal-conditioned
RL, Eysenbach et al. 2022, "Contrastive Learning as Goal-Conditioned RL"), and the planning
cost it gives (`plan.critic_cost`).

Two heads on the encoder's latent: φ(z_t, a_t) and ψ(z_g), whose inner product scores how
likely frame g follows drag a_t from frame o_t. Trained by InfoNCE on sequence batches
(`encode_once`): the positive of row (o_t, a_t) is the frame k steps later in the same window,
k in 1..T - t drawn with P(k) ∝ discount^(k-1), so the score estimates the log of the
discounted occupancy of g under the data's (random) drags, up to a function of g alone, which
no ranking of one frame's candidates sees. Geometric rather than uniform: the planner's last
steps need near futures told apart, and a uniform k weighs the far frames of a window as
much (discount 1.0 is uniform). The negatives are the other windows' positives; another row of
the same window is left out, since its positive is also a future of the row.

The InfoNCE is symmetric: each row's positive among the candidate goals, and each goal's row
among the candidate (o, a). The first alone pins the score only up to a term c(o, a) of the row
(its softmax over goals never sees it), and c decides which drag a planner takes toward a fixed
goal; the second pins it up to a term of the goal alone, which no ranking of drags sees.

`encoder_grad` of the critic's gradient reaches the encoder. At the default 0 the heads read
detached latents, so the encoder and the forward model train as without the critic; with the
encoder taking the critic's gradient both InfoNCE and the critic trained worse (the evidence:
docs/training.md, "The goal critic").
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ropelab.config.terms import CriticConfig
from ropelab.models.base import WorldModel
from ropelab.models.terms.base import Encoded, Host, Step, Term, weight_of
from ropelab.task import ACTION_DIM
from ropelab.utils.errors import UserError


def _mlp(inputs: int, width: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, width), nn.LeakyReLU(),
                         nn.Linear(width, width), nn.LeakyReLU(),
                         nn.Linear(width, out))


def scale_grad(x: Tensor, share: float) -> Tensor:
    """x in the forward pass; `share` of the gradient flows back into it."""
    if share == 1.0:  # exactly the identity: the graph stays the plain one
        return x
    return x.detach() + share * (x - x.detach()) if share else x.detach()


class Critic(Term):
    """The critic term and its heads (the modules `critic_phi`, `critic_psi`)."""

    needs = ("obs", "action")
    adds = ("critic", "critic_accuracy")
    cfg: CriticConfig

    def __init__(self, cfg: CriticConfig, model: Host) -> None:
        super().__init__(cfg, model)
        self.weight = weight_of(cfg, "critic")
        if not 0.0 < cfg.discount <= 1.0:
            raise UserError(f"model.terms.critic.discount must be in (0, 1], got {cfg.discount}")
        if not 0.0 <= cfg.encoder_grad <= 1.0:
            raise UserError("model.terms.critic.encoder_grad (a share) must be in [0, 1], got "
                            f"{cfg.encoder_grad}")
        if cfg.width <= 0 or cfg.dim <= 0:
            raise UserError("model.terms.critic.width and dim must be > 0")
        self.trains_latent = cfg.encoder_grad > 0
        z_dim = model.cfg.z_dim
        self.phi = _mlp(z_dim + ACTION_DIM, cfg.width, cfg.dim)
        self.psi = _mlp(z_dim, cfg.width, cfg.dim)
        model.add_module("critic_phi", self.phi)
        model.add_module("critic_psi", self.psi)

    def check(self, parts: list[Term], model: Host) -> None:
        """The positives are later frames of a window: sequence batches, read by the model."""
        if not model.cfg.encode_once or any(p.data_kind is not None for p in parts):
            raise UserError("the critic term reads whole windows: set model.encode_once=true "
                            "(and leave branch_negatives out)")

    # ---- the score ----------------------------------------------------------------------
    def query(self, latent: Tensor, action: Tensor) -> Tensor:
        """φ(z, a): (B, z_dim), (B, 4) -> (B, dim), float32 with autocast off."""
        with torch.autocast(latent.device.type, enabled=False):
            return self.phi(torch.cat((latent.float(), action.float()), dim=-1))

    def key(self, latent: Tensor) -> Tensor:
        """ψ(z_g): (B, z_dim) -> (B, dim), float32 with autocast off."""
        with torch.autocast(latent.device.type, enabled=False):
            return self.psi(latent.float())

    def critic_cost(self, model: Host) -> WorldModel:
        return CriticCost(model, self)

    # ---- training -----------------------------------------------------------------------
    def loss(self, step: Step) -> tuple[Tensor, dict[str, Tensor]]:
        enc = step.enc
        window, t, frames_left = window_positions(enc)
        k = future_steps(frames_left, self.cfg.discount)
        share = self.cfg.encoder_grad
        q = self.query(scale_grad(enc.z_t, share), enc.action)  # (R, dim)
        keys = self.key(scale_grad(enc.z_frames[enc.frame_t + k], share))  # (R, dim)
        logits = q @ keys.T  # (R, R): row r's score of every row's positive
        rows = torch.arange(len(q), device=q.device)
        others = window[:, None] == window[None, :]
        others[rows, rows] = False
        logits = logits.masked_fill(others, float("-inf"))  # symmetric: so is the mask
        own = logits[rows, rows]
        # goals given (o, a) (rows), and (o, a) given a goal (columns): see the docstring
        nce = ((torch.logsumexp(logits, dim=1) - own).mean()
               + (torch.logsumexp(logits, dim=0) - own).mean()) / 2
        with torch.no_grad():
            rival = logits.masked_fill(rows[:, None] == rows[None, :], float("-inf"))
            accuracy = ((own > rival.amax(dim=1)).float().mean()
                        + (own > rival.amax(dim=0)).float().mean()) / 2
        return self.weight * nce, {"critic": nce, "critic_accuracy": accuracy}


def window_positions(enc: Encoded) -> tuple[Tensor, Tensor, Tensor]:
    """Each row's window b, step t, and frames left after it (T - t) in a sequence batch:
    B windows of T + 1 frames, frame id b (T + 1) + t (`ContrastiveModel._encode_sequence`),
    B T rows."""
    if enc.row_state is not None:
        raise UserError("the critic term reads sequence batches (model.encode_once=true)")
    windows = len(enc.z_frames) - len(enc.z_t)  # B (T + 1) - B T
    frames = len(enc.z_frames) // windows  # T + 1
    window, t = enc.frame_t // frames, enc.frame_t % frames
    return window, t, frames - 1 - t


def future_steps(frames_left: Tensor, discount: float) -> Tensor:
    """k (R,) in 1..frames_left[r], P(k) ∝ discount^(k-1), from torch's global generator
    (which the trainer seeds with train.seed, as the rotation negatives' angles)."""
    steps = torch.arange(1, int(frames_left.max()) + 1, device=frames_left.device)
    weights = torch.tensor(discount, device=frames_left.device).pow(steps - 1.0)
    weights = weights[None, :].masked_fill(steps[None, :] > frames_left[:, None], 0.0)
    return torch.multinomial(weights, 1).squeeze(1) + 1


class CriticCost(WorldModel):
    """A contrastive model planning with its goal critic: a candidate drag a from the current
    frame o_t scores −φ(z_t, a)·ψ(z_goal), from the two images and its own drag only.

    A latent is [z, q, p]: the model's z, the query q = φ(z, a) of the drag that led to it (an
    observed frame's is the zero drag's, φ(z, 0): staying), and its key p = ψ(z) (the goal's
    is the one the cost reads). A prediction moves z under the model's dynamics and sets q to
    φ of the drag from the frame before it, so at horizon H a sequence scores its last drag
    from the predicted latent before it.
    """

    def __init__(self, model: Host, part: Critic) -> None:
        super().__init__(model.cfg)
        self.model, self.part = model, part
        self.z_dim, self.dim = model.cfg.z_dim, part.cfg.dim

    def encode(self, obs_uint8: Tensor) -> Tensor:
        """(B, 64, 64, 3) uint8 -> (B, z_dim + 2 dim): z, φ(z, 0) and ψ(z), float32."""
        z = self.model.encode(obs_uint8).float()
        stay = torch.zeros(len(z), ACTION_DIM, device=z.device)
        return torch.cat((z, self.part.query(z, stay), self.part.key(z)), dim=-1)

    def _split(self, latent: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        z, rest = latent[..., :self.z_dim], latent[..., self.z_dim:]
        return z, rest[..., :self.dim], rest[..., self.dim:]

    def predict(self, latent: Tensor, action: Tensor) -> Tensor:
        """z one step on under the model's dynamics; q = φ(z, a); the key kept."""
        z, _, key = self._split(latent)
        z_next = self.model.predict(z, action)
        return torch.cat((z_next.float(), self.part.query(z, action), key.float()), dim=-1)

    def project(self, latent: Tensor) -> Tensor:
        """The model's projection of z; the query and key unchanged."""
        z, q, key = self._split(latent)
        return torch.cat((self.model.project(z).float(), q.float(), key.float()), dim=-1)

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        """−q·ψ(z_goal) of latents (B, ...) against a goal (1 or B rows) -> (B,) float32."""
        return -(self._split(latent)[1].float() * self._split(goal)[2].float()).sum(-1)
