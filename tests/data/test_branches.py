"""Same-state counterfactual branches (`data.branches`): the main trajectory keeps its bytes,
branches replay exactly, verify and resume cover them, and the torch view's batch format."""

from __future__ import annotations

import hashlib
import json
import shutil

import numpy as np
import pytest
import torch

from ropelab.config import Config, DataConfig, SimConfig
from ropelab.data.collect import (SMALL_DRAG_BAND, collect, draw_branch_actions,
                                  simulate_branches)
from ropelab.data.datasets import BranchDataset, TransitionDataset, dataset_for
from ropelab.data.identity import collection_config, config_id
from ropelab.data.readers import open_dataset
from ropelab.data.verify import verify
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json

B = 3  # drags per state in these tests
MAIN = ("obs.npy", "actions.npy", "links.npy", "states.npy", "dr.json")
# The tiny data set as collected before data sets had branches (same lock, MuJoCo 4.0.1): its
# config_id and a digest of its shard entries (seeds and every file's sha256)
PINNED_TINY_CONFIG_ID = "17f26d38e301"
PINNED_TINY_SPLITS = "ef7c4c85454b74c807b7d98c82cdbe68e09a8588be152433e65d6466e3ca64c2"


@pytest.fixture(scope="module")
def branched(tmp_path_factory, tiny_config):
    """The tiny data set collected with B drags per state."""
    return collect(tiny_config(branches=B), tmp_path_factory.mktemp("branches") / "b3")


def _files(root, names=MAIN) -> dict[str, bytes]:
    """{relative path: bytes} of the shard files called `names` (None: every file)."""
    return {str(p.relative_to(root)): p.read_bytes()
            for p in sorted(root.glob("*/shard_*/*")) if names is None or p.name in names}


def test_default_collections_keep_their_bytes_and_ids(tiny_dataset, tiny_config):
    m = read_json(tiny_dataset / "manifest.json")
    assert m["config_id"] == PINNED_TINY_CONFIG_ID
    digest = hashlib.sha256(json.dumps(m["splits"], sort_keys=True).encode()).hexdigest()
    assert digest == PINNED_TINY_SPLITS
    assert set(m["config"]["data"]) == {"out", "trajectories", "length", "test_trajectories",
                                        "shard_trajectories", "workers", "seed", "dr"}
    assert "branch_transitions" not in m["counts"]["train"]
    cfg = tiny_config(branches=1, branch_small=0.5, planner="", planner_trajectories=0)
    explicit = collection_config(cfg.sim, cfg.randomization, cfg.data)
    assert config_id(explicit) == PINNED_TINY_CONFIG_ID
    assert explicit["data"] == {**m["config"]["data"], "out": cfg.data.out}
    unused = tiny_config(branch_small=0.25, planner_epsilon=0.5)  # shares of features off
    assert config_id(collection_config(
        unused.sim, unused.randomization, unused.data)) == PINNED_TINY_CONFIG_ID
    # a manifest that spells out the new fields at their defaults still has the old identity
    spelled = {**m["config"], "data": {**m["config"]["data"], "branches": 1, "planner": ""}}
    assert config_id(spelled) == PINNED_TINY_CONFIG_ID
    assert config_id(collection_config(
        SimConfig(), Config().randomization, DataConfig())) == "091e6fec2216"


def test_main_trajectories_are_those_of_a_collection_without_branches(branched, tiny_dataset):
    assert _files(branched) == _files(tiny_dataset)
    m = read_json(branched / "manifest.json")
    assert m["config"]["data"]["branches"] == B and "branch_small" not in m["config"]["data"]
    assert m["config_id"] != PINNED_TINY_CONFIG_ID
    assert m["counts"]["train"] == {"trajectories": 12, "transitions": 60,
                                    "branch_transitions": 60 * (B - 1)}
    assert verify(branched) == []
    d = branched / "train" / "shard_00000"
    for name, shape, dtype in [("branch_obs", (4, 5, B - 1, 64, 64, 3), np.uint8),
                               ("branch_actions", (4, 5, B - 1, 4), np.float32),
                               ("branch_links", (4, 5, B - 1, 25, 2), np.float32),
                               ("branch_states", (4, 5, B - 1, m["state_size"]), np.float64)]:
        arr = np.load(d / f"{name}.npy")
        assert arr.shape == shape and arr.dtype == dtype
        assert f"{name}.npy" in read_json(d / "shard.json")["sha256"]
    actions = np.load(d / "branch_actions.npy")
    assert np.all(np.abs(actions) <= 1) and not np.array_equal(actions[:, :, 0], actions[:, :, 1])


