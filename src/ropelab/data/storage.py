"""The data set on disk: shards of plain `.npy` files and one `manifest.json`.

Why this format: anyone can read it with numpy alone (`np.load(path, mmap_mode="r")`), random
access is a memory-mapped fancy index (no decompression, no library), and a shard is a
directory, so it can be written under a temporary name, verified and renamed atomically.
Format "ropelab-rope-v1" (also described in docs/data-format.md):

```
DIR/manifest.json
DIR/train/shard_00000/obs.npy       (n, T+1, H, W, 3) uint8    observations o_0..o_T
DIR/train/shard_00000/actions.npy   (n, T, 4)         float32  a_0..a_{T-1} (sim/ conventions)
DIR/train/shard_00000/links.npy     (n, T+1, 25, 2)   float32  link x, y in metres
DIR/train/shard_00000/states.npy    (n, T+1, S)       float64  MuJoCo mjSTATE_PHYSICS vectors
DIR/train/shard_00000/dr.json       per-trajectory DR parameters (a list), or null without DR
DIR/train/shard_00000/shard.json    this shard's manifest entry (so a shard describes itself)
DIR/test/...                        the held-out split, same layout
```

With `data.branches` B > 1 every shard also holds the same-state counterfactuals: from each
o_t (t < T), B - 1 further drags from the restored state `states[:, t]`:

```
branch_obs.npy      (n, T, B-1, H, W, 3) uint8    the frame after each branch drag
branch_actions.npy  (n, T, B-1, 4)       float32  the branch drags (sim/ conventions)
branch_links.npy    (n, T, B-1, 25, 2)   float32  link x, y in metres after each
branch_states.npy   (n, T, B-1, S)       float64  physics state after each
```

A planner-driven shard (the last `data.planner_trajectories` of the train split) also holds
the goal each trajectory was driven toward and who chose each drag:

```
goal_obs.npy     (n, H, W, 3) uint8    the goal image (rendered in the trajectory's world)
goal_links.npy   (n, 25, 2)   float32  its link x, y in metres
goal_states.npy  (n, S)       float64  its physics state
planned.npy      (n, T)       bool     True where the planner chose a_t, False: a random drag
goals.json       per trajectory {"kind": "state" | "straight", "angle_deg": float | null}
```

`manifest.json` holds `format`, `complete` (false while a collection is running), `config`
(the `sim`, `randomization` and `data` sections; a `data` field added after the format was
fixed is recorded only when it differs from its default, so a collection that uses none of
them has the manifest it always had; and, for planner-driven data, a `planner` section with
the run's checkpoint sha256 and planning settings), `config_id` (hash of the parts that decide
the bytes: everything but `data.workers`, `data.out` and the run's path `data.planner`, which
`planner.sha256` stands for, and `randomization` only with DR),
`versions`, `simulator` (the MuJoCo release and a hash of the `sim` section: what decides how
the rope moves, checked by every command that reads the data set), the shapes (`length`,
`image_size`, `n_links`, `state_size`), `counts` (trajectories and transitions per split, as
planned; with branches also `branch_transitions`) and, per split, `planned_shards` and the
list `shards` of finished shards, each `{name, index, seed, trajectories, trajectory_seeds,
config_id, sha256: {file: hex}}` (a planner-driven shard's also `policy: "planner"`).
Trajectory `j` of a split is trajectory `j - first` of the shard holding it, shards in index
order; shard `i` of split `s` (train 0, test 1) was made from `child_seed(data.seed, s, i)`
alone.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.config import DataConfig, RandomizationConfig, SimConfig, config_hash, from_dict
from ropelab.utils.errors import UserError
from ropelab.utils.io import fsync_path, read_json, read_user_json, sha256_file, write_json
from ropelab.utils.log import get_logger

log = get_logger("ropelab.data")

FORMAT = "ropelab-rope-v1"
MANIFEST = "manifest.json"
SPLITS = ("train", "test")  # split index = position (the `s` in child_seed(seed, s, i))
ARRAYS = ("obs", "actions", "links", "states")  # one .npy file each per shard
BRANCH_ARRAYS = ("branch_obs", "branch_actions", "branch_links", "branch_states")  # B > 1
PLANNER_ARRAYS = ("goal_obs", "goal_links", "goal_states", "planned")  # planner-driven shards
SHARD_META = "shard.json"
DR_FILE = "dr.json"
GOALS_FILE = "goals.json"  # planner-driven shards: each trajectory's goal kind (and angle)
DTYPES = {"obs": "uint8", "actions": "float32", "links": "float32", "states": "float64",
          "branch_obs": "uint8", "branch_actions": "float32", "branch_links": "float32",
          "branch_states": "float64", "goal_obs": "uint8", "goal_links": "float32",
          "goal_states": "float64", "planned": "bool"}  # the dtype of each array
PLANNER_POLICY = "planner"  # the `policy` of a planner-driven shard's entry
TMP_PREFIX = "."  # temporary shard dirs are ".shard_00000.<random>.tmp"
TMP_SUFFIX = ".tmp"


def shard_name(index: int) -> str:
    """Directory name of shard `index`."""
    return f"shard_{index:05d}"


NOT_IDENTITY = ("workers", "out")  # DataConfig fields that change no byte of a data set


def key_view(data: DataConfig) -> DataConfig:
    """`data` with the fields that change no byte (NOT_IDENTITY) at their defaults: what the
    study hashes into a data set's directory name, so that e.g. another worker count reuses
    the data set (and every directory keyed before this rule keeps its name)."""
    return dataclasses.replace(data, **{f.name: f.default for f in dataclasses.fields(data)
                                        if f.name in NOT_IDENTITY})


# DataConfig fields added after data sets were keyed by config_id: at their default (which
# keeps the old behaviour) they are neither recorded nor hashed, so old IDs stay valid
_NEUTRAL = {f.name: f.default for f in dataclasses.fields(DataConfig)
            if f.metadata.get("key_neutral")}


def _data_identity(data: dict[str, Any]) -> dict[str, Any]:
    """`data` less what changes no byte: NOT_IDENTITY, the run's path, key-neutral fields at
    their defaults, and the share settings of a feature that is off."""
    unused = {"planner", *(["branch_small"] if branch_count(data) == 1 else []),
              *([] if data.get("planner_trajectories") else ["planner_epsilon"])}
    return {k: v for k, v in data.items() if k not in NOT_IDENTITY and k not in unused
            and not (k in _NEUTRAL and v == _NEUTRAL[k])}


def identity(config: dict[str, Any]) -> dict[str, Any]:
    """The part of a collection config that decides the bytes (used for resume and verify).

    Worker count and output path do not change a single byte (shards are seed-pure), and the
    randomization ranges matter only when DR is on. A key-neutral data field at its default
    is left out (so every data set keeps its ID); a planner-driven collection's run enters
    through its `planner` section (checkpoint sha256 and planning settings), not its path,
    so a different run never resumes into the directory and a moved one still does.
    """
    data = _data_identity(config["data"])
    view = {"sim": config["sim"], "data": data,
            "randomization": config["randomization"] if randomized(config) else None}
    if config.get("planner") is not None:
        view["planner"] = {k: v for k, v in config["planner"].items() if k != "run"}
    return view


def randomized(config: dict[str, Any]) -> bool:
    """Whether a collection config randomizes: `data.dr`, or a `randomization.level` above
    none (RandomizationConfig.applied; the level is recorded only when set)."""
    return bool(config["data"]["dr"]) or \
        config["randomization"].get("level", "none") != "none"


def config_id(config: dict[str, Any]) -> str:
    """Short hash of `identity(config)`."""
    return config_hash(identity(config))


def collection_config(sim: SimConfig, randomization: RandomizationConfig,
                      data: DataConfig) -> dict[str, Any]:
    """The manifest's `config` section as plain JSON (key-neutral fields at their default
    left out: `recorded`)."""
    return {"sim": recorded(sim), "randomization": recorded(randomization),
            "data": recorded(data)}


def recorded(section: Any) -> dict[str, Any]:
    """A config dataclass as plain JSON without its key-neutral fields at their defaults: a
    field added later is written down only where it changes something."""
    return json.loads(json.dumps({
        f.name: getattr(section, f.name) for f in dataclasses.fields(section)
        if not (f.metadata.get("key_neutral") and getattr(section, f.name) == f.default)}))


def branch_count(data: dict[str, Any]) -> int:
    """B of a manifest's data config: drags per recorded state (1: no branch arrays)."""
    return int(data.get("branches", _NEUTRAL["branches"]))


