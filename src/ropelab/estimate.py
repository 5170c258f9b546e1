"""How long a study will take on this machine, from a few seconds of calibration.

Why: the same profile takes ~10 minutes on a 2-core CPU with native bf16 (AMX) and several
times longer on an older fp32-only one, and only the machine itself can tell which it is.

The model is a sum over the study's stages of (units of work) x (unit cost measured here):
- collect: resets and pick-and-drag transitions (physics), renders; divided over the workers;
- train: optimizer steps x one step of `ours` at the profile's batch and precision, scaled by
  each method's step cost relative to `ours` (METHOD_RATIOS, measured with `calibrate(all)`)
  and by the extra frames a variant encodes (rotated negatives), plus the per-epoch validation
  pass;
- eval: episodes x actions x (an executed action + the controller's choice): the oracle
  simulates K candidate drags, a learned method runs one batched planning call.
It ignores process start-up beyond a constant per stage, and contention from other jobs, so
expect about +-25% (docs/benchmarks.md compares estimates with measured studies).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ropelab.config import Config, PlanConfig, SimConfig, apply_overrides, config_hash
from ropelab.utils.timing import median_seconds

# Step and planning cost of each method relative to `ours` (train step at batch 128, planning
# one action at K = 100), per autocast precision. Measured with
# `python -c "from ropelab.estimate import calibrate; print(calibrate(methods=ALL))"` on the
# 2-core Xeon (AMX-bf16) of docs/benchmarks.md; ratios move less across CPUs than seconds do.
# visual_forward's fp32 planning ratio is re-measured on the 2-core EPYC (2026-12-18) after
# `predict_shared` and the evaluation workers' kept heap (29.6); its bf16 one predates both.
METHOD_RATIOS: dict[str, dict[str, tuple[float, float]]] = {
    "bfloat16": {"ours": (1.0, 1.0), "cfm": (0.8, 0.55), "visual_forward": (1.4, 23.0),
                 "autoencoder": (1.4, 0.6), "planet": (0.5, 0.75)},
    "float32": {"ours": (1.0, 1.0), "cfm": (1.3, 1.1), "visual_forward": (1.05, 30.0),
                "autoencoder": (1.45, 0.75), "planet": (0.2, 0.5)},
}
PARALLEL_EFFICIENCY = 0.85  # 2 collection workers ran 1.71x one (docs/benchmarks.md)
VALIDATION_COST = 0.35  # a forward-only batch costs about this fraction of a training step
STAGE_OVERHEAD_S = 3.0  # process start-up, model load, figures and files per stage
# One rotated negative (`rotation_negatives`) costs about this many of the 2B frames a step
# encodes: its rotation, its encoding and its column of logits. Fitted on one pair of stages of
# the same study (fp32 EPYC, 2026-12-18: `ours rot64` trained in 998 s against ours's 694 s at
# B = 128, i.e. 1.44x = 1 + 1.76 * 64 / 256).
ROTATION_NEGATIVE_COST = 1.76
# Measured / modelled seconds per kind of stage, fitted on one measured study (the bf16 demo of
# 2026-12-16 on the 2-core Xeon: collect 64 s vs 42 modelled, train 162 vs 138, eval 168 vs
# 138): what the unit costs miss (collection's re-drawn unstable resets, checksums and fsyncs;
# the trainer's data loading and checkpoints; the workers' start-up and model loading). The fp32
# demo, not used for the fit, is the check (docs/benchmarks.md, "Estimates").
FITTED = {"collect": 1.5, "train": 1.15, "eval": 1.2}


@dataclass
class Calibration:
    """Unit costs measured on this machine (seconds)."""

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
        train_ratio, plan_ratio = METHOD_RATIOS[self.precision].get(method, (1.0, 1.0))
        return self.train_step_s["ours"] * train_ratio, self.plan_action_s["ours"] * plan_ratio


def _calibrate_physics(sim: SimConfig) -> tuple[float, float, float]:
    from ropelab.plan.samplers import sample_candidates
    from ropelab.sim.world import RopeWorld

    rng = np.random.default_rng(0)
    world = RopeWorld(sim)
    try:
        reset_s = median_seconds(lambda: world.reset(rng), repeat=2)
        image = world.render()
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
    """Measure the unit costs here (a few seconds: physics, rendering, `methods`' steps)."""
    cfg = cfg or Config()
    reset_s, action_s, render_s = _calibrate_physics(cfg.sim)
    cal = Calibration(reset_s, action_s, render_s, precision="", batch_size=cfg.train.batch_size,
                      cores=os.cpu_count() or 1)
    for method in methods:
        train_s, plan_s, cal.precision = _calibrate_method(
            method, cfg.train.batch_size, cfg.train.precision, cfg.plan.candidates)
        cal.train_step_s[method], cal.plan_action_s[method] = train_s, plan_s
    return cal


def _speedup(workers: int, cores: int, jobs: int) -> float:
    n = max(1, min(workers or cores, cores, jobs))
    return 1.0 if n == 1 else n * PARALLEL_EFFICIENCY


def _step_factor(model: Any, batch_size: int) -> float:
    """A training step's cost relative to the calibrated one of its method: the rotated
    negatives a contrastive model adds (`rotation_negatives`, at most one per row)."""
    rotated = min(getattr(model, "rotation_negatives", 0), batch_size)
    return 1.0 + ROTATION_NEGATIVE_COST * rotated / (2 * batch_size)


def estimate(cfg: Config, cal: Calibration) -> dict[str, float]:
    """Seconds per stage of `cfg`'s study (the keys of stages.json) on the calibrated machine."""
    from ropelab.plan.controllers import ORACLES
    from ropelab.study import seed_suffix

    d, t, p, e = cfg.data, cfg.train, cfg.plan, cfg.eval
    test = d.test_trajectories or max(1, d.trajectories // 10)
    trajectories = d.trajectories + test
    collect_s = (trajectories * (cal.reset_s + cal.render_s)
                 + trajectories * d.length * (cal.action_s + cal.render_s))
    shards = math.ceil(d.trajectories / d.shard_trajectories) + math.ceil(test / d.shard_trajectories)
    collect_s = collect_s / _speedup(d.workers, cal.cores, shards) + STAGE_OVERHEAD_S

    def steps_per_epoch(trajectories: int) -> int:
        steps = math.ceil((trajectories or d.trajectories) * d.length / t.batch_size)
        return min(steps, t.max_steps_per_epoch) if t.max_steps_per_epoch else steps

    validation = math.ceil(test * d.length / t.batch_size) * VALIDATION_COST
    scale = t.batch_size / cal.batch_size  # step cost grows about linearly with the batch

    episodes = len(e.goals) * e.episodes
    executed = cal.action_s + cal.render_s

    def train_s(step_s: float, trajectories: int) -> float:
        return (t.epochs * (steps_per_epoch(trajectories) + validation) * step_s * scale
                + STAGE_OVERHEAD_S)

    def eval_s(per_action: float, n: int = episodes) -> float:
        return (n * p.actions * per_action / _speedup(e.workers, cal.cores, n)
                + STAGE_OVERHEAD_S)

    # the oracle controllers may run a sub-list (eval.oracle_episodes per goal)
    oracle_n = len(e.goals) * min(e.oracle_episodes or e.episodes, e.episodes)

    controllers = {"noop": executed, "random": executed,
                   "oracle": executed + e.oracle_candidates * cal.action_s,
                   # K sequences of H simulated actions per search round
                   "oracle_cem": executed + e.oracle_candidates * e.oracle_cem_horizon
                   * (1 + e.oracle_cem_iterations) * cal.action_s}
    # rows: (label, method, plan settings, whether it trains a run of its own, trajectories,
    # the training step's cost relative to the method's default). A row trains only if no
    # earlier row trains the same model and training settings: the study reuses that run
    # (a plan-only variant, or one that repeats another variant's training).
    rows = []
    trained: set[str] = set()
    for label, vcfg in [(m, cfg) for m in cfg.study.methods] + [
            (label, apply_overrides(cfg, list(o))) for label, o in cfg.study_variants().items()]:
        method = label if vcfg is cfg else vcfg.model.method
        model = vcfg.method_config(method)
        key = config_hash(model, vcfg.train)
        rows.append((label, method, vcfg.plan, key not in trained, vcfg.train.trajectories,
                     _step_factor(model, vcfg.train.batch_size)))
        trained.add(key)
    stages: dict[str, float] = {}
    for condition in ("nodr", "dr") if cfg.study.dr else ("nodr",):
        stages[f"collect/{condition}"] = collect_s
        for c in ("noop", *[c for c in cfg.study.controllers if c != "noop"]):
            stages[f"eval/{c}/{condition}"] = eval_s(
                controllers[c], oracle_n if c in ORACLES else episodes)
        for label, method, plan, trains, trajectories, factor in rows:
            step_s, plan_s = cal.method_cost(method)
            step_s *= factor
            # a horizon-H plan calls the model H times per scoring round, CEM 1 + its rounds
            plan_s *= plan.horizon * (1 + (plan.cem_iterations if plan.optimizer == "cem"
                                           and plan.horizon > 1 else 0))
            for seed in cfg.study.method_seeds(label):
                suffix = seed_suffix(seed, "/")
                if trains:
                    stages[f"train/{label}/{condition}{suffix}"] = train_s(step_s, trajectories)
                stages[f"eval/{label}/{condition}{suffix}"] = eval_s(executed + plan_s)
    return {name: s * FITTED[name.split("/")[0]] for name, s in stages.items()}


def describe(stages: dict[str, float], done: set[str] = frozenset()) -> str:
    """One line: the total still to run and its split into collect / train / eval."""
    todo = {k: v for k, v in stages.items() if k not in done}
    if not todo:
        return f"nothing left to run (all {len(stages)} stages done)"
    parts = {kind: sum(v for k, v in todo.items() if k.startswith(kind))
             for kind in ("collect", "train", "eval")}
    total = sum(todo.values())
    split = ", ".join(f"{k} {v / 60:.1f}" for k, v in parts.items() if v)
    skipped = f"; {len(stages) - len(todo)} stage(s) already done" if len(todo) < len(stages) else ""
    return f"about {total / 60:.0f} min ({split} min){skipped}"


def as_dict(cal: Calibration) -> dict:
    """The calibration as plain JSON (for doctor's report)."""
    return {k: (round(v, 5) if isinstance(v, float) else v)
            for k, v in dataclasses.asdict(cal).items()}
