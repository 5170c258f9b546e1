"""The one interface every method implements, and the image conversion they share.

The trainer calls only `loss` (and picks the data set view from `data_kind`); the planner calls
only `encode`, `predict`, `distance` (and the hook `predict_shared`). Optional hooks have no-op
defaults here, so neither the trainer nor the planner ever asks `hasattr`. A method's settings
are its `config_class`, a `MethodConfig` subclass the registry builds it with (`Cls(cfg)`, cfg
in `self.cfg`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch
from torch import Tensor, nn

from ropelab.config import MethodConfig
from ropelab.utils.errors import UserError


def obs_to_float(obs_uint8: Tensor, channels_last: bool = True) -> Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, H, W) float in [0, 1] (channels_last memory if asked).

    Conversion happens per batch inside the model so that data sets stay uint8 on disk and in RAM.
    """
    x = obs_uint8.permute(0, 3, 1, 2).float().div_(255.0)
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    return x


def repeat_rows(latent: Tensor, k: int) -> Tensor:
    """(1, ...) -> (K, ...) copies, keeping a channels-last layout (image latents of the visual
    forward model): converting it to NCHW costs its convolutions ~25% on CPU."""
    rows = latent.expand(k, *latent.shape[1:])
    channels_last = latent.dim() == 4 and not latent.is_contiguous() and \
        latent.is_contiguous(memory_format=torch.channels_last)
    return rows.contiguous(memory_format=torch.channels_last if channels_last
                           else torch.contiguous_format)


class WorldModel(nn.Module):
    """A learned model of the rope world that the MPC planner can use.

    Batches are dicts of tensors. "transition" batches: obs (B, 64, 64, 3) uint8, action (B, 4)
    float32, next_obs (B, 64, 64, 3) uint8. "sequence" batches: obs (B, T+1, 64, 64, 3) uint8,
    action (B, T, 4) float32.
    """

    config_class: ClassVar[type[MethodConfig]] = MethodConfig

    def __init__(self, cfg: MethodConfig) -> None:
        super().__init__()
        self.cfg = cfg

    @property
    def data_kind(self) -> str:
        """The batches `loss` reads: "transition" or "sequence" (T-step windows).

        A property, so that a method whose settings choose its batches (contrastive
        `encode_once`) says so from its config; a class attribute overrides it just as well.
        """
        return "transition"

    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """Scalar training loss and named float metrics (e.g. accuracy) for logging."""
        raise NotImplementedError

    def encode(self, obs_uint8: Tensor) -> Tensor:
        """(B, 64, 64, 3) uint8 images -> latent (B, ...)."""
        raise NotImplementedError

    def predict(self, latent: Tensor, action: Tensor) -> Tensor:
        """One step of the latent dynamics, batched: (B, ...) and (B, 4) -> (B, ...)."""
        raise NotImplementedError

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        """(B,) planning cost between latents and a goal latent (1 or B rows); smaller is closer."""
        raise NotImplementedError

    # ---- optional hooks (no-op defaults) -------------------------------------------------
    def predict_shared(self, latent: Tensor, action: Tensor) -> Tensor:
        """One step from ONE latent (1, ...) under K actions (K, 4) -> (K, ...): the planner's
        first step, where every candidate starts from the current image. By default the latent
        is repeated K times and `predict` runs; a model whose prediction starts with work that
        does not depend on the action overrides it to do that work once."""
        return self.predict(repeat_rows(latent, action.shape[0]), action)

    def sequence_length(self) -> int:
        """Window length T of "sequence" batches; only asked when `data_kind` is "sequence"."""
        raise NotImplementedError(f"{type(self).__name__} reads sequences: say how long")

    def figure(self, batch: dict[str, Tensor]) -> np.ndarray | None:
        """A uint8 (H, W, 3) image grid of what the model learned, written every epoch.

        None means the method has nothing to show (the trainer then writes no figure).
        """
        return None

    def project(self, latent: Tensor) -> Tensor:
        """A predicted latent mapped onto the set the encoder outputs; the planner applies it
        after every `predict` when `plan.project_predictions` is on. Identity by default."""
        return latent

    def anchored(self) -> WorldModel:
        """This model with its planning cost anchored at the observed frames
        (`plan.anchor_cost`): a model whose cost is a learned image of an image cost returns
        a model whose latents carry that cost's exact value for every observed frame, so that
        only a drag's change is predicted. Models without such a cost cannot."""
        raise UserError(f"plan.anchor_cost: {type(self).__name__} has no learned image cost to "
                        "anchor (use ours or cfm with the part model.terms.change with a "
                        "head, or model.terms.metric in mode descriptor)")

    def critic(self) -> WorldModel:
        """This model planning with a learned goal critic's score (`plan.critic_cost`): a
        model with one returns a model whose `distance` of a predicted candidate is that
        score. Models without a critic cannot."""
        raise UserError(f"plan.critic_cost: {type(self).__name__} has no goal critic (use ours "
                        "or cfm with the part model.terms.critic and model.encode_once=true)")

    def on_step(self, step: int) -> None:
        """Called by the trainer after every optimizer step (e.g. for schedules inside a model)."""