def planner_driven(data: dict[str, Any], split: str, index: int) -> bool:
    """Whether shard `index` of `split` holds planner-driven trajectories under the data
    config `data` (a manifest's): the train shards that start at or after trajectory
    `trajectories - planner_trajectories` (collect checks that this boundary is a shard's)."""
    n = int(data.get("planner_trajectories", _NEUTRAL["planner_trajectories"]))
    return split == "train" and n > 0 and \
        index * data["shard_trajectories"] >= data["trajectories"] - n


def expected_shapes(manifest: dict[str, Any], n: int, planner: bool = False
                    ) -> dict[str, tuple[tuple[int, ...], str]]:
    """File -> (shape, dtype) of a shard with `n` trajectories under `manifest`; `planner`:
    a planner-driven shard (`planner_driven`), which also holds its goals."""
    T, H, L = manifest["length"], manifest["image_size"], manifest["n_links"]
    S = manifest.get("state_size")
    shapes = {"obs": (n, T + 1, H, H, 3), "actions": (n, T, 4), "links": (n, T + 1, L, 2)}
    if S is not None:
        shapes["states"] = (n, T + 1, S)
    b = branch_count(manifest["config"]["data"]) - 1
    if b > 0:
        shapes.update({"branch_obs": (n, T, b, H, H, 3), "branch_actions": (n, T, b, 4),
                       "branch_links": (n, T, b, L, 2)})
        if S is not None:
            shapes["branch_states"] = (n, T, b, S)
    if planner:
        shapes.update({"goal_obs": (n, H, H, 3), "goal_links": (n, L, 2), "planned": (n, T)})
        if S is not None:
            shapes["goal_states"] = (n, S)
    return {f"{k}.npy": (shape, DTYPES[k]) for k, shape in shapes.items()}


