"""The data set on disk: shards of plain `.npy` files and one `manifest.json`, its names and
the shapes a shard holds (the other data modules, and anyone reading the format, start here).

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

With `data.masks` every shard also holds the simulator's segmentation of the rope in each
frame (`RopeWorld.rope_pixels`: the pixels where the camera sees a rope geom), bit-packed
along the image rows (`np.packbits(mask, axis=-1)`, big-endian bit order; `unpack_masks`):

```
masks.npy           (n, T+1, H, ceil(W/8)) uint8  rope masks of o_0..o_T, 8 pixels a byte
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
order; shard `i` of split `s` (train 0, test 1, val 2, confirm 3: `data.splits.SPLIT_STREAMS`)
was made from `child_seed(data.seed, s, i)` alone.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.config import DataConfig
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_user_json, write_json

FORMAT = "ropelab-rope-v1"
MANIFEST = "manifest.json"
SPLITS = ("train", "test")  # split index = position (the `s` in child_seed(seed, s, i))
ARRAYS = ("obs", "actions", "links", "states")  # one .npy file each per shard
MASK_ARRAYS = ("masks",)  # with data.masks: the rope segmentation of every frame
BRANCH_ARRAYS = ("branch_obs", "branch_actions", "branch_links", "branch_states")  # B > 1
PLANNER_ARRAYS = ("goal_obs", "goal_links", "goal_states", "planned")  # planner-driven shards
SHARD_META = "shard.json"
DR_FILE = "dr.json"
GOALS_FILE = "goals.json"  # planner-driven shards: each trajectory's goal kind (and angle)
DTYPES = {"obs": "uint8", "actions": "float32", "links": "float32", "states": "float64",
          "branch_obs": "uint8", "branch_actions": "float32", "branch_links": "float32",
          "branch_states": "float64", "goal_obs": "uint8", "goal_links": "float32",
          "goal_states": "float64", "planned": "bool", "masks": "uint8"}  # the dtype of each array
PLANNER_POLICY = "planner"  # the `policy` of a planner-driven shard's entry


def shard_name(index: int) -> str:
    """Directory name of shard `index`."""
    return f"shard_{index:05d}"


# DataConfig fields added after data sets were keyed by config_id (key-neutral): a manifest
# made before one existed has no entry for it, and its default keeps the old behaviour
NEUTRAL_DATA_DEFAULTS = {f.name: f.default for f in dataclasses.fields(DataConfig)
                         if f.metadata.get("key_neutral")}


def branch_count(data: dict[str, Any]) -> int:
    """B of a manifest's data config: drags per recorded state (1: no branch arrays)."""
    return int(data.get("branches", NEUTRAL_DATA_DEFAULTS["branches"]))


def stores_masks(data: dict[str, Any]) -> bool:
    """Whether a manifest's data config stores the rope masks (masks.npy)."""
    return bool(data.get("masks", NEUTRAL_DATA_DEFAULTS["masks"]))


def pack_masks(masks: np.ndarray) -> np.ndarray:
    """bool masks (..., H, W) -> uint8 (..., H, ceil(W/8)), the layout of masks.npy."""
    return np.packbits(np.asarray(masks, dtype=bool), axis=-1)


def unpack_masks(packed: np.ndarray, width: int) -> np.ndarray:
    """masks.npy's uint8 (..., H, ceil(W/8)) -> bool masks (..., H, `width`)."""
    return np.unpackbits(packed, axis=-1, count=width).astype(bool)


def planner_driven(data: dict[str, Any], split: str, index: int) -> bool:
    """Whether shard `index` of `split` holds planner-driven trajectories under the data
    config `data` (a manifest's): the train shards that start at or after trajectory
    `trajectories - planner_trajectories` (collect checks that this boundary is a shard's)."""
    n = int(data.get("planner_trajectories", NEUTRAL_DATA_DEFAULTS["planner_trajectories"]))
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
    if stores_masks(manifest["config"]["data"]):
        shapes["masks"] = (n, T + 1, H, -(-H // 8))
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
    if stores_masks(manifest["config"]["data"]):
        arrays += MASK_ARRAYS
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
