"""Controllers: what chooses the next action in an evaluation episode.

All controllers draw from the episode's rng in the same way (`sample_candidates`), so on the
same episode the learned planner and the oracle (with the same K) consider the same first
candidates, and `random` executes the first candidate the others would have scored.

- `ModelController`: MPC over a trained WorldModel (plan.mpc).
- `RandomController`: one random action on the rope (CFM's sampler) per step.
- `NoopController`: the zero displacement (0, 0, 0, 0). It IS stepped through the simulator:
  the picked link is already within the drag tolerance of its target, so no force is applied
  and only the `settle_steps` physics steps run on a rope at rest. This keeps one rollout code
  path for every controller; the error curve of noop shows the (near-zero) drift of settling.
- `OracleController`: tries K candidates in the true simulator (get_state / set_state on the
  episode's own world, so DR is the same) and returns the one with the smallest true geom error
  after the action: the bound for a greedy one-step planner with a perfect model. It needs
  the goal's link positions, so it exists only for episodes whose goal state is known.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ropelab.config import EvalConfig, PlanConfig
from ropelab.eval.episodes import Episode
from ropelab.eval.metrics import geom_error
from ropelab.plan.mpc import MPCPlanner
from ropelab.plan.samplers import sample_candidates
from ropelab.sim.world import RopeWorld
from ropelab.utils.device import resolve_device
from ropelab.utils.errors import UserError

CONTROLLERS = ("random", "noop", "oracle")


class Controller:
    """Chooses actions for one episode at a time: `reset(episode, world)`, then `act`."""

    name: str = "controller"

    def reset(self, episode: Episode, world: RopeWorld) -> None:
        """Start `episode`; `world` is already at its start state."""
        self.episode = episode

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The (4,) float32 action to execute, given the current image."""
        raise NotImplementedError


class ModelController(Controller):
    """One-step (or horizon) MPC with a trained model; the goal image is encoded at reset."""

    def __init__(self, planner: MPCPlanner, name: str) -> None:
        self.planner = planner
        self.name = name

    def reset(self, episode: Episode, world: RopeWorld) -> None:
        super().reset(episode, world)
        self.planner.set_goal(episode.goal_image)

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.planner.act(image, rng)


class RandomController(Controller):
    """A random action on the rope every step."""

    name = "random"

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return sample_candidates(image, rng, 1)[0]


class NoopController(Controller):
    """The zero displacement every step (see the module docstring)."""

    name = "noop"

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.zeros(4, dtype=np.float32)


class OracleController(Controller):
    """Greedy one-step search with the true simulator over `candidates` random actions."""

    name = "oracle"

    def __init__(self, candidates: int) -> None:
        if candidates < 1:
            raise UserError("eval.oracle_candidates must be >= 1")
        self.candidates = candidates
        self.last_best_error = float("nan")  # true error the chosen action leads to

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        candidates = sample_candidates(image, rng, self.candidates)
        start = world.get_state()
        errors = np.empty(len(candidates))
        for i, action in enumerate(candidates):
            world.set_state(start)
            world.step(action)
            errors[i] = geom_error(world.links(), self.episode.goal_links)
        world.set_state(start)  # the rollout executes the choice from the unchanged state
        best = int(np.argmin(errors))
        self.last_best_error = float(errors[best])
        return candidates[best]


def has_checkpoint(run: Path) -> bool:
    """True when `run` holds checkpoints/best.pt or checkpoints/last.pt."""
    from ropelab.train.checkpoint import checkpoint_path

    return any(checkpoint_path(run, w).is_file() for w in ("best", "last"))


def load_run_planner(run: Path, plan: PlanConfig, device: torch.device) -> MPCPlanner:
    """An MPCPlanner over the run's best checkpoint (its last one if it has no best)."""
    from ropelab.train.checkpoint import checkpoint_path, load_model

    run = Path(run)
    if not run.is_dir():
        raise UserError(f"run directory not found: {run}")
    if not has_checkpoint(run):
        raise UserError(f"{run} has no checkpoint (checkpoints/best.pt or last.pt): "
                        "train it first with `ropelab train --out RUN`")
    which = "best" if checkpoint_path(run, "best").is_file() else "last"
    return MPCPlanner(load_model(run, which=which, device=device), plan, device)


def build_controller(name_or_run: str | Path, plan: PlanConfig, eval_cfg: EvalConfig,
                     device: torch.device | None = None) -> Controller:
    """A reference controller by name (random, noop, oracle), or MPC over a run directory."""
    if isinstance(name_or_run, str) and name_or_run in CONTROLLERS:
        if name_or_run == "random":
            return RandomController()
        if name_or_run == "noop":
            return NoopController()
        return OracleController(eval_cfg.oracle_candidates)
    planner = load_run_planner(Path(name_or_run), plan, device or resolve_device())
    return ModelController(planner, planner.model.cfg.method)
