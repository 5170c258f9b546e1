"""How long a study will take on this machine, from a few seconds of calibration.

Why: the same profile takes several times longer on an older fp32-only CPU than on one with
native bf16 (AMX) (docs/benchmarks.md, "`make demo` wall time per machine"), and only the
machine itself can tell which it is.

The model is a sum over the study's stages of (units of work) x (unit cost timed here):
- collect: resets and pick-and-drag transitions (physics), renders; divided over the workers;
- train: optimizer steps x one step of `ours` at the profile's batch and precision, scaled by
  each method's step cost relative to `ours` (METHOD_RATIOS, from `calibrate(all)`)
  and by the extra frames a variant encodes (rotated negatives), plus the per-epoch validation
  pass;
- eval: episodes x actions x (an executed action + the controller's choice): a controller's
  search is priced by its registry entry (`cost`: the oracle simulates K candidate drags), a
  learned method runs H batched planning calls per round of its optimizer (`rounds`);
- diagnose: the frames it encodes.
The stages are the study plan's (study.plan), so the estimate prices exactly what runs; a
method it has no cost ratio for is timed directly (`calibrate(methods=...)`).
It ignores process start-up beyond a constant per stage, and contention from other jobs, so
treat it as a guide: docs/benchmarks.md ("Estimates") shows how far it was off on finished
studies.

Tests switch the calibration off: with NOMINAL_ENV (`ROPELAB_NOMINAL_CALIBRATION=1`) in the
environment, `calibrate` times nothing and returns NOMINAL's unit costs, so `ropelab doctor`
and every study still price their stages, without seconds of timing a test does not check
(tests/conftest.py sets it; a test of the calibration itself removes it).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ropelab.config import Config, PlanConfig, SimConfig
from ropelab.plan.controllers import CONTROLLERS, StepCosts
from ropelab.plan.optimizers import OPTIMIZERS, Search
from ropelab.study.plan import Stage, StudyPlan
from ropelab.utils.errors import UserError
from ropelab.utils.timing import median_seconds

# Step and planning cost of each method relative to `ours` (train step at batch 128, planning
# one action at K = 100), per autocast precision, from
# `python -c "from ropelab.study.estimate import calibrate; print(calibrate(methods=ALL))"`;
# ratios move less across CPUs than seconds do, so one table serves every machine. Where each
# ratio was taken: docs/benchmarks.md, "Figures behind code comments".
METHOD_RATIOS: dict[str, dict[str, tuple[float, float]]] = {
    "bfloat16": {"ours": (1.0, 1.0), "cfm": (0.8, 0.55), "visual_forward": (1.4, 23.0),
                 "autoencoder": (1.4, 0.6), "planet": (0.5, 0.75)},
    "float32": {"ours": (1.0, 1.0), "cfm": (1.3, 1.1), "visual_forward": (1.05, 30.0),
                "autoencoder": (1.45, 0.75), "planet": (0.2, 0.5)},
}
PARALLEL_EFFICIENCY = 0.85  # two collection workers' scaling (docs/benchmarks.md, "Collection")
VALIDATION_COST = 0.35  # a forward-only batch costs about this fraction of a training step
STAGE_OVERHEAD_S = 3.0  # process start-up, model load, figures and files per stage
# One rotated negative (`rotation_negatives`) costs about this many of the 2B frames a step
# encodes: its rotation, its encoding and its column of logits. Fitted on one pair of stages of
# the same study, `ours rot64` against ours (docs/benchmarks.md, "Figures behind code
# comments").
ROTATION_NEGATIVE_COST = 1.76
# Timed / modelled seconds per kind of stage, fitted on one finished study (the bf16 demo on
# the Xeon: docs/benchmarks.md, "Figures behind code comments"): what the unit costs miss
# (collection's re-drawn unstable resets, checksums and fsyncs; the trainer's data loading and
# checkpoints; the workers' start-up and model loading). The fp32 demo, not used for the fit,
# is the check (docs/benchmarks.md, "Estimates").
FITTED = {"collect": 1.5, "train": 1.15, "eval": 1.2, "diagnose": 1.0}


NOMINAL_ENV = "ROPELAB_NOMINAL_CALIBRATION"  # "1": `calibrate` returns NOMINAL, times nothing
# Unit costs of the right order for a 2-core CPU in fp32 (seconds), for NOMINAL_ENV: an
# estimate from them is not this machine's, only a well-formed one
NOMINAL = {"reset_s": 0.03, "action_s": 0.008, "render_s": 0.0006, "train_step_s": 1.0,
           "plan_action_s": 0.005}


@dataclass
class Calibration:
    """Unit costs timed on this machine (seconds)."""

    reset_s: float  # one random initial shape (130 + 50 physics steps)
    action_s: float  # one pick-and-drag with its settling steps, no render
    render_s: float  # one 64x64 render
    precision: str  # the trainer's autocast dtype here ("bfloat16" or "float32")
    batch_size: int
    train_step_s: dict[str, float] = field(default_factory=dict)  # per method timed
    plan_action_s: dict[str, float] = field(default_factory=dict)  # per method timed
    cores: int = 1

    def method_cost(self, method: str) -> tuple[float, float]:
        """(train step s, planning s per action) of `method`: timed, or scaled from `ours`."""
        if method in self.train_step_s:
            return self.train_step_s[method], self.plan_action_s[method]
        if method not in METHOD_RATIOS[self.precision]:
            raise UserError(f"the estimate cannot price method {method!r}: time it with "
                            f"calibrate(methods=(..., {method!r}))")
        train_ratio, plan_ratio = METHOD_RATIOS[self.precision][method]
        return self.train_step_s["ours"] * train_ratio, self.plan_action_s["ours"] * plan_ratio


def _calibrate_physics(sim: SimConfig) -> tuple[float, float, float]:
    from ropelab.plan.samplers import picks_on, sample_candidates
    from ropelab.sim.world import RopeWorld

    rng = np.random.default_rng(0)
    world = RopeWorld(sim)
    try:
        reset_s = median_seconds(lambda: world.reset(rng), repeat=2)
        image = world.render()
        with picks_on(world.pick_mask()):  # the planners' pick rule (segmentation: hard)
            actions = iter(sample_candidates(image, rng, 16))
        action_s = median_seconds(lambda: world.step(next(actions)), repeat=5)
        render_s = median_seconds(world.render, repeat=10)
    finally:
        world.close()
    return reset_s, action_s, render_s


def synthetic_batch(model: Any, rows: int, seed: int = 0) -> dict[str, Any]:
    """A CPU batch of `rows` of the shape the method's data set view yields (random uint8
    images: a step's cost does not depend on what the images show)."""
    import torch

    gen = torch.Generator().manual_seed(seed)
    img = (64, 64, 3)
    if model.data_kind == "sequence":
        t = model.sequence_length()
        return {"obs": torch.randint(0, 256, (rows, t + 1, *img), dtype=torch.uint8,
                                     generator=gen),
                "action": torch.rand(rows, t, 4, generator=gen) * 2 - 1}
    return {"obs": torch.randint(0, 256, (rows, *img), dtype=torch.uint8, generator=gen),
            "next_obs": torch.randint(0, 256, (rows, *img), dtype=torch.uint8, generator=gen),
            "action": torch.rand(rows, 4, generator=gen) * 2 - 1}


