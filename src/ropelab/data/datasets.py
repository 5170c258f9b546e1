"""Torch views over a data set split: transitions (o_t, a_t, o_{t+1}), action windows and
same-state branches (o_t and every drag simulated from it).

Every view has a batched `__getitems__(indices) -> dict[str, Tensor]`; torch's DataLoader
calls it with a whole batch of indices when the dataset defines it, and `collate_batched`
passes the dict through. A batch is therefore one numpy fancy index per shard memory map
instead of `batch_size` small reads and a stack (c-swm's StateTransitionsDataset maps a flat
index to (episode, step) the same way). Observations stay uint8; models convert in `encode`.
A data set collected with `data.masks` adds the simulator's rope masks of the frames, bool,
aligned with them (`mask` with `obs`, `next_mask` with `next_obs`): privileged labels that
only training reads.

    loader = DataLoader(TransitionDataset(root, "train"), batch_size=128, shuffle=True,
                        collate_fn=collate_batched)
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from ropelab.data.readers import SplitArrays, open_dataset
from ropelab.utils.errors import UserError

OBS_SIZE = 64  # models take 64x64 RGB observations (docs/paper.md §1)


def collate_batched(batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """DataLoader collate_fn for the views below: the batch is already a dict of tensors."""
    return batch


def _open_split(root: str | Path, split: str, image_size: int, trajectories: int) -> SplitArrays:
    arrays = open_dataset(root, image_size=image_size).split(split)
    if arrays.n_trajectories == 0:
        raise UserError(f"{root}: split {split!r} is empty")
    if trajectories < 0:
        raise UserError(f"the number of trajectories to read must be >= 0 (0: all), "
                        f"got {trajectories}")
    if trajectories > arrays.n_trajectories:
        raise UserError(f"{root}: split {split!r} has {arrays.n_trajectories} trajectories, "
                        f"fewer than the {trajectories} asked for")
    return arrays


class _View(Dataset):
    """Shared indexing: a flat item index -> (trajectory, first step), over the split's first
    `trajectories` trajectories (0: all of them). Shards are seed-pure, so the first N
    trajectories of a large data set are the data set a smaller collection would have made:
    a scaling study's sizes are nested."""

    def __init__(self, arrays: SplitArrays, per_trajectory: int, trajectories: int = 0):
        self.arrays = arrays
        self.per_trajectory = per_trajectory
        self.n_trajectories = trajectories or arrays.n_trajectories

    def __len__(self) -> int:
        return self.n_trajectories * self.per_trajectory

    def _locate(self, indices: Sequence[int] | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise IndexError(f"index out of range [0, {len(self)})")
        return idx // self.per_trajectory, idx % self.per_trajectory

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        """One item: the subclass's batched `__getitems__` with a batch of one, unbatched."""
        return {k: v[0] for k, v in self.__getitems__([index]).items()}


class TransitionDataset(_View):
    """Transitions of a split: item = {obs, action, next_obs} (and mask, next_mask: bool
    (64, 64) with data.masks).

    obs, next_obs: uint8 (64, 64, 3); action: float32 (4,). Index i is step i % T of
    trajectory i // T.
    """

    def __init__(self, root: str | Path, split: str = "train", image_size: int = OBS_SIZE,
                 trajectories: int = 0):
        arrays = _open_split(root, split, image_size, trajectories)
        super().__init__(arrays, arrays.length, trajectories)

    def __getitems__(self, indices: Sequence[int]) -> dict[str, torch.Tensor]:
        """A batch: obs, next_obs uint8 (B, 64, 64, 3); action float32 (B, 4)."""
        traj, t = self._locate(indices)
        steps = np.stack([t, t + 1], axis=1)
        frames = self.arrays.obs(traj, steps)  # (B, 2, H, W, 3)
        batch = {"obs": torch.from_numpy(np.ascontiguousarray(frames[:, 0])),
                 "action": torch.from_numpy(self.arrays.actions(traj, t)),
                 "next_obs": torch.from_numpy(np.ascontiguousarray(frames[:, 1]))}
        if self.arrays.has_masks:
            masks = self.arrays.masks(traj, steps)  # (B, 2, H, W)
            batch["mask"] = torch.from_numpy(np.ascontiguousarray(masks[:, 0]))
            batch["next_mask"] = torch.from_numpy(np.ascontiguousarray(masks[:, 1]))
        return batch


class SequenceDataset(_View):
    """Windows of `length` consecutive actions: item = {obs (L+1, 64, 64, 3) uint8,
    action (L, 4) float32} (and mask (L+1, 64, 64) bool with data.masks); `length == T`
    gives whole trajectories (one window each)."""

    def __init__(self, root: str | Path, split: str = "train", length: int = 10,
                 image_size: int = OBS_SIZE, trajectories: int = 0):
        arrays = _open_split(root, split, image_size, trajectories)
        if not 1 <= length <= arrays.length:
            raise UserError(f"{root}: sequence length {length} must be in 1..{arrays.length} "
                            "(the trajectories' length)")
        super().__init__(arrays, arrays.length - length + 1, trajectories)
        self.length = length

    def __getitems__(self, indices: Sequence[int]) -> dict[str, torch.Tensor]:
        """A batch: obs uint8 (B, L+1, 64, 64, 3); action float32 (B, L, 4)."""
        traj, start = self._locate(indices)
        steps = start[:, None] + np.arange(self.length + 1)  # (B, L+1)
        batch = {"obs": torch.from_numpy(self.arrays.obs(traj, steps)),
                 "action": torch.from_numpy(self.arrays.actions(traj, steps[:, :-1]))}
        if self.arrays.has_masks:
            batch["mask"] = torch.from_numpy(self.arrays.masks(traj, steps))
        return batch


class BranchDataset(_View):
    """Same-state counterfactuals (a data set collected with `data.branches` NB > 1): item =
    {obs, action, next_obs} for one (trajectory, t), one item per transition as in
    TransitionDataset (index i is step i % T of trajectory i // T).

    obs: uint8 (64, 64, 3), o_t; action: float32 (NB, 4); next_obs: uint8 (NB, 64, 64, 3).
    Branch 0 is the trajectory's own transition (a_t, o_{t+1}), branches 1..NB-1 the
    counterfactual drags from the same state (branch_actions, branch_obs), so every row's
    other branches are negatives that share its o_t.
    """

    def __init__(self, root: str | Path, split: str = "train", image_size: int = OBS_SIZE,
                 trajectories: int = 0):
        arrays = _open_split(root, split, image_size, trajectories)
        if arrays.branches < 2:
            raise UserError(f"{root} has no same-state branches (collected with data.branches "
                            "1); a method whose data_kind is 'branch' needs a data set "
                            "collected with `ropelab collect --branches B` (B >= 2)")
        super().__init__(arrays, arrays.length, trajectories)
        self.branches = arrays.branches

    def __getitems__(self, indices: Sequence[int]) -> dict[str, torch.Tensor]:
        """A batch: obs uint8 (B, 64, 64, 3); action float32 (B, NB, 4); next_obs uint8
        (B, NB, 64, 64, 3)."""
        traj, t = self._locate(indices)
        frames = self.arrays.obs(traj, np.stack([t, t + 1], axis=1))  # (B, 2, H, W, 3)
        next_obs = np.concatenate([frames[:, 1:], self.arrays.gather("branch_obs", traj, t)],
                                  axis=1)
        action = np.concatenate([self.arrays.actions(traj, t)[:, None],
                                 self.arrays.gather("branch_actions", traj, t)], axis=1)
        return {"obs": torch.from_numpy(np.ascontiguousarray(frames[:, 0])),
                "action": torch.from_numpy(action), "next_obs": torch.from_numpy(next_obs)}


def dataset_for(kind: str, root: str | Path, split: str, length: int = 10,
                trajectories: int = 0) -> Any:
    """The view a method's `data_kind` asks for ("transition", "sequence" windows of
    `length` actions, or "branch": every drag from the same state), over the split's first
    `trajectories` trajectories (0: all); the trainer and the tests build their views here."""
    if kind == "transition":
        return TransitionDataset(root, split, trajectories=trajectories)
    if kind == "sequence":
        return SequenceDataset(root, split, length, trajectories=trajectories)
    if kind == "branch":
        return BranchDataset(root, split, trajectories=trajectories)
    raise UserError(f"unknown data kind {kind!r} (a method's data_kind); use 'transition', "
                    "'sequence' or 'branch'")
