"""Autoencoder baseline: a conv autoencoder trained jointly with a latent forward model.

docs/paper.md §9 ("Autoencoder"); CFM's cfm/baselines/train_autoencoder.py is the reference
(read, not copied). Loss per transition (o_t, a_t, o_{t+1}):
    L = (mse(dec(z_t), o_t) + mse(dec(z_{t+1}), o_{t+1})) / 2
        + latent_loss_scale * mse(f(z_t, a_t), z_{t+1}),       z = enc(o)

Design choices and why:
- Encoder: CFM's six-conv encoder (`build_encoder("cfm", z_dim)`, or `AutoencoderConfig.encoder`
  when set), z_dim 8: the same encoder as the CFM method, so the comparison isolates the loss.
- Decoder: `conv.LatentDecoder`, CFM's Decoder layout, tanh output on [-1, 1] images.
- Forward model: `build_dynamics(cfg.dynamics, ...)`, the one the contrastive methods use
  (default `reparam_w_tanh`), again so that only the training signal differs. CFM's script
  defaults to `linear`; `model.dynamics=linear` reproduces that.
- Both frames are reconstructed (CFM reconstructs only o_t): o_{t+1} is encoded anyway for the
  latent target, and decoding it too doubles the decoder's training images at the cost of one
  decoder pass, and keeps the target code z_{t+1} as informative as z_t. The two terms are
  averaged, so reconstruction and latent prediction keep CFM's 1 : latent_loss_scale balance.
- No stop-gradient on the target z_{t+1}, as in CFM: the encoder is then also shaped to make
  the dynamics predictable. The collapse this invites (all z equal) is prevented by the
  reconstruction terms; the latent may still shrink in scale, which does not change which
  candidate is nearest the goal. We tried the stop-gradient (250 Adam steps on 16 real
  transitions): the latent scale and f then chased each other, the latent loss swinging
  between 1e-4 and 86, while without it training was smooth (latent loss / latent variance
  falling to ~0.7), so CFM's choice stays.
- The prediction f(z_t, a_t) is not decoded in the loss (CFM does not): the latent loss alone
  trains f; decoding it is left to the figure, to show what the model predicts.
- Losses are means over elements (CFM's F.mse_loss), computed in float32 under autocast.
  Beyond the paper, `rope_weight` > 0 weights the rope pixels of each reconstructed frame up
  (`losses.pixel_sq_error`, normalised per frame so the 1 : latent_loss_scale balance holds);
  0, the default, is CFM's plain MSE. The
  encoder's last linear layer and the (tiny) forward model run in float32 with autocast off, as
  in the contrastive methods: an 8-number latent rounded to bf16 would blur planning distances.
- Planning: latent = z (B, z_dim); predict = f; distance = squared L2 in the latent (CFM ranks
  by the L2 norm, the same order).
- Figure rows: o_t, dec(z_t), o_{t+1}, dec(f(z_t, a_t)).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from ropelab.config import AutoencoderConfig
from ropelab.models.base import WorldModel, obs_to_float
from ropelab.models.conv import (
    FIGURE_COLUMNS,
    LatentDecoder,
    signed_to_uint8,
)
from ropelab.models.dynamics import build_dynamics
from ropelab.models.encoders import build_encoder
from ropelab.models.losses import pixel_sq_error
from ropelab.task import ACTION_DIM
from ropelab.utils.images import image_grid


class Autoencoder(WorldModel):
    """Reconstruction + latent prediction; plans by squared L2 distance in the latent."""

    config_class = AutoencoderConfig

    def __init__(self, cfg: AutoencoderConfig) -> None:
        super().__init__(cfg)
        self.encoder = build_encoder(cfg.encoder or "cfm", cfg.z_dim)
        self.decoder = LatentDecoder(cfg.z_dim)
        self.dynamics = build_dynamics(cfg.dynamics, cfg.z_dim, ACTION_DIM, cfg.hidden)

    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        obs, next_obs = batch["obs"], batch["next_obs"]
        frames = torch.cat([obs, next_obs])
        z = self.encoder(obs_to_float(frames))  # one conv pass, 2B frames
        recon = pixel_sq_error(self.decoder(z), frames, self.cfg.rope_weight).mean()
        z_t, z_next = z.float().chunk(2)
        latent = F.mse_loss(self.predict(z_t, batch["action"]), z_next)
        loss = recon + self.cfg.latent_loss_scale * latent
        return loss, {"recon": recon.item(), "latent": latent.item()}

    def encode(self, obs_uint8: Tensor) -> Tensor:
        return self.encoder(obs_to_float(obs_uint8)).float()

    def predict(self, latent: Tensor, action: Tensor) -> Tensor:
        """f(z, a) in float32 with autocast off (module docstring)."""
        with torch.autocast(latent.device.type, enabled=False):
            return self.dynamics(latent.float(), action.float())

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        return (latent.float() - goal.float()).square().sum(-1)

    @torch.no_grad()
    def figure(self, batch: dict[str, Tensor]) -> np.ndarray:
        obs, action = batch["obs"][:FIGURE_COLUMNS], batch["action"][:FIGURE_COLUMNS]
        next_obs = batch["next_obs"][:FIGURE_COLUMNS]
        z = self.encode(obs)
        rows = [
            obs.cpu().numpy(),
            signed_to_uint8(self.decoder(z)),
            next_obs.cpu().numpy(),
            signed_to_uint8(self.decoder(self.predict(z, action))),
        ]
        return image_grid(rows)
