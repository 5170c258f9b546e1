"""Parallel, resumable collection of random pick-and-drag trajectories (`ropelab collect`).

Each trajectory (docs/paper.md §2, CFM's data collection): `world.reset(rng)` draws the DR
parameters (when on) and a random initial shape, then T actions are drawn with
`sim.actions.sample_actions` on the current image (picks on rope pixels) and executed; we keep
o_0..o_T, a_0..a_{T-1}, the link positions and physics states, and the DR parameters.

Determinism: shard `i` of split `s` is a pure function of (config, `child_seed(seed, s, i)`);
trajectory `j` of the shard uses `child_seed(shard_seed, j)`. A worker keeps one RopeWorld
(one renderer) for all its shards; `reset` restores everything a trajectory depends on. So
the bytes do not depend on the worker count or on which worker made which shard.

Crash safety: a shard is written into a temporary directory, verified and renamed (storage.
write_shard); the manifest is rewritten atomically after every finished shard. A SIGKILL
therefore loses at most the shards in flight, and `--resume` checks the finished shards'
checksums, re-does the rest and refuses a different config.
"""

from __future__ import annotations

import math
import os
import queue
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.config import Config, DataConfig, RandomizationConfig, SimConfig, from_dict
from ropelab.data import storage
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json
from ropelab.utils.seeding import child_seed

_POLL_S = 0.2  # how often the parent wakes up to move the progress bar


def n_test_trajectories(data: DataConfig) -> int:
    """Held-out trajectories: `data.test_trajectories`, or 10% of the training ones (>= 1)."""
    return data.test_trajectories or max(1, round(0.1 * data.trajectories))


def plan_shards(data: DataConfig) -> list[tuple[str, int, int]]:
    """(split, shard index, trajectories) of every shard, train first."""
    plan = []
    for split, n in (("train", data.trajectories), ("test", n_test_trajectories(data))):
        k = data.shard_trajectories
        plan += [(split, i, min(k, n - i * k)) for i in range(math.ceil(n / k))]
    return plan


def shard_seed(seed: int, split: str, index: int) -> int:
    """The seed that alone decides shard `index` of `split`."""
    return child_seed(seed, storage.SPLITS.index(split), index)


def make_world(sim: SimConfig, randomization: RandomizationConfig | None):
    """One RopeWorld (and its renderer) for a worker."""
    from ropelab.sim.world import RopeWorld

    return RopeWorld(sim, randomization=randomization)


def collect_shard(world: Any, sim: SimConfig, length: int, n: int, seed: int,
                  progress: Any = None) -> tuple[dict[str, np.ndarray], list | None, list[int]]:
    """The arrays, DR list and trajectory seeds of one shard (pure in `seed`).

    progress: a callable told `length` after each trajectory (the progress bar), or None.
    """
    from ropelab.sim.actions import sample_actions

    H = sim.image_size
    obs = np.empty((n, length + 1, H, H, 3), np.uint8)
    actions = np.empty((n, length, 4), np.float32)
    links = np.empty((n, length + 1, sim.n_links, 2), np.float32)
    states: np.ndarray | None = None
    dr, seeds = [], []
    for j in range(n):
        seeds.append(child_seed(seed, j))
        rng = np.random.default_rng(seeds[-1])
        world.reset(rng)
        dr.append(world.dr_params())
        for t in range(length + 1):
            if t:
                world.step(actions[j, t - 1])
            obs[j, t] = world.render(H)
            links[j, t] = world.links()
            state = world.get_state()
            if states is None:
                states = np.empty((n, length + 1, state.size), np.float64)
            states[j, t] = state
            if t < length:
                actions[j, t] = sample_actions(obs[j, t], rng, 1)[0]
        if progress is not None:
            progress(length)
    arrays = {"obs": obs, "actions": actions, "links": links, "states": states}
    return arrays, (None if all(d is None for d in dr) else dr), seeds


def produce_shard(world: Any, cfg_dict: dict[str, Any], root: Path, task: tuple[str, int, int],
                  progress: Any = None) -> dict[str, Any]:
    """Collect, write, verify and rename one shard; its manifest entry."""
    split, index, n = task
    sim = from_dict(SimConfig, cfg_dict["sim"])
    data = cfg_dict["data"]
    seed = shard_seed(data["seed"], split, index)
    name = storage.shard_name(index)
    tmp = storage.make_temp_shard(root / split, name)
    try:
        arrays, dr, seeds = collect_shard(world, sim, data["length"], n, seed, progress)
        entry = {"name": name, "index": index, "seed": seed, "trajectories": n,
                 "trajectory_seeds": seeds, "config_id": storage.config_id(cfg_dict),
                 "state_size": int(arrays["states"].shape[-1])}
        return storage.write_shard(tmp, root / split / name, arrays, dr, entry)
    except BaseException:  # an exception (not a kill): leave no temporary directory behind
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# -- worker processes (spawn): one world per process, created once ---------------------------
_worker: dict[str, Any] = {}


