"""What every part of the contrastive model implements, and what it is handed.

A part (`Term`) is built with its settings and the model, adds its modules to the model under
names of its own (so checkpoints name them as the part does), and takes part through hooks
with no-op defaults: a loss term returns its weighted value and the metrics it adds from
`loss`; a source of negatives adds frames to the model's encoder call (`extra_frames`) or
reads its own batches (`data_kind`, `encode`); a head may be the planning cost's (`cost_head`)
or predict the descriptor change the anchored cost adds (`predicts_change`); a perception part
(`perceives`) sees the rope mask in a frame (`segment`), and the model's descriptor of a frame
is then the image cost's descriptor of that mask; a goal critic plans with a cost of its own
(`critic_cost`).

Privileged training: where a part asks for the field `mask` (the segmenter, true_masks), the
encoded batch carries the simulator's rope masks of its frames (`Encoded.masks`, from a data
set collected with `data.masks`), and every descriptor target is then computed on those true
masks (`Step.targets`), never on the colour threshold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Protocol

import numpy as np
import torch
from torch import Tensor, nn

from ropelab.config import SimConfig
from ropelab.config.methods import ContrastiveConfig
from ropelab.config.terms import TermConfig
from ropelab.models.base import WorldModel
from ropelab.task import IMAGE_COSTS
from ropelab.utils.errors import UserError

class Host(Protocol):
    """What a part may use of the model it belongs to (`ContrastiveModel` is the one host).
    Parts name this protocol rather than the model's class, so the model imports its parts
    and no part imports the model."""

    cfg: ContrastiveConfig
    descriptor: Descriptor | None
    metric_log_scale: nn.Parameter

    def add_module(self, name: str, module: nn.Module | None) -> None: ...
    def register_parameter(self, name: str, param: nn.Parameter | None) -> None: ...
    def descriptor_of(self, cost: str) -> Descriptor: ...
    def encode(self, obs_uint8: Tensor) -> Tensor: ...
    def predict(self, latent: Tensor, action: Tensor) -> Tensor: ...
    def project(self, latent: Tensor) -> Tensor: ...
    def cost_features(self, latent: Tensor) -> Tensor: ...
    def head_targets(self, images: Tensor) -> Tensor: ...
    def predicted_change(self, latent: Tensor, action: Tensor, predicted: Tensor) -> Tensor: ...


@dataclass
class Encoded:
    """One batch, encoded: the states, the transitions' rows and what the loss compares."""

    z_t: Tensor  # (S, D) the states' latents (S = B, or B T for sequences)
    z_next: Tensor  # (R, D) each row's positive (R rows = transitions)
    action: Tensor  # (R, 4)
    frame_t: Tensor  # (S,) frame ids of the states
    frame_next: Tensor  # (R,) frame ids of the positives
    row_state: Tensor | None  # (R,) index into z_t of each row's state; None: row r is state r
    z_frames: Tensor  # (N, D) every distinct frame encoded (the metric term's pairs)
    images: Tensor  # (N, H, W, 3) uint8, those frames
    negatives: list[tuple[Tensor, Tensor]]  # extra local candidates (C, D) and masks (R, C)
    masks: Tensor | None = None  # (N, H, W) bool: true masks of `images`, where a part asks

    def state_of_rows(self, per_state: Tensor) -> Tensor:
        """A per-state tensor (S, ...) repeated for each row (R, ...)."""
        return per_state if self.row_state is None else per_state[self.row_state]


@dataclass
class Step:
    """What a loss term reads in one training step: the model, the encoded batch, the forward
    model's predictions of the rows' next latents, and the image cost's targets (computed on
    the CPU once a step, by the first term that asks): of the batch's true rope masks where
    the model reads them (privileged training), else `model.head_targets` of its frames."""

    model: Host
    enc: Encoded
    z_pred: Tensor  # (R, D) f(z_t, a_t)
    _targets: Tensor | None = field(default=None, repr=False)

    def targets(self) -> Tensor:
        """The descriptor targets (N, D) of every encoded frame: of its true mask, or
        `model.head_targets` of the frame."""
        if self._targets is None:
            if self.enc.masks is not None and self.model.descriptor is not None:
                self._targets = self.model.descriptor.mask_targets(self.enc.masks)
            else:
                self._targets = self.model.head_targets(self.enc.images)
        return self._targets


