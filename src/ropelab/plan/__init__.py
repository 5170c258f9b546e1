"""ropelab.plan: model-predictive control over a WorldModel and the reference controllers.

`MPCPlanner` is the paper's one-step planner (and optional horizon H with random shooting or
CEM); `build_controller` gives MPC over a run directory or the random / noop / oracle
controllers; `plan_episode` is the `ropelab plan` verb.
"""

from ropelab.plan.controllers import (CONTROLLERS, Controller, ModelController, NoopController,
                                      OracleController, RandomController, build_controller)
from ropelab.plan.episode import plan_episode
from ropelab.plan.mpc import MPCPlanner

__all__ = ["CONTROLLERS", "Controller", "MPCPlanner", "ModelController", "NoopController",
           "OracleController", "RandomController", "build_controller", "plan_episode"]