def _init_worker(cfg_dict: dict[str, Any], root: str, progress_queue: Any) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    randomization = from_dict(RandomizationConfig, cfg_dict["randomization"]) \
        if cfg_dict["data"]["dr"] else None
    _worker.update(world=make_world(from_dict(SimConfig, cfg_dict["sim"]), randomization),
                   cfg=cfg_dict, root=Path(root), queue=progress_queue)


def _worker_shard(task: tuple[str, int, int]) -> tuple[str, dict[str, Any]]:
    entry = produce_shard(_worker["world"], _worker["cfg"], _worker["root"], task,
                          progress=_worker["queue"].put)
    return task[0], entry


# -- the collection ----------------------------------------------------------------------------
def _validate(cfg: Config) -> None:
    data = cfg.data
    for field in ("trajectories", "length", "shard_trajectories"):
        if getattr(data, field) <= 0:
            raise UserError(f"data.{field} must be positive, got {getattr(data, field)}")
    for field in ("test_trajectories", "workers"):
        if getattr(data, field) < 0:
            raise UserError(f"data.{field} must be >= 0, got {getattr(data, field)}")


def _check_writable(out: Path) -> None:
    """UserError unless `out` can be created (or is an existing directory) and written."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out} exists and is not a directory")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise UserError(f"cannot write to {out}: {parent} is not a writable directory")


def _new_manifest(cfg_dict: dict[str, Any], plan: list[tuple[str, int, int]]) -> dict[str, Any]:
    from importlib.metadata import version

    import ropelab

    data, sim = cfg_dict["data"], cfg_dict["sim"]
    counts, splits = {}, {}
    for split in storage.SPLITS:
        n = sum(t[2] for t in plan if t[0] == split)
        counts[split] = {"trajectories": n, "transitions": n * data["length"]}
        splits[split] = {"planned_shards": sum(t[0] == split for t in plan), "shards": []}
    return {"format": storage.FORMAT, "complete": False, "config": cfg_dict,
            "config_id": storage.config_id(cfg_dict),
            "simulator": storage.simulator_record(sim),
            "versions": {"ropelab": ropelab.__version__, "mujoco": version("mujoco"),
                         "numpy": np.__version__, "python": sys.version.split()[0]},
            "seeds": {"base": data["seed"], "rule": "shard i of split s: child_seed(base, s, i) "
                      "(train 0, test 1); trajectory j: child_seed(shard seed, j)"},
            "length": data["length"], "image_size": sim["image_size"],
            "n_links": sim["n_links"], "state_size": None, "counts": counts, "splits": splits}


def _finished(root: Path, manifest: dict[str, Any], task: tuple[str, int, int]
              ) -> dict[str, Any] | None:
    """The entry of a finished, intact shard for `task` (manifest or shard.json), else None."""
    split, index, n = task
    path = root / split / storage.shard_name(index)
    candidates = [e for e in manifest["splits"][split]["shards"] if e["index"] == index]
    if not candidates and (path / storage.SHARD_META).is_file():
        # renamed into place but killed before the manifest update
        candidates = [read_json(path / storage.SHARD_META)]
    for entry in candidates:
        ok = entry.get("trajectories") == n and entry.get("config_id") == manifest["config_id"]
        if ok and not storage.check_shard(path, entry, {**manifest,
                                                        "state_size": entry["state_size"]}):
            return entry
    return None


def _record(root: Path, manifest: dict[str, Any], split: str, entry: dict[str, Any]) -> None:
    shards = [e for e in manifest["splits"][split]["shards"] if e["index"] != entry["index"]]
    manifest["splits"][split]["shards"] = sorted([*shards, entry], key=lambda e: e["index"])
    if manifest["state_size"] is None:
        manifest["state_size"] = entry["state_size"]
    storage.write_manifest(root, manifest)


def _prepare(cfg_dict: dict[str, Any], out: Path, resume: bool, plan: list
             ) -> tuple[dict[str, Any], list[tuple[str, int, int]]]:
    """Validate `out` and return the manifest and the shards still to do; writes nothing
    until every check has passed."""
    _check_writable(out)
    has_content = out.is_dir() and any(out.iterdir())
    if has_content and not resume:
        raise UserError(f"--out {out} is not empty; pass --resume to continue a collection "
                        "there, or choose a new directory")
    if has_content:
        manifest = storage.read_manifest(out)
        storage.check_config_match(manifest, cfg_dict, out)
        # no override here: one data set must not hold shards of two physics
        storage.check_simulator(manifest, out / storage.MANIFEST)
        manifest["config"] = cfg_dict  # same identity; records e.g. this run's worker count
        done = {(t[0], t[1]): e for t in plan if (e := _finished(out, manifest, t))}
    else:
        manifest, done = _new_manifest(cfg_dict, plan), {}
    try:
        out.mkdir(parents=True, exist_ok=True)
        for split in storage.SPLITS:
            (out / split).mkdir(exist_ok=True)
            storage.remove_temp_shards(out / split)
        for split in storage.SPLITS:
            manifest["splits"][split]["shards"] = sorted(
                [e for (s, _), e in done.items() if s == split], key=lambda e: e["index"])
            for stale in (out / split).glob("shard_*"):
                if not any(e["name"] == stale.name for e in manifest["splits"][split]["shards"]):
                    shutil.rmtree(stale)  # partial or corrupted: re-done below
        if done and manifest["state_size"] is None:
            manifest["state_size"] = next(iter(done.values()))["state_size"]
        manifest["complete"] = False
        storage.write_manifest(out, manifest)
    except OSError as e:
        raise UserError(f"cannot write to {out}: {e.strerror or e}") from None
    return manifest, [t for t in plan if (t[0], t[1]) not in done]


def collect(cfg: Config, out: Path, resume: bool = False) -> Path:
    """Collect `cfg.data` into `out` (a new or empty directory, or one to `resume`); `out`."""
    from tqdm import tqdm

    _validate(cfg)
    out = Path(out)
    data = cfg.data
    cfg_dict = storage.collection_config(cfg.sim, cfg.randomization, data)
    cfg_dict["data"]["out"] = str(out)  # where it was written (not part of the identity)
    plan = plan_shards(data)
    manifest, todo = _prepare(cfg_dict, out, resume, plan)
    counts = manifest["counts"]
    n_traj = sum(c["trajectories"] for c in counts.values())
    n_trans = sum(c["transitions"] for c in counts.values())
    todo_trans = sum(t[2] for t in todo) * data.length
    cores = len(os.sched_getaffinity(0))
    workers = max(1, min(data.workers or cores, len(todo)))
    print(f"collecting {counts['train']['trajectories']} train + "
          f"{counts['test']['trajectories']} test trajectories x {data.length} actions = "
          f"{n_trans} transitions in {len(plan)} shards into {out}"
          + (f"; {len(plan) - len(todo)} shards already done" if len(todo) < len(plan) else "")
          + (f"; {workers} worker(s)" if todo else "; nothing left to do")
          + (", DR on" if data.dr else ""), flush=True)
    t0 = time.perf_counter()
    bar = tqdm(total=n_trans, initial=n_trans - todo_trans, unit="transition",
               dynamic_ncols=True, smoothing=0.1)
    try:
        if todo and workers == 1:
            randomization = cfg.randomization if data.dr else None
            world = make_world(cfg.sim, randomization)
            try:
                for task in todo:
                    _record(out, manifest, task[0],
                            produce_shard(world, cfg_dict, out, task, progress=bar.update))
            finally:
                world.close()
        elif todo:
            _run_pool(cfg_dict, out, manifest, todo, workers, bar)
    finally:
        bar.close()
    manifest["complete"] = True
    storage.write_manifest(out, manifest)
    seconds = time.perf_counter() - t0
    print(f"collected {n_traj} trajectories = {n_trans} transitions into {out} "
          f"({todo_trans} new transitions in {seconds:.1f} s, "
          f"{todo_trans / max(seconds, 1e-9):.0f} transitions/s)", flush=True)
    return out


def _run_pool(cfg_dict: dict[str, Any], out: Path, manifest: dict[str, Any],
              todo: list[tuple[str, int, int]], workers: int, bar: Any) -> None:
    """Produce `todo` on `workers` spawned processes, recording shards as they finish."""
    import multiprocessing as mp

    from ropelab.sim.render import choose_backend

    choose_backend()  # probe the GL backend once here; spawned workers inherit MUJOCO_GL
    ctx = mp.get_context("spawn")
    progress = ctx.Queue()
    with ctx.Pool(workers, initializer=_init_worker,
                  initargs=(cfg_dict, str(out), progress)) as pool:
        pending = [pool.apply_async(_worker_shard, (task,)) for task in todo]
        while pending:
            try:
                bar.update(progress.get(timeout=_POLL_S))
            except queue.Empty:
                pass
            for result in [r for r in pending if r.ready()]:
                pending.remove(result)
                _record(out, manifest, *result.get())
        while True:  # the last trajectories' ticks
            try:
                bar.update(progress.get_nowait())
            except queue.Empty:
                break
