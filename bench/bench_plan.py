"""Planning-step and evaluation throughput (docs/benchmarks.md section "plan").

Run: `python bench/bench_plan.py [--data DIR]`.

1. Per registered method (untrained weights: the cost does not depend on their values), on
   CPU with one torch thread and freed memory kept in the heap (as in an evaluation worker):
   encoding the current image, scoring K = 100 candidates in ONE batched predict + distance
   call (ropelab's planner), and scoring them one at a time (the CFM reference's loop,
   `MPCPlanner.score_sequential`). The speed-up is loop time / batched time, measured in the
   same run. Beside it, the same batched scoring
   with the first step on the base class's default `predict_shared` (the latent repeated K
   times, then `predict`: the planner before visual_forward's override): shared-latent
   speed-up = repeated time / batched time.
2. Evaluation throughput of MPC with "ours" (K = 100, 20 actions) on 1 worker and on all cores.
3. The oracle's cost per action at K = 100 (it drags K + 1 times per action).
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import timeit, write_section  # noqa: E402
from ropelab.config import Config, EvalConfig, PlanConfig  # noqa: E402
from ropelab.eval.episodes import make_episode_set  # noqa: E402
from ropelab.eval.rollout import rollout  # noqa: E402
from ropelab.models.base import WorldModel  # noqa: E402
from ropelab.models.registry import build_method, method_names  # noqa: E402
from ropelab.plan.controllers import OracleController  # noqa: E402
from ropelab.plan.mpc import MPCPlanner  # noqa: E402
from ropelab.plan.samplers import sample_candidates  # noqa: E402
from ropelab.sim import RopeWorld, goal  # noqa: E402
from ropelab.utils.device import resolve_device  # noqa: E402
from ropelab.utils.heap import keep_freed_memory  # noqa: E402
from ropelab.utils.seeding import make_rng  # noqa: E402

K = 100  # CFM's candidate count
TARGET = 20.0  # batched scoring must be >= 20x faster than the one-by-one loop


def score_repeated(planner: MPCPlanner, latent: torch.Tensor, actions: np.ndarray) -> np.ndarray:
    """`planner.score` with the model's first step on the base class's default (the latent
    repeated K times, then `predict`: the planner before `predict_shared`), so the ratio
    isolates the shared first step (the same costs up to float rounding: tests/plan/test_mpc.py)."""
    model = planner.model
    model.predict_shared = functools.partial(WorldModel.predict_shared, model)
    try:
        return planner.score(latent, actions)
    finally:
        del model.predict_shared


def bench_scoring(repeat: int) -> tuple[str, dict[str, float]]:
    world = RopeWorld()
    world.reset(make_rng(0))
    image = world.render()
    world.close()
    goal_image = goal("90").image
    actions = sample_candidates(image, make_rng(1), K)
    rows, ratios = [], {}
    for name in method_names():
        torch.manual_seed(0)
        planner = MPCPlanner(build_method(name), PlanConfig(candidates=K), resolve_device("cpu"))
        planner.set_goal(goal_image)
        latent = planner.encode(image)
        t_enc = timeit(lambda: planner.encode(image), repeat=repeat)
        t_batch = timeit(lambda: planner.score(latent, actions), repeat=repeat)
        t_rep = timeit(lambda: score_repeated(planner, latent, actions), repeat=repeat)
        t_loop = timeit(lambda: planner.score_sequential(latent, actions),
                        repeat=max(3, repeat // 4))
        ratios[name] = t_loop / t_batch
        rows.append(f"| {name} | {t_enc * 1e3:.2f} | {t_batch * 1e3:.2f} | {t_rep * 1e3:.2f} | "
                    f"{t_rep / t_batch:.2f}x | {t_loop * 1e3:.1f} | {ratios[name]:.0f}x | "
                    f"{(t_enc + t_batch) * 1e3:.2f} |")
    table = ("| method | encode 1 image (ms) | score K=100 batched (ms) | batched, latent repeated "
             "K times (ms) | shared-latent speed-up | score K=100 one by one (ms) | scoring "
             "speed-up | planning step = encode + batched (ms) |\n"
             "|---|---|---|---|---|---|---|---|\n" + "\n".join(rows))
    return table, ratios


def bench_episodes(data: Path, run: Path, episodes: int, oracle_actions: int) -> str:
    eval_cfg = EvalConfig(goals=("90", "random"), episodes=episodes, workers=1)
    eset = make_episode_set(data, eval_cfg)
    plan = PlanConfig(candidates=K, actions=20)
    lines = []
    cores = os.cpu_count() or 1
    for workers in sorted({1, cores}):
        cfg = EvalConfig(**{**eval_cfg.__dict__, "workers": workers})
        t0 = time.perf_counter()
        rollout(None, eset, plan, cfg, run=run, device="cpu", progress=False)
        dt = time.perf_counter() - t0
        n = len(eset.episodes)
        lines.append(f"| ours, MPC K=100, 20 actions | {workers} | {n} | {dt:.1f} | "
                     f"{n / dt:.2f} |")
    # the oracle: per action, K + 1 drags in the true simulator (1 process)
    world = RopeWorld(eset.sim)
    ep = eset.episodes[0]
    world.set_state(ep.start_state)
    oracle = OracleController(K)
    oracle.reset(ep.goal_image, ep.goal_links)
    rng, image = make_rng(ep.seed), world.render()
    t0 = time.perf_counter()
    for _ in range(oracle_actions):
        world.step(oracle.act(world, image, rng))
        image = world.render()
    per_action = (time.perf_counter() - t0) / oracle_actions
    world.close()
    return ("| controller | workers | episodes | seconds | episodes/s |\n|---|---|---|---|---|\n"
            + "\n".join(lines) + "\n\nSeconds include starting the worker processes (spawn, "
            "imports, model load), which short runs do not amortise; the load of other jobs on "
            f"the machine was {os.getloadavg()[0]:.1f} (1-min average) at the end.\n\n"
            f"Oracle (K = 100, 1 process): {per_action:.2f} s per "
            f"action, i.e. {20 * per_action:.0f} s per 20-action episode (measured over "
            f"{oracle_actions} actions); its results are cached per episode list.")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, help="data set with a test split (default: collect a "
                   "tiny one in a temporary directory)")
    p.add_argument("--episodes", type=int, default=4, help="episodes per goal (goals 90, random)")
    p.add_argument("--oracle-actions", type=int, default=3)
    p.add_argument("--repeat", type=int, default=20)
    p.add_argument("--default-heap", action="store_true",
                   help="leave glibc's heap as it is (the evaluation workers keep freed memory, "
                   "utils/heap.py): run once with and once without to see what that buys; "
                   "prints only, docs/benchmarks.md keeps the kept-heap run")
    args = p.parse_args()
    torch.set_num_threads(1)
    heap = "glibc's default heap" if args.default_heap else "freed memory kept"
    if not args.default_heap:
        keep_freed_memory()
    table, ratios = bench_scoring(args.repeat)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        data = args.data
        if data is None:
            from ropelab.data.collect import collect
            from ropelab.config import DataConfig

            data = collect(Config(data=DataConfig(trajectories=4, length=2, test_trajectories=4,
                                                  shard_trajectories=4, workers=1)), tmp / "d")
        from ropelab.train.checkpoint import checkpoint_path, save_checkpoint

        model = build_method("ours")
        save_checkpoint(checkpoint_path(tmp / "run", "best"), model,
                        torch.optim.Adam(model.parameters()), epoch=0, step=0)
        episodes = bench_episodes(data, tmp / "run", args.episodes, args.oracle_actions)
    met = [m for m, r in ratios.items() if r >= TARGET]
    missed = [m for m in ratios if m not in met]
    md = (f"### Planning step (CPU, 1 torch thread, {heap}, untrained weights)\n\n" + table +
          f"\n\nMedians of repeated runs. Target: batched scoring >= {TARGET:.0f}x faster than "
          f"the one-by-one loop. Met: {', '.join(met) or 'none'}."
          + (f" Not met: {', '.join(missed)} (a predict that is compute-bound per candidate, "
             "such as visual_forward's image decoder, gains little from batching)."
             if missed else "") +
          "\n\n### Evaluation throughput\n\n" + episodes)
    print(md)
    if not args.default_heap:
        write_section("plan", md)


if __name__ == "__main__":
    main()
