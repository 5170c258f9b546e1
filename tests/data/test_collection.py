"""Collection: seed-pure shards (worker count does not matter), manifest, stored contents."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ropelab.data.collect import collect
from ropelab.data.layout import FORMAT
from ropelab.data.readers import open_dataset
from ropelab.data.verify import verify
from ropelab.utils.io import read_json

SHARD_TRAJECTORIES, LENGTH = 4, 5  # the tiny data sets (tests/conftest.py)


@pytest.mark.parametrize("dr", [False, True], ids=["plain", "dr"])
def test_two_workers_give_the_same_bytes_as_one(dr, tiny_dataset, tiny_dataset_dr, tmp_path,
                                                 tiny_config, shard_files):
    one = tiny_dataset_dr if dr else tiny_dataset
    two = collect(tiny_config(dr=dr, workers=2), tmp_path / "two")
    assert shard_files(one) == shard_files(two)
    m1, m2 = read_json(one / "manifest.json"), read_json(two / "manifest.json")
    assert m1["splits"] == m2["splits"] and m1["config_id"] == m2["config_id"]


def test_manifest_counts_both_units_and_verifies(tiny_dataset):
    m = read_json(tiny_dataset / "manifest.json")
    assert m["format"] == FORMAT and m["complete"]
    assert m["counts"]["train"] == {"trajectories": 12, "transitions": 60}
    assert m["counts"]["test"] == {"trajectories": 4, "transitions": 20}
    assert [e["name"] for e in m["splits"]["train"]["shards"]] == \
        ["shard_00000", "shard_00001", "shard_00002"]
    assert verify(tiny_dataset) == []


def test_files_are_plain_numpy_with_the_documented_shapes(tiny_dataset):
    d = tiny_dataset / "train" / "shard_00000"
    n, T = SHARD_TRAJECTORIES, LENGTH
    obs = np.load(d / "obs.npy")
    assert obs.dtype == np.uint8 and obs.shape == (n, T + 1, 64, 64, 3)
    actions = np.load(d / "actions.npy")
    assert actions.dtype == np.float32 and actions.shape == (n, T, 4)
    assert np.all(np.abs(actions) <= 1)
    assert np.load(d / "links.npy").shape == (n, T + 1, 25, 2)
    assert np.load(d / "states.npy").dtype == np.float64
    assert json.loads((d / "dr.json").read_text()) is None


def test_stored_states_reproduce_stored_images_and_links(tiny_dataset):
    from ropelab.sim import RopeWorld, rope_mask

    split = open_dataset(tiny_dataset).split("train")
    world = RopeWorld()
    try:
        world.set_state(split.states(5, 3)[0])
        assert np.array_equal(world.render(64), split.obs(5, 3)[0])
        np.testing.assert_allclose(world.links(), split.links(5, 3)[0], atol=1e-6)
    finally:
        world.close()
    # picks are sampled on rope pixels of the image they were chosen on
    obs, act = split.obs(np.arange(12), 0), split.actions(np.arange(12), 0)
    cols = np.clip(((act[:, 0] + 1) * 32).astype(int), 0, 63)
    rows = np.clip(((act[:, 1] + 1) * 32).astype(int), 0, 63)
    assert all(rope_mask(o)[r, c] for o, r, c in zip(obs, rows, cols))
    # actions change the image
    assert not np.array_equal(split.obs(0, 0), split.obs(0, 1))


def test_dr_data_set_stores_a_dr_draw_per_trajectory(tiny_dataset_dr, tiny_dataset, shard_files):
    params = read_json(tiny_dataset_dr / "train" / "shard_00000" / "dr.json")
    assert len(params) == SHARD_TRAJECTORIES and params[0] != params[1]
    assert open_dataset(tiny_dataset_dr).split("train").dr(1) == params[1]
    assert verify(tiny_dataset_dr) == []
    assert shard_files(tiny_dataset_dr) != shard_files(tiny_dataset)


def test_another_seed_gives_other_data(tiny_dataset, tmp_path, tiny_config):
    other = collect(tiny_config(seed=1, trajectories=4, test_trajectories=1), tmp_path / "s1")
    a = np.load(tiny_dataset / "train" / "shard_00000" / "actions.npy")
    b = np.load(other / "train" / "shard_00000" / "actions.npy")
    assert not np.array_equal(a, b)