def shard_files(manifest: dict[str, Any], planner: bool = False) -> list[str]:
    """Every file a shard holds besides shard.json, in the order of its checksums."""
    arrays = [*ARRAYS]
    if branch_count(manifest["config"]["data"]) > 1:
        arrays += BRANCH_ARRAYS
    if planner:
        arrays += PLANNER_ARRAYS
    return [*(f"{a}.npy" for a in arrays), DR_FILE, *([GOALS_FILE] if planner else [])]


def read_manifest(root: Path) -> dict[str, Any]:
    """The manifest of data set `root`; UserError if `root` is not a ropelab data set."""
    path = Path(root) / MANIFEST
    manifest = read_user_json(path, f"{root} is not a ropelab data set (no {MANIFEST}); "
                                    "create one with `ropelab collect --out DIR`")
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise UserError(f"{path}: not a {FORMAT} manifest")
    return manifest


def write_manifest(root: Path, manifest: dict[str, Any]) -> None:
    """Write the manifest atomically (a crash leaves the previous one)."""
    write_json(Path(root) / MANIFEST, manifest)


def installed_mujoco() -> str:
    """The MuJoCo release this interpreter runs (the lock pins it; see requirements.lock)."""
    return metadata.version("mujoco")


def simulator_record(sim: dict[str, Any]) -> dict[str, str]:
    """What decides how the rope moves besides the data config: the MuJoCo release (physics
    changes between releases: 4.0.1 -> 4.1.0 moved the golden trajectory by 1e-2 m) and the
    `sim` config section."""
    return {"mujoco": installed_mujoco(), "sim_config_id": config_hash(sim)}


def collected_mujoco(record: dict[str, Any]) -> str | None:
    """The MuJoCo release a manifest (or run.json) was made with; older files name it only
    under `versions`."""
    return (record.get("simulator") or {}).get("mujoco") or record.get("versions", {}).get("mujoco")