def test_a_branch_with_the_main_action_reproduces_the_main_step(tiny_dataset, branched):
    from ropelab.sim import RopeWorld

    main = open_dataset(tiny_dataset).split("train")
    split = open_dataset(branched).split("train")
    world = RopeWorld()
    try:
        for j, t in [(0, 0), (5, 3), (11, 4)]:
            frames, links, states = simulate_branches(world, main.states(j, t)[0],
                                                      main.actions(j, t), 64)
            assert np.array_equal(frames[0], main.obs(j, t + 1)[0])
            assert np.array_equal(links[0].astype(np.float32), main.links(j, t + 1)[0])
            assert np.array_equal(states[0], main.states(j, t + 1)[0])
            assert np.array_equal(world.get_state(), main.states(j, t)[0])  # left at the start
            # a stored branch state restores its stored frame
            world.set_state(split.gather("branch_states", j, t)[0, 1])
            assert np.array_equal(world.render(64), split.gather("branch_obs", j, t)[0, 1])
    finally:
        world.close()


def test_small_branch_drags_move_the_rope_a_little(tiny_dataset):
    from ropelab.sim import RopeWorld
    from ropelab.sim.actions import sample_actions

    split = open_dataset(tiny_dataset).split("train")
    image, state, sim = split.obs(2, 1)[0], split.states(2, 1)[0], SimConfig()
    plain = draw_branch_actions(image, np.random.default_rng(3), 8, 0.0, sim)
    assert np.array_equal(plain, sample_actions(image, np.random.default_rng(3), 8))
    small = draw_branch_actions(image, np.random.default_rng(3), 8, 1.0, sim)
    length = np.linalg.norm(small[:, 2:], axis=1)
    shortest = sim.drag_tolerance_m / sim.drag_scale_m
    assert np.all((length > shortest) & (length <= shortest + SMALL_DRAG_BAND + 1e-6))
    direction = plain[:, 2:] / np.linalg.norm(plain[:, 2:], axis=1, keepdims=True)
    np.testing.assert_allclose(small[:, 2:] / length[:, None], direction, atol=1e-5)
    still = small.copy()
    still[:, 2:] = 0.0  # the same picks, no displacement: the rope only settles
    world = RopeWorld()
    try:
        moved, _, _ = simulate_branches(world, state, small, 64)
        settled, _, _ = simulate_branches(world, state, still, 64)
    finally:
        world.close()
    assert all(not np.array_equal(a, b) for a, b in zip(moved, settled))


def test_same_seed_gives_the_same_branch_bytes(branched, tiny_config, tmp_path):
    again = collect(tiny_config(branches=B, trajectories=4, workers=2), tmp_path / "again")
    assert _files(again, None) and all(
        (branched / rel).read_bytes() == data for rel, data in _files(again, None).items()
        if not rel.endswith("shard.json"))


def test_verify_catches_a_corrupted_branch_array_and_resume_repairs_it(branched, tmp_path,
                                                                       tiny_config, flip_byte):
    copy = tmp_path / "copy"
    shutil.copytree(branched, copy)
    bad = copy / "train" / "shard_00001" / "branch_obs.npy"
    flip_byte(bad)
    np.save(copy / "test" / "shard_00000" / "branch_actions.npy",
            np.zeros((4, 5, B, 4), np.float32))
    (copy / "train" / "shard_00002" / "branch_links.npy").unlink()
    problems = " | ".join(verify(copy))
    assert f"{bad}: checksum mismatch" in problems
    assert f"test/shard_00000/branch_actions.npy: float32[4, 5, {B}, 4], expected " \
           f"float32[4, 5, {B - 1}, 4]" in problems
    assert "train/shard_00002/branch_links.npy: missing" in problems
    collect(tiny_config(branches=B), copy, resume=True)
    assert verify(copy) == []
    assert _files(copy, None) == _files(branched, None)


