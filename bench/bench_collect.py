"""Collection throughput beside the two bounds that limit it, measured in the same run.

Issue 2, Performance: collection transitions/s on 1 worker and on all cores, next to
(a) the raw `mj_step` rate while a link is dragged, divided by the mean physics steps one
transition costs (drag + settle, plus the reset's steps spread over the trajectory's T
actions), and (b) the raw 64x64 render rate (T+1 renders per T transitions). Target: one
worker >= 60% of the tighter bound; near-linear scaling across cores.

    python bench/bench_collect.py [--trajectories 48] [--length 10] [--workers 0]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import write_section  # noqa: E402
from ropelab.config import Config, DataConfig, SimConfig  # noqa: E402
from ropelab.data.collect import collect  # noqa: E402
from ropelab.sim import RopeWorld, sample_actions  # noqa: E402

import mujoco  # noqa: E402  (after ropelab.sim, which picks the GL backend)

DRAG_FORCE_N = 0.5  # a steady planar pull on the middle link: contacts and motion like a drag


def step_rate(world: RopeWorld, steps: int = 3000) -> float:
    """Raw mj_step calls per second on the rope while its middle link is pulled."""
    world.reset(np.random.default_rng(0))
    start = world.get_state()
    body = int(world.link_body_ids[world.sim.n_links // 2])
    total = 0.0
    for chunk in range(steps // 100):
        if chunk % 5 == 0:
            world.set_state(start)
            world.data.xfrc_applied[body, :2] = DRAG_FORCE_N * np.array([1.0, -0.5])
        t0 = time.perf_counter()
        for _ in range(100):
            mujoco.mj_step(world.model, world.data)
        total += time.perf_counter() - t0
    world.data.xfrc_applied[:] = 0.0
    return steps // 100 * 100 / total


def render_rate(world: RopeWorld, frames: int = 400) -> float:
    """64x64 renders per second (scene update + render + read-back)."""
    world.render(64)
    t0 = time.perf_counter()
    for _ in range(frames):
        world.render(64)
    return frames / (time.perf_counter() - t0)


def steps_per_action(world: RopeWorld, sim: SimConfig, actions: int = 200) -> float:
    """Mean physics steps of one random action (drag + settle), from the real action loop."""
    rng = np.random.default_rng(1)
    world.reset(rng)
    steps = []
    for _ in range(actions):
        steps.append(world.step(sample_actions(world.render(64), rng, 1)[0])["physics_steps"])
    return float(np.mean(steps))


def collection_rate(trajectories: int, length: int, workers: int, root: Path) -> float:
    """Transitions per second of a whole `collect` call (start-up and writing included)."""
    cfg = Config(data=DataConfig(trajectories=trajectories, length=length, test_trajectories=1,
                                 shard_trajectories=4, workers=workers, seed=0))
    t0 = time.perf_counter()
    collect(cfg, root / f"w{workers}")
    return (trajectories + 1) * length / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trajectories", type=int, default=24, help="per worker")
    parser.add_argument("--length", type=int, default=10)
    parser.add_argument("--workers", type=int, default=0, help="the 'all cores' run (0 = all)")
    args = parser.parse_args()
    cores = args.workers or len(os.sched_getaffinity(0))
    sim = SimConfig()
    T = args.length
    world = RopeWorld(sim)
    steps_s = step_rate(world)
    renders_s = render_rate(world)
    per_action = steps_per_action(world, sim)
    world.close()
    per_transition = per_action + (sim.reset_force_steps + sim.reset_settle_steps) / T
    physics_bound = steps_s / per_transition
    render_bound = renders_s * T / (T + 1)
    tighter = min(physics_bound, render_bound)
    serial = 1 / (1 / physics_bound + 1 / render_bound)  # both costs on one core, in turn
    with tempfile.TemporaryDirectory() as tmp:
        one = collection_rate(args.trajectories, T, 1, Path(tmp))
        many = collection_rate(args.trajectories * cores, T, cores, Path(tmp))
    rows = [
        ("raw mj_step rate while dragging", f"{steps_s:,.0f} steps/s"),
        ("mean physics steps per action (drag + settle)", f"{per_action:.1f}"),
        ("physics steps per transition (+ reset / T)", f"{per_transition:.1f}"),
        ("bound (a): physics", f"{physics_bound:,.0f} transitions/s"),
        ("raw 64x64 render rate", f"{renders_s:,.0f} frames/s"),
        ("bound (b): rendering", f"{render_bound:,.0f} transitions/s"),
        ("both in turn on one core", f"{serial:,.0f} transitions/s"),
        ("**collection, 1 worker**", f"**{one:,.0f} transitions/s** "
         f"({one / tighter:.0%} of the tighter bound, {one / serial:.0%} of both in turn)"),
        (f"**collection, {cores} workers**", f"**{many:,.0f} transitions/s** "
         f"({many / one:.2f}x one worker, {many / one / cores:.0%} scaling efficiency)"),
    ]
    table = "| quantity | value |\n|---|---|\n" + "\n".join(f"| {a} | {b} |" for a, b in rows)
    text = (
        "## Collection (`ropelab collect`)\n\n"
        f"Trajectories of T = {T} random actions; {args.trajectories} trajectories per worker, "
        "shards of 4, whole `collect` calls (process start-up, writing, verifying and "
        "checksumming included). Bounds measured in the same run on one process. Issue 2's "
        "prototype: ~130 transitions/s on one process, ~215 on two.\n\n" + table + "\n\n"
        f"Target: 1 worker >= 60% of the tighter bound: "
        f"{'met' if one >= 0.6 * tighter else 'NOT met'}. On a shared machine the all-cores "
        "figure also measures the other load on the cores."
    )
    print(text)
    write_section("collect", text)


if __name__ == "__main__":
    main()