def check_simulator(record: dict[str, Any], where: Path | str, allow: bool = False) -> None:
    """UserError when `record` (a manifest or run.json) was made under another MuJoCo release
    than the installed one; with `allow`, a warning instead.

    Mixing releases silently mixes two physics: a model trained on one and evaluated on the
    other is not the measurement the docs describe.
    """
    made, have = collected_mujoco(record), installed_mujoco()
    if made is None or made == have:
        return
    msg = f"{where} was made with MuJoCo {made}, but this install runs MuJoCo {have}"
    if not allow:
        raise UserError(f"{msg}; install the locked versions (scripts/setup.sh), recollect the "
                        "data, or pass --allow-sim-mismatch to use it anyway")
    log.warning(f"{msg}; continuing because of --allow-sim-mismatch")


def describe_simulator(record: dict[str, Any]) -> str:
    """"collected with MuJoCo X, sim config ID" (and the mismatch, if the install differs)."""
    made, have = collected_mujoco(record), installed_mujoco()
    sim_id = (record.get("simulator") or {}).get("sim_config_id", "unrecorded")
    note = "" if made in (None, have) else f"; this install runs MuJoCo {have}: a mismatch"
    return f"collected with MuJoCo {made}, sim config {sim_id}{note}"


def check_dataset_simulator(root: Path, allow: bool = False) -> None:
    """`check_simulator` for data set `root`'s manifest."""
    check_simulator(read_manifest(root), Path(root) / MANIFEST, allow)


def check_config_match(manifest: dict[str, Any], config: dict[str, Any], where: Path) -> None:
    """UserError unless `config` would produce the same bytes as the one in `manifest`."""
    old, new = identity(manifest["config"]), identity(config)
    if old == new:
        return
    sections = [*new, *(sec for sec in old if sec not in new)]
    old, new = ({sec: view.get(sec) or {} for sec in sections} for view in (old, new))
    diffs = [f"{sec}.{k}: {old[sec].get(k)!r} -> {new[sec].get(k)!r}"
             for sec in sections for k in sorted(set(old[sec]) | set(new[sec]))
             if old[sec].get(k) != new[sec].get(k)]
    raise UserError(f"{where} was collected with a different config ({'; '.join(diffs)}); "
                    "use the same flags to --resume, or a new --out")


def make_temp_shard(split_dir: Path, name: str) -> Path:
    """Create the temporary directory a shard is written into before its rename."""
    split_dir.mkdir(parents=True, exist_ok=True)
    return Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{name}.", suffix=TMP_SUFFIX,
                                 dir=split_dir))


def remove_temp_shards(split_dir: Path) -> None:
    """Delete leftovers of interrupted shard writes."""
    for tmp in split_dir.glob(f"{TMP_PREFIX}shard_*{TMP_SUFFIX}"):
        shutil.rmtree(tmp, ignore_errors=True)


def write_shard(tmp: Path, final: Path, arrays: dict[str, np.ndarray], dr: list | None,
                entry: dict[str, Any], goals: list | None = None) -> dict[str, Any]:
    """Write a shard into `tmp`, verify it, fsync it and rename it onto `final`.

    `arrays`: ARRAYS and any of BRANCH_ARRAYS and PLANNER_ARRAYS, written in that order;
    `goals`: a planner-driven shard's goals.json list (None: no such file). `entry` is the
    shard's manifest entry without checksums; the returned entry has them. Verification
    re-opens every file and compares it with the array it came from, so a shard that
    reaches its final name is known to be complete and correct.
    """
    sha = {}
    for name in [n for n in (*ARRAYS, *BRANCH_ARRAYS, *PLANNER_ARRAYS) if n in arrays]:
        path = tmp / f"{name}.npy"
        with open(path, "wb") as f:
            np.save(f, arrays[name], allow_pickle=False)
            f.flush()
            os.fsync(f.fileno())
        back = np.load(path, mmap_mode="r", allow_pickle=False)
        if back.shape != arrays[name].shape or back.dtype != arrays[name].dtype or \
                not np.array_equal(back, arrays[name]):
            raise OSError(f"shard file {path} did not read back as written")
        sha[path.name] = sha256_file(path)
    dr_path = tmp / DR_FILE
    write_json(dr_path, dr)
    sha[DR_FILE] = sha256_file(dr_path)
    if goals is not None:
        write_json(tmp / GOALS_FILE, goals)
        sha[GOALS_FILE] = sha256_file(tmp / GOALS_FILE)
    entry = {**entry, "sha256": sha}
    write_json(tmp / SHARD_META, entry)
    fsync_path(tmp)
    if final.exists():  # a stale copy (e.g. not in the manifest): replace it
        shutil.rmtree(final)
    os.replace(tmp, final)
    fsync_path(final.parent)
    return entry


