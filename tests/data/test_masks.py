"""`data.masks`: the simulator's rope masks stored beside the frames. The frames keep their
bytes and a collection without masks keeps its ID; the masks are the world's segmentation,
verify checks them, and the torch views hand them out aligned with the frames."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from ropelab.config import Config, DataConfig, RandomizationConfig
from ropelab.data.collect import collect
from ropelab.data.datasets import BranchDataset, SequenceDataset, TransitionDataset
from ropelab.data.identity import collection_config, config_id
from ropelab.data.layout import pack_masks, unpack_masks
from ropelab.data.readers import open_dataset
from ropelab.data.verify import verify
from ropelab.sim import RopeWorld
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json

MAIN = ("obs.npy", "actions.npy", "links.npy", "states.npy", "dr.json")


@pytest.fixture(scope="module")
def masked(tmp_path_factory, tiny_config):
    """The tiny data set collected with its rope masks."""
    return collect(tiny_config(masks=True), tmp_path_factory.mktemp("masks") / "masked")


def _files(root, names=MAIN) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes()
            for p in sorted(root.glob("*/shard_*/*")) if p.name in names}


def test_masks_off_keeps_the_data_set_and_its_id(tiny_dataset, tiny_config):
    m = read_json(tiny_dataset / "manifest.json")
    assert "masks" not in m["config"]["data"]
    assert not list(tiny_dataset.glob("*/shard_*/masks.npy"))
    off = tiny_config(masks=False)
    assert config_id(collection_config(off.sim, off.randomization, off.data)) == m["config_id"]
    on = tiny_config(masks=True)
    assert config_id(collection_config(on.sim, on.randomization, on.data)) != m["config_id"]


def test_masks_leave_the_frames_as_they_were_and_are_the_worlds_segmentation(masked,
                                                                             tiny_dataset):
    assert _files(masked) == _files(tiny_dataset)  # the segmentation render draws nothing
    assert read_json(masked / "manifest.json")["config"]["data"]["masks"] is True
    assert verify(masked) == []
    ds = open_dataset(masked)
    train = ds.split("train")
    packed = train.gather("masks", 0)[0]
    assert packed.dtype == np.uint8 and packed.shape == (6, 64, 8)
    world = RopeWorld(ds.sim)
    try:
        for t in (0, 3, 5):
            world.set_state(train.states(0, t)[0])
            true = world.rope_pixels(64)
            np.testing.assert_array_equal(train.masks(0, t)[0], true)
            assert 50 < true.sum() < 2000  # a rope's worth of pixels, not empty, not all
    finally:
        world.close()


def test_views_hand_out_masks_aligned_with_the_frames(masked, tiny_dataset):
    arrays = open_dataset(masked).split("train")
    batch = TransitionDataset(masked).__getitems__([0, 7, 13])
    assert batch["mask"].dtype == torch.bool and batch["mask"].shape == (3, 64, 64)
    traj, t = np.array([0, 1, 2]), np.array([0, 2, 3])
    np.testing.assert_array_equal(batch["mask"].numpy(), arrays.masks(traj, t))
    np.testing.assert_array_equal(batch["next_mask"].numpy(), arrays.masks(traj, t + 1))
    seq = SequenceDataset(masked, length=2).__getitems__([0, 5])
    assert seq["mask"].shape == (2, 3, 64, 64)
    window = arrays.masks([1], np.arange(1, 4)[None])[0]  # item 5: trajectory 1, steps 1..3
    np.testing.assert_array_equal(seq["mask"][1].numpy(), window)
    assert "mask" not in TransitionDataset(tiny_dataset).__getitems__([0])
    with pytest.raises(UserError, match="data.masks"):
        open_dataset(tiny_dataset).split("train").masks(0)


def test_pack_round_trips_any_width():
    rng = np.random.default_rng(0)
    for width in (64, 61):
        masks = rng.uniform(size=(3, 5, width)) < 0.3
        np.testing.assert_array_equal(unpack_masks(pack_masks(masks), width), masks)


def test_verify_catches_a_corrupted_or_wrong_mask_array(masked, tmp_path, flip_byte):
    copy = tmp_path / "copy"
    shutil.copytree(masked, copy)
    bad = copy / "train" / "shard_00001" / "masks.npy"
    flip_byte(bad)
    np.save(copy / "test" / "shard_00000" / "masks.npy", np.zeros((4, 6, 64, 64), bool))
    (copy / "train" / "shard_00002" / "masks.npy").unlink()
    problems = " | ".join(verify(copy))
    assert f"{bad}: checksum mismatch" in problems
    assert "test/shard_00000/masks.npy: bool[4, 6, 64, 64], expected uint8[4, 6, 64, 8]" \
        in problems
    assert "train/shard_00002/masks.npy: missing" in problems


def test_masks_with_branches_is_a_user_error_before_anything_is_written(tmp_path, tiny_config):
    with pytest.raises(UserError, match="data.masks"):
        collect(tiny_config(masks=True, branches=2), tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_hard_masks_are_the_rope_where_the_threshold_is_not(tmp_path):
    cfg = Config(data=DataConfig(trajectories=2, length=1, test_trajectories=1,
                                 shard_trajectories=1, workers=1, seed=3, masks=True),
                 randomization=RandomizationConfig(level="hard"))
    root = collect(cfg, tmp_path / "hard")
    assert verify(root) == []
    train = open_dataset(root).split("train")
    with pytest.raises(UserError, match="branches"):
        BranchDataset(root)
    for j in range(2):
        true, image = train.masks(j, 0)[0], train.obs(j, 0)[0]
        assert true.sum() > 50
        world = RopeWorld(open_dataset(root).sim, randomization=cfg.randomization)
        try:
            world.apply_dr(train.dr(j))
            world.set_state(train.states(j, 0)[0])
            np.testing.assert_array_equal(world.rope_pixels(64), true)
        finally:
            world.close()


def test_verify_catches_bits_past_the_last_column_of_a_narrow_image(tmp_path):
    from ropelab.data.shards import _mask_padding

    packed = pack_masks(np.ones((2, 3, 61, 61), bool))
    assert _mask_padding(tmp_path / "m.npy", packed, 61) == []
    packed[1, 2, 7, -1] |= 1  # the lowest bit of a row's last byte: column 63 of 61
    assert "past column 61" in _mask_padding(tmp_path / "m.npy", packed, 61)[0]
