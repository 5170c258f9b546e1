"""The metric term: the planning cost learns an image cost (task.IMAGE_COSTS) from the images
alone. `pairs` mode: latent distances (or the head's) of frame pairs regress the cost's; with
`head` > 0 the planning cost is ||h(z) - h(z_goal)||^2 for an MLP h, so InfoNCE keeps its own
geometry; `descriptor` mode: h regresses the cost's descriptor of every frame, and of every
next frame from the forward model's prediction (docs/training.md, "The metric head")."""

from __future__ import annotations


import torch
from torch import Tensor, nn

from ropelab.config.terms import MetricConfig
from ropelab.models.terms.base import Encoded, Host, Step, Term, weight_of
from ropelab.utils.errors import UserError

METRIC_EPS = 1e-3  # log(d + eps), so identical frames (d = 0) stay finite
METRIC_MODES = ("pairs", "descriptor")


class Metric(Term):
    """The metric term and its head (the module `metric_head`, the scale `metric_log_scale`)."""

    adds = ("metric",)
    trains_latent = True
    cfg: MetricConfig

    def __init__(self, cfg: MetricConfig, model: Host) -> None:
        super().__init__(cfg, model)
        self.weight = weight_of(cfg, "metric")
        if cfg.head < 0:
            raise UserError(f"model.terms.metric.head (a width) must be >= 0, got {cfg.head}")
        if cfg.mode not in METRIC_MODES:
            raise UserError(f"unknown metric mode {cfg.mode!r}: use pairs or descriptor")
        if cfg.mode == "descriptor" and not cfg.head:
            raise UserError("metric mode descriptor (metric_mode=descriptor) needs a head "
                            "(metric_head), which outputs the descriptor")
        self.image_cost = cfg.cost
        descriptor = model.descriptor_of(cfg.cost)
        self.model = model
        # the learned scale s of the pairs (log s, starts at 1); kept in descriptor mode too,
        # where nothing trains it, so that checkpoints hold the same tensors in both modes
        model.register_parameter("metric_log_scale", nn.Parameter(torch.zeros(())))
        self.head = None
        self.predicts_change = cfg.mode == "descriptor"
        if cfg.head:
            out = descriptor.length if cfg.mode == "descriptor" else cfg.head
            self.head = nn.Sequential(nn.Linear(model.cfg.z_dim, cfg.head), nn.LeakyReLU(),
                                      nn.Linear(cfg.head, out))
            model.add_module("metric_head", self.head)

    def cost_head(self) -> nn.Module | None:
        return self.head

    def change(self, latent: Tensor, action: Tensor, predicted: Tensor) -> Tensor:
        """The descriptor head's h(f(z, a)) - h(z)."""
        return self.model.cost_features(predicted) - self.model.cost_features(latent)

    def loss(self, step: Step) -> tuple[Tensor, dict[str, Tensor]]:
        enc = step.enc
        if self.cfg.mode == "descriptor":
            metric = self.descriptor_loss(enc, step.z_pred, step.targets())
        else:
            metric = self.pairs_loss(enc.z_frames, enc.images, enc.masks)
        return self.weight * metric, {"metric": metric}

    def descriptor_loss(self, enc: Encoded, z_pred: Tensor, target: Tensor) -> Tensor:
        """Mean squared error of the head's output against `head_targets`, for every encoded
        frame and, from the forward model's prediction, for every row's next frame: the
        planner then compares predicted descriptors, whose distance is the cost, and the
        prediction is trained in exactly that space."""
        features = self.model.cost_features
        frames = (features(enc.z_frames) - target).pow(2).mean()
        nexts = (features(z_pred) - target[enc.frame_next]).pow(2).mean()
        return frames + nexts

    def pairs_loss(self, z: Tensor, images: Tensor, masks: Tensor | None = None) -> Tensor:
        """Mean over all pairs of the encoded frames of (log(d_z + ε) − log(s D + ε))²: the
        latent distance d_z = ||z_i − z_j||² (through the head, if any) regresses, up to the
        learned scale s, the image cost D = ||φ_i − φ_j||² of the descriptor, computed from
        the images alone (or of their true `masks`, where the batch has them). In logs,
        because the planner's choices near the goal are among small distances, which a plain
        squared error would neglect beside the far pairs."""
        descriptor = self.model.descriptor
        phi = descriptor.raw(images) if masks is None else descriptor.raw_of_masks(masks)
        target = torch.cdist(phi, phi).pow(2)
        features = self.model.cost_features(z)
        d = torch.cdist(features, features).pow(2)
        upper = torch.triu_indices(len(z), len(z), offset=1, device=z.device)
        d, target = d[upper[0], upper[1]], target[upper[0], upper[1]]
        log_d = torch.log(d + METRIC_EPS)
        # looked up, not kept: moving the model to a device may replace the parameter
        log_t = torch.log(target * self.model.metric_log_scale.exp() + METRIC_EPS)
        return (log_d - log_t).pow(2).mean()