def check_shard(path: Path, entry: dict[str, Any], manifest: dict[str, Any]) -> list[str]:
    """Problems with the shard at `path` against its manifest `entry` (empty = good)."""
    if not path.is_dir():
        return [f"{path}: missing"]
    problems = []
    if entry.get("config_id") != manifest.get("config_id"):
        problems.append(f"{path}: made with config {entry.get('config_id')}, "
                        f"data set has {manifest.get('config_id')}")
    meta_path = path / SHARD_META
    try:
        meta = read_json(meta_path)
    except (OSError, json.JSONDecodeError):
        meta = None
    if not isinstance(meta, dict):
        problems.append(f"{meta_path}: missing or unreadable")
    elif meta.get("config_id") != entry.get("config_id") or meta.get("sha256") != \
            entry.get("sha256"):
        problems.append(f"{meta_path}: disagrees with the manifest entry of {path.name}")
    planner = planner_driven(manifest["config"]["data"], path.parent.name, entry["index"])
    if planner != (entry.get("policy") == PLANNER_POLICY):
        problems.append(f"{path}: {'not ' if planner else ''}planner-driven in the manifest's "
                        f"config, but its entry says policy {entry.get('policy')!r}")
    shapes = expected_shapes(manifest, entry["trajectories"], planner)
    files = shard_files(manifest, planner)
    for fname in sorted(set(entry.get("sha256", {})) - set(files)):
        problems.append(f"{path / fname}: listed in the entry, but not a file of this shard")
    for fname in files:
        file = path / fname
        if not file.is_file():
            problems.append(f"{file}: missing")
            continue
        if fname.endswith(".npy"):
            try:
                arr = np.load(file, mmap_mode="r", allow_pickle=False)
            except (OSError, ValueError) as e:
                problems.append(f"{file}: unreadable .npy ({e})")
                continue
            if fname in shapes:
                shape, dtype = shapes[fname]
                if arr.shape != shape or arr.dtype != np.dtype(dtype):
                    problems.append(f"{file}: {arr.dtype}{list(arr.shape)}, "
                                    f"expected {dtype}{list(shape)}")
            elif fname == "states.npy" and (arr.dtype != np.float64 or
                                            arr.shape[:2] != shapes["obs.npy"][0][:2]):
                problems.append(f"{file}: {arr.dtype}{list(arr.shape)}, expected float64 "
                                f"[{entry['trajectories']}, {manifest['length'] + 1}, S]")
        if sha256_file(file) != entry.get("sha256", {}).get(fname):
            problems.append(f"{file}: checksum mismatch (corrupted or modified)")
    return problems


