"""ropelab.plan: model-predictive control over a WorldModel, the controllers and the planner
optimizers (both registries: `CONTROLLERS`, `OPTIMIZERS`).

`MPCPlanner` is the paper's one-step planner (and optional horizon H with a registered
optimizer); `build_controller` gives a registered controller or MPC over a run directory;
`plan_episode` is the `ropelab plan` verb. Names load on first use (PEP 562): the registries
come without torch or MuJoCo.
"""

import importlib
from typing import Any

_EXPORTS = {"CONTROLLERS": "controllers", "Controller": "controllers",
            "ModelController": "controllers", "NoopController": "controllers",
            "OracleController": "controllers", "RandomController": "controllers",
            "build_controller": "controllers", "OPTIMIZERS": "optimizers",
            "MPCPlanner": "mpc", "plan_episode": "episode"}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"ropelab.plan.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'ropelab.plan' has no attribute {name!r}")
