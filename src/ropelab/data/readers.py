"""Reading a data set: `open_dataset` and the memory-mapped splits, with numpy alone.

A split is indexed as one array across its shards (trajectory `j` is trajectory `j - first`
of the shard holding it, shards in index order), read by one fancy index per shard.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.config import RandomizationConfig, SimConfig, from_dict
from ropelab.data.identity import randomized
from ropelab.data.layout import (DR_FILE, branch_count, read_manifest, stores_masks,
                                 unpack_masks)
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json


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
        self.has_masks = stores_masks(manifest["config"]["data"])  # masks.npy (data.masks)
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

    def masks(self, traj: Any, t: Any = None) -> np.ndarray:
        """The simulator's rope masks bool (..., H, W) of the frames `obs` gives (a data set
        collected with data.masks; UserError for one without)."""
        if not self.has_masks:
            raise UserError(f"{self.root} holds no rope masks; collect it with "
                            "`--set data.masks=true`")
        return unpack_masks(self.gather("masks", traj, t), self.image_size)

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
