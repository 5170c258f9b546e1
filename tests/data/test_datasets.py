"""Torch views: shapes, dtypes, values equal to the stored arrays, batched DataLoader."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from ropelab.data.collect import collect
from ropelab.data.datasets import SequenceDataset, TransitionDataset, collate_batched
from ropelab.utils.errors import UserError


def stored(root, split, name):
    """All trajectories of `split` concatenated from the raw .npy files (numpy alone)."""
    files = sorted((root / split).glob(f"shard_*/{name}.npy"))
    return np.concatenate([np.load(f) for f in files])


def test_transition_items_match_the_stored_arrays(tiny_dataset):
    ds = TransitionDataset(tiny_dataset, "train")
    assert len(ds) == 12 * 5
    obs, actions = stored(tiny_dataset, "train", "obs"), stored(tiny_dataset, "train", "actions")
    for i in (0, 4, 5, 23, 59):
        item = ds[i]
        traj, t = divmod(i, 5)
        assert item["obs"].dtype == torch.uint8 and item["obs"].shape == (64, 64, 3)
        assert item["action"].dtype == torch.float32 and item["action"].shape == (4,)
        assert np.array_equal(item["obs"].numpy(), obs[traj, t])
        assert np.array_equal(item["next_obs"].numpy(), obs[traj, t + 1])
        assert np.array_equal(item["action"].numpy(), actions[traj, t])
    batch = ds.__getitems__([59, 0, 23, 23])  # unsorted, repeated, across shards
    assert batch["obs"].shape == (4, 64, 64, 3)
    assert np.array_equal(batch["next_obs"][0].numpy(), obs[11, 5])
    assert len(TransitionDataset(tiny_dataset, "test")) == 4 * 5


def test_sequence_windows_and_whole_trajectories(tiny_dataset):
    obs, actions = stored(tiny_dataset, "test", "obs"), stored(tiny_dataset, "test", "actions")
    ds = SequenceDataset(tiny_dataset, "test", length=3)
    assert len(ds) == 4 * 3
    item = ds[5]  # trajectory 1, start 2
    assert item["obs"].shape == (4, 64, 64, 3) and item["obs"].dtype == torch.uint8
    assert item["action"].shape == (3, 4) and item["action"].dtype == torch.float32
    assert np.array_equal(item["obs"].numpy(), obs[1, 2:6])
    assert np.array_equal(item["action"].numpy(), actions[1, 2:5])
    whole = SequenceDataset(tiny_dataset, "test", length=5)
    assert len(whole) == 4
    assert np.array_equal(whole.__getitems__([3])["obs"][0].numpy(), obs[3])
    with pytest.raises(UserError, match="sequence length 6"):
        SequenceDataset(tiny_dataset, "test", length=6)


def test_the_first_trajectories_are_a_prefix_of_the_split(tiny_dataset):
    """train.trajectories (the scaling study's sizes): the first N trajectories, nothing else."""
    whole, part = TransitionDataset(tiny_dataset, "train"), TransitionDataset(
        tiny_dataset, "train", trajectories=5)
    assert len(part) == 5 * 5
    assert np.array_equal(part.__getitems__(list(range(25)))["obs"].numpy(),
                          whole.__getitems__(list(range(25)))["obs"].numpy())
    with pytest.raises(IndexError):
        part[25]  # trajectory 5 is outside the subset
    assert len(SequenceDataset(tiny_dataset, "train", length=5, trajectories=3)) == 3
    with pytest.raises(UserError, match="has 12 trajectories, fewer than the 13"):
        TransitionDataset(tiny_dataset, "train", trajectories=13)
    with pytest.raises(UserError, match="must be >= 0"):
        TransitionDataset(tiny_dataset, "train", trajectories=-1)


def test_dataloader_fetches_whole_batches(tiny_dataset):
    ds = TransitionDataset(tiny_dataset, "train")
    loader = DataLoader(ds, batch_size=16, shuffle=True, collate_fn=collate_batched,
                        generator=torch.Generator().manual_seed(0))
    batches = list(loader)
    assert [b["obs"].shape[0] for b in batches] == [16, 16, 16, 12]
    assert batches[0]["action"].shape == (16, 4) and batches[0]["next_obs"].dtype == torch.uint8
    seen = torch.cat([b["action"] for b in batches])
    assert torch.equal(seen.sort(0).values, torch.from_numpy(
        stored(tiny_dataset, "train", "actions").reshape(-1, 4)).sort(0).values)
    assert len(pickle.dumps(ds)) < 10_000  # workers re-map the files, they get no copies


def test_not_a_data_set_and_wrong_image_size_name_the_path(tmp_path, tiny_config):
    with pytest.raises(UserError, match=str(tmp_path)):
        TransitionDataset(tmp_path, "train")
    cfg = tiny_config(trajectories=1, length=1, test_trajectories=1)
    cfg.sim.image_size = 32
    small = collect(cfg, tmp_path / "small")
    with pytest.raises(UserError, match=f"{small}: images are 32x32, expected 64x64"):
        TransitionDataset(small, "train")
    with pytest.raises(UserError, match="no split 'val'"):
        SequenceDataset(small, "val", length=1, image_size=32)
