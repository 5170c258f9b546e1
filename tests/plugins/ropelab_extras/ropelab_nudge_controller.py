"""A controller: a random pick on the rope, dragged a fifth of the way a random action drags."""

import numpy as np

from ropelab.plan.controllers import CONTROLLERS, Controller
from ropelab.plan.samplers import sample_candidates


class Nudge(Controller):
    name = "nudge"

    def act(self, world, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        action = sample_candidates(image, rng, 1)[0]
        action[2:] *= 0.2
        return action


@CONTROLLERS.add("nudge", cost=lambda step, plan, eval_cfg: 0.0)  # no search beyond the drag
def nudge(ctx) -> Controller:
    return Nudge()
