"""Contrastive forward models (docs/paper.md §3-5): `ours` (ResNet encoder) and `cfm` (CFM's).

An encoder g and a latent forward model f are trained jointly with InfoNCE: the prediction
z_pred = f(g(o_t), a_t) must be nearer (squared L2) to its own z_{t+1} = g(o_{t+1}) than to the
candidates, the batch's other latents (`ContrastiveConfig.negatives`: their current encodings
z_t as in CFM's train_cfm.py, the row's own z_t excluded, or their next ones). Under DDP the
candidates are gathered from every rank with gradients, so each row keeps 128 W - 1 negatives.

Options beyond the paper, off by default (docs/training.md says why each exists and what it
measured): `own_negative` (the row's own z_t is a negative too), `rotation_negatives` N (the
first N positives, turned 20°-160° about the table centre, as hard negatives for "which
way"), `encode_once` (sequence batches, each frame encoded once; a candidate that is the row's
own current or positive frame is dropped by frame identity). `latent_norm` "layer" (on by
default, not the paper's) fixes the latent scale with a LayerNorm without affine parameters:
without it the loss sits at ln(K+1) and then spikes (docs/training.md, "The contrastive
start").

Planning: `encode` -> (B, z_dim), `predict` -> next latent, `distance` = squared L2 in latent
(with a metric head, between the head's images). `AnchoredCost` (plan.anchor_cost) plans with
the image cost's exact descriptor of the observed frames plus a learned change: the change
head's (`change_head`, an MLP on (z, a)) or the descriptor head's.
The loss is computed in float32 whatever the autocast: encoders end in a float32 linear layer,
and the (tiny) forward model runs with autocast off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ropelab.config import ContrastiveConfig, SimConfig
from ropelab.models.base import WorldModel, obs_to_float
from ropelab.models.dynamics import build_dynamics
from ropelab.models.encoders import build_encoder
from ropelab.models.losses import info_nce_with_accuracy
from ropelab.task import ACTION_DIM, IMAGE_COSTS
from ropelab.utils import distributed
from ropelab.utils.errors import UserError

NEGATIVES = ("current", "next")
ROTATION_DEG = (20.0, 160.0)  # |angle| of a rotation negative: never near 0 or 180 degrees,
# where a straight rope would look like itself
# Optional normalisation of the latent (`latent_norm`; not in the paper, see the docstring)
LATENT_NORMS = {"none": lambda d: torch.nn.Identity(),
                "batch": lambda d: torch.nn.BatchNorm1d(d, affine=False),
                "layer": lambda d: torch.nn.LayerNorm(d, elementwise_affine=False)}

METRIC_EPS = 1e-3  # metric term: log(d + eps), so identical frames (d = 0) stay finite
METRIC_MODES = ("pairs", "descriptor")


class ContrastiveModel(WorldModel):
    """Encoder + latent forward model trained by InfoNCE; see the module docstring."""

    config_class = ContrastiveConfig
    default_encoder = "resnet"  # subclasses choose theirs; ContrastiveConfig.encoder overrides

    def __init__(self, cfg: ContrastiveConfig) -> None:
        super().__init__(cfg)
        if cfg.negatives not in NEGATIVES:
            raise UserError(f"unknown negatives {cfg.negatives!r}: use current or next")
        if cfg.own_negative and cfg.negatives != "current":
            raise UserError("own_negative needs negatives=current (the candidates that hold "
                            "the row's own current latent)")
        if cfg.rotation_negatives < 0:
            raise UserError(f"rotation_negatives must be >= 0, got {cfg.rotation_negatives}")
        if cfg.rotation_negatives and cfg.encode_once:
            raise UserError("rotation_negatives needs transition batches: set encode_once=false")
        if cfg.latent_norm not in LATENT_NORMS:
            raise UserError(f"unknown latent_norm {cfg.latent_norm!r}: use none, batch or layer")
        if cfg.metric_weight < 0 or cfg.prediction_weight < 0:
            raise UserError("metric_weight and prediction_weight must be >= 0")
        if cfg.metric_weight or cfg.change_head:  # both regress metric_cost's descriptor
            entry = IMAGE_COSTS.get(cfg.metric_cost)
            if entry.meta.get("descriptor") is None:
                raise UserError(f"metric_cost {cfg.metric_cost!r} has no descriptor (it is not "
                                "a Euclidean image cost); use e.g. sw or blur4")
            self._descriptor = entry.descriptor
        if cfg.branch_negatives and (cfg.encode_once or cfg.rotation_negatives):
            raise UserError("branch_negatives reads branch batches: set encode_once=false and "
                            "rotation_negatives=0")
        self.encoder = self.build_encoder()
        self.latent_norm = LATENT_NORMS[cfg.latent_norm](cfg.z_dim)
        self.dynamics = build_dynamics(cfg.dynamics, cfg.z_dim, ACTION_DIM, cfg.hidden)
        if cfg.metric_weight:  # the learned scale s of the metric term (log s, starts at 1)
            self.metric_log_scale = nn.Parameter(torch.zeros(()))
        if cfg.metric_head < 0 or (cfg.metric_head and not cfg.metric_weight):
            raise UserError("metric_head (a width) needs metric_weight > 0, which trains it")
        if cfg.metric_mode not in METRIC_MODES:
            raise UserError(f"unknown metric_mode {cfg.metric_mode!r}: use pairs or descriptor")
        if cfg.metric_mode == "descriptor" and not (cfg.metric_weight and cfg.metric_head):
            raise UserError("metric_mode=descriptor needs metric_weight > 0 and a metric_head")
        if cfg.change_head < 0 or (cfg.change_head and not cfg.change_weight):
            raise UserError("change_head (a width) needs change_weight > 0, which trains it")
        if cfg.change_weight < 0 or (cfg.change_weight and cfg.metric_mode != "descriptor"
                                     and not cfg.change_head):
            raise UserError("change_weight (>= 0) needs a change_head or metric_mode="
                            "descriptor: what predicts the descriptor change it regresses")
        if cfg.info_nce_weight < 0 or (cfg.info_nce_weight == 0 and not (
                cfg.change_head and cfg.metric_weight == 0 and cfg.prediction_weight == 0)):
            raise UserError("info_nce_weight must be >= 0; 0 (an untrained latent) needs a "
                            "change_head and metric_weight = prediction_weight = 0")
        d = 0  # D, the descriptor's length, for the frames every encoder takes
        if cfg.metric_mode == "descriptor" or cfg.change_head:
            size = SimConfig().image_size
            d = self._descriptor(np.zeros((1, size, size, 3), np.uint8)).shape[1]
        out = d if cfg.metric_mode == "descriptor" else cfg.metric_head
        self.metric_head = nn.Sequential(
            nn.Linear(cfg.z_dim, cfg.metric_head), nn.LeakyReLU(),
            nn.Linear(cfg.metric_head, out)) if cfg.metric_head else None
        width = cfg.change_head
        self.change_head = nn.Sequential(
            nn.Linear(cfg.z_dim + ACTION_DIM, width), nn.LeakyReLU(),
            nn.Linear(width, width), nn.LeakyReLU(),
            nn.Linear(width, d)) if width else None

    def build_encoder(self) -> nn.Module:
        """g: float (B, 3, 64, 64) images in [0, 1] -> (B, z_dim) float32; a variant with an
        encoder of its own overrides this (docs/architecture.md has an MLP example)."""
        return build_encoder(self.cfg.encoder or self.default_encoder, self.cfg.z_dim)

    @property
    def data_kind(self) -> str:
        """Sequence batches with encode_once (whole windows, each frame encoded once), branch
        batches with branch_negatives (same-state drags: data collected with --branches)."""
        if self.cfg.branch_negatives:
            return "branch"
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
        sphere (measured on quick runs: |p|^2 = 16.7 +- 1.3 for ours); the same LayerNorm puts
        them back. Measured, this does not help the planner (docs/results.md, "Why the learned
        planners stall"). For latent_norm none or batch there is no such set: identity."""
        if self.cfg.latent_norm != "layer":
            return latent
        return self.latent_norm(latent.float())

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        """Squared L2 between latents (B, D) and a goal (1, D) or (B, D) -> (B,); with a
        metric head, between their images under the head (the cost it learned)."""
        return (self.cost_features(latent) - self.cost_features(goal)).pow(2).sum(-1)

    def cost_features(self, latent: Tensor) -> Tensor:
        """What the planning cost compares: the latent, or its image under the metric head,
        in float32 with autocast off."""
        if self.metric_head is None:
            return latent.float()
        with torch.autocast(latent.device.type, enabled=False):
            return self.metric_head(latent.float())

    def predicted_change(self, latent: Tensor, action: Tensor, predicted: Tensor) -> Tensor:
        """The descriptor change (B, D), in head_targets' units, that drags (B, 4) make from
        latents (B, z_dim), whose predicted next latents `predicted` = f(z, a) the caller has:
        the change head's output, or without one the descriptor head's h(f(z, a)) - h(z);
        float32 with autocast off."""
        if self.change_head is not None:
            return self._head_change(latent, action)
        return self.cost_features(predicted) - self.cost_features(latent)

    def _head_change(self, latent: Tensor, action: Tensor) -> Tensor:
        """The change head's output for latents (B, z_dim) and drags (B, 4), in float32 with
        autocast off, as the forward model runs."""
        with torch.autocast(latent.device.type, enabled=False):
            return self.change_head(torch.cat((latent.float(), action.float()), dim=-1))

    def anchored(self) -> WorldModel:
        """The model with its cost anchored at the observed frames (`AnchoredCost`); needs
        a change head or the descriptor head, which predict the image cost's descriptors."""
        if self.change_head is None and self.cfg.metric_mode != "descriptor":
            return super().anchored()  # the base class's error: nothing to anchor
        return AnchoredCost(self)

    # ---- training ---------------------------------------------------------------------
    def loss(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict[str, float]]:
        """InfoNCE over in-batch (and cross-rank) negatives, times `info_nce_weight`, plus the
        prediction, metric and change terms where their weights are > 0; metrics
        {"accuracy": ..., and "prediction", "metric", "change" for those terms}."""
        encode = {"sequence": self._encode_sequence, "branch": self._encode_branches,
                  "transition": self._encode_transitions}[self.data_kind]
        # info_nce_weight 0: the latent and the dynamics stay as initialised, no graph for them
        with torch.set_grad_enabled(torch.is_grad_enabled() and self.cfg.info_nce_weight > 0):
            enc = encode(batch)
            z_pred = self.predict(enc.state_of_rows(enc.z_t), enc.action)
        if self.cfg.negatives == "current":
            cand, cand_frame = enc.z_t, enc.frame_t
        else:
            cand, cand_frame = enc.z_next, enc.frame_next
        # Candidates from every rank (identity without DDP). Frame ids are unique within a
        # rank; offset by rank * n_frames they are unique across ranks too.
        n_local = cand.shape[0]
        cand = distributed.gather_with_grad(cand)
        ranks = torch.arange(cand.shape[0] // n_local, device=cand.device)
        cand_frame = (ranks[:, None] * n_frames_of(enc) + cand_frame[None, :]).flatten()
        own = distributed.rank() * n_frames_of(enc)
        mask = cand_frame[None, :] != (enc.frame_next + own)[:, None]  # (rows, candidates)
        if not self.cfg.own_negative:
            mask &= cand_frame[None, :] != (enc.state_of_rows(enc.frame_t) + own)[:, None]
        for extra, extra_mask in enc.negatives:  # local: rotations, same-state branches
            cand = torch.cat((cand, extra))
            mask = torch.cat((mask, extra_mask), dim=1)
        nce, accuracy = info_nce_with_accuracy(z_pred, enc.z_next, cand, mask)
        loss = self.cfg.info_nce_weight * nce
        metrics = {"accuracy": accuracy.item()}
        if self.cfg.prediction_weight:  # in the planner's space: through the metric head
            error = (self.cost_features(z_pred)
                     - self.cost_features(enc.z_next).detach()).pow(2).sum(-1).mean()
            loss = loss + self.cfg.prediction_weight * error
            metrics["prediction"] = error.item()
        target = (self.head_targets(enc.images)
                  if self.cfg.metric_mode == "descriptor" or self.cfg.change_weight else None)
        if self.cfg.metric_weight:
            metric = (self.descriptor_loss(enc, z_pred, target)
                      if self.cfg.metric_mode == "descriptor"
                      else self.metric_loss(enc.z_frames, enc.images))
            loss = loss + self.cfg.metric_weight * metric
            metrics["metric"] = metric.item()
        if self.cfg.change_weight:
            change = self.change_loss(enc, target)
            loss = loss + self.cfg.change_weight * change
            metrics["change"] = change.item()
        return loss, metrics

    def change_loss(self, enc: Encoded, target: Tensor) -> Tensor:
        """The squared error on the change of the descriptor a drag makes, φ(o_{t+1}) -
        φ(o_t), over the change's own mean square (1 = no better than predicting no change),
        averaged over what predicts it: the change head's output (with `change_head`), and
        with the descriptor head h both the prediction's h(f(z_t, a)) - h(z_t) and the encoded
        next frame's h(z_{t+1}) - h(z_t). `descriptor_loss` fits whole descriptors, whose
        spread across the data dwarfs what one drag changes; measured on a quick run, its
        predicted changes were 2.6 times further from the true ones than no change at all.
        Through h and the 8-number f(z, a) the change stayed hard to learn (anchored rank ρ
        0.72 whatever the width or the dynamics); the change head reads (z_t, a) directly.

        The latents are detached: the term trains the head and the forward model, not the
        encoder. From scratch its gradient into the encoder kept InfoNCE from starting
        (test accuracy 0.01 after an epoch, against 0.41); fine-tuning a quick run with the encoder
        frozen ranked the drags as well as with it trained (ρ 0.745 against 0.748)."""
        z_t, z_next = enc.state_of_rows(enc.z_t).detach(), enc.z_next.detach()
        true = target[enc.frame_next] - target[enc.state_of_rows(enc.frame_t)]
        errors = []
        if self.change_head is not None:
            errors.append((self._head_change(z_t, enc.action) - true).pow(2).mean())
        if self.cfg.metric_mode == "descriptor":
            h_now = self.cost_features(z_t)
            errors.append((self.cost_features(self.predict(z_t, enc.action)) - h_now
                           - true).pow(2).mean())
            errors.append((self.cost_features(z_next) - h_now - true).pow(2).mean())
        return sum(errors) / len(errors) / true.pow(2).mean().clamp_min(METRIC_EPS)

    def head_targets(self, images: Tensor) -> Tensor:
        """What the head regresses for uint8 frames (N, H, W, 3): the descriptor φ of
        `metric_cost`, per entry φ √D (for sw the projections' quantiles in image units), so
        that the squared distance of two targets is the cost (sw: sliced Wasserstein)."""
        phi = self._descriptors(images)
        return phi * math.sqrt(phi.shape[1])

    def descriptor_loss(self, enc: Encoded, z_pred: Tensor, target: Tensor) -> Tensor:
        """Mean squared error of the head's output against `head_targets`, for every encoded
        frame and, from the forward model's prediction, for every row's next frame: the
        planner then compares predicted descriptors, whose distance is the cost, and the
        prediction is trained in exactly that space."""
        frames = (self.cost_features(enc.z_frames) - target).pow(2).mean()
        nexts = (self.cost_features(z_pred) - target[enc.frame_next]).pow(2).mean()
        return frames + nexts

    def metric_loss(self, z: Tensor, images: Tensor) -> Tensor:
        """Mean over all pairs of the encoded frames of (log(d_z + ε) − log(s D + ε))²: the
        latent distance d_z = ||z_i − z_j||² regresses, up to a learned scale s, the image
        cost D = ||φ_i − φ_j||² of the descriptor `metric_cost` (task.IMAGE_COSTS), computed
        from the images alone. In logs, because the planner's choices near the goal are among
        small distances, which a plain squared error would neglect beside the far pairs."""
        phi = self._descriptors(images)
        target = torch.cdist(phi, phi).pow(2)
        features = self.cost_features(z)
        d = torch.cdist(features, features).pow(2)
        upper = torch.triu_indices(len(z), len(z), offset=1, device=z.device)
        d, target = d[upper[0], upper[1]], target[upper[0], upper[1]]
        log_d = torch.log(d + METRIC_EPS)
        log_t = torch.log(target * self.metric_log_scale.exp() + METRIC_EPS)
        return (log_d - log_t).pow(2).mean()

    @torch.no_grad()
    def _descriptors(self, images: Tensor) -> Tensor:
        """φ of `metric_cost` for uint8 frames (N, H, W, 3), float32 on their device: the
        metric terms' target, computed on the CPU from the images alone."""
        return torch.from_numpy(self._descriptor(images.cpu().numpy())).float().to(images.device)

    def _encode_transitions(self, batch: dict[str, Tensor]) -> Encoded:
        """One encoder call on [obs; next_obs; rotated next_obs of the first N rows]; frame
        ids: current i, next B + i; the rotated frames are negatives of every row."""
        obs, next_obs = batch["obs"], batch["next_obs"]
        B = obs.shape[0]
        n_rot = min(self.cfg.rotation_negatives, B)
        frames = [obs, next_obs]
        if n_rot:
            frames.append(rotate_images(next_obs[:n_rot], rotation_angles(n_rot)))
        z = self.encode(torch.cat(frames, dim=0))
        ids = torch.arange(2 * B, device=z.device)
        negatives = [(z[2 * B:], torch.ones(B, n_rot, dtype=torch.bool, device=z.device))] \
            if n_rot else []
        return Encoded(z[:B], z[B:2 * B], batch["action"], ids[:B], ids[B:], None,
                       z[:2 * B], torch.cat((obs, next_obs)), negatives)

    def _encode_sequence(self, batch: dict[str, Tensor]) -> Encoded:
        """Each of the B (T+1) frames encoded once -> B T transitions; frame id b (T+1) + t."""
        obs, action = batch["obs"], batch["action"]
        B, T1 = obs.shape[:2]
        z = self.encode(obs.flatten(0, 1)).view(B, T1, -1)
        ids = torch.arange(B * T1, device=z.device).view(B, T1)
        return Encoded(z[:, :-1].flatten(0, 1), z[:, 1:].flatten(0, 1), action.flatten(0, 1),
                       ids[:, :-1].flatten(), ids[:, 1:].flatten(), None, z.flatten(0, 1),
                       obs.flatten(0, 1), [])

    def _encode_branches(self, batch: dict[str, Tensor]) -> Encoded:
        """B states, each with NB drags (branch 0 the recorded one): B NB transitions from
        one encoder call on [obs; every next_obs]; frame ids: state b, next B + b NB + k. With
        `branch_negatives` the other branches' next frames of the same state are negatives
        of a row (besides the batch's): the outcomes a planner must tell apart."""
        obs, next_obs, action = batch["obs"], batch["next_obs"], batch["action"]
        B, NB = action.shape[:2]
        z = self.encode(torch.cat((obs, next_obs.flatten(0, 1))))
        ids = torch.arange(B + B * NB, device=z.device)
        state = torch.arange(B, device=z.device).repeat_interleave(NB)
        z_next = z[B:]
        negatives = []
        if self.cfg.negatives == "current":  # with "next" the siblings are candidates anyway
            # a drag shorter than the tolerance moves nothing: two such siblings have the same
            # frame, which must not be a negative of the other
            flat = next_obs.flatten(2)
            same = (flat[:, :, None] == flat[:, None, :]).all(-1)  # (B, NB, NB)
            sibling = torch.block_diag(*(~s for s in same))
            negatives.append((z_next, sibling))
        return Encoded(z[:B], z_next, action.flatten(0, 1), ids[:B], ids[B:], state, z,
                       torch.cat((obs, next_obs.flatten(0, 1))), negatives)


class AnchoredCost(WorldModel):
    """A contrastive model planning with its cost anchored at the observed frames.

    A latent is [z, c]: the model's z and c, the descriptor of metric_cost (in head_targets'
    units). For an observed frame c is the exact φ of the frame, so the current and goal
    frames enter the cost exactly (the goal's cost is the image cost's); a prediction moves z
    under the model's dynamics and adds the change the model predicts to c
    (`ContrastiveModel.predicted_change`), so a candidate scores φ(o_t) + Δ̂(z_t, a) −
    φ(goal), and the cost compares c alone. Only the change a drag makes is left to learn:
    without the anchor, the descriptor head's error on the current and goal frames (15% of
    the descriptors' spread, quick) sets where the planner believes the goal is.
    """

    def __init__(self, model: ContrastiveModel) -> None:
        super().__init__(model.cfg)
        self.model = model
        self.z_dim = model.cfg.z_dim

    def encode(self, obs_uint8: Tensor) -> Tensor:
        """(B, 64, 64, 3) uint8 -> (B, z_dim + D): z and the frame's descriptor, float32."""
        z = self.model.encode(obs_uint8).float()
        return torch.cat((z, self.model.head_targets(obs_uint8).to(z.device)), dim=-1)

    def _split(self, latent: Tensor) -> tuple[Tensor, Tensor]:
        return latent[..., :self.z_dim], latent[..., self.z_dim:]

    def predict(self, latent: Tensor, action: Tensor) -> Tensor:
        """z one step on under the model's dynamics; c plus the change the drag makes."""
        z, c = self._split(latent)
        z_next = self.model.predict(z, action)
        change = self.model.predicted_change(z, action, z_next)
        return torch.cat((z_next, c.float() + change), dim=-1)

    def project(self, latent: Tensor) -> Tensor:
        """The model's projection of z; the descriptor unchanged."""
        z, c = self._split(latent)
        return torch.cat((self.model.project(z).float(), c.float()), dim=-1)

    def distance(self, latent: Tensor, goal: Tensor) -> Tensor:
        """Squared distance of the descriptors c of latents (B, ...) and a goal (1 or B)."""
        return (self._split(latent)[1].float() - self._split(goal)[1].float()).pow(2).sum(-1)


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

    def state_of_rows(self, per_state: Tensor) -> Tensor:
        """A per-state tensor (S, ...) repeated for each row (R, ...)."""
        return per_state if self.row_state is None else per_state[self.row_state]


def n_frames_of(enc: Encoded) -> int:
    """Frames per rank: the span of the frame ids."""
    return len(enc.z_frames)


def rotation_angles(n: int) -> Tensor:
    """(n,) angles in degrees for rotation negatives, |angle| uniform in ROTATION_DEG with a
    random sign, drawn from torch's global generator (signs first, then magnitudes)."""
    sign = torch.where(torch.rand(n) < 0.5, -1.0, 1.0)
    low, high = ROTATION_DEG
    return sign * (low + (high - low) * torch.rand(n))


def rotate_images(images: Tensor, degrees: Tensor) -> Tensor:
    """uint8 (N, H, W, C) images turned about their centre by `degrees` (N,), counter-clockwise
    as seen in the image (the goals' convention), bilinear, border pixels replicated into the
    corners (the table's colour); uint8 of the same shape and device."""
    x = images.permute(0, 3, 1, 2).float()
    theta = torch.deg2rad(degrees.to(x.device, torch.float32))
    cos, sin = torch.cos(theta), torch.sin(theta)
    zero = torch.zeros_like(cos)
    # output pixel (x, y) (y down) reads the input at R(-theta) (x, y) in y-up terms
    affine = torch.stack((torch.stack((cos, -sin, zero), -1),
                          torch.stack((sin, cos, zero), -1)), 1)
    grid = F.affine_grid(affine, list(x.shape), align_corners=False)
    out = F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)
    return out.round_().clamp_(0, 255).to(torch.uint8).permute(0, 2, 3, 1).contiguous()


class OursModel(ContrastiveModel):
    """The paper's method: ResNet encoder (encoders.ResNetEncoder) + contrastive loss."""

    default_encoder = "resnet"


class CFMModel(ContrastiveModel):
    """CFM (Yan et al. 2020): six-conv encoder (encoders.CFMEncoder) + the same loss."""

    default_encoder = "cfm"
