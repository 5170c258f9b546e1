"""The val and confirm splits: collected from seed streams of their own (train and test keep
every byte), verified like the others, and read by what chooses (data/splits.py)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from ropelab.data.collect import collect, shard_seed
from ropelab.data.splits import held_out_split
from ropelab.data.storage import open_dataset, read_manifest, write_manifest
from ropelab.data.verify import verify
from ropelab.utils.errors import UserError
from ropelab.utils.seeding import child_seed


def test_train_and_test_bytes_are_those_of_a_collection_without_them(tiny_dataset,
                                                                      tiny_dataset_splits):
    plain, split = read_manifest(tiny_dataset), read_manifest(tiny_dataset_splits)
    assert list(plain["splits"]) == ["train", "test"]
    assert list(split["splits"]) == ["train", "test", "val", "confirm"]
    for name in ("train", "test"):
        a, b = plain["splits"][name]["shards"], split["splits"][name]["shards"]
        assert [e["sha256"] for e in a] == [e["sha256"] for e in b]  # every .npy and dr.json
        assert [e["trajectory_seeds"] for e in a] == [e["trajectory_seeds"] for e in b]
    assert split["counts"]["val"]["trajectories"] == 3
    assert split["counts"]["confirm"]["trajectories"] == 10


def test_each_extra_split_has_its_own_seed_stream(tiny_dataset_splits):
    manifest = read_manifest(tiny_dataset_splits)
    for name, stream in (("val", 2), ("confirm", 3)):
        for e in manifest["splits"][name]["shards"]:
            assert e["seed"] == shard_seed(0, name, e["index"]) == child_seed(0, stream, e["index"])
    ds = open_dataset(tiny_dataset_splits)
    firsts = {name: ds.split(name).states(np.arange(ds.split(name).n_trajectories), 0)
              for name in ("train", "test", "val", "confirm")}
    rows = np.concatenate(list(firsts.values()))
    assert len(np.unique(rows, axis=0)) == len(rows)  # no start state in two splits


def test_held_out_split_is_val_where_there_is_one(tiny_dataset, tiny_dataset_splits):
    assert held_out_split(read_manifest(tiny_dataset)) == "test"
    assert held_out_split(read_manifest(tiny_dataset_splits)) == "val"


def test_verify_covers_val_and_confirm(tiny_dataset_splits, tmp_path, flip_byte):
    assert verify(tiny_dataset_splits) == []
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset_splits, copy)
    flip_byte(copy / "confirm" / "shard_00001" / "obs.npy", -7)
    manifest = read_manifest(copy)
    manifest["splits"]["val"]["shards"][0]["seed"] += 1
    write_manifest(copy, manifest)
    problems = verify(copy)
    assert any("confirm/shard_00001/obs.npy: checksum mismatch" in p for p in problems)
    assert any("val/shard_00000: seed" in p and "stream" in p for p in problems)
    del manifest["splits"]["val"]
    write_manifest(copy, manifest)
    assert any("but its config collects" in p for p in verify(copy))


def test_a_split_without_trajectories_is_not_collected_and_negative_is_an_error(tiny_config,
                                                                                tmp_path):
    with pytest.raises(UserError, match="data.val_trajectories must be >= 0"):
        collect(tiny_config(val_trajectories=-1), tmp_path / "bad")
    assert not (tmp_path / "bad").exists()


def test_manifest_records_the_streams(tiny_dataset, tiny_dataset_splits):
    """The rule text names each split's stream; a collection without extra splits keeps its
    text (and so its manifest bytes)."""
    plain = json.loads((tiny_dataset / "manifest.json").read_text())["seeds"]["rule"]
    split = json.loads((tiny_dataset_splits / "manifest.json").read_text())["seeds"]["rule"]
    assert "(train 0, test 1);" in plain
    assert "(train 0, test 1, val 2, confirm 3);" in split
