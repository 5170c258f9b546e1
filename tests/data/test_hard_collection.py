"""`ropelab collect --set randomization.level=hard`: keyed apart, replayable, resumable."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.cli import main
from ropelab.config import Config, DataConfig
from ropelab.data.collect import collect
from ropelab.data.storage import open_dataset, read_manifest
from ropelab.sim import RopeWorld, camera
from ropelab.utils.errors import UserError

FLAGS = ["--trajectories=2", "--length=2", "--test-trajectories=1", "--shard-trajectories=1",
         "--workers=1", "--seed=3"]


def test_hard_collection_is_its_own_data_set(tmp_path, shard_files):
    hard, again, plain = tmp_path / "hard", tmp_path / "again", tmp_path / "plain"
    for out, extra in ((hard, ["--set", "randomization.level=hard"]),
                       (again, ["--set", "randomization.level=hard"]), (plain, [])):
        assert main(["collect", "--out", str(out), *FLAGS, *extra]) == 0
    manifest = read_manifest(hard)
    assert manifest["config"]["randomization"]["level"] == "hard"
    assert "level" not in read_manifest(plain)["config"]["randomization"]  # default: unrecorded
    assert manifest["config_id"] != read_manifest(plain)["config_id"]
    assert shard_files(hard) == shard_files(again)  # same seed, same bytes
    ds = open_dataset(hard)
    assert ds.randomization is not None and ds.randomization.level == "hard"
    # every recorded pick lies on the rope's segmentation of its frame
    train = ds.split("train")
    world = RopeWorld(ds.sim)
    try:
        for j in range(train.n_trajectories):
            params = train.dr(j)
            assert params["level"] == "hard"
            for t in range(2):
                world.apply_dr(params)
                world.set_state(train.states(j, t)[0])
                np.testing.assert_array_equal(world.render(), train.obs(j, t)[0])
                row, col = camera.uv_to_pixel(train.actions(j, t)[0][:2], ds.sim.image_size)
                assert world.pick_mask()[row, col]
    finally:
        world.close()
    # a collection at another level never resumes into it
    cfg = Config(data=DataConfig(trajectories=2, length=2, test_trajectories=1,
                                 shard_trajectories=1, workers=1, seed=3))
    with pytest.raises(UserError):
        collect(cfg, hard, resume=True)
