"""The prediction term: ||f(z_t, a_t) - z_{t+1}||^2 (the target's gradient stopped), in the
planner's space (through the metric head if there is one): the planner scores predictions by
their distance, so in a shaped metric the prediction's own error is what it pays for."""

from __future__ import annotations


from torch import Tensor

from ropelab.config.terms import PredictionConfig
from ropelab.models.terms.base import Host, Step, Term, weight_of



class Prediction(Term):
    """The forward model's error in the planning cost's space."""

    adds = ("prediction",)
    trains_latent = True
    cfg: PredictionConfig

    def __init__(self, cfg: PredictionConfig, model: Host) -> None:
        super().__init__(cfg, model)
        self.weight = weight_of(cfg, "prediction")

    def loss(self, step: Step) -> tuple[Tensor, dict[str, Tensor]]:
        features = step.model.cost_features
        error = (features(step.z_pred)
                 - features(step.enc.z_next).detach()).pow(2).sum(-1).mean()
        return self.weight * error, {"prediction": error}
