"""Planner-driven data (`ropelab collect --planner RUN`): one round of data aggregation.

A trained run's MPC planner chooses the drags of the last `data.planner_trajectories`
training trajectories, each toward a goal of its own; a share `data.planner_epsilon` of the
drags stays random (the data's own sampler), so the states next to the planner's path are
covered too, as in DAgger-style aggregation with epsilon-greedy exploration (0.2: two of
ten drags on average). Every other shard, the first `trajectories - planner_trajectories`
training trajectories and the whole test split, is exactly the shard a random collection
with the same seed makes (shards are pure in (seed, split, index)): so the evaluation
episodes, drawn from the test split, are those of the random data set, and planner data
replaces random data at the same number of transitions.

Goals come from the training distribution, never from the evaluation: per trajectory, from
its own stream `make_rng(trajectory seed, GOAL_STREAM)`, with probability 1/2 each,
- "state": the final state of a fresh random rollout (a reset and `data.length` random drags
  from that stream, not from any test trajectory's): a shape like the data set's own frames;
- "straight": a straight rope through the table centre at a random angle at least
  STRAIGHT_GOAL_MARGIN_DEG from the evaluation's straight goals (0, 45, 90, 135), because
  the learned planners stall next to straight shapes, which random drags rarely reach.
The goal image is rendered in the trajectory's own world (its DR visuals, as the evaluation
renders its goals). Each planner-driven shard records the goals (goal_obs, goal_links,
goal_states, goals.json) and which drags the planner chose (planned.npy).

Same seed, same bytes: the planner runs on the CPU in fp32 with one torch thread per worker,
and the run enters the data set's identity by its checkpoint's sha256 and the planning
settings (the manifest's `config.planner`), so a different run never resumes into the same
directory. A missing or unloadable run is one UserError before anything is written.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ropelab.config import Config, PlanConfig, SimConfig, from_dict, to_dict
from ropelab.data.identity import recorded
from ropelab.data.collect import GOAL_STREAM, PolicySpec, TrajectoryGoal, collect
from ropelab.plan.mpc import MPCPlanner
from ropelab.task import PAPER_GOALS, straight_goal_angles
from ropelab.utils.errors import UserError
from ropelab.utils.io import sha256_file
from ropelab.utils.seeding import make_rng

# the paper's straight goals (task.GOALS; the same bytes whatever goal plugins are installed)
EVAL_STRAIGHT_ANGLES = tuple(straight_goal_angles(PAPER_GOALS).values())
STRAIGHT_GOAL_MARGIN_DEG = 7.5  # a straight goal's angle keeps this far from each of them
GOAL_KINDS = ("state", "straight")  # drawn with probability 1/2 each


def angle_distance_deg(a: float, b: float) -> float:
    """Distance of two straight-rope angles in degrees, modulo 180 (a line has no head)."""
    d = abs(a - b) % 180.0
    return min(d, 180.0 - d)


def straight_goal_angle(rng: np.random.Generator) -> float:
    """An angle in [0, 180) drawn uniformly from those at least STRAIGHT_GOAL_MARGIN_DEG from
    every EVAL_STRAIGHT_ANGLES (the gaps between them, less the margin at both ends)."""
    named = sorted(a % 180.0 for a in EVAL_STRAIGHT_ANGLES)
    lows = np.array(named) + STRAIGHT_GOAL_MARGIN_DEG
    highs = np.array([*named[1:], named[0] + 180.0]) - STRAIGHT_GOAL_MARGIN_DEG
    widths = np.maximum(highs - lows, 0.0)
    gap = int(rng.choice(len(widths), p=widths / widths.sum()))
    return float((lows[gap] + rng.uniform(0.0, widths[gap])) % 180.0)


def draw_goal(world: Any, sim: SimConfig, length: int, seed: int) -> TrajectoryGoal:
    """The goal of trajectory `seed` (module docstring), laid out in `world`, whose DR
    parameters it keeps for the goal image; the world is left at the goal."""
    from ropelab.sim.actions import sample_actions

    rng = make_rng(seed, GOAL_STREAM)
    kind = GOAL_KINDS[int(rng.integers(len(GOAL_KINDS)))]
    angle = None
    if kind == "straight":
        angle = straight_goal_angle(rng)
        world.set_links_straight(angle)
    else:
        params = world.dr_params()
        world.reset(rng)  # under DR this draws other parameters: they shape the goal only
        for _ in range(length):
            world.step(sample_actions(world.render(sim.image_size), rng, 1,  # hard: on the
                                      mask=world.pick_mask(sim.image_size))[0])  # segmentation
        state = world.get_state()
        world.apply_dr(params)
        world.set_state(state)
    return TrajectoryGoal(kind, angle, world.render(sim.image_size), world.links(),
                          world.get_state())


class PlannerPolicy:
    """Drives a trajectory toward its goal with `planner`; a share `epsilon` of the drags is
    random (the data's sampler). Implements `ropelab.data.collect.Policy`."""

    def __init__(self, planner: MPCPlanner, sim: SimConfig, length: int, epsilon: float):
        self.planner, self.sim, self.length, self.epsilon = planner, sim, length, epsilon

    def begin(self, world: Any, seed: int) -> TrajectoryGoal:
        """Draw trajectory `seed`'s goal and plan toward it from now on."""
        goal = draw_goal(world, self.sim, self.length, seed)
        self.planner.set_goal(goal.image)
        return goal

    def choose(self, image: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
        """A random drag with probability epsilon, else the planner's (rng: the trajectory's)."""
        from ropelab.sim.actions import sample_actions

        if rng.uniform() < self.epsilon:
            return sample_actions(image, rng, 1)[0], False
        return self.planner.act(image, rng), True


def planning_config(plan: PlanConfig) -> PlanConfig:
    """`plan` as collection runs it: fp32 (bf16 rounding would make the bytes depend on the
    CPU's support for it)."""
    return dataclasses.replace(plan, precision="fp32")


def load_planner(run: Path, plan: PlanConfig) -> MPCPlanner:
    """The run's planner on the CPU; one UserError (on one line) for a run that cannot give
    one: an unreadable checkpoint, or one that does not fit its method."""
    from ropelab.plan.controllers import load_run_planner

    try:
        return load_run_planner(run, plan, torch.device("cpu"))
    except Exception as e:  # torch's messages span several lines: keep the first
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise UserError(f"{run}: cannot build a planner from its checkpoint ({first})") \
            from None


def build_policy(run: str, sha256: str, plan: dict[str, Any], sim: dict[str, Any],
                 length: int, epsilon: float) -> PlannerPolicy:
    """A worker's policy (`PolicySpec.build`): one torch thread, the checkpoint checked
    against the sha256 the collection recorded, the planner loaded on the CPU."""
    from ropelab.train.checkpoint import resolve

    torch.set_num_threads(1)
    if sha256_file(resolve(Path(run), "best")) != sha256:
        raise UserError(f"{run}: its checkpoint changed during the collection; collect again "
                        "from a run that is not training")
    planner = load_planner(Path(run), from_dict(PlanConfig, plan))
    return PlannerPolicy(planner, from_dict(SimConfig, sim), length, epsilon)


def planner_spec(cfg: Config) -> PolicySpec:
    """The policy of `cfg.data.planner` and its record (the manifest's `config.planner`:
    run path, checkpoint file and sha256, method, planning settings, device, torch release);
    UserError for a run without a loadable checkpoint."""
    from ropelab.train.checkpoint import resolve

    run = Path(cfg.data.planner).resolve()
    checkpoint = resolve(run, "best")
    plan = planning_config(cfg.plan)
    planner = load_planner(run, plan)
    sha = sha256_file(checkpoint)
    settings = {k: v for k, v in recorded(plan).items() if k != "actions"}
    record = {"run": str(run), "checkpoint": checkpoint.name, "sha256": sha,
              "method": planner.model.cfg.method, "plan": settings, "device": "cpu",
              "torch": torch.__version__}
    return PolicySpec(build_policy, (str(run), sha, to_dict(plan), to_dict(cfg.sim),
                                     cfg.data.length, cfg.data.planner_epsilon), record)


def collect_with_planner(cfg: Config, out: Path, resume: bool = False) -> Path:
    """Collect `cfg.data` into `out` with the last `data.planner_trajectories` training
    trajectories driven by the planner of run `data.planner` (module docstring); `out`."""
    if not cfg.data.planner:
        raise UserError("planner-driven data needs data.planner (--planner RUN)")
    spec = planner_spec(cfg)
    threads = torch.get_num_threads()  # an in-process collection sets 1; give it back
    try:
        return collect(cfg, Path(out), resume=resume, policy=spec)
    finally:
        torch.set_num_threads(threads)