class SplitArrays:
    """One split of a data set, memory-mapped shard by shard and indexed as one array.

    Memory maps open lazily and are dropped when pickled, so DataLoader worker processes
    each map the files themselves instead of receiving copies of the data.
    """

    def __init__(self, root: Path, manifest: dict[str, Any], split: str):
        if split not in manifest["splits"]:
            raise UserError(f"{root}: no split {split!r}; splits: {', '.join(manifest['splits'])}")
        self.root = Path(root)
        self.split = split
        self.shards = sorted(manifest["splits"][split]["shards"], key=lambda e: e["index"])
        sizes = [e["trajectories"] for e in self.shards]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.n_trajectories = int(self.offsets[-1])
        self.length = int(manifest["length"])
        self.image_size = int(manifest["image_size"])
        self.branches = branch_count(manifest["config"]["data"])  # B: 1 = no branch arrays
        self._maps: dict[str, list[np.ndarray]] | None = None

    def __getstate__(self) -> dict[str, Any]:
        return {**self.__dict__, "_maps": None}

    def _arrays(self, name: str) -> list[np.ndarray]:
        if self._maps is None:
            self._maps = {}
        if name not in self._maps:
            self._maps[name] = [
                np.load(self.root / self.split / e["name"] / f"{name}.npy", mmap_mode="r",
                        allow_pickle=False) for e in self.shards]
        return self._maps[name]

    def gather(self, name: str, traj: Any, t: Any = None) -> np.ndarray:
        """`name`[traj, t] across shards, as a new array.

        traj: int or (B,) ints (trajectory indices in the split). t: None (all steps),
        (B,) ints (one step each) or (B, L) ints (a window each). Reads are grouped by
        shard: one numpy fancy index on each shard's memory map.
        """
        traj = np.atleast_1d(np.asarray(traj, dtype=np.int64))
        if traj.size and (traj.min() < 0 or traj.max() >= self.n_trajectories):
            raise IndexError(f"trajectory index out of range [0, {self.n_trajectories})")
        maps = self._arrays(name)
        shard = np.searchsorted(self.offsets, traj, side="right") - 1
        local = traj - self.offsets[shard]
        first = maps[0]
        if t is None:
            steps, tail = None, first.shape[1:]
        else:
            steps = np.asarray(t, dtype=np.int64)
            steps = np.broadcast_to(steps, (len(traj), *steps.shape[1:])) if steps.ndim \
                else np.full(len(traj), steps)
            tail = steps.shape[1:] + first.shape[2:]  # (L,) for windows, () for single steps
        out = np.empty((len(traj), *tail), dtype=first.dtype)
        for s in np.unique(shard):
            rows = np.flatnonzero(shard == s)
            if steps is None:
                out[rows] = maps[s][local[rows]]
            elif steps.ndim == 2:
                out[rows] = maps[s][local[rows, None], steps[rows]]
            else:
                out[rows] = maps[s][local[rows], steps[rows]]
        return out

    def obs(self, traj: Any, t: Any = None) -> np.ndarray:
        """Observations uint8 (..., H, W, 3)."""
        return self.gather("obs", traj, t)

    def actions(self, traj: Any, t: Any = None) -> np.ndarray:
        """Actions float32 (..., 4)."""
        return self.gather("actions", traj, t)

    def links(self, traj: Any, t: Any = None) -> np.ndarray:
        """Link positions float32 (..., 25, 2), metres."""
        return self.gather("links", traj, t)

    def states(self, traj: Any, t: Any = None) -> np.ndarray:
        """Physics states float64 (..., S)."""
        return self.gather("states", traj, t)

    def dr(self, traj: int) -> dict | None:
        """DR parameters of trajectory `traj` (None without DR)."""
        s = int(np.searchsorted(self.offsets, traj, side="right") - 1)
        params = read_json(self.root / self.split / self.shards[s]["name"] / DR_FILE)
        return None if params is None else params[traj - int(self.offsets[s])]


@dataclasses.dataclass
class Dataset:
    """An opened data set: its manifest and its splits."""

    root: Path
    manifest: dict[str, Any]

    def split(self, name: str) -> SplitArrays:
        """The memory-mapped arrays of split `name` ("train" or "test")."""
        return SplitArrays(self.root, self.manifest, name)

    @property
    def sim(self) -> SimConfig:
        """The simulator config the data was collected with."""
        return from_dict(SimConfig, self.manifest["config"]["sim"])

    @property
    def randomization(self) -> RandomizationConfig | None:
        """The DR ranges (and level), or None when collected without randomization."""
        cfg = self.manifest["config"]
        return from_dict(RandomizationConfig, cfg["randomization"]) if randomized(cfg) else None


def open_dataset(root: str | os.PathLike, image_size: int | None = None) -> Dataset:
    """Open a complete data set; UserError for a directory that is not one.

    image_size: when given, images of another size are a UserError (models expect 64x64).
    """
    root = Path(root)
    manifest = read_manifest(root)
    if not manifest.get("complete"):
        raise UserError(f"{root}: collection is incomplete; finish it with "
                        "`ropelab collect --resume` and the same flags")
    if image_size is not None and manifest["image_size"] != image_size:
        size = manifest["image_size"]
        raise UserError(f"{root}: images are {size}x{size}, expected {image_size}x{image_size}")
    return Dataset(root, manifest)
