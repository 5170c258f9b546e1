"""`RopeEnv`: the rope world as a gymnasium environment, `ropelab/Rope-v0` (registered by
`import ropelab`, see `ropelab/__init__.py`).

Observation: the 64x64 uint8 RGB image; action: Box(-1, 1, (4,)) float32 pick-and-drag (see
`ropelab.sim`). Episodes never terminate by themselves (the task is defined by the planner's
goal); `max_episode_steps` truncates. Every random draw comes from `self.np_random`, seeded by
`reset(seed=...)`.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ropelab.config import RandomizationConfig, SimConfig
from ropelab.sim.world import RopeWorld
from ropelab.task import ACTION_DIM


class RopeEnv(gymnasium.Env):
    """Gymnasium view of `RopeWorld`; info has the picked `link` and `physics_steps`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, sim: SimConfig | None = None,
                 randomization: RandomizationConfig | None = None,
                 render_mode: str | None = "rgb_array") -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not supported; use 'rgb_array'")
        self.render_mode = render_mode
        self.world = RopeWorld(sim, randomization)
        size = self.world.sim.image_size
        self.observation_space = spaces.Box(0, 255, (size, size, 3), dtype=np.uint8)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict]:
        """New random initial shape (and DR draw) from the seeded generator.

        `options={"state": s}` starts from a stored physics state instead (and
        `options={"dr": params}` applies stored DR parameters), to replay an episode.
        """
        super().reset(seed=seed)
        options = options or {}
        if "state" in options:
            self.world.apply_dr(options.get("dr"))
            self.world.set_state(np.asarray(options["state"]))
        else:
            self.world.reset(self.np_random)
        return self.world.render(), {"dr": self.world.dr_params()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """One pick-and-drag; reward 0 (goals live in the planner), never terminates."""
        info = self.world.step(np.asarray(action, dtype=np.float32))
        return self.world.render(), 0.0, False, False, info

    def render(self, size: int | None = None) -> np.ndarray:  # type: ignore[override]
        """uint8 RGB image of the current state (any size; default the observation size)."""
        return self.world.render(size)

    def links(self) -> np.ndarray:
        """(n_links, 2) link positions in metres."""
        return self.world.links()

    def get_state(self) -> np.ndarray:
        """Physics state vector (see RopeWorld.get_state)."""
        return self.world.get_state()

    def set_state(self, state: np.ndarray) -> None:
        """Restore a physics state."""
        self.world.set_state(state)

    def close(self) -> None:
        """Free the renderers."""
        self.world.close()