def _calibrate_method(method: str, batch_size: int, precision: str,
                      candidates: int) -> tuple[float, float, str]:
    """(train step s, planning s per action, dtype name) of an untrained `method`."""
    import torch

    from ropelab.config import TrainConfig
    from ropelab.models.registry import build_method
    from ropelab.plan.mpc import MPCPlanner
    from ropelab.train.distributed import LossModule
    from ropelab.train.loop import batch_rows, forward_backward
    from ropelab.utils.device import resolve_device, resolve_precision
    from ropelab.utils.heap import keep_freed_memory

    device = resolve_device("cpu")
    dtype = resolve_precision(precision, device)
    keep_freed_memory()  # as the trainer runs on CPU
    torch.manual_seed(0)
    model = build_method(method).to(memory_format=torch.channels_last)
    batch = synthetic_batch(model, batch_rows(model, batch_size))
    loss_fn, opt = LossModule(model), torch.optim.Adam(model.parameters(), lr=1e-4)

    def step() -> None:
        forward_backward(loss_fn, batch, model, opt, 1e-4, TrainConfig.grad_clip, device, dtype)
        opt.step()

    train_s = median_seconds(step, repeat=3)
    planner = MPCPlanner(model, PlanConfig(candidates=candidates, precision=precision), device)
    image = batch["obs"][0, 0] if model.data_kind == "sequence" else batch["obs"][0]
    image = image.numpy()
    planner.set_goal(image)
    rng = np.random.default_rng(0)
    plan_s = median_seconds(lambda: planner.act(image, rng), repeat=3)
    return train_s, plan_s, str(dtype).removeprefix("torch.")


