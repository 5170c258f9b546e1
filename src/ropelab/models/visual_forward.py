"""Visual forward model baseline: predict the next image from the image and the action.

docs/paper.md §9 ("Visual Forward Model"); CFM's cfm/baselines/train_visual_forward.py and
`PixelForwardModel` in cfm/models.py are the reference (read, not copied).

Design choices and why:
- Network: `conv.PixelForwardNet`, a U-Net with the action injected as per-channel gains at
  every decoder scale, CFM's layout (about 3.6 M parameters, like CFM's). See conv.py for why we
  keep CFM's multiplicative gating rather than tiling the action as input channels.
- Target: the next image itself, not the difference o_{t+1} - o_t: CFM's default
  (`learn_delta` off) and the version the paper's table reports.
- Loss: per-pixel MSE on images in [-1, 1] (CFM's), computed in float32 whatever the autocast
  dtype, so bf16 training does not round the loss. Beyond the paper, `rope_weight` > 0 weights
  the rope pixels of the target image up (`losses.pixel_sq_error`; 0, the default, is CFM's).
- Planning: the "latent" is the image (float (B, 3, 64, 64) in [-1, 1]); `predict` is the
  network, and `predict_shared` the same network on the one current image, whose action-free
  encoder then runs once for all K candidates; `distance` is the per-sample pixel MSE to the
  goal image. CFM ranks candidates by the L2 norm of the same difference
  (cfm/evaluate_planning.py), which orders them identically. `cost` = an image cost name
  (task.IMAGE_COSTS) scores the predicted images with it instead: a model that predicts
  images can plan with any cost of images, so the cost and the dynamics can be compared
  separately (docs/results.md, "planning").
- Figure: rows o_t, true o_{t+1}, predicted o_{t+1}, so a copy-the-input model (a common failure
  when the rope moves little) is visible at a glance.
- Settings: the loss's `rope_weight` and the planner's `cost` (the network is CFM's, fixed).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from ropelab.config import VisualForwardConfig
from ropelab.models.base import WorldModel
from ropelab.models.conv import (
    FIGURE_COLUMNS,
    PixelForwardNet,
    obs_to_signed,
    signed_to_uint8,
)
from ropelab.models.losses import pixel_sq_error
from ropelab.task import ACTION_DIM, IMAGE_COSTS
from ropelab.utils.images import image_grid


class VisualForward(WorldModel):
    """Next-image prediction; plans by pixel distance between predicted and goal images."""

    config_class = VisualForwardConfig

    def __init__(self, cfg: VisualForwardConfig) -> None:
        super().__init__(cfg)
        self.net = PixelForwardNet(ACTION_DIM)
        self.image_cost = IMAGE_COSTS.get(cfg.cost).obj if cfg.cost else None

    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        pred = self.net(obs_to_signed(batch["obs"]), batch["action"])
        loss = pixel_sq_error(pred, batch["next_obs"], self.cfg.rope_weight).mean()
        return loss, {"pixel_mse": loss.item()}

    def encode(self, obs_uint8: Tensor) -> Tensor:
        return obs_to_signed(obs_uint8)

    def predict(self, latent: Tensor, action: Tensor) -> Tensor:
        return self.net(latent, action)

    def predict_shared(self, latent: Tensor, action: Tensor) -> Tensor:
        # The U-Net's encoder and its first up-convolution do not see the action: run them on
        # the one image and let the action gains broadcast it to K rows (fewer FLOPs per step;
        # bench/bench_plan.py times the planning step).
        return self.net(latent, action)

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        if self.image_cost is None:
            return (latent.float() - goal.float()).square().mean(dim=(1, 2, 3))
        images, goals = signed_to_uint8(latent), signed_to_uint8(goal)
        if len(goals) == 1:
            d = self.image_cost(images, goals[0])
        else:  # one goal per row
            d = np.array([self.image_cost(images[i:i + 1], goals[i])[0]
                          for i in range(len(images))])
        return torch.as_tensor(d, dtype=torch.float32, device=latent.device)

    @torch.no_grad()
    def figure(self, batch: dict[str, Tensor]) -> np.ndarray:
        obs, action = batch["obs"][:FIGURE_COLUMNS], batch["action"][:FIGURE_COLUMNS]
        pred = self.predict(self.encode(obs), action)
        rows = [obs.cpu().numpy(), batch["next_obs"][:FIGURE_COLUMNS].cpu().numpy()]
        return image_grid(rows + [signed_to_uint8(pred)])
