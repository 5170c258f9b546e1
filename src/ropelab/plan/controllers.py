"""Controllers: what chooses the next action in an evaluation episode, registered by name.

All controllers draw from the episode's rng in the same way (`sample_candidates`), so on the
same episode the learned planner and the oracle (with the same K) consider the same first
candidates, and `random` executes the first candidate the others would have scored.

- `ModelController`: MPC over a trained WorldModel (plan.mpc); built from a run directory.
- `random`: one random action on the rope (CFM's sampler) per step.
- `noop`: the zero displacement (0, 0, 0, 0). It IS stepped through the simulator: the picked
  link is already within the drag tolerance of its target, so no force is applied and only
  the `settle_steps` physics steps run on a rope at rest. This keeps one rollout code path for
  every controller; the error curve of noop shows the (near-zero) drift of settling.
- `oracle`: tries K candidates in the true simulator (get_state / set_state on the episode's
  own world, so DR is the same) and returns the one with the smallest true geom error after
  the action: the bound for a greedy one-step planner with a perfect model. It needs the
  goal's link positions, so it exists only for episodes whose goal state is known.
  `oracle_cem` is the same with the learned planners' multi-step search (plan.optimizers
  "cem": K sequences of `eval.oracle_cem_horizon` actions, `eval.oracle_cem_iterations`
  rounds keeping `plan.cem_elites` elites, each sequence simulated from the current state,
  the first action executed): the bound for that planner with a perfect model, which
  separates what the planner can do from what the model gets wrong.
- `oracle_<cost>` (one per image cost of `task.IMAGE_COSTS`: sw, blur4, blur8, pixel, xor):
  the true simulator's next frames scored by that image cost; `latent_oracle` (needs a run):
  scored by the run's own latent distance. Their G is the ceiling of the cost: what a planner
  with a perfect model and that cost would reach (docs/evaluation.md, "Cost ceilings").

A controller is registered with a factory, `(ControllerContext) -> Controller`, and facts the
rest of ropelab reads from the registry instead of from lists of names:
- `cost(step: StepCosts, plan, eval) -> seconds` of its search per action, beyond executing
  the action (the study's cost estimate);
- `oracle=True`: it searches in the true simulator, so `eval.oracle_episodes` applies and its
  records are cached per episode list (evaluate);
- `needs_run=True`: it scores with a trained model (`ropelab eval --run RUN --controller X`);
- `reference=True`: one end of the gap closure G (noop is 0, the oracle 1), so the report
  gives it no G of its own; every other controller (random, the cost ceilings) gets one;
- `depends_on`: the config fields (dotted `section.field`, or a tuple of them) its records
  depend on besides the episode list, by the name its cache key gives each: the key of the
  oracles' record cache (evaluate); a true-simulator search without it is keyed on every
  plan and eval field.

A controller is told only the goal (its image, and its links where known) at `reset`: that is
all a planner can know, and it keeps this package free of the evaluation's episode records.
This module imports neither torch nor MuJoCo: the CLI lists the registry for --help.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ropelab.config import EvalConfig, PlanConfig
from ropelab.plan.optimizers import OPTIMIZERS, Search
from ropelab.plan.samplers import sample_candidates
from ropelab.task import ACTION_DIM, IMAGE_COSTS, geom_error
from ropelab.utils.errors import UserError
from ropelab.utils.registry import Registry

if TYPE_CHECKING:
    import torch

    from ropelab.plan.mpc import MPCPlanner
    from ropelab.sim.world import RopeWorld

CONTROLLERS = Registry("controller", "ropelab.controllers", required=("cost",))


@dataclass(frozen=True)
class ControllerContext:
    """What a controller factory may use."""

    plan: PlanConfig
    eval: EvalConfig
    run: Path | None = None  # a trained run, for controllers registered with needs_run
    device: str = "cpu"  # where a model runs (utils.device.resolve_device)


@dataclass(frozen=True)
class StepCosts:
    """Unit costs (seconds) a controller's `cost` prices its search with (study.estimate)."""

    action_s: float  # one simulated pick-and-drag, no render
    render_s: float  # one 64x64 render
    model_s: float = 0.0  # one batched planning call of the row's model (needs_run)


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