def calibrate(cfg: Config | None = None, methods: tuple[str, ...] = ("ours",)) -> Calibration:
    """Measure the unit costs here (a few seconds: physics, rendering, `methods`' steps);
    NOMINAL's instead, timing nothing, when NOMINAL_ENV is "1" (tests)."""
    cfg = cfg or Config()
    if os.environ.get(NOMINAL_ENV) == "1":
        return _nominal(cfg, methods)
    reset_s, action_s, render_s = _calibrate_physics(cfg.sim)
    cal = Calibration(reset_s, action_s, render_s, precision="", batch_size=cfg.train.batch_size,
                      cores=os.cpu_count() or 1)
    for method in methods:
        train_s, plan_s, cal.precision = _calibrate_method(
            method, cfg.train.batch_size, cfg.train.precision, cfg.plan.candidates)
        cal.train_step_s[method], cal.plan_action_s[method] = train_s, plan_s
    return cal


def _nominal(cfg: Config, methods: tuple[str, ...]) -> Calibration:
    """NOMINAL's unit costs for `methods`, at the precision the trainer would run here."""
    from ropelab.utils.device import resolve_device, resolve_precision

    precision = str(resolve_precision(cfg.train.precision, resolve_device("cpu")))
    return Calibration(NOMINAL["reset_s"], NOMINAL["action_s"], NOMINAL["render_s"],
                       precision=precision.removeprefix("torch."),
                       batch_size=cfg.train.batch_size,
                       train_step_s={m: NOMINAL["train_step_s"] for m in methods},
                       plan_action_s={m: NOMINAL["plan_action_s"] for m in methods},
                       cores=os.cpu_count() or 1)


def _speedup(workers: int, cores: int, jobs: int) -> float:
    n = max(1, min(workers or cores, cores, jobs))
    return 1.0 if n == 1 else n * PARALLEL_EFFICIENCY


def _step_factor(model: Any, batch_size: int, branches: int = 1) -> float:
    """A training step's cost relative to the calibrated one of its method: the rotated
    negatives a contrastive model adds (the term `rotation_negatives`, at most one per row),
    the frames a branch batch encodes (B / NB states and B next frames, against 2 B), and
    those an `encode_once` batch encodes (windows of T drags: B (T + 1) / T frames)."""
    terms = getattr(model, "terms", {})
    rotation = terms.get("rotation_negatives")
    rotated = min(rotation.count if rotation is not None else 0, batch_size)
    frames = (1 + 1 / branches) / 2 if "branch_negatives" in terms else 1.0
    if getattr(model, "encode_once", False):
        frames = (1 + 1 / model.sequence_length) / 2
    return frames + ROTATION_NEGATIVE_COST * rotated / (2 * batch_size)


