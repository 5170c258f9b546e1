"""The change term: the squared error on the change of the image cost's descriptor a drag
makes, φ(o_{t+1}) - φ(o_t), over the change's own mean square (1 = no better than predicting
no change), averaged over what predicts it: the change head's output (`head` > 0, an MLP on
(z_t, a_t)), and with the metric term's descriptor head h both the prediction's
h(f(z_t, a)) - h(z_t) and the encoded next frame's h(z_{t+1}) - h(z_t). The metric term fits
whole descriptors, whose spread across the data dwarfs what one drag changes, so it predicts
changes poorly; through h and the 8-number f(z, a) the change stayed hard to learn, so the change
head reads (z_t, a) directly.

The latents are detached: the term trains the heads and the forward model, not the encoder.
From scratch its gradient into the encoder kept InfoNCE from starting, and with the encoder
frozen the head ranks drags as well as with it trained. The evidence: docs/training.md, "The
change head".
"""

from __future__ import annotations


import torch
from torch import Tensor, nn

from ropelab.config.terms import ChangeConfig
from ropelab.models.terms.base import Host, Step, Term, weight_of
from ropelab.models.terms.metric import METRIC_EPS
from ropelab.task import ACTION_DIM
from ropelab.utils.errors import UserError


class Change(Term):
    """The change term and its head (the module `change_head`)."""

    adds = ("change",)
    cfg: ChangeConfig

    def __init__(self, cfg: ChangeConfig, model: Host) -> None:
        super().__init__(cfg, model)
        self.weight = weight_of(cfg, "change")
        if cfg.head < 0:
            raise UserError(f"model.terms.change.head (a width) must be >= 0, got {cfg.head}")
        self.image_cost, self.model, self.head = cfg.cost, model, None
        descriptor = model.descriptor_of(cfg.cost)  # the metric term's, if both
        if cfg.head:
            d, width = descriptor.length, cfg.head
            self.head = nn.Sequential(
                nn.Linear(model.cfg.z_dim + ACTION_DIM, width), nn.LeakyReLU(),
                nn.Linear(width, width), nn.LeakyReLU(),
                nn.Linear(width, d))
            model.add_module("change_head", self.head)
        self.predicts_change = self.head is not None

    def check(self, parts: list[Term], model: Host) -> None:
        """Without a head, the descriptor head (metric mode descriptor) predicts the change."""
        self.descriptor_heads = [p for p in parts if p is not self and p.predicts_change]
        if self.head is None and not self.descriptor_heads:
            raise UserError("the change term (change_weight) needs a head (change_head) or "
                            "the metric term in descriptor mode (metric_mode=descriptor): what "
                            "predicts the descriptor change it regresses")

    def change(self, latent: Tensor, action: Tensor, predicted: Tensor) -> Tensor:
        """The change head's output for latents (B, z_dim) and drags (B, 4), in float32 with
        autocast off, as the forward model runs."""
        with torch.autocast(latent.device.type, enabled=False):
            return self.head(torch.cat((latent.float(), action.float()), dim=-1))

    def loss(self, step: Step) -> tuple[Tensor, dict[str, Tensor]]:
        enc, model, target = step.enc, step.model, step.targets()
        z_t, z_next = enc.state_of_rows(enc.z_t).detach(), enc.z_next.detach()
        true = target[enc.frame_next] - target[enc.state_of_rows(enc.frame_t)]
        errors = []
        if self.head is not None:
            errors.append((self.change(z_t, enc.action, z_t) - true).pow(2).mean())
        if self.descriptor_heads:
            h_now = model.cost_features(z_t)
            errors.append((model.cost_features(model.predict(z_t, enc.action)) - h_now
                           - true).pow(2).mean())
            errors.append((model.cost_features(z_next) - h_now - true).pow(2).mean())
        change = sum(errors) / len(errors) / true.pow(2).mean().clamp_min(METRIC_EPS)
        return self.weight * change, {"change": change}
