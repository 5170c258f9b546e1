"""A training term from a package of its own (a ropelab plugin): slowness, the mean squared
distance between the latents of consecutive frames, which pulls a drag's two frames together
against InfoNCE's push apart."""

from dataclasses import dataclass

from torch import Tensor

from ropelab.config.terms import TERMS, TermConfig
from ropelab.models.terms.base import Step, Term, weight_of


class Slowness(Term):
    """weight * mean ||z_{t+1} - z_t||^2 over the batch's transitions."""

    adds = ("slowness",)
    trains_latent = True

    def __init__(self, cfg: "SlownessConfig", model) -> None:
        super().__init__(cfg, model)
        self.weight = weight_of(cfg, "slowness")

    def loss(self, step: Step) -> tuple[Tensor, dict[str, Tensor]]:
        enc = step.enc
        slowness = (enc.z_next - enc.state_of_rows(enc.z_t)).pow(2).sum(-1).mean()
        return self.weight * slowness, {"slowness": slowness}


@TERMS.add("slowness", part=Slowness)
@dataclass
class SlownessConfig(TermConfig):
    """Consecutive frames' latents pulled together (a plugin's term)."""

    weight: float = 0.1  # the term's weight (> 0)
