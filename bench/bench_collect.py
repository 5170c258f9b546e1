"""Collection throughput beside the two bounds that limit it, measured in the same run.

Collection transitions/s on 1 worker and on all cores, next to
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

DRAG_FORCE_N = 0.75  # ~ drag_gain_n_per_m x a typical remaining distance (30 N/m x 2.5 cm)


def cpu_seconds() -> float:
    """CPU seconds used so far by this process and its reaped children (load-insensitive)."""
    import resource

    child = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + child.ru_utime + child.ru_stime


def step_rate(world: RopeWorld, sim: SimConfig, actions: int = 60) -> float:
    """Raw mj_step calls per CPU-second on the rope while it is dragged.

    The same pattern of steps as the action loop, without its Python: a planar pull on a
    random link for drag_max_steps, then settle_steps without force, from a reset shape.
    """
    rng = np.random.default_rng(0)
    world.reset(rng)
    start = world.get_state()
    total, n = 0.0, 0
    for k in range(actions):
        if k % 10 == 0:
            world.set_state(start)
        body = int(world.link_body_ids[rng.integers(sim.n_links)])
        force = DRAG_FORCE_N * rng.uniform(-1, 1, size=2)
        t0 = time.process_time()
        world.data.xfrc_applied[body, :2] = force
        for _ in range(sim.drag_max_steps):
            mujoco.mj_step(world.model, world.data)
        world.data.xfrc_applied[body, :2] = 0.0
        for _ in range(sim.settle_steps):
            mujoco.mj_step(world.model, world.data)
        total += time.process_time() - t0
        n += sim.drag_max_steps + sim.settle_steps
    return n / total


def render_rate(world: RopeWorld, frames: int = 400) -> float:
    """64x64 renders per CPU-second (scene update + render + read-back)."""
    world.render(64)
    t0 = time.process_time()
    for _ in range(frames):
        world.render(64)
    return frames / (time.process_time() - t0)


def steps_per_action(world: RopeWorld, actions: int = 100) -> float:
    """Mean physics steps of one random action (drag + settle), from the real action loop."""
    rng = np.random.default_rng(1)
    world.reset(rng)
    steps = []
    for _ in range(actions):
        steps.append(world.step(sample_actions(world.render(64), rng, 1)[0])["physics_steps"])
    return float(np.mean(steps))


def collection_rate(trajectories: int, length: int, workers: int, root: Path
                    ) -> tuple[float, float]:
    """(transitions per wall second, per CPU-second of all processes) of a whole `collect`
    call (process start-up, writing, verifying and checksumming included)."""
    cfg = Config(data=DataConfig(trajectories=trajectories, length=length, test_trajectories=1,
                                 shard_trajectories=4, workers=workers, seed=0))
    wall, cpu = time.perf_counter(), cpu_seconds()
    collect(cfg, root / f"w{workers}")
    n = (trajectories + 1) * length
    return n / (time.perf_counter() - wall), n / (cpu_seconds() - cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trajectories", type=int, default=24, help="per worker")
    parser.add_argument("--length", type=int, default=10)
    parser.add_argument("--workers", type=int, default=0, help="the 'all cores' run (0 = all)")
    args = parser.parse_args()
    cores = args.workers or len(os.sched_getaffinity(0))
    sim = SimConfig()
    T = args.length
    load = os.getloadavg()[0]
    world = RopeWorld(sim)
    steps_s = step_rate(world, sim)
    renders_s = render_rate(world)
    per_action = steps_per_action(world)
    world.close()
    per_transition = per_action + (sim.reset_force_steps + sim.reset_settle_steps) / T
    physics_bound = steps_s / per_transition
    render_bound = renders_s * T / (T + 1)
    tighter = min(physics_bound, render_bound)
    serial = 1 / (1 / physics_bound + 1 / render_bound)  # both costs on one core, in turn
    with tempfile.TemporaryDirectory() as tmp:
        one, one_cpu = collection_rate(args.trajectories, T, 1, Path(tmp))
        many, many_cpu = collection_rate(args.trajectories * cores, T, cores, Path(tmp))
    rows = [
        ("raw mj_step rate while dragging", f"{steps_s:,.0f} steps/CPU-s"),
        ("mean physics steps per action (drag + settle)", f"{per_action:.1f}"),
        ("physics steps per transition (+ reset / T)", f"{per_transition:.1f}"),
        ("bound (a): physics", f"{physics_bound:,.0f} transitions/CPU-s"),
        ("raw 64x64 render rate", f"{renders_s:,.0f} frames/CPU-s"),
        ("bound (b): rendering", f"{render_bound:,.0f} transitions/CPU-s"),
        ("both in turn on one core", f"{serial:,.0f} transitions/CPU-s"),
        ("**collection, 1 worker**", f"**{one_cpu:,.0f} transitions/CPU-s** "
         f"({one_cpu / tighter:.0%} of the tighter bound, {one_cpu / serial:.0%} of both in "
         f"turn); {one:,.0f} transitions/s wall"),
        (f"**collection, {cores} workers**", f"**{many:,.0f} transitions/s wall** "
         f"({many / one:.2f}x one worker, {many / one / cores:.0%} scaling efficiency); "
         f"{many_cpu:,.0f} transitions/CPU-s"),
    ]
    table = "| quantity | value |\n|---|---|\n" + "\n".join(f"| {a} | {b} |" for a, b in rows)
    text = (
        "## Collection (`ropelab collect`)\n\n"
        f"Trajectories of T = {T} random actions; {args.trajectories} trajectories per worker, "
        "shards of 4, whole `collect` calls (process start-up, writing, verifying and "
        "checksumming included). Bounds measured in the same run on one process, in CPU "
        "seconds (the 1-worker collection too), so that other load on the machine does not "
        "distort the ratio; the scaling row is wall time. Load average at the start: "
        f"{load:.1f} on {len(os.sched_getaffinity(0))} cores. For scale, a first "
        "prototype collector: ~130 transitions/s on one process, ~215 on two.\n\n" + table + "\n\n"
        f"Target: 1 worker >= 60% of the tighter bound: "
        f"{'met' if one_cpu >= 0.6 * tighter else 'NOT met'}. Scaling is meaningful only on "
        "otherwise idle cores (compare the load average with the core count)."
    )
    print(text)
    write_section("collect", text)


if __name__ == "__main__":
    main()