def test_resume_with_branches_finishes_an_interrupted_collection(branched, tmp_path,
                                                                 tiny_config):
    """A collection stopped after its first shards: the manifest lists only those, a later
    shard is half-written, a temporary directory is left; --resume does the rest."""
    copy = tmp_path / "copy"
    shutil.copytree(branched, copy)
    manifest = read_json(copy / "manifest.json")
    manifest["splits"]["train"]["shards"] = manifest["splits"]["train"]["shards"][:1]
    manifest["splits"]["test"]["shards"] = []
    manifest["complete"] = False
    (copy / "manifest.json").write_text(json.dumps(manifest))
    shutil.rmtree(copy / "train" / "shard_00002")
    (copy / "test" / "shard_00000" / "shard.json").unlink()  # killed before its rename ...
    (copy / "train" / ".shard_00002.x.tmp").mkdir()  # ... and in the middle of a write
    with pytest.raises(UserError, match="data.branches: 3 -> 2"):
        collect(tiny_config(branches=2), copy, resume=True)
    kept = copy / "train" / "shard_00001" / "branch_obs.npy"
    stamp = kept.stat().st_mtime_ns
    collect(tiny_config(branches=B), copy, resume=True)
    assert kept.stat().st_mtime_ns == stamp  # adopted from its shard.json, not re-collected
    assert verify(copy) == [] and not list(copy.glob("*/.shard_*"))
    assert _files(copy, None) == _files(branched, None)
    assert read_json(copy / "manifest.json")["splits"] == \
        read_json(branched / "manifest.json")["splits"]


def test_branch_dataset_batches(branched):
    ds = BranchDataset(branched, "train")
    transitions = TransitionDataset(branched, "train")
    assert len(ds) == len(transitions) == 12 * 5 and ds.branches == B
    idx = [59, 0, 23, 23, 7]  # unsorted, repeated, across shards
    batch, plain = ds.__getitems__(idx), transitions.__getitems__(idx)
    assert batch["obs"].dtype == torch.uint8 and batch["obs"].shape == (5, 64, 64, 3)
    assert batch["action"].dtype == torch.float32 and batch["action"].shape == (5, B, 4)
    assert batch["next_obs"].dtype == torch.uint8 and batch["next_obs"].shape == (5, B, 64, 64, 3)
    assert torch.equal(batch["obs"], plain["obs"])
    assert torch.equal(batch["action"][:, 0], plain["action"])  # branch 0: the main step
    assert torch.equal(batch["next_obs"][:, 0], plain["next_obs"])
    split = open_dataset(branched).split("train")
    traj, t = np.divmod(np.array(idx), 5)
    assert np.array_equal(batch["next_obs"][:, 1:].numpy(), split.gather("branch_obs", traj, t))
    assert np.array_equal(batch["action"][:, 1:].numpy(),
                          split.gather("branch_actions", traj, t))
    item = ds[23]
    assert item["next_obs"].shape == (B, 64, 64, 3) and item["action"].shape == (B, 4)
    assert len(dataset_for("branch", branched, "test")) == 4 * 5
    assert len(BranchDataset(branched, "train", trajectories=4)) == 4 * 5


def test_branch_view_of_a_data_set_without_branches_is_a_user_error(tiny_dataset):
    with pytest.raises(UserError, match="--branches"):
        dataset_for("branch", tiny_dataset, "train")
    with pytest.raises(UserError, match="'branch'"):
        dataset_for("pairs", tiny_dataset, "train")


@pytest.mark.parametrize("fields, message", [
    ({"branches": 0}, "data.branches must be >= 1"),
    ({"branch_small": 1.5}, "data.branch_small is a share"),
])
def test_bad_branch_settings_are_user_errors_before_anything_is_written(
        fields, message, tiny_config, tmp_path):
    with pytest.raises(UserError, match=message):
        collect(tiny_config(**fields), tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_collect_flags_set_the_new_fields():
    from ropelab.cli import build_parser, config_from_args

    args = build_parser().parse_args(
        ["collect", "--out", "x", "--branches", "4", "--branch-small", "0.25", "--planner",
         "runs/ours", "--planner-trajectories", "50", "--planner-epsilon", "0.1"])
    data = config_from_args(args).data
    assert (data.branches, data.branch_small, data.planner, data.planner_trajectories,
            data.planner_epsilon) == (4, 0.25, "runs/ours", 50, 0.1)
    assert config_from_args(build_parser().parse_args(["collect", "--out", "x"])).data == \
        DataConfig()
