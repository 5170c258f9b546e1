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

`manifest.json` holds `format`, `complete` (false while a collection is running), `config`
(the `sim`, `randomization` and `data` sections), `config_id` (hash of the parts that decide
the bytes: everything but `data.workers` and `data.out`, and `randomization` only with DR),
`versions`, `simulator` (the MuJoCo release and a hash of the `sim` section: what decides how
the rope moves, checked by every command that reads the data set), the shapes (`length`, `image_size`, `n_links`, `state_size`), `counts`
(trajectories and transitions per split, as planned) and, per split, `planned_shards` and the
list `shards` of finished shards, each `{name, index, seed, trajectories, trajectory_seeds,
config_id, sha256: {file: hex}}`. Trajectory `j` of a split is trajectory `j - first` of the
shard holding it, shards in index order; shard `i` of split `s` (train 0, test 1) was made
from `child_seed(data.seed, s, i)` alone.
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
SHARD_META = "shard.json"
DR_FILE = "dr.json"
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


def identity(config: dict[str, Any]) -> dict[str, Any]:
    """The part of a collection config that decides the bytes (used for resume and verify).

    Worker count and output path do not change a single byte (shards are seed-pure), and the
    randomization ranges matter only when DR is on.
    """
    data = {k: v for k, v in config["data"].items() if k not in NOT_IDENTITY}
    return {"sim": config["sim"], "data": data,
            "randomization": config["randomization"] if data["dr"] else None}


def config_id(config: dict[str, Any]) -> str:
    """Short hash of `identity(config)`."""
    return config_hash(identity(config))


def collection_config(sim: SimConfig, randomization: RandomizationConfig,
                      data: DataConfig) -> dict[str, Any]:
    """The manifest's `config` section as plain JSON."""
    return json.loads(json.dumps({"sim": dataclasses.asdict(sim),
                                  "randomization": dataclasses.asdict(randomization),
                                  "data": dataclasses.asdict(data)}))


def expected_shapes(manifest: dict[str, Any], n: int) -> dict[str, tuple[tuple[int, ...], str]]:
    """File -> (shape, dtype) of a shard with `n` trajectories under `manifest`."""
    T, H, L = manifest["length"], manifest["image_size"], manifest["n_links"]
    shapes = {"obs": ((n, T + 1, H, H, 3), "uint8"), "actions": ((n, T, 4), "float32"),
              "links": ((n, T + 1, L, 2), "float32")}
    if manifest.get("state_size") is not None:
        shapes["states"] = ((n, T + 1, manifest["state_size"]), "float64")
    return {f"{k}.npy": v for k, v in shapes.items()}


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
    diffs = [f"{sec}.{k}: {old[sec].get(k) if old[sec] else None!r} -> "
             f"{new[sec].get(k) if new[sec] else None!r}"
             for sec in new for k in sorted(set(old[sec] or {}) | set(new[sec] or {}))
             if (old[sec] or {}).get(k) != (new[sec] or {}).get(k)]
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
                entry: dict[str, Any]) -> dict[str, Any]:
    """Write a shard into `tmp`, verify it, fsync it and rename it onto `final`.

    `entry` is the shard's manifest entry without checksums; the returned entry has them.
    Verification re-opens every file and compares it with the array it came from, so a
    shard that reaches its final name is known to be complete and correct.
    """
    sha = {}
    for name in ARRAYS:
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
    shapes = expected_shapes(manifest, entry["trajectories"])
    for fname in [*(f"{a}.npy" for a in ARRAYS), DR_FILE]:
        file = path / fname
        if not file.is_file():
            problems.append(f"{file}: missing")
            continue
        if fname in shapes or fname == "states.npy":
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
            elif arr.dtype != np.float64 or arr.shape[:2] != shapes["obs.npy"][0][:2]:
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
        """The DR ranges, or None when collected without DR."""
        cfg = self.manifest["config"]
        return from_dict(RandomizationConfig, cfg["randomization"]) if cfg["data"]["dr"] else None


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
