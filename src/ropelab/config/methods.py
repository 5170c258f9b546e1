"""The settings of the built-in methods, registered by name (no model code is imported).

Each class is the `config_class` of its method's model (`ropelab.models`); the field comments
are the documentation (`--help`, docs/training.md). Registration order is the order in which
the study trains the methods.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, TypeVar

from ropelab.config.base import MethodConfig, key_neutral, register_method_config
from ropelab.config.terms import default_terms, parse_terms, upgrade_old_flags

T = TypeVar("T")
# ContrastiveConfig's fields before the parts, in their order (`ContrastiveConfig.key_fields`)
OLD_FIELD_ORDER = (
    "method", "encoder", "z_dim", "dynamics", "hidden", "latent_norm", "negatives",
    "own_negative", "rotation_negatives", "encode_once", "sequence_length", "metric_weight",
    "metric_cost", "metric_head", "metric_mode", "change_weight", "change_head",
    "info_nce_weight", "prediction_weight", "branch_negatives")


def _accepting_old_flags(cls: type[T]) -> type[T]:
    """`cls(...)` also takes the old flags that `terms` replaced (`config.terms.OLD_FLAGS`),
    for one release, as parsing does (`upgrade`)."""
    init = cls.__init__

    @functools.wraps(init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        init(self, *args, **upgrade_old_flags(kwargs))

    cls.__init__ = __init__  # type: ignore[method-assign]
    return cls


@register_method_config("ours", "cfm", builtin=True)
@_accepting_old_flags
@dataclass
class ContrastiveConfig(MethodConfig):
    """Settings of the contrastive methods (`ours`, `cfm` and variants)."""

    encoder: str = ""  # resnet | cfm; "" = the method's own (resnet for ours, cfm for cfm)
    z_dim: int = 8  # latent size (CFM rope: 8)
    dynamics: str = "reparam_w_tanh"  # linear | mlp | reparam_w_tanh (CFM's best for rope)
    hidden: int = 64  # hidden width of MLP dynamics
    latent_norm: str = "layer"  # layer | batch | none (paper/CFM): normalise the encoder output
    # (it makes the contrastive start robust: docs/training.md, "The contrastive start")
    negatives: str = "current"  # InfoNCE negatives: current (CFM) or next encodings of others
    encode_once: bool = False  # encode each distinct frame once (reads sequence batches)
    sequence_length: int = 10  # window length T that encode_once reads
    # The model's parts, term name -> settings (config.terms; `ropelab train --help` lists
    # them): the paper's model is InfoNCE alone; the others are beyond it (docs/training.md)
    terms: dict[str, Any] = field(default_factory=default_terms)  # e.g. {info_nce: {}}

    def __post_init__(self) -> None:
        self.terms = parse_terms(self.terms, f"model ({self.method}).terms")

    @classmethod
    def upgrade(cls, data: Mapping[str, Any]) -> Mapping[str, Any]:
        """The old flags folded into `terms` (`config.terms.upgrade_old_flags`)."""
        return upgrade_old_flags(data)

    def key_fields(self) -> dict[str, Any]:
        """The fields a run was keyed by before the parts: a part with an old spelling keys
        as its flags did (`TermConfig.old_flags`), so the paper's model, and every row
        spelled with flags, keep their run keys; only parts without flags key as `terms`."""
        fields = super().key_fields()
        del fields["terms"]
        others: dict[str, Any] = {}
        for name, term in self.terms.items():
            flags = term.old_flags()
            if flags is None:
                others[name] = term
            else:
                fields.update(flags)
        # in the old field order (the hash sorts keys; a listing of settings reads as before)
        order = {k: i for i, k in enumerate(OLD_FIELD_ORDER)}
        view = dict(sorted(fields.items(), key=lambda kv: order.get(kv[0], len(order))))
        return {**view, "terms": others} if others else view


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
