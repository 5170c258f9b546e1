"""The settings of the built-in methods, registered by name (no model code is imported).

Each class is the `config_class` of its method's model (`ropelab.models`); the field comments
are the documentation (`--help`, docs/training.md). Registration order is the order in which
the study trains the methods.
"""

from __future__ import annotations

from dataclasses import dataclass

from ropelab.config.base import MethodConfig, key_neutral, register_method_config


@register_method_config("ours", "cfm", builtin=True)
@dataclass
class ContrastiveConfig(MethodConfig):
    """Settings of the contrastive methods (`ours`, `cfm` and variants)."""

    encoder: str = ""  # resnet | cfm; "" = the method's own (resnet for ours, cfm for cfm)
    z_dim: int = 8  # latent size (CFM rope: 8)
    dynamics: str = "reparam_w_tanh"  # linear | mlp | reparam_w_tanh (CFM's best for rope)
    hidden: int = 64  # hidden width of MLP dynamics
    latent_norm: str = "layer"  # layer | batch | none (paper/CFM): normalise the encoder output
    # (measured: makes the contrastive start robust; docs/training.md)
    negatives: str = "current"  # InfoNCE negatives: current (CFM) or next encodings of others
    own_negative: bool = key_neutral(False)  # with current: own z_t is a negative too (not CFM)
    rotation_negatives: int = key_neutral(0)  # rotated o_{t+1} of the first N rows as negatives
    encode_once: bool = False  # encode each distinct frame once (reads sequence batches)
    sequence_length: int = 10  # window length T that encode_once reads
    # Beyond the paper, off by default (docs/training.md): latent distances of frame pairs
    # regress the image cost `metric_cost` (from the images alone) with this weight
    metric_weight: float = key_neutral(0.0)
    metric_cost: str = key_neutral("sw")  # an image cost with a descriptor (task.IMAGE_COSTS)
    # > 0: the cost is ||h(z) - h(z_goal)||^2 with h an MLP of this width (z_dim -> width ->
    # width), and the metric term shapes h(z), not z: the planning cost split from the latent
    # the dynamics predict in, so InfoNCE keeps its own geometry
    metric_head: int = key_neutral(0)
    # pairs: latent distances regress the cost's pairwise distances (in logs, up to a scale);
    # descriptor: the head (width metric_head) regresses the cost's per-image descriptor of
    # every frame, and of every next frame from the forward model's prediction
    metric_mode: str = key_neutral("pairs")
    # descriptor mode: weight of the head's error on the CHANGE a drag makes, h(f(z_t, a_t)) -
    # h(z_t) (and h(z_{t+1}) - h(z_t)) against phi(o_{t+1}) - phi(o_t), relative to the change:
    # the planner ranks drags from one state, whose outcomes differ by that change alone
    change_weight: float = key_neutral(0.0)
    # > 0: a change head of this width, an MLP (z_t, a_t) -> phi(o_{t+1}) - phi(o_t) of
    # metric_cost's descriptor, trained by the change term on the latents (detached); the
    # anchored cost (plan.anchor_cost) then predicts a drag's change with it, not through
    # h(f(z, a)) - h(z). Needs change_weight > 0; no metric head needed
    change_head: int = key_neutral(0)
    # weight of InfoNCE itself; 0 (with a change_head and no metric or prediction term) leaves
    # the encoder and the dynamics at their initialisation: the control that measures what the
    # contrastive latent adds to the change head
    info_nce_weight: float = key_neutral(1.0)
    # weight of ||f(z_t, a_t) - z_{t+1}||^2 (the target's gradient stopped; through the metric
    # head if there is one): the planner scores predictions by their distance, so in a shaped
    # metric the prediction's own error is what it pays for
    prediction_weight: float = key_neutral(0.0)
    # same-state drags (data collected with --branches) as transitions, the other branches'
    # next frames as negatives of a row
    branch_negatives: bool = key_neutral(False)


@register_method_config("visual_forward", builtin=True)
@dataclass
class VisualForwardConfig(MethodConfig):
    """Settings of the visual forward baseline (ropelab.models.visual_forward)."""

    rope_weight: float = 0.0  # extra loss weight of rope pixels; 0 = CFM's plain MSE
    # the planner's cost: "" = CFM's pixel MSE to the goal image; else an image cost of
    # task.IMAGE_COSTS (e.g. sw, blur4) on the predicted images, rendered to uint8
    cost: str = key_neutral("")


@register_method_config("autoencoder", builtin=True)
@dataclass
class AutoencoderConfig(MethodConfig):
    """Settings of the autoencoder baseline (ropelab.models.autoencoder)."""

    encoder: str = ""  # resnet | cfm; "" = cfm, CFM's own encoder, as the cfm method uses
    z_dim: int = 8  # latent size (CFM rope: 8)
    dynamics: str = "reparam_w_tanh"  # linear (CFM's script) | mlp | reparam_w_tanh
    hidden: int = 64  # hidden width of MLP dynamics
    latent_loss_scale: float = 1.0  # weight of the latent prediction loss (CFM: 1)
    rope_weight: float = 0.0  # extra reconstruction weight of rope pixels; 0 = CFM's plain MSE


@register_method_config("planet", builtin=True)
@dataclass
class PlanetConfig(MethodConfig):
    """Settings of the PlaNet baseline (ropelab.models.planet)."""

    sequence_length: int = 10  # training window length T (paper data: whole 10-action runs)
    free_nats: float = 3.0  # KL free nats per frame (PlaNet, CFM)
    kl_scale: float = 1.0  # KL weight
    belief_dim: int = 200  # deterministic GRU state (PlaNet; CFM train_planet.py --hidden-size)
    state_dim: int = 30  # stochastic state (PlaNet; CFM --state-size)
    hidden_dim: int = 200  # width of the prior / posterior MLPs (PlaNet)
    min_std: float = 0.1  # std floor of prior and posterior (PlaNet; CFM planet_models.py)
    rope_weight: float = 0.0  # extra reconstruction weight of rope pixels; 0 = PlaNet's loss