class Descriptor:
    """The descriptor φ of an image cost (task.IMAGE_COSTS), whose squared distance is the
    cost: what the metric, change and anchored parts regress or carry."""

    def __init__(self, cost: str) -> None:
        entry = IMAGE_COSTS.get(cost)
        if entry.meta.get("descriptor") is None:
            raise UserError(f"image cost {cost!r} has no descriptor (it is not a Euclidean "
                            "image cost); use e.g. sw or blur4")
        self.cost, self._phi = cost, entry.descriptor
        self._phi_masks = entry.meta.get("mask_descriptor")  # φ of bool masks, if it has one
        size = SimConfig().image_size
        self.length = self._phi(np.zeros((1, size, size, 3), np.uint8)).shape[1]  # D

    @torch.no_grad()
    def raw(self, images: Tensor) -> Tensor:
        """φ for uint8 frames (N, H, W, 3), float32 on their device, computed on the CPU from
        the images alone."""
        return torch.from_numpy(self._phi(images.cpu().numpy())).float().to(images.device)

    @torch.no_grad()
    def raw_of_masks(self, masks: Tensor) -> Tensor:
        """φ of bool rope masks (N, H, W) instead of the frames' threshold masks, float32 on
        their device; UserError for a cost that does not read the image through a mask."""
        if self._phi_masks is None:
            raise UserError(f"image cost {self.cost!r} is not computed from a rope mask, so "
                            "neither true nor learned masks can stand in for it; use sw or "
                            "blur4")
        phi = self._phi_masks(masks.cpu().numpy().astype(bool))
        return torch.from_numpy(phi).float().to(masks.device)

    def targets(self, images: Tensor) -> Tensor:
        """φ √D per entry (for sw the projections' quantiles in image units), so that the
        squared distance of two targets is the cost (sw: sliced Wasserstein)."""
        phi = self.raw(images)
        return phi * math.sqrt(phi.shape[1])

    def mask_targets(self, masks: Tensor) -> Tensor:
        """`targets` computed on bool rope masks (N, H, W)."""
        phi = self.raw_of_masks(masks)
        return phi * math.sqrt(phi.shape[1])


class Term:
    """One part of the contrastive model; see the module docstring for the hooks."""

    needs: ClassVar[tuple[str, ...]] = ()  # batch fields its hooks read
    adds: ClassVar[tuple[str, ...]] = ()  # the metrics its `loss` adds
    data_kind: ClassVar[str | None] = None  # batches it reads itself (then it has `encode`)
    trains_latent: bool = False  # its gradient reaches the encoder or the forward model
    predicts_change: bool = False  # `change` predicts the image cost's descriptor change
    perceives: ClassVar[bool] = False  # `segment` gives the rope mask the descriptor reads
    image_cost: str | None = None  # the image cost whose descriptor it regresses

    def __init__(self, cfg: TermConfig, model: Host) -> None:
        self.cfg = cfg

    def check(self, parts: list[Term], model: Host) -> None:
        """UserError for a combination of parts or settings it cannot train with."""

    def loss(self, step: Step) -> tuple[Tensor | None, dict[str, Tensor]]:
        """Its weighted contribution to the loss (None: none) and the metrics it adds."""
        return None, {}

    def extra_frames(self, batch: dict[str, Tensor]) -> Tensor | None:
        """uint8 frames (C, H, W, 3) encoded with a transition batch's (one encoder call)."""
        return None

    def negatives(self, z_extra: Tensor, rows: int) -> tuple[Tensor, Tensor]:
        """Its extra frames' latents (C, D) as candidates, and their mask (rows, C)."""
        raise NotImplementedError

    def encode(self, model: Host, batch: dict[str, Tensor]) -> Encoded:
        """A batch of its own `data_kind`, encoded."""
        raise NotImplementedError

    def cost_head(self) -> nn.Module | None:
        """The head whose images of latents the planning cost compares, if it has one."""
        return None

    def change(self, latent: Tensor, action: Tensor, predicted: Tensor) -> Tensor:
        """The descriptor change (B, D) drags (B, 4) make from latents (B, z_dim), whose
        predicted next latents are `predicted`; float32 with autocast off."""
        raise NotImplementedError

    def segment(self, images: Tensor) -> Tensor:
        """A perception part's rope mask, bool (N, H, W), of uint8 frames (N, H, W, 3)."""
        raise NotImplementedError

    def critic_cost(self, model: Host) -> WorldModel | None:
        """The model planning with this part's goal critic (a WorldModel, `plan.critic_cost`),
        if it has one."""
        return None


def weight_of(cfg: TermConfig, name: str) -> float:
    """A loss term's weight, which must be > 0 (without the term, leave it out)."""
    weight = cfg.weight  # type: ignore[attr-defined]
    if weight <= 0:
        raise UserError(f"model.terms.{name}.weight must be > 0, got {weight} (to switch the "
                        "term off, leave it out of model.terms)")
    return weight
