"""PlaNet baseline: a recurrent state-space model (RSSM) trained on sequences, planned one step.

docs/paper.md §9 ("PlaNet"); Hafner et al., "Learning Latent Dynamics for Planning from Pixels"
(ICML 2019) for the RSSM; CFM's cfm/baselines/train_planet.py and planet_models.py for how the
CFM authors trained it on the rope data (read, not copied).

The model. Deterministic belief h_t (GRU) and stochastic state s_t (diagonal Gaussian):
    h_0 = 0,   h_t = GRU(h_{t-1}, relu(W [s_{t-1}, a_{t-1}]))              (t >= 1)
    prior      p(s_t | h_t)          = N(mu_p(h_t), sigma_p(h_t))
    posterior  q(s_t | h_t, o_t)     = N(mu_q(h_t, e(o_t)), sigma_q(h_t, e(o_t)))
    decoder    o_t ~ N(dec(h_t, s_t), I)
Loss per window (obs o_0..o_T, actions a_0..a_{T-1}), every frame t = 0..T:
    sum_pixels (dec(h_t, s_t) - o_t)^2  +  kl_scale * max(KL(q_t || p_t), free_nats)
averaged over batch and time, with s_t sampled from q_t (reparameterised).

Design choices and why:
- A true RSSM (deterministic + stochastic path), as the paper names PlaNet. CFM's own "PlaNet"
  script trains a purely stochastic SSM whose posterior sees only the image; the RSSM is the
  method Hafner et al. found necessary, so it is the fairer baseline.
- Sizes are PlaNet's and CFM's defaults: belief 200, state 30, hidden 200, 1024-d conv
  embedding, std floor 0.1. They are PlanetConfig's own fields, distinct from the contrastive
  methods' z_dim and hidden (CFM's latent size 8 and MLP width 64). 5.04 M params (conv
  encoder 0.69 M, RSSM 0.56 M, decoder 3.80 M); the embedding's 1024 is fixed by the conv
  stack (`PlanetEncoder`).
- Frame 0 has a posterior from the zero belief and a (learned, constant) prior p(s_0 | h_0 = 0),
  so every frame, the first included, is reconstructed and KL-regularised; this is also exactly
  the state `encode` computes for planning, so planning uses a state the loss trained.
- Reconstruction: squared error summed over pixels (a unit-variance Gaussian, as in PlaNet and
  CFM's script) on images in [-1, 1] (CFM's normalisation); free nats applied per frame and
  sample to the KL summed over state dimensions (PlaNet, CFM). No latent overshooting (off in
  CFM's script, and a one-step planner never rolls the prior further than one step).
- Under bf16 autocast only the convs (encoder, decoder: nearly all the compute) run in bf16. The
  RSSM (GRU and MLPs, cheap) runs in float32 with autocast off, so rounding cannot accumulate
  along the sequence or blur the planner's state distances; losses and the KL are float32.
- Planning uses means, never samples: `encode` = (h_0 = 0, mean of q(s_0 | 0, o)),
  `predict` = one prior step (h' = GRU(h, [s, a]), s' = mean of p(s' | h')), so the planner's
  scores are deterministic and a candidate is judged by the model's expected outcome.
- Distance: squared L2 between the predicted state (h', s') and the goal image's posterior state
  *under the same belief*, (h', mean of q(s | h', o_goal)), which reduces to the s part since the
  h parts are equal. We do not compare (h', s') with the goal's state encoded from the zero
  belief, (0, s_goal): the term ||h' - 0||^2 does not depend on the goal at all, yet it varies
  with the candidate action about as much as the goal term does (docs/benchmarks.md, "Figures
  behind code comments"), so it would steer the planner towards
  whatever keeps h' small; and s means different things under different beliefs. To evaluate the
  goal's posterior at h', the latent also carries the frame's 1024-d conv embedding:
  latent = concat(h, s, e) (B, 200 + 30 + 1024); `predict` passes e through unchanged; only
  the goal's e is read. distance(encode(x), encode(x)) = 0 exactly.
- Figure: one window per figure, columns = time: the true frames, the posterior reconstructions,
  and the one-step prior predictions decode(h_t, mean p(s_t | h_t)) that planning relies on.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ropelab.config import PlanetConfig
from ropelab.models.base import WorldModel
from ropelab.models.conv import (
    FIGURE_COLUMNS,
    PlanetDecoder,
    PlanetEncoder,
    obs_to_signed,
    signed_to_uint8,
)
from ropelab.models.losses import pixel_sq_error
from ropelab.task import ACTION_DIM
from ropelab.utils.images import image_grid


def _gaussian(params: Tensor, min_std: float) -> tuple[Tensor, Tensor]:
    """(B, 2S) network output -> mean, std (softplus + floor)."""
    mean, raw_std = params.chunk(2, dim=-1)
    return mean, F.softplus(raw_std) + min_std


def gaussian_kl(mq: Tensor, sq: Tensor, mp: Tensor, sp: Tensor) -> Tensor:
    """KL(N(mq, sq) || N(mp, sp)) for diagonal Gaussians, summed over the last dim."""
    var_ratio = (sq / sp).square()
    return 0.5 * (var_ratio + ((mq - mp) / sp).square() - 1.0 - var_ratio.log()).sum(-1)


class RSSM(nn.Module):
    """The transition, prior and posterior networks of PlaNet's RSSM (module docstring).

    Every method takes and returns float32 and runs with autocast off (module docstring).
    """

    def __init__(self, embed_dim: int, cfg: PlanetConfig) -> None:
        super().__init__()
        belief, state, hidden = cfg.belief_dim, cfg.state_dim, cfg.hidden_dim
        self.min_std = cfg.min_std
        self.state_action = nn.Linear(state + ACTION_DIM, belief)
        self.gru = nn.GRUCell(belief, belief)
        self.prior_net = nn.Sequential(
            nn.Linear(belief, hidden), nn.ReLU(), nn.Linear(hidden, 2 * state)
        )
        self.posterior_net = nn.Sequential(
            nn.Linear(belief + embed_dim, hidden),
            nn.ReLU(),
            nn.Linear(hidden, 2 * state),
        )

    def step(self, belief: Tensor, state: Tensor, action: Tensor) -> Tensor:
        """h' = GRU(h, relu(W [s, a]))."""
        with torch.autocast(belief.device.type, enabled=False):
            x = F.relu(self.state_action(torch.cat([state, action], -1).float()))
            return self.gru(x, belief.float())

    def prior(self, belief: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and std of p(s | h)."""
        with torch.autocast(belief.device.type, enabled=False):
            return _gaussian(self.prior_net(belief.float()), self.min_std)

    def posterior(self, belief: Tensor, embed: Tensor) -> tuple[Tensor, Tensor]:
        """Mean and std of q(s | h, e(o))."""
        with torch.autocast(belief.device.type, enabled=False):
            return _gaussian(self.posterior_net(torch.cat([belief, embed], -1).float()),
                             self.min_std)

    def posterior_shared(self, belief: Tensor, embed: Tensor) -> tuple[Tensor, Tensor]:
        """`posterior` for K beliefs (K, H) and embeddings (K, E) or ONE (1, E) shared by all.

        The planner's case is one goal embedding under every candidate's belief: the first
        layer is linear in [h, e], so W [h, e] = W_h h + W_e e, and a shared e costs one row
        instead of K (that layer's 1,224 x 200 multiply per candidate was about half the
        scoring cost, bench/bench_plan.py). Equal to `posterior` up to float32 rounding;
        training keeps `posterior`, so its results stay bit for bit those of the concat form.
        """
        with torch.autocast(belief.device.type, enabled=False):
            first, belief_dim = self.posterior_net[0], belief.shape[-1]
            w_h, w_e = first.weight.split([belief_dim, first.in_features - belief_dim], dim=1)
            x = F.linear(belief.float(), w_h) + F.linear(embed.float(), w_e, first.bias)
            return _gaussian(self.posterior_net[1:](x), self.min_std)


class PlaNet(WorldModel):
    """PlaNet's RSSM behind the WorldModel interface (see the module docstring)."""

    config_class = PlanetConfig
    data_kind = "sequence"

    def __init__(self, cfg: PlanetConfig) -> None:
        super().__init__(cfg)
        self.encoder = PlanetEncoder()
        self.embed_dim = PlanetEncoder.embed_dim
        self.rssm = RSSM(self.embed_dim, cfg)
        self.decoder = PlanetDecoder(cfg.belief_dim + cfg.state_dim, self.embed_dim)

    def sequence_length(self) -> int:
        """The training window length (PlanetConfig.sequence_length)."""
        return self.cfg.sequence_length

    # ---- filtering over a window ---------------------------------------------------------
    def _embed(self, obs: Tensor) -> Tensor:
        """(B, L, 64, 64, 3) uint8 -> (B, L, E) embeddings, all frames in one conv batch."""
        b, length = obs.shape[:2]
        return self.encoder(obs_to_signed(obs.flatten(0, 1))).reshape(b, length, -1)

    def _filter(self, embed: Tensor, action: Tensor, sample: bool) -> dict[str, Tensor]:
        """Run the posterior over frames 0..T; stacked (B, T+1, .) beliefs, states, dists."""
        b, length = embed.shape[:2]
        belief = embed.new_zeros(b, self.cfg.belief_dim, dtype=torch.float32)
        state = belief.new_zeros(b, self.cfg.state_dim)
        out: dict[str, list[Tensor]] = {k: [] for k in ("h", "s", "mp", "sp", "mq", "sq")}
        for t in range(length):
            if t > 0:
                belief = self.rssm.step(belief, state, action[:, t - 1])
            mp, sp = self.rssm.prior(belief)
            mq, sq = self.rssm.posterior(belief, embed[:, t])
            state = mq + sq * torch.randn_like(sq) if sample else mq
            for key, val in zip(out, (belief, state, mp, sp, mq, sq)):
                out[key].append(val)
        return {k: torch.stack(v, dim=1) for k, v in out.items()}

    def _decode(self, belief: Tensor, state: Tensor) -> Tensor:
        """(..., Dh), (..., Ds) -> (..., 3, 64, 64) predicted images in [-1, 1] units."""
        lead = belief.shape[:-1]
        image = self.decoder(torch.cat([belief, state], -1).flatten(0, len(lead) - 1))
        return image.reshape(*lead, *image.shape[1:])

    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        obs, action = batch["obs"], batch["action"]  # (B, T+1, 64, 64, 3), (B, T, 4)
        f = self._filter(self._embed(obs), action, sample=True)
        pred = self._decode(f["h"], f["s"]).flatten(0, 1)  # (B (T+1), 3, 64, 64)
        error = pixel_sq_error(pred, obs.flatten(0, 1), self.cfg.rope_weight)
        recon = error.sum((1, 2, 3)).mean()
        kl = gaussian_kl(f["mq"], f["sq"], f["mp"], f["sp"])  # (B, T+1)
        kl_loss = kl.clamp(min=self.cfg.free_nats).mean()
        loss = recon + self.cfg.kl_scale * kl_loss
        return loss, {"recon": recon.item(), "kl": kl.mean().item()}

    # ---- planning interface --------------------------------------------------------------
    def _split(self, latent: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        return latent.split([self.cfg.belief_dim, self.cfg.state_dim, self.embed_dim], dim=-1)

    def encode(self, obs_uint8: Tensor) -> Tensor:
        embed = self.encoder(obs_to_signed(obs_uint8)).float()
        belief = embed.new_zeros(embed.shape[0], self.cfg.belief_dim)
        state, _ = self.rssm.posterior(belief, embed)
        return torch.cat([belief, state, embed], dim=-1)

    def predict(self, latent: Tensor, action: Tensor) -> Tensor:
        belief, state, embed = self._split(latent.float())
        belief = self.rssm.step(belief, state, action)
        state, _ = self.rssm.prior(belief)
        return torch.cat([belief, state, embed], dim=-1)

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        belief, state, _ = self._split(latent.float())
        goal_embed = self._split(goal.float())[2]  # (1, E) for the planner's one goal, or (B, E)
        goal_state, _ = self.rssm.posterior_shared(belief, goal_embed)
        return (state - goal_state).square().sum(-1)

    @torch.no_grad()
    def figure(self, batch: dict[str, Tensor]) -> np.ndarray:
        obs = batch["obs"][:1, :FIGURE_COLUMNS]  # one window, up to 8 frames
        action = batch["action"][:1, : obs.shape[1] - 1]
        f = self._filter(self._embed(obs), action, sample=False)
        posterior = self._decode(f["h"], f["mq"])[0]
        prior = self._decode(f["h"], f["mp"])[0]
        rows = [obs[0].cpu().numpy(), signed_to_uint8(posterior), signed_to_uint8(prior)]
        return image_grid(rows)
