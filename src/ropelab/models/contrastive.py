"""Contrastive forward models (docs/paper.md §3-5): `ours` (ResNet encoder) and `cfm` (CFM's).

The paper's model: an encoder g, a latent norm and a latent forward model f, trained jointly
with InfoNCE (`terms.info_nce`). Everything else is a part, `model.terms` (config.terms,
models/terms/): the metric, change and prediction terms, branch and rotation negatives, each
one module, built here in registration order and called through the hooks of `terms.Term`
only, so this class knows no part by name. `encode_once` (sequence batches, each frame encoded
once; a candidate that is the row's own current or positive frame is dropped by frame
identity) and `latent_norm` "layer" (on by default, not the paper's: a LayerNorm without
affine parameters fixes the latent scale; without it the loss sits at ln(K+1) and then
spikes, docs/training.md, "The contrastive start") are the model's own settings.

Planning: `encode` -> (B, z_dim), `predict` -> next latent, `distance` = the latent distance
(`terms.latent_distance`: squared L2, through a part's cost head if there is one).
`anchored()` (plan.anchor_cost) plans with the image cost's exact descriptor of the observed
frames plus the change a part predicts (`terms.anchored`); with a perception part (the
segmenter) that descriptor is of the rope mask the part sees (`head_targets`), and the true
masks of a data set collected with `data.masks` reach the parts only where one asks for them.
`critic()` (plan.critic_cost) plans with a goal critic's score (`terms.critic`).
The loss is computed in float32 whatever the autocast: encoders end in a float32 linear layer,
and the (tiny) forward model runs with autocast off.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from ropelab.config import ContrastiveConfig
from ropelab.models.base import WorldModel, obs_to_float
from ropelab.models.dynamics import build_dynamics
from ropelab.models.encoders import build_encoder
from ropelab.models.terms import part_class
from ropelab.models.terms.anchored import AnchoredCost
from ropelab.models.terms.base import Descriptor, Encoded, Step, Term
from ropelab.models.terms.latent_distance import latent_distance
from ropelab.task import ACTION_DIM
from ropelab.utils.errors import UserError

NEGATIVES = ("current", "next")
# Optional normalisation of the latent (`latent_norm`; not in the paper, see the docstring)
LATENT_NORMS = {"none": lambda d: torch.nn.Identity(),
                "batch": lambda d: torch.nn.BatchNorm1d(d, affine=False),
                "layer": lambda d: torch.nn.LayerNorm(d, elementwise_affine=False)}


class ContrastiveModel(WorldModel):
    """Encoder + latent forward model + InfoNCE, plus parts; see the module docstring."""

    config_class = ContrastiveConfig
    default_encoder = "resnet"  # subclasses choose theirs; ContrastiveConfig.encoder overrides

    def __init__(self, cfg: ContrastiveConfig) -> None:
        super().__init__(cfg)
        if cfg.negatives not in NEGATIVES:
            raise UserError(f"unknown negatives {cfg.negatives!r}: use current or next")
        if cfg.latent_norm not in LATENT_NORMS:
            raise UserError(f"unknown latent_norm {cfg.latent_norm!r}: use none, batch or layer")
        self.encoder = self.build_encoder()
        self.latent_norm = LATENT_NORMS[cfg.latent_norm](cfg.z_dim)
        self.dynamics = build_dynamics(cfg.dynamics, cfg.z_dim, ACTION_DIM, cfg.hidden)
        self.descriptor: Descriptor | None = None  # the image cost parts regress, if any
        # built after the model's own modules, in registration order: parameters, their
        # initialisation and checkpoints' tensors come in that order
        self.parts: dict[str, Term] = {}
        for name, term in cfg.terms.items():
            self.parts[name] = part_class(name)(term, self)
        parts = list(self.parts.values())
        for part in parts:
            part.check(parts, self)
        heads = [p for p in parts if p.cost_head() is not None]
        if len(heads) > 1:
            raise UserError("model.terms: more than one part has a planning cost head")
        self._cost_part = heads[0] if heads else None
        self._changer = next((p for p in reversed(parts) if p.predicts_change), None)
        readers = [p for p in parts if p.data_kind is not None]
        if len(readers) > 1:
            raise UserError("model.terms: more than one part reads batches of its own")
        self._reader = readers[0] if readers else None
        self._perceiver = next((p for p in parts if p.perceives), None)  # the segmenter
        self._needs = {k for p in parts for k in p.needs}
        # the true rope masks reach the parts only where one asks for them (privileged
        # training: the segmenter, true_masks); every other model trains as without them
        self._masks = "mask" in self._needs
        # with no part training the latent (info_nce weight 0), the encoder and the dynamics
        # stay as initialised and the loss builds no graph for them
        self._trains_latent = any(p.trains_latent for p in parts)

    def build_encoder(self) -> nn.Module:
        """g: float (B, 3, 64, 64) images in [0, 1] -> (B, z_dim) float32; a variant with an
        encoder of its own overrides this (docs/architecture.md has an MLP example)."""
        return build_encoder(self.cfg.encoder or self.default_encoder, self.cfg.z_dim)

    def descriptor_of(self, cost: str) -> Descriptor:
        """The descriptor of image cost `cost`, for a part that regresses it: one per model,
        so that every such part (and the anchored cost) means the same image cost."""
        if self.descriptor is None:
            self.descriptor = Descriptor(cost)
        elif self.descriptor.cost != cost:
            raise UserError(f"model.terms: the parts regress two image costs, "
                            f"{self.descriptor.cost} and {cost}: give them the same cost")
        return self.descriptor

    @property
    def data_kind(self) -> str:
        """Sequence batches with encode_once (whole windows, each frame encoded once), or the
        batches a part reads (branch_negatives: same-state drags, collected with
        --branches)."""
        if self._reader is not None:
            return self._reader.data_kind
        return "sequence" if self.cfg.encode_once else "transition"

    def sequence_length(self) -> int:
        """The window length encode_once reads (ContrastiveConfig.sequence_length)."""
        return self.cfg.sequence_length

    # ---- planner interface ------------------------------------------------------------
    def encode(self, obs_uint8: Tensor) -> Tensor:
        """(B, 64, 64, 3) uint8 -> (B, z_dim) float32."""
        return self.latent_norm(self.encoder(obs_to_float(obs_uint8)))

    def predict(self, latent: Tensor, action: Tensor) -> Tensor:
        """(B, z_dim), (B, 4) -> (B, z_dim), in float32 with autocast off."""
        with torch.autocast(latent.device.type, enabled=False):
            return self.dynamics(latent.float(), action.float())

    def project(self, latent: Tensor) -> Tensor:
        """With latent_norm=layer every encoded latent has zero mean and unit variance over its
        entries (squared norm z_dim), and InfoNCE with squared-L2 scores never sees the norm of
        a prediction (-|p - z|^2 = 2 p.z - |p|^2 - z_dim: |p|^2 is the same for every
        candidate z of a row, so the softmax drops it). Predictions therefore leave that
        sphere; the same LayerNorm puts them back. It does not help the planner (the evidence:
        docs/results.md, "The prediction leaves the latent set; putting it back does not
        help"). For latent_norm none or batch there is no such set: identity."""
        if self.cfg.latent_norm != "layer":
            return latent
        return self.latent_norm(latent.float())

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        """The latent distance (`terms.latent_distance`) of latents (B, D) to a goal (1 or B
        rows) -> (B,)."""
        return latent_distance(self, latent, goal)

    def cost_features(self, latent: Tensor) -> Tensor:
        """What the planning cost compares: the latent, or its image under a part's cost head
        (the metric head), in float32 with autocast off."""
        if self._cost_part is None:
            return latent.float()
        with torch.autocast(latent.device.type, enabled=False):
            return self._cost_part.cost_head()(latent.float())

    def head_targets(self, images: Tensor) -> Tensor:
        """The descriptor targets of uint8 frames (N, H, W, 3) (`terms.base.Descriptor`)
        that the parts regress and the anchored cost carries: of the rope mask a perception
        part (the segmenter) sees in them, else of their colour-threshold masks."""
        if self.descriptor is None:
            raise UserError("this model has no part that regresses an image cost")
        if self._perceiver is not None:
            return self.descriptor.mask_targets(self._perceiver.segment(images))
        return self.descriptor.targets(images)

    def predicted_change(self, latent: Tensor, action: Tensor, predicted: Tensor) -> Tensor:
        """The descriptor change (B, D), in head_targets' units, that drags (B, 4) make from
        latents (B, z_dim), whose predicted next latents `predicted` = f(z, a) the caller has:
        from the last part (in registration order) that predicts one, the change head before
        the descriptor head; float32 with autocast off."""
        return self._changer.change(latent, action, predicted)

    def anchored(self) -> WorldModel:
        """The model with its cost anchored at the observed frames (`AnchoredCost`); needs
        a part that predicts the image cost's descriptor change."""
        if self._changer is None:
            return super().anchored()  # the base class's error: nothing to anchor
        return AnchoredCost(self)

    def critic(self) -> WorldModel:
        """The model planning with its part's goal critic (`plan.critic_cost`; the part
        `terms.critic`)."""
        for part in self.parts.values():
            cost = part.critic_cost(self)
            if cost is not None:
                return cost
        return super().critic()  # the base class's error: no critic

    # ---- training ---------------------------------------------------------------------
    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """The sum of the parts' weighted terms, in registration order (InfoNCE first), and
        the metrics they add ({"accuracy": ...} for InfoNCE)."""
        missing = self._needs - batch.keys()
        if missing:
            hint = " (the rope masks: collect with --set data.masks=true)" \
                if "mask" in missing else ""
            raise UserError(f"model.terms need batch fields {sorted(missing)}, which "
                            f"{self.data_kind} batches lack{hint}")
        with torch.set_grad_enabled(torch.is_grad_enabled() and self._trains_latent):
            enc = self.read(batch)
            z_pred = self.predict(enc.state_of_rows(enc.z_t), enc.action)
        step = Step(self, enc, z_pred)
        loss: Tensor | None = None
        metrics: dict[str, float] = {}
        for part in self.parts.values():
            value, named = part.loss(step)
            if value is not None:
                loss = value if loss is None else loss + value
            metrics.update({k: v.item() for k, v in named.items()})
        return loss, metrics

    def read(self, batch: dict[str, Tensor]) -> Encoded:
        """The batch encoded as `data_kind` says: by the part that reads it, as sequences, or
        as transitions."""
        if self._reader is not None:
            return self._reader.encode(self, batch)
        if self.cfg.encode_once:
            return self._encode_sequence(batch)
        return self._encode_transitions(batch)

    def _encode_transitions(self, batch: dict[str, Tensor]) -> Encoded:
        """One encoder call on [obs; next_obs; the parts' extra frames]; frame ids: current
        i, next B + i; each part's extra frames are negatives as its `negatives` says."""
        obs, next_obs = batch["obs"], batch["next_obs"]
        B = obs.shape[0]
        extra = [(p, f) for p in self.parts.values()
                 if (f := p.extra_frames(batch)) is not None]
        z = self.encode(torch.cat([obs, next_obs, *(f for _, f in extra)], dim=0))
        ids = torch.arange(2 * B, device=z.device)
        negatives, start = [], 2 * B
        for part, frames in extra:
            negatives.append(part.negatives(z[start:start + len(frames)], B))
            start += len(frames)
        masks = torch.cat((batch["mask"], batch["next_mask"])) if self._masks else None
        return Encoded(z[:B], z[B:2 * B], batch["action"], ids[:B], ids[B:], None,
                       z[:2 * B], torch.cat((obs, next_obs)), negatives, masks)

    def _encode_sequence(self, batch: dict[str, Tensor]) -> Encoded:
        """Each of the B (T+1) frames encoded once -> B T transitions; frame id b (T+1) + t."""
        obs, action = batch["obs"], batch["action"]
        B, T1 = obs.shape[:2]
        z = self.encode(obs.flatten(0, 1)).view(B, T1, -1)
        ids = torch.arange(B * T1, device=z.device).view(B, T1)
        masks = batch["mask"].flatten(0, 1) if self._masks else None
        return Encoded(z[:, :-1].flatten(0, 1), z[:, 1:].flatten(0, 1), action.flatten(0, 1),
                       ids[:, :-1].flatten(), ids[:, 1:].flatten(), None, z.flatten(0, 1),
                       obs.flatten(0, 1), [], masks)


class OursModel(ContrastiveModel):
    """The paper's method: ResNet encoder (encoders.ResNetEncoder) + contrastive loss."""

    default_encoder = "resnet"


class CFMModel(ContrastiveModel):
    """CFM (Yan et al. 2020): six-conv encoder (encoders.CFMEncoder) + the same loss."""

    default_encoder = "cfm"
