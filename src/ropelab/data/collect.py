"""Parallel, resumable collection of random pick-and-drag trajectories (`ropelab collect`).

Each trajectory (docs/paper.md §2, CFM's data collection): `world.reset(rng)` draws the DR
parameters (when on) and a random initial shape, then T actions are drawn with
`sim.actions.sample_actions` on the current image (picks on rope pixels: the threshold mask,
or under the hard visuals the world's segmentation of the rope, `RopeWorld.pick_mask`) and
executed; we keep o_0..o_T, a_0..a_{T-1}, the link positions and physics states, and the DR
parameters (the randomization level: `RandomizationConfig.applied`).

Counterfactual branches (`data.branches` B > 1): from every o_t with t < T the world also
runs B - 1 other drags, each from the restored state (`RopeWorld.set_state` is exact), and
keeps the frame, links and state after each; then it restores o_t and goes on with a_t. The
branch drags come from the same sampler on o_t, but from a stream of their own
(`make_rng(trajectory seed, BRANCH_STREAM)`), so the main trajectory is byte for byte the
one a collection without branches makes. A share `data.branch_small` of them is small
(`draw_branch_actions`): near a goal the planner chooses among small drags, which random
data rarely shows from the same state. The branch states are kept too (11% of the branch
frames' bytes): any branch can be replayed, re-rendered or checked without the simulator's
history.

Who chooses the drags: random sampling, or a `Policy` (the hook planner-driven data plugs
into, ropelab.plan.collect: this layer imports no planner). A `PolicySpec` is picklable; each
worker turns it into its policy once, for the shards `planner_driven` names; every
other shard is the random shard it always was.

Determinism: shard `i` of split `s` is a pure function of (config, `child_seed(seed, s, i)`);
trajectory `j` of the shard uses `child_seed(shard_seed, j)`. A worker keeps one RopeWorld
(one renderer) for all its shards; `reset` restores everything a trajectory depends on. So
the bytes do not depend on the worker count or on which worker made which shard.

Crash safety: a shard is written into a temporary directory, verified and renamed (shards.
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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ropelab.config import Config, DataConfig, RandomizationConfig, SimConfig, from_dict
from ropelab.data.identity import check_config_match, collection_config, config_id
from ropelab.data.layout import (DTYPES, FORMAT, MANIFEST, PLANNER_POLICY, SHARD_META,
                                 branch_count, pack_masks, planner_driven, read_manifest,
                                 shard_name, write_manifest)
from ropelab.data.shards import check_shard, make_temp_shard, remove_temp_shards, write_shard
from ropelab.data.sim_version import check_simulator, simulator_record
from ropelab.data.splits import CONFIRM, SPLIT_STREAMS, VAL
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json
from ropelab.utils.seeding import child_seed, make_rng

_POLL_S = 0.2  # how often the parent wakes up to move the progress bar
# Streams beside a trajectory's own rng (default_rng(trajectory seed)), each
# make_rng(trajectory seed, key): the branch drags, and a planner-driven trajectory's goal
BRANCH_STREAM, GOAL_STREAM = 1, 2
# A small branch drag keeps its direction and gets a length in [lo, lo + SMALL_DRAG_BAND]
# action units, lo = drag_tolerance_m / drag_scale_m (1/3 by default): the drag stops within
# the tolerance of its target, so a shorter displacement applies no force at all and every
# such branch would show the same settled frame. 0.3 units (2.25 cm by default) is the range
# of drags that move the rope a little: what the planner picks between next to a goal.
SMALL_DRAG_BAND = 0.3
_LEVEL_NOTES = {"dr": ", DR on", "hard": ", hard visuals on"}  # the start line, per level


@dataclass
class TrajectoryGoal:
    """The goal a policy drives one trajectory toward (recorded in a planner-driven shard)."""

    kind: str  # "state" (a random rollout's final state) or "straight"
    angle_deg: float | None  # a straight goal's angle (image right, counter-clockwise)
    image: np.ndarray  # uint8 (H, W, 3), rendered in the trajectory's world
    links: np.ndarray  # (n_links, 2) metres
    state: np.ndarray  # float64 physics state


class Policy(Protocol):
    """Chooses the drags of a trajectory instead of random sampling."""

    def begin(self, world: Any, seed: int) -> TrajectoryGoal:
        """Start trajectory `seed` (just reset in `world`): its goal. It may use the world;
        the collection restores the trajectory's DR parameters and start state afterwards."""

    def choose(self, image: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
        """The (4,) float32 drag for `image` with the trajectory's rng, and whether the
        policy's planner chose it (False: a random drag)."""


@dataclass(frozen=True)
class PolicySpec:
    """A policy as something a spawned worker can rebuild: `build(*args)` (a module-level
    function, so that it pickles by name) makes it, once per worker. `record` (plain JSON)
    identifies it: the manifest's `config.planner`, part of `config_id`."""

    build: Callable[..., Policy]
    args: tuple = ()
    record: dict[str, Any] = field(default_factory=dict)

    def make(self) -> Policy:
        """A fresh policy (loads whatever it needs, e.g. a model)."""
        return self.build(*self.args)


def n_test_trajectories(data: DataConfig) -> int:
    """Held-out trajectories: `data.test_trajectories`, or 10% of the training ones (>= 1)."""
    return data.test_trajectories or max(1, round(0.1 * data.trajectories))


def split_sizes(data: DataConfig) -> list[tuple[str, int]]:
    """(split, trajectories) of every split `data` collects, in stream order: train and test
    always, val and confirm where their counts are set (data/splits.py)."""
    extra = [(VAL, data.val_trajectories), (CONFIRM, data.confirm_trajectories)]
    return [("train", data.trajectories), ("test", n_test_trajectories(data)),
            *[(split, n) for split, n in extra if n > 0]]


def plan_shards(data: DataConfig) -> list[tuple[str, int, int]]:
    """(split, shard index, trajectories) of every shard, train first."""
    plan = []
    for split, n in split_sizes(data):
        k = data.shard_trajectories
        plan += [(split, i, min(k, n - i * k)) for i in range(math.ceil(n / k))]
    return plan


def shard_seed(seed: int, split: str, index: int) -> int:
    """The seed that alone decides shard `index` of `split`."""
    return child_seed(seed, SPLIT_STREAMS[split], index)


def make_world(sim: SimConfig, randomization: RandomizationConfig | None):
    """One RopeWorld (and its renderer) for a worker."""
    from ropelab.sim.world import RopeWorld

    return RopeWorld(sim, randomization=randomization)


def draw_branch_actions(image: np.ndarray, rng: np.random.Generator, k: int,
                        small_share: float, sim: SimConfig, mask: np.ndarray | None = None
                        ) -> np.ndarray:
    """(k, 4) float32 branch drags on `image`: `sample_actions`, then each one with
    probability `small_share` made small (its (dx, dy) rescaled to a length in the band of
    SMALL_DRAG_BAND above the shortest drag that moves the rope). Draws the same numbers
    whatever the share, so `rng` advances alike. `mask`: where the picks are drawn
    (`RopeWorld.pick_mask`; None: the image's threshold mask)."""
    from ropelab.sim.actions import sample_actions

    actions = sample_actions(image, rng, k, mask=mask)
    small = rng.uniform(size=k) < small_share
    shortest = sim.drag_tolerance_m / sim.drag_scale_m
    length = shortest + SMALL_DRAG_BAND * rng.uniform(size=k)
    disp = actions[:, 2:].astype(np.float64)
    norm = np.maximum(np.linalg.norm(disp, axis=1), 1e-12)
    scaled = disp * (length / norm)[:, None]
    actions[:, 2:] = np.where(small[:, None], np.clip(scaled, -1.0, 1.0), disp)
    return actions


def simulate_branches(world: Any, state: np.ndarray, actions: np.ndarray, size: int
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each drag of `actions` (k, 4) from `state`: the frames uint8 (k, size, size, 3), links
    (k, n_links, 2) and physics states (k, S) after it; `world` is left at `state`."""
    obs, links, states = [], [], []
    for action in actions:
        world.set_state(state)
        world.step(action)
        obs.append(world.render(size))
        links.append(world.links())
        states.append(world.get_state())
    world.set_state(state)
    return np.stack(obs), np.stack(links), np.stack(states)


def collect_shard(world: Any, sim: SimConfig, length: int, n: int, seed: int,
                  progress: Any = None, branches: int = 1, branch_small: float = 0.5,
                  policy: Policy | None = None, masks: bool = False
                  ) -> tuple[dict[str, np.ndarray], list | None, list[int], list | None]:
    """The arrays, DR list, trajectory seeds and goals (a policy's, else None) of one shard
    (pure in `seed`).

    progress: a callable told `length` after each trajectory (the progress bar), or None.
    branches: B, drags simulated from each o_t (t < T): a_t and B - 1 counterfactual ones
    (layout.BRANCH_ARRAYS). policy: who chooses a_t (None: random sampling); with one the
    arrays include layout.PLANNER_ARRAYS. masks: also store each frame's rope segmentation
    (layout.MASK_ARRAYS; a render of its own, which draws no random number).
    """
    from ropelab.sim.actions import picks_on, sample_actions

    H, b = sim.image_size, branches - 1
    obs = np.empty((n, length + 1, H, H, 3), np.uint8)
    actions = np.empty((n, length, 4), np.float32)
    links = np.empty((n, length + 1, sim.n_links, 2), np.float32)
    states: np.ndarray | None = None
    extra: dict[str, np.ndarray] = {}  # branch and planner arrays, made on first use
    dr, seeds, goals = [], [], []
    for j in range(n):
        seeds.append(child_seed(seed, j))
        rng = np.random.default_rng(seeds[-1])
        world.reset(rng)
        dr.append(world.dr_params())
        if policy is not None:
            goals.append(_begin(world, policy, seeds[-1], n, extra, j))
        branch_rng = make_rng(seeds[-1], BRANCH_STREAM) if b else None
        for t in range(length + 1):
            if t:
                world.step(actions[j, t - 1])
            obs[j, t] = world.render(H)
            links[j, t] = world.links()
            state = world.get_state()
            if states is None:
                states = np.empty((n, length + 1, state.size), np.float64)
            states[j, t] = state
            if masks:
                _put(extra, "masks", (n, length + 1), j, pack_masks(world.rope_pixels(H)), t)
            mask = world.pick_mask(H) if t < length else None  # hard: the segmentation
            if t < length:
                if policy is None:
                    actions[j, t] = sample_actions(obs[j, t], rng, 1, mask=mask)[0]
                else:
                    with picks_on(mask):
                        actions[j, t], planned = policy.choose(obs[j, t], rng)
                    _put(extra, "planned", (n, length), j, planned, t)
            if t < length and b:
                drags = draw_branch_actions(obs[j, t], branch_rng, b, branch_small, sim, mask)
                frames, after, ends = simulate_branches(world, state, drags, H)
                for name, value in (("branch_obs", frames), ("branch_actions", drags),
                                    ("branch_links", after), ("branch_states", ends)):
                    _put(extra, name, (n, length), j, value, t)
        if progress is not None:
            progress(length)
    arrays = {"obs": obs, "actions": actions, "links": links, "states": states, **extra}
    return arrays, (None if all(d is None for d in dr) else dr), seeds, \
        (goals if policy is not None else None)


def _put(extra: dict[str, np.ndarray], name: str, lead: tuple[int, ...], j: int,
         value: Any, t: int | None = None) -> None:
    """extra[name][j] (or [j, t]) = value, allocating extra[name] (`lead` + value's shape)."""
    value = np.asarray(value)
    if name not in extra:
        extra[name] = np.empty((*lead, *value.shape), DTYPES[name])
    extra[name][j if t is None else (j, t)] = value


def _begin(world: Any, policy: Policy, seed: int, n: int, extra: dict[str, np.ndarray],
           j: int) -> dict[str, Any]:
    """Start trajectory j under `policy`: record its goal, then put the world back at the
    start state (and DR parameters) `reset` made; the goals.json row."""
    start, params = world.get_state(), world.dr_params()
    goal = policy.begin(world, seed)
    world.apply_dr(params)
    world.set_state(start)
    for name, value in (("goal_obs", goal.image), ("goal_links", goal.links),
                        ("goal_states", goal.state)):
        _put(extra, name, (n,), j, value)
    return {"kind": goal.kind, "angle_deg": goal.angle_deg}


def produce_shard(world: Any, cfg_dict: dict[str, Any], root: Path, task: tuple[str, int, int],
                  progress: Any = None, get_policy: Callable[[], Policy] | None = None
                  ) -> dict[str, Any]:
    """Collect, write, verify and rename one shard; its manifest entry.

    get_policy: gives the policy of a planner-driven shard (`planner_driven`),
    called only for one; None where the collection has none.
    """
    split, index, n = task
    sim = from_dict(SimConfig, cfg_dict["sim"])
    data = from_dict(DataConfig, cfg_dict["data"])
    seed = shard_seed(data.seed, split, index)
    driven = planner_driven(cfg_dict["data"], split, index)
    name = shard_name(index)
    tmp = make_temp_shard(root / split, name)
    try:
        arrays, dr, seeds, goals = collect_shard(
            world, sim, data.length, n, seed, progress, data.branches, data.branch_small,
            get_policy() if driven else None, data.masks)
        entry = {"name": name, "index": index, "seed": seed, "trajectories": n,
                 "trajectory_seeds": seeds, "config_id": config_id(cfg_dict),
                 "state_size": int(arrays["states"].shape[-1])}
        if driven:
            entry["policy"] = PLANNER_POLICY
        return write_shard(tmp, root / split / name, arrays, dr, entry, goals)
    except BaseException:  # an exception (not a kill): leave no temporary directory behind
        shutil.rmtree(tmp, ignore_errors=True)
        raise


# -- worker processes (spawn): one world per process, created once ---------------------------
_worker: dict[str, Any] = {}


def _init_worker(cfg_dict: dict[str, Any], root: str, progress_queue: Any,
                 spec: PolicySpec | None = None) -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    randomization = from_dict(RandomizationConfig, cfg_dict["randomization"]).applied(
        cfg_dict["data"]["dr"])
    _worker.update(world=make_world(from_dict(SimConfig, cfg_dict["sim"]), randomization),
                   cfg=cfg_dict, root=Path(root), queue=progress_queue,
                   policy=_lazy_policy(spec))


def _worker_shard(task: tuple[str, int, int]) -> tuple[str, dict[str, Any]]:
    entry = produce_shard(_worker["world"], _worker["cfg"], _worker["root"], task,
                          progress=_worker["queue"].put, get_policy=_worker["policy"])
    return task[0], entry


def _lazy_policy(spec: PolicySpec | None) -> Callable[[], Policy] | None:
    """A function that makes `spec`'s policy on its first call and returns it on every one
    (a worker that gets only random shards never loads the planner)."""
    if spec is None:
        return None
    made: list[Policy] = []

    def get() -> Policy:
        if not made:
            made.append(spec.make())
        return made[0]

    return get


# -- the collection ----------------------------------------------------------------------------
def _validate(cfg: Config) -> None:
    data = cfg.data
    for name in ("trajectories", "length", "shard_trajectories"):
        if getattr(data, name) <= 0:
            raise UserError(f"data.{name} must be positive, got {getattr(data, name)}")
    for name in ("test_trajectories", "val_trajectories", "confirm_trajectories", "workers",
                 "planner_trajectories"):
        if getattr(data, name) < 0:
            raise UserError(f"data.{name} must be >= 0, got {getattr(data, name)}")
    if data.branches < 1:
        raise UserError(f"data.branches must be >= 1 (1: no branches), got {data.branches}")
    if data.masks and data.branches > 1:
        raise UserError("data.masks stores the masks of the trajectories' frames, not of "
                        "same-state branches: collect with data.branches 1 or data.masks false")
    for name in ("branch_small", "planner_epsilon"):
        if not 0.0 <= getattr(data, name) <= 1.0:
            raise UserError(f"data.{name} is a share, in [0, 1]; got {getattr(data, name)}")
    n, k = data.planner_trajectories, data.shard_trajectories
    if bool(data.planner) != (n > 0):
        raise UserError("planner-driven data needs both data.planner (--planner RUN) and "
                        f"data.planner_trajectories >= 1 (--planner-trajectories N); got "
                        f"planner {data.planner!r} and {n} trajectories")
    if n > data.trajectories:
        raise UserError(f"data.planner_trajectories ({n}) exceeds data.trajectories "
                        f"({data.trajectories})")
    if n and (data.trajectories - n) % k:
        fits = data.trajectories - (data.trajectories - n) // k * k
        raise UserError(f"data.planner_trajectories ({n}) must leave the first trajectories "
                        f"in whole shards of data.shard_trajectories ({k}), so that every "
                        f"shard is all random or all planner-driven: e.g. {fits}")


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
    b = branch_count(data) - 1
    counts, splits = {}, {}
    names = list(dict.fromkeys(t[0] for t in plan))  # train, test, then val / confirm if set
    for split in names:
        n = sum(t[2] for t in plan if t[0] == split)
        counts[split] = {"trajectories": n, "transitions": n * data["length"]}
        if b:
            counts[split]["branch_transitions"] = n * data["length"] * b
        splits[split] = {"planned_shards": sum(t[0] == split for t in plan), "shards": []}
    streams = ", ".join(f"{name} {SPLIT_STREAMS[name]}" for name in names)
    seeds = {"base": data["seed"], "rule": "shard i of split s: child_seed(base, s, i) "
             f"({streams}); trajectory j: child_seed(shard seed, j)"}
    if b:
        seeds["branches"] = f"make_rng(trajectory seed, {BRANCH_STREAM})"
    if "planner" in cfg_dict:
        seeds["goals"] = f"make_rng(trajectory seed, {GOAL_STREAM})"
    return {"format": FORMAT, "complete": False, "config": cfg_dict,
            "config_id": config_id(cfg_dict),
            "simulator": simulator_record(sim),
            "versions": {"ropelab": ropelab.__version__, "mujoco": version("mujoco"),
                         "numpy": np.__version__, "python": sys.version.split()[0]},
            "seeds": seeds,
            "length": data["length"], "image_size": sim["image_size"],
            "n_links": sim["n_links"], "state_size": None, "counts": counts, "splits": splits}


def _finished(root: Path, manifest: dict[str, Any], task: tuple[str, int, int]
              ) -> dict[str, Any] | None:
    """The entry of a finished, intact shard for `task` (manifest or shard.json), else None."""
    split, index, n = task
    path = root / split / shard_name(index)
    candidates = [e for e in manifest["splits"][split]["shards"] if e["index"] == index]
    if not candidates and (path / SHARD_META).is_file():
        # renamed into place but killed before the manifest update
        candidates = [read_json(path / SHARD_META)]
    for entry in candidates:
        ok = entry.get("trajectories") == n and entry.get("config_id") == manifest["config_id"]
        if ok and not check_shard(path, entry, {**manifest,
                                                        "state_size": entry["state_size"]}):
            return entry
    return None


def _record(root: Path, manifest: dict[str, Any], split: str, entry: dict[str, Any]) -> None:
    shards = [e for e in manifest["splits"][split]["shards"] if e["index"] != entry["index"]]
    manifest["splits"][split]["shards"] = sorted([*shards, entry], key=lambda e: e["index"])
    if manifest["state_size"] is None:
        manifest["state_size"] = entry["state_size"]
    write_manifest(root, manifest)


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
        manifest = read_manifest(out)
        check_config_match(manifest, cfg_dict, out)
        # no override here: one data set must not hold shards of two physics
        check_simulator(manifest, out / MANIFEST)
        manifest["config"] = cfg_dict  # same identity; records e.g. this run's worker count
        done = {(t[0], t[1]): e for t in plan if (e := _finished(out, manifest, t))}
    else:
        manifest, done = _new_manifest(cfg_dict, plan), {}
    try:
        out.mkdir(parents=True, exist_ok=True)
        for split in manifest["splits"]:
            (out / split).mkdir(exist_ok=True)
            remove_temp_shards(out / split)
        for split in manifest["splits"]:
            manifest["splits"][split]["shards"] = sorted(
                [e for (s, _), e in done.items() if s == split], key=lambda e: e["index"])
            for stale in (out / split).glob("shard_*"):
                if not any(e["name"] == stale.name for e in manifest["splits"][split]["shards"]):
                    shutil.rmtree(stale)  # partial or corrupted: re-done below
        if done and manifest["state_size"] is None:
            manifest["state_size"] = next(iter(done.values()))["state_size"]
        manifest["complete"] = False
        write_manifest(out, manifest)
    except OSError as e:
        raise UserError(f"cannot write to {out}: {e.strerror or e}") from None
    return manifest, [t for t in plan if (t[0], t[1]) not in done]


def collect(cfg: Config, out: Path, resume: bool = False, policy: PolicySpec | None = None
            ) -> Path:
    """Collect `cfg.data` into `out` (a new or empty directory, or one to `resume`); `out`.

    policy: who drives the planner-driven shards (`data.planner`; built by
    ropelab.plan.collect), None for random data.
    """
    from tqdm import tqdm

    _validate(cfg)
    if bool(cfg.data.planner) != (policy is not None):
        raise UserError("data.planner is set: collect with ropelab.plan.collect."
                        "collect_with_planner (`ropelab collect --planner RUN`)"
                        if cfg.data.planner else "a policy needs data.planner (its run)")
    out = Path(out)
    data = cfg.data
    cfg_dict = collection_config(cfg.sim, cfg.randomization, data)
    cfg_dict["data"]["out"] = str(out)  # where it was written (not part of the identity)
    if policy is not None:
        cfg_dict["planner"] = policy.record
    plan = plan_shards(data)
    manifest, todo = _prepare(cfg_dict, out, resume, plan)
    counts = manifest["counts"]
    n_traj = sum(c["trajectories"] for c in counts.values())
    n_trans = sum(c["transitions"] for c in counts.values())
    todo_trans = sum(t[2] for t in todo) * data.length
    randomization = cfg.randomization.applied(data.dr)
    cores = len(os.sched_getaffinity(0))
    workers = max(1, min(data.workers or cores, len(todo)))
    held = " + ".join(f"{c['trajectories']} {split}" for split, c in counts.items()
                      if split != "train")
    print(f"collecting {counts['train']['trajectories']} train + "
          f"{held} trajectories x {data.length} actions = "
          f"{n_trans} transitions in {len(plan)} shards into {out}"
          + (f"; {len(plan) - len(todo)} shards already done" if len(todo) < len(plan) else "")
          + (f"; {workers} worker(s)" if todo else "; nothing left to do")
          + (_LEVEL_NOTES[randomization.level] if randomization else "")
          + (f", {data.branches} drags per state" if data.branches > 1 else "")
          + (f", the last {data.planner_trajectories} train trajectories planner-driven"
             if policy is not None else ""), flush=True)
    t0 = time.perf_counter()
    bar = tqdm(total=n_trans, initial=n_trans - todo_trans, unit="transition",
               dynamic_ncols=True, smoothing=0.1)
    try:
        if todo and workers == 1:
            world = make_world(cfg.sim, randomization)
            get_policy = _lazy_policy(policy)
            try:
                for task in todo:
                    _record(out, manifest, task[0], produce_shard(
                        world, cfg_dict, out, task, progress=bar.update,
                        get_policy=get_policy))
            finally:
                world.close()
        elif todo:
            _run_pool(cfg_dict, out, manifest, todo, workers, bar, policy)
    finally:
        bar.close()
    manifest["complete"] = True
    write_manifest(out, manifest)
    seconds = time.perf_counter() - t0
    print(f"collected {n_traj} trajectories = {n_trans} transitions into {out} "
          f"({todo_trans} new transitions in {seconds:.1f} s, "
          f"{todo_trans / max(seconds, 1e-9):.0f} transitions/s)", flush=True)
    return out


def _run_pool(cfg_dict: dict[str, Any], out: Path, manifest: dict[str, Any],
              todo: list[tuple[str, int, int]], workers: int, bar: Any,
              policy: PolicySpec | None = None) -> None:
    """Produce `todo` on `workers` spawned processes, recording shards as they finish."""
    import multiprocessing as mp

    from ropelab.sim.render import choose_backend

    choose_backend()  # probe the GL backend once here; spawned workers inherit MUJOCO_GL
    ctx = mp.get_context("spawn")
    progress = ctx.Queue()
    with ctx.Pool(workers, initializer=_init_worker,
                  initargs=(cfg_dict, str(out), progress, policy)) as pool:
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
