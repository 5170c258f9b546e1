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
  `oracle_cem` is the same with the learned planners' multi-step search (`search_sequence`:
  K sequences of `eval.oracle_cem_horizon` actions, `eval.oracle_cem_iterations` CEM rounds
  keeping `plan.cem_elites` elites, each
  sequence simulated from the current state, the first action executed): the bound for that
  planner with a perfect model, which separates what the planner can do from what the model
  gets wrong.

A controller is told only the goal (its image, and its links where known) at `reset`: that is
all a planner can know, and it keeps this package free of the evaluation's episode records.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ropelab.config import EvalConfig, PlanConfig
from ropelab.plan.mpc import MPCPlanner
from ropelab.plan.samplers import sample_candidates, search_sequence
from ropelab.sim.world import RopeWorld
from ropelab.task import ACTION_DIM, geom_error
from ropelab.utils.device import resolve_device
from ropelab.utils.errors import UserError

CONTROLLERS = ("random", "noop", "oracle", "oracle_cem")
# the controllers that search in the true simulator: cached, and `eval.oracle_episodes` applies
ORACLES = ("oracle", "oracle_cem")


class Controller:
    """Chooses actions for one episode at a time: `reset(goal_image, goal_links)`, then `act`."""

    name: str = "controller"

    def reset(self, goal_image: np.ndarray, goal_links: np.ndarray | None = None) -> None:
        """Start an episode toward the goal: its uint8 (H, W, 3) image, its (n_links, 2) links
        when known (named goals and held-out states; a goal PNG has none)."""
        self.goal_image, self.goal_links = goal_image, goal_links

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The (4,) float32 action to execute, given the current image."""
        raise NotImplementedError

    def trace(self) -> dict[str, float] | None:
        """What the last `act` predicted (a learned planner's costs), or None."""
        return None


class ModelController(Controller):
    """One-step (or horizon) MPC with a trained model; the goal image is encoded at reset."""

    def __init__(self, planner: MPCPlanner, name: str) -> None:
        self.planner = planner
        self.name = name

    def reset(self, goal_image: np.ndarray, goal_links: np.ndarray | None = None) -> None:
        super().reset(goal_image, goal_links)
        self.planner.set_goal(goal_image)

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.planner.act(image, rng)

    def trace(self) -> dict[str, float] | None:
        return dict(self.planner.last_search)


class RandomController(Controller):
    """A random action on the rope every step."""

    name = "random"

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return sample_candidates(image, rng, 1)[0]


class NoopController(Controller):
    """The zero displacement every step (see the module docstring)."""

    name = "noop"

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.zeros(ACTION_DIM, dtype=np.float32)


class OracleController(Controller):
    """Search with the true simulator: greedy one-step over `candidates` random actions, or
    (horizon > 1) `search_sequence`'s shooting + `cem_iterations` CEM rounds over sequences."""

    name = "oracle"

    def __init__(self, candidates: int, horizon: int = 1, cem_iterations: int = 0,
                 cem_elites: int = 1) -> None:
        if candidates < 1 or horizon < 1:
            raise UserError("eval.oracle_candidates and eval.oracle_cem_horizon must be >= 1")
        if cem_iterations and not 1 <= cem_elites <= candidates:
            raise UserError("plan.cem_elites must be between 1 and eval.oracle_candidates")
        self.candidates, self.horizon = candidates, horizon
        self.cem_iterations, self.cem_elites = cem_iterations, cem_elites
        self.last_best_error = float("nan")  # true error the chosen sequence leads to

    def reset(self, goal_image: np.ndarray, goal_links: np.ndarray | None = None) -> None:
        if goal_links is None:
            raise UserError("the oracle needs the goal's link positions (a named or held-out "
                            "goal), not a goal image alone")
        super().reset(goal_image, goal_links)

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        start = world.get_state()

        def true_errors(seqs: np.ndarray) -> np.ndarray:
            errors = np.empty(len(seqs))
            for i, seq in enumerate(seqs):
                world.set_state(start)
                for action in seq:
                    world.step(action)
                errors[i] = geom_error(world.links(), self.goal_links)
            return errors

        best, self.last_best_error = search_sequence(image, rng, self.candidates, self.horizon,
                                                     true_errors, self.cem_iterations,
                                                     self.cem_elites)
        world.set_state(start)  # the rollout executes the choice from the unchanged state
        return best[0]


def load_run_planner(run: Path, plan: PlanConfig, device: torch.device) -> MPCPlanner:
    """An MPCPlanner over the run's best checkpoint (its last one if it has no best)."""
    from ropelab.train.checkpoint import load_model

    return MPCPlanner(load_model(Path(run), which="best", device=device), plan, device)


def build_controller(name_or_run: str | Path, plan: PlanConfig, eval_cfg: EvalConfig,
                     device: torch.device | None = None) -> Controller:
    """A reference controller by name (random, noop, oracle), or MPC over a run directory."""
    if isinstance(name_or_run, str) and name_or_run in CONTROLLERS:
        if name_or_run == "random":
            return RandomController()
        if name_or_run == "noop":
            return NoopController()
        if name_or_run == "oracle_cem":
            oracle = OracleController(eval_cfg.oracle_candidates, eval_cfg.oracle_cem_horizon,
                                      eval_cfg.oracle_cem_iterations, plan.cem_elites)
            oracle.name = "oracle_cem"
            return oracle
        return OracleController(eval_cfg.oracle_candidates)
    planner = load_run_planner(Path(name_or_run), plan, device or resolve_device())
    return ModelController(planner, planner.model.cfg.method)