class SimulatedSearch(Controller):
    """Search with the true simulator: every candidate sequence is simulated from the current
    state and scored by `outcome_costs` of the states it reaches; the best sequence's first
    action is executed. The oracle scores by the true geom error."""

    def __init__(self, name: str, search: Search, optimizer: str = "random") -> None:
        if search.candidates < 1 or search.horizon < 1:
            raise UserError("eval.oracle_candidates and eval.oracle_cem_horizon must be >= 1")
        if search.iterations and not 1 <= search.elites <= search.candidates:
            raise UserError("plan.cem_elites must be between 1 and eval.oracle_candidates")
        self.name, self.search, self.optimizer = name, search, OPTIMIZERS.get(optimizer).obj
        self.last_best_error = float("nan")  # the cost the chosen sequence leads to

    def outcome_costs(self, world: RopeWorld, start: np.ndarray, seqs: np.ndarray
                      ) -> np.ndarray:
        """(K,) costs of the candidate sequences (K, H, 4), each simulated from `start`."""
        raise NotImplementedError

    def act(self, world: RopeWorld, image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        start = world.get_state()
        best, self.last_best_error = self.optimizer(
            image, rng, self.search, lambda seqs: self.outcome_costs(world, start, seqs))
        world.set_state(start)  # the rollout executes the choice from the unchanged state
        return best[0]


class OracleController(SimulatedSearch):
    """The true geom error after each candidate sequence (module docstring): greedy one-step
    over `candidates` random actions, or (horizon > 1) CEM over sequences."""

    name = "oracle"

    def __init__(self, candidates: int, horizon: int = 1, cem_iterations: int = 0,
                 cem_elites: int = 1, name: str = "oracle") -> None:
        super().__init__(name, Search(candidates, horizon, cem_iterations, cem_elites),
                         "cem" if cem_iterations else "random")

    def reset(self, goal_image: np.ndarray, goal_links: np.ndarray | None = None) -> None:
        if goal_links is None:
            raise UserError("the oracle needs the goal's link positions (a named or held-out "
                            "goal), not a goal image alone")
        super().reset(goal_image, goal_links)

    def outcome_costs(self, world: RopeWorld, start: np.ndarray, seqs: np.ndarray
                      ) -> np.ndarray:
        errors = np.empty(len(seqs))
        for i, seq in enumerate(seqs):
            world.set_state(start)
            for action in seq:
                world.step(action)
            errors[i] = geom_error(world.links(), self.goal_links)
        return errors


class ImageCostOracle(SimulatedSearch):
    """True dynamics, an image cost: each candidate is simulated and its next frame scored
    against the goal image by `cost` (task.IMAGE_COSTS), so the controller's G is the ceiling
    a planner with a perfect model and that cost reaches. The learned planners' costs get
    their ceiling from `LatentOracle`."""

    def __init__(self, name: str, candidates: int,
                 cost: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> None:
        super().__init__(name, Search(candidates, 1))
        self.cost = cost

    def outcome_costs(self, world: RopeWorld, start: np.ndarray, seqs: np.ndarray
                      ) -> np.ndarray:
        return self.cost(simulate_next_frames(world, start, seqs), self.goal_image)


class LatentOracle(ImageCostOracle):
    """True dynamics, the model's own cost: each candidate's true next frame is encoded and
    scored by the model's distance to the encoded goal. Separates the cost (its latent
    distance) from the dynamics (its forward model): its G is the ceiling of the cost."""

    def __init__(self, planner: MPCPlanner, candidates: int) -> None:
        super().__init__("latent_oracle", candidates, self._score)
        self.planner = planner

    def reset(self, goal_image: np.ndarray, goal_links: np.ndarray | None = None) -> None:
        super().reset(goal_image, goal_links)
        self.planner.set_goal(goal_image)

    def _score(self, images: np.ndarray, goal_image: np.ndarray) -> np.ndarray:
        return self.planner.score_images(images)


def simulate_next_frames(world: RopeWorld, start: np.ndarray, seqs: np.ndarray) -> np.ndarray:
    """uint8 (K, H, W, 3): the frame after each one-step candidate (K, 1, 4) from `start`."""
    frames = []
    for seq in seqs:
        world.set_state(start)
        world.step(seq[0])
        frames.append(world.render())
    return np.stack(frames)


def _executed_only(step: StepCosts, plan: PlanConfig, eval_cfg: EvalConfig) -> float:
    return 0.0


@CONTROLLERS.add("random", cost=_executed_only)
def _random(ctx: ControllerContext) -> Controller:
    return RandomController()


@CONTROLLERS.add("noop", reference=True, cost=_executed_only)
def _noop(ctx: ControllerContext) -> Controller:
    return NoopController()


ORACLE_DEPENDS_ON = {"k": "eval.oracle_candidates", "actions": "plan.actions"}


@CONTROLLERS.add("oracle", oracle=True, reference=True, depends_on=ORACLE_DEPENDS_ON,
                 cost=lambda step, plan, e: e.oracle_candidates * step.action_s)
def _oracle(ctx: ControllerContext) -> Controller:
    return OracleController(ctx.eval.oracle_candidates)


@CONTROLLERS.add("oracle_cem", oracle=True,
                 depends_on={**ORACLE_DEPENDS_ON, "horizon": "eval.oracle_cem_horizon",
                             "cem": ("eval.oracle_cem_iterations", "plan.cem_elites")},
                 cost=lambda step, plan, e: e.oracle_candidates * e.oracle_cem_horizon
                 * (1 + e.oracle_cem_iterations) * step.action_s)
def _oracle_cem(ctx: ControllerContext) -> Controller:
    e = ctx.eval
    return OracleController(e.oracle_candidates, e.oracle_cem_horizon, e.oracle_cem_iterations,
                            ctx.plan.cem_elites, name="oracle_cem")


def _simulate_and_render(step: StepCosts, plan: PlanConfig, e: EvalConfig) -> float:
    return e.oracle_candidates * (step.action_s + step.render_s)


for _name in IMAGE_COSTS.names():
    CONTROLLERS.add(f"oracle_{_name}", oracle=True, depends_on=ORACLE_DEPENDS_ON,
                    cost=_simulate_and_render)(
        lambda ctx, cost=_name: ImageCostOracle(f"oracle_{cost}", ctx.eval.oracle_candidates,
                                                IMAGE_COSTS.get(cost).obj))


@CONTROLLERS.add("latent_oracle", oracle=True, needs_run=True,
                 cost=lambda step, plan, e: _simulate_and_render(step, plan, e)
                 + step.model_s * e.oracle_candidates / plan.candidates)
def _latent_oracle(ctx: ControllerContext) -> Controller:
    from ropelab.utils.device import resolve_device

    planner = load_run_planner(ctx.run, ctx.plan, resolve_device(ctx.device))
    return LatentOracle(planner, ctx.eval.oracle_candidates)


def load_run_planner(run: Path, plan: PlanConfig, device: torch.device) -> MPCPlanner:
    """An MPCPlanner over the run's best checkpoint (its last one if it has no best)."""
    from ropelab.plan.mpc import MPCPlanner
    from ropelab.train.checkpoint import load_model

    return MPCPlanner(load_model(Path(run), which="best", device=device), plan, device)


def build_controller(name: str | None, plan: PlanConfig, eval_cfg: EvalConfig,
                     run: Path | None = None, device: str = "cpu") -> Controller:
    """The registered controller `name`, or MPC over `run` when `name` is None."""
    if name is None:
        if run is None:
            raise UserError("give a controller name or a run directory")
        from ropelab.utils.device import resolve_device

        planner = load_run_planner(Path(run), plan, resolve_device(device))
        return ModelController(planner, planner.model.cfg.method)
    entry = CONTROLLERS.get(name)
    if entry.meta.get("needs_run") and run is None:
        raise UserError(f"controller {name!r} scores with a trained model: give --run RUN")
    return entry.obj(ControllerContext(plan, eval_cfg, Path(run) if run else None, device))