def _collect_s(cfg: Config, cal: Calibration) -> float:
    d = cfg.data
    test = d.test_trajectories or max(1, d.trajectories // 10)
    held_out = test + d.val_trajectories + d.confirm_trajectories
    trajectories = d.trajectories + held_out
    seconds = (trajectories * (cal.reset_s + cal.render_s)
               + trajectories * d.length * d.branches * (cal.action_s + cal.render_s))
    if d.planner:  # a goal rollout and a planning call of `ours` per planned drag
        seconds += d.planner_trajectories * (d.length * (cal.action_s + cal.plan_action_s["ours"])
                                             + cal.reset_s + cal.render_s)
    shards = (math.ceil(d.trajectories / d.shard_trajectories)
              + math.ceil(held_out / d.shard_trajectories))
    return seconds / _speedup(d.workers, cal.cores, shards) + STAGE_OVERHEAD_S


def _train_s(stage: Stage, cal: Calibration) -> float:
    cfg = stage.cfg
    d, t = cfg.data, cfg.train
    # the best checkpoint is chosen on the val split where there is one, else on test
    held = d.val_trajectories or d.test_trajectories or max(1, d.trajectories // 10)
    drags = d.branches if "branch_negatives" in getattr(cfg.model, "terms", {}) else 1
    steps = math.ceil((t.trajectories or d.trajectories) * d.length * drags / t.batch_size)
    steps = min(steps, t.max_steps_per_epoch) if t.max_steps_per_epoch else steps
    validation = math.ceil(held * d.length * drags / t.batch_size) * VALIDATION_COST
    step_s = cal.method_cost(stage.method)[0] * _step_factor(cfg.model, t.batch_size,
                                                             d.branches)
    scale = t.batch_size / cal.batch_size  # step cost grows about linearly with the batch
    return t.epochs * (steps + validation) * step_s * scale + STAGE_OVERHEAD_S


def _eval_s(stage: Stage, cal: Calibration) -> float:
    cfg = stage.cfg
    e, p = cfg.eval, cfg.plan
    executed = cal.action_s + cal.render_s
    if stage.controller:
        entry = CONTROLLERS.get(stage.controller)
        model_s = cal.method_cost(stage.method)[1] if stage.method else 0.0
        per_action = executed + entry.cost(StepCosts(cal.action_s, cal.render_s, model_s), p, e)
        oracle = entry.meta.get("oracle", False)
    else:  # a learned planner: H model calls per scoring round of its optimizer
        optimizer = OPTIMIZERS.get(p.optimizer if p.horizon > 1 else "random")
        rounds = optimizer.rounds(Search(p.candidates, p.horizon, p.cem_iterations,
                                         p.cem_elites))
        per_action = executed + cal.method_cost(stage.method)[1] * p.horizon * rounds
        oracle = False
    applied = stage.cfg.randomization.applied(e.dr)
    if applied is not None and applied.level == "hard":  # picks on a segmentation render
        per_action += cal.render_s
    per_goal = min(e.oracle_episodes or e.episodes, e.episodes) if oracle else e.episodes
    n = len(e.goals) * per_goal
    return n * p.actions * per_action / _speedup(e.workers, cal.cores, n) + STAGE_OVERHEAD_S


def _diagnose_s(stage: Stage, cal: Calibration, simulate: bool = True) -> float:
    """Encoding the probe's, the test and the action-ranking frames (DiagnoseOptions' caps,
    the ranking check's sizes from the study config), at a forward pass's share of a
    training step per 2 B frames, plus, for the first run of a condition (`simulate`), the
    ranking check's simulated drags, which the others share."""
    from ropelab.eval.measures import DiagnoseOptions
    from ropelab.eval.ranking import state_count

    o, d, study = DiagnoseOptions(), stage.cfg.data, stage.cfg.study
    test = d.test_trajectories or max(1, d.trajectories // 10)
    states = state_count(study.ranking_states, test, d.length)
    ranked = states * (study.ranking_candidates + 2)
    frames = o.probe_frames + o.test_frames + ranked
    per_frame = cal.method_cost(stage.method)[0] * VALIDATION_COST / (2 * cal.batch_size)
    drags = states * study.ranking_candidates * (cal.action_s + cal.render_s)
    return frames * per_frame + (drags if simulate else 0.0) + STAGE_OVERHEAD_S


def unpriced_methods(plan: StudyPlan) -> list[str]:
    """The plan's methods with no METHOD_RATIOS entry (plugins): `calibrate` times them."""
    ratios = METHOD_RATIOS["float32"]
    return sorted({s.method for s in plan.stages if s.method and s.method not in ratios})


PRICES = {"collect": lambda stage, cal: _collect_s(stage.cfg, cal), "train": _train_s,
          "eval": _eval_s}


def estimate(plan: StudyPlan, cal: Calibration, confirm: bool = False) -> dict[str, float]:
    """Seconds per stage of the study plan (the keys of stages.json) on the calibrated machine,
    with `confirm` the confirmation draw's too; a train stage that reuses an earlier run
    costs nothing and is left out."""
    stages: dict[str, float] = {}
    ranked: set[str] = set()  # conditions whose ranking simulations are priced already
    for stage in plan.stages + (plan.confirm_stages if confirm else []):
        if stage.reuses:
            continue
        if stage.kind == "episodes":  # a confirmation list: a goal render per episode
            stages[stage.name] = STAGE_OVERHEAD_S
            continue
        if stage.kind == "diagnose":
            seconds = _diagnose_s(stage, cal, simulate=stage.condition not in ranked)
            ranked.add(stage.condition)
        else:
            seconds = PRICES[stage.kind](stage, cal)
        stages[stage.name] = seconds * FITTED[stage.kind]
    return stages


def describe(stages: dict[str, float], done: set[str] = frozenset()) -> str:
    """One line: the total still to run and its split into collect / train / eval (and the
    confirmation draw's stages)."""
    todo = {k: v for k, v in stages.items() if k not in done}
    if not todo:
        return f"nothing left to run (all {len(stages)} stages done)"
    parts = {kind: sum(v for k, v in todo.items() if k.startswith(kind))
             for kind in ("collect", "train", "eval", "confirm")}
    total = sum(todo.values())
    split = ", ".join(f"{k} {v / 60:.1f}" for k, v in parts.items() if v)
    skipped = (f"; {len(stages) - len(todo)} stage(s) already done"
               if len(todo) < len(stages) else "")
    return f"about {total / 60:.0f} min ({split} min){skipped}"


def as_dict(cal: Calibration) -> dict:
    """The calibration as plain JSON (for doctor's report)."""
    return {k: (round(v, 5) if isinstance(v, float) else v)
            for k, v in dataclasses.asdict(cal).items()}
