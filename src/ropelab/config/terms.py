"""The settings of the contrastive model's parts, registered by name (no model code imported).

The contrastive model (`ours`, `cfm`) is the paper's encoder, latent norm and forward model
plus a list of parts, `model.terms`: term name -> its settings, e.g.

    model: {terms: {info_nce: {}, change: {weight: 1.0, head: 512}}}

The paper's model is `{info_nce: {}}`, the default. Each part's settings are a `TermConfig`
subclass registered in `TERMS` with the part's class (`part="module:Class"`, imported only
when a model is built, so configs parse without torch); a part from another package is one
module registering both, named by an entry point of the group `ropelab.terms`
(docs/architecture.md, "Adding a term").

The research toggles these parts replace (`change_head`, `metric_weight`, ...) are still read
for one release (`upgrade_old_flags`), with a warning naming the new spelling, and a part
that has an old spelling keys its runs as the flags did (`TermConfig.old_flags`), so study
directories made before the parts keep their keys.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ropelab.config.base import from_dict, to_dict
from ropelab.utils.errors import UserError
from ropelab.utils.log import get_logger
from ropelab.utils.registry import Registry

log = get_logger(__name__)

TERMS: Registry[type[TermConfig]] = Registry("term", "ropelab.terms", required=("part",))
REQUIRED_TERM = "info_nce"  # the paper's loss: every contrastive model has it


@dataclass
class TermConfig:
    """A part's settings: the fields of its subclass, registered with `TERMS.add(name,
    part=...)`."""

    def old_flags(self) -> dict[str, Any] | None:
        """This part as the ContrastiveConfig fields it replaces, those not at their old
        defaults (what keyed a run before the parts), or None for a part that had no flags:
        its settings then key the run under `terms`."""
        return None


@TERMS.add("info_nce", part="ropelab.models.terms.info_nce:InfoNCE")
@dataclass
class InfoNCEConfig(TermConfig):
    """InfoNCE, the paper's loss: f(g(o_t), a_t) nearest its own g(o_{t+1}) among candidates."""

    # its weight; 0 (with a change head and no term that trains the latent) leaves the encoder
    # and the dynamics at their initialisation: the control of what the latent adds
    weight: float = 1.0
    own_negative: bool = False  # with model.negatives=current: own z_t is a negative too (not CFM)

    def old_flags(self) -> dict[str, Any]:
        return _changed({"info_nce_weight": (self.weight, 1.0),
                         "own_negative": (self.own_negative, False)})


@TERMS.add("prediction", part="ropelab.models.terms.prediction:Prediction")
@dataclass
class PredictionConfig(TermConfig):
    """||f(z_t, a_t) - z_{t+1}||^2 in the planner's space (through a metric head if any)."""

    weight: float = 1.0  # the term's weight (> 0); the target's gradient is stopped

    def old_flags(self) -> dict[str, Any]:
        return {"prediction_weight": self.weight}


@TERMS.add("metric", part="ropelab.models.terms.metric:Metric")
@dataclass
class MetricConfig(TermConfig):
    """Latent distances (or a head on the latent) regress an image cost, from the images."""

    weight: float = 1.0  # the term's weight (> 0)
    cost: str = "sw"  # an image cost with a descriptor (task.IMAGE_COSTS)
    # > 0: the planning cost is ||h(z) - h(z_goal)||^2 with h an MLP of this width, and the
    # term shapes h(z), not z: InfoNCE keeps its own geometry
    head: int = 0
    # pairs: distances regress the cost's pairwise distances (in logs, up to a scale);
    # descriptor: the head regresses the cost's descriptor of every frame, and of every next
    # frame from the forward model's prediction
    mode: str = "pairs"

    def old_flags(self) -> dict[str, Any]:
        return {"metric_weight": self.weight, **_changed({
            "metric_cost": (self.cost, "sw"), "metric_head": (self.head, 0),
            "metric_mode": (self.mode, "pairs")})}


@TERMS.add("change", part="ropelab.models.terms.change:Change")
@dataclass
class ChangeConfig(TermConfig):
    """The error on the descriptor change a drag makes, phi(o_{t+1}) - phi(o_t), over its size."""

    weight: float = 1.0  # the term's weight (> 0)
    # > 0: a change head of this width, an MLP (z_t, a_t) -> the change, on detached latents,
    # which the anchored cost (plan.anchor_cost) plans with; 0: the metric term's descriptor
    # head predicts the change, h(f(z, a)) - h(z) (needs metric mode descriptor)
    head: int = 0
    cost: str = "sw"  # the image cost whose descriptor changes (the metric term's, if both)

    def old_flags(self) -> dict[str, Any]:
        return {"change_weight": self.weight, **_changed({
            "change_head": (self.head, 0), "metric_cost": (self.cost, "sw")})}


@TERMS.add("branch_negatives", part="ropelab.models.terms.branch_negatives:BranchNegatives")
@dataclass
class BranchNegativesConfig(TermConfig):
    """Same-state drags (data collected with --branches): siblings' next frames as negatives."""

    def old_flags(self) -> dict[str, Any]:
        return {"branch_negatives": True}


@TERMS.add("rotation_negatives",
           part="ropelab.models.terms.rotation_negatives:RotationNegatives")
@dataclass
class RotationNegativesConfig(TermConfig):
    """The first rows' next frames, turned 20-160 degrees, as hard negatives of every row."""

    count: int = 64  # how many rows' next frames (at most the batch's rows)

    def old_flags(self) -> dict[str, Any]:
        return {"rotation_negatives": self.count}


@TERMS.add("segmenter", part="ropelab.models.terms.segmenter:Segmenter")
@dataclass
class SegmenterConfig(TermConfig):
    """A small U-Net from the frame to the rope's mask, trained on the stored masks
    (data.masks: privileged); the model's descriptor of a frame is then that of its mask."""

    weight: float = 1.0  # the term's weight (> 0)
    width: int = 16  # channels of the first level (doubled at each of the two below it)
    # BCE weight of rope pixels (a few hundred of the 4096 a frame): about the table-to-rope
    # ratio, so the net marks every likely rope pixel first and the Dice term then trims them
    pos_weight: float = 10.0


@TERMS.add("true_masks", part="ropelab.models.terms.true_masks:TrueMasks")
@dataclass
class TrueMasksConfig(TermConfig):
    """The descriptor targets from the stored rope masks (data.masks), not the colour
    threshold: privileged training of the metric and change terms, without a segmenter."""


def _changed(values: dict[str, tuple[Any, Any]]) -> dict[str, Any]:
    """{flag: value} for the (value, old default) pairs whose value is not the default."""
    return {k: v for k, (v, default) in values.items() if v != default}


def default_terms() -> dict[str, TermConfig]:
    """The paper's model: InfoNCE alone."""
    return {REQUIRED_TERM: InfoNCEConfig()}


def term_order(name: str) -> int:
    """Where a part runs: registration order (built-ins first), so a model's loss sums its
    terms in the same order however a config lists them."""
    return TERMS.names().index(name)


def parse_terms(raw: Mapping[str, Any], where: str) -> dict[str, TermConfig]:
    """`model.terms` as settings objects, in `term_order`: each value a mapping of its part's
    fields (None or {} for the defaults) or already its settings; UserError for an unknown
    name (listing the known ones), a bad field, or no `info_nce`."""
    if not isinstance(raw, Mapping):
        raise UserError(f"config {where}: expected a mapping of term name -> settings, got "
                        f"{raw!r}")
    terms: dict[str, TermConfig] = {}
    for name, value in raw.items():
        cls = TERMS.get(str(name)).obj
        if isinstance(value, cls):
            terms[str(name)] = value
        elif value is None or isinstance(value, Mapping):
            terms[str(name)] = from_dict(cls, dict(value or {}), f"{where}.{name}")
        else:
            raise UserError(f"config {where}.{name}: expected a mapping of {name}'s fields, "
                            f"got {value!r}")
    if REQUIRED_TERM not in terms:
        raise UserError(f"config {where}: every contrastive model has the term {REQUIRED_TERM}"
                        f" (add `{REQUIRED_TERM}: {{}}`; `{{weight: 0}}` leaves it untrained)")
    return {n: terms[n] for n in sorted(terms, key=term_order)}


def term_help() -> str:
    """One line per registered term (its settings' first docstring line and fields), for
    `ropelab train --help`; a plugin term not yet imported is listed by its entry point."""
    lines = ["terms (model.terms: NAME -> settings; default {info_nce: {}}; e.g. --set "
             "'model.terms={info_nce: {}, change: {weight: 1.0, head: 512}}'):"]
    for name in TERMS.names():
        try:
            cls = TERMS.get(name).obj
        except UserError as e:  # a broken plugin: list it, with why
            lines.append(f"  {name}: {e}")
            continue
        doc = (cls.__doc__ or "").strip().splitlines()[0]
        fields = ", ".join(f.name for f in dataclasses.fields(cls)) or "no fields"
        lines.append(f"  {name}: {doc} [{fields}]")
    return "\n".join(lines)


# ---- the flags the parts replace ------------------------------------------------------------
# old ContrastiveConfig field -> (term, field of its settings); metric_cost sets both terms'
OLD_FLAGS: dict[str, tuple[str, str | None]] = {
    "info_nce_weight": ("info_nce", "weight"), "own_negative": ("info_nce", "own_negative"),
    "prediction_weight": ("prediction", "weight"),
    "metric_weight": ("metric", "weight"), "metric_cost": ("metric", "cost"),
    "metric_head": ("metric", "head"), "metric_mode": ("metric", "mode"),
    "change_weight": ("change", "weight"), "change_head": ("change", "head"),
    "branch_negatives": ("branch_negatives", None),
    "rotation_negatives": ("rotation_negatives", "count"),
}
# each flag's old default: a flag at it changes nothing (old run directories hold them all)
OLD_DEFAULTS: dict[str, Any] = {
    "info_nce_weight": 1.0, "own_negative": False, "prediction_weight": 0.0,
    "metric_weight": 0.0, "metric_cost": "sw", "metric_head": 0, "metric_mode": "pairs",
    "change_weight": 0.0, "change_head": 0, "branch_negatives": False, "rotation_negatives": 0,
}
# a term that the flags switch on and off: its flag, and the value that means "off"
SWITCHES = {"prediction": ("prediction_weight", 0.0), "metric": ("metric_weight", 0.0),
            "change": ("change_weight", 0.0), "branch_negatives": ("branch_negatives", False),
            "rotation_negatives": ("rotation_negatives", 0)}
_warned: set[str] = set()


def upgrade_old_flags(data: Mapping[str, Any]) -> dict[str, Any]:
    """`data` (a contrastive model's settings) with the old flags folded into `terms`: a
    weight (or count, or branch_negatives) flag adds its term, or removes it at 0 / false; the
    other flags set fields of a term that is there. Each flag is warned about once, with its
    new spelling; a flag at its old default changes nothing. UserError for what the flags
    forbade (a head without the weight that trains it, a negative weight or count)."""
    flags = {k: data[k] for k in OLD_FLAGS if k in data}
    out = {k: v for k, v in data.items() if k not in OLD_FLAGS}
    if not flags:
        return out
    terms = {str(n): _raw(v) for n, v in dict(out.get("terms") or default_terms()).items()}
    for flag, value in flags.items():
        if value != OLD_DEFAULTS[flag]:
            _warn(flag, value)
    for term, (flag, off) in SWITCHES.items():
        if flag not in flags:
            continue
        value = flags[flag]
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value < 0:
            raise UserError(f"{flag} must be >= 0, got {value}")
        if value == off:
            terms.pop(term, None)
        else:
            _, field = OLD_FLAGS[flag]
            terms.setdefault(term, {}).update({field: value} if field else {})
    for flag, value in flags.items():
        term, field = OLD_FLAGS[flag]
        if term in SWITCHES and SWITCHES[term][0] == flag or field is None:
            continue  # done above
        targets = ("metric", "change") if flag == "metric_cost" else (term,)
        present = [t for t in targets if t in terms or t not in SWITCHES]
        if not present and value != OLD_DEFAULTS[flag]:
            weight = SWITCHES[term][0]
            raise UserError(f"{flag} needs {weight} > 0, which trains it (new spelling: "
                            f"model.terms.{term})")
        for t in present:
            terms.setdefault(t, {})[field] = value
    out["terms"] = terms
    return out


def _raw(value: Any) -> dict[str, Any]:
    """A term's settings as a plain mapping, from settings or a mapping (None: defaults)."""
    if dataclasses.is_dataclass(value):
        return to_dict(value)
    return dict(value or {})


def _warn(flag: str, value: Any) -> None:
    if flag in _warned:
        return
    _warned.add(flag)
    term, field = OLD_FLAGS[flag]
    spelled = f"{term}: {{}}" if field is None else f"{term}: {{{field}: {value!r}}}"
    log.warning("model.%s is deprecated and goes in the next release: write it as a part, "
                "model.terms: {%s} (`ropelab train --help` lists the terms)", flag, spelled)


@TERMS.add("critic", part="ropelab.models.terms.critic:Critic")
@dataclass
class CriticConfig(TermConfig):
    """A goal critic phi(z_t, a_t) . psi(z_g) by InfoNCE on later frames (plan.critic_cost)."""

    weight: float = 1.0  # the term's weight (> 0)
    # the positive of row (o_t, a_t) is the frame k steps later, k in 1..(frames left in the
    # window), P(k) proportional to discount^(k-1): the discounted future the score estimates
    # (Eysenbach et al. 2022); 1.0 draws k uniformly
    discount: float = 0.8
    width: int = 256  # hidden width of the two MLP heads
    dim: int = 64  # size of phi and psi, whose inner product is the score
    # the share of the critic's gradient that reaches the encoder (1: all of it); 0, the
    # heads on detached latents, leaves the model's latent as without the critic, and trained
    # both the critic and InfoNCE better (docs/training.md, "The goal critic")
    encoder_grad: float = 0.0
