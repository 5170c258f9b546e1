"""Run one controller on an episode list, episodes in parallel worker processes.

Each worker (started with "spawn": no forked MuJoCo/GL or torch state) builds its world and its
controller once (a learned model is loaded once per worker, with one torch thread, since the
workers already occupy the cores) and then runs whole episodes. `workers` 1 runs in this
process. Results do not depend on the worker count: an episode's actions come from its own
rng (`make_rng(episode.seed)`) and its world is restored from the saved state and DR params.
Under the hard visuals every controller's picks come from the world's segmentation of the
rope at that step (`RopeWorld.pick_mask`, `plan.samplers.picks_on`): the same candidates for
every row and the oracle, never read from the image.

Per episode the record holds the geom error after every action 0..A (0 = the start), the
executed actions, the final link positions, the final mask IoU and XOR against the goal image,
a learned planner's per-action `trace` (eval.trace: what it predicted against what happened),
and, for the episodes in `keep_frames`, every frame (uint8 (A+1, H, W, 3)) for figures.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from ropelab.config import EvalConfig, PlanConfig, SimConfig
from ropelab.eval.episodes import Episode, EpisodeSet
from ropelab.plan.controllers import Controller, build_controller
from ropelab.plan.samplers import picks_on
from ropelab.sim.world import RopeWorld
from ropelab.task import geom_error, mask_iou, mask_xor
from ropelab.utils.heap import keep_freed_memory
from ropelab.utils.seeding import make_rng


@dataclass(frozen=True)
class RolloutSpec:
    """Everything a worker needs to build its controller and world (picklable)."""

    controller: str | None  # a registered controller, or None: MPC over `run`
    run: str | None  # a trained run directory (MPC, or a controller that needs a run)
    plan: PlanConfig
    eval: EvalConfig
    sim: SimConfig
    device: str = "cpu"  # a resolve_device name, for a learned model


def run_episode(controller: Controller, world: RopeWorld, episode: Episode, actions: int,
                keep_frames: bool = False) -> dict[str, Any]:
    """Run `actions` steps of `controller` on `episode` in `world`; return its record."""
    t0 = time.perf_counter()
    world.apply_dr(episode.dr)
    world.set_state(episode.start_state)
    controller.reset(episode.goal_image, episode.goal_links)
    rng = make_rng(episode.seed)
    image = world.render()
    frames = [image] if keep_frames else None
    errors = [geom_error(world.links(), episode.goal_links)]
    executed, trace = [], []
    for _ in range(actions):
        with picks_on(world.pick_mask()):  # the hard level: every controller, one mask
            action = np.asarray(controller.act(world, image, rng), dtype=np.float32)
        if (step := controller.trace()) is not None:
            trace.append(step)
        world.step(action)
        image = world.render()
        errors.append(geom_error(world.links(), episode.goal_links))
        executed.append(action.tolist())
        if frames is not None:
            frames.append(image)
    return {"id": episode.id, "goal": episode.goal, "index": episode.index,
            "errors": [float(e) for e in errors], "final_error": float(errors[-1]),
            "iou": float(mask_iou(image, episode.goal_image)),
            "xor": int(mask_xor(image, episode.goal_image)), "actions": executed,
            "final_links": world.links().tolist(),
            "seconds": time.perf_counter() - t0, "trace": trace or None,
            "frames": np.stack(frames) if frames is not None else None}


def _build(spec: RolloutSpec) -> tuple[Controller, RopeWorld]:
    # An evaluation is long and, for the visual forward model, allocation-heavy (K predicted
    # images of 64 channels per action): glibc would map and fault them in afresh every action
    # (utils/heap.py; bench/bench_plan.py measures it). Computation is unchanged.
    keep_freed_memory()
    controller = build_controller(spec.controller, spec.plan, spec.eval,
                                  Path(spec.run) if spec.run else None, spec.device)
    return controller, RopeWorld(spec.sim)


_WORKER: dict[str, Any] = {}  # per worker process: its controller, world and settings


def _init_worker(spec: RolloutSpec) -> None:
    import torch

    torch.set_num_threads(1)
    _WORKER["controller"], _WORKER["world"] = _build(spec)
    _WORKER["actions"] = spec.plan.actions


def _work(job: tuple[Episode, bool]) -> dict[str, Any]:
    episode, keep = job
    return run_episode(_WORKER["controller"], _WORKER["world"], episode, _WORKER["actions"],
                       keep)


def worker_count(requested: int, jobs: int) -> int:
    """0 = all cores; never more workers than episodes."""
    n = requested if requested > 0 else (os.cpu_count() or 1)
    return max(1, min(n, jobs))


def rollout(controller: str | None, eset: EpisodeSet, plan: PlanConfig, eval_cfg: EvalConfig,
            run: Path | None = None, device: str = "cpu", keep_frames: Collection[str] = (),
            progress: bool = True) -> list[dict[str, Any]]:
    """Records of the registered `controller` (or, when None, MPC over `run`) on every
    episode of `eset`, in the list's order.

    keep_frames: ids of the episodes whose frames to keep. workers: `eval_cfg.workers`.
    """
    spec = RolloutSpec(controller, str(run) if run else None, plan, eval_cfg, eset.sim, device)
    jobs = [(e, e.id in keep_frames) for e in eset.episodes]
    n_workers = worker_count(eval_cfg.workers, len(jobs))
    label = " ".join(x for x in (Path(run).name if run else None, controller) if x)
    bar = tqdm(total=len(jobs), desc=f"eval {label}", unit="ep", file=sys.stderr,
               disable=not progress, dynamic_ncols=True)
    records = []
    try:
        if n_workers == 1:
            ctrl, world = _build(spec)
            try:
                for episode, keep in jobs:
                    records.append(run_episode(ctrl, world, episode, plan.actions, keep))
                    bar.update()
            finally:
                world.close()
        else:
            ctx = mp.get_context("spawn")
            with ctx.Pool(n_workers, initializer=_init_worker, initargs=(spec,)) as pool:
                for rec in pool.imap(_work, jobs, chunksize=1):
                    records.append(rec)
                    bar.update()
    finally:
        bar.close()
    return records
