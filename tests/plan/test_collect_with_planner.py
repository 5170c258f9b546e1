"""Planner-driven data (`ropelab collect --planner RUN`) with an untrained run: the random
shards and the test split are the random data set's, same seed gives the same bytes, goals
are never evaluation goals, verify and resume cover it, a bad run is one UserError."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from ropelab.config import EvalConfig
from ropelab.data.collect import collect
from ropelab.data.readers import open_dataset
from ropelab.data.verify import verify
from ropelab.plan.collect import (STRAIGHT_GOAL_MARGIN_DEG, angle_distance_deg,
                                  collect_with_planner, straight_goal_angle)
from ropelab.task import geom_error, straight_goal_angles, straight_links
from ropelab.utils.errors import UserError
from ropelab.utils.io import read_json, sha256_file

PLANNED = 4  # the last shard of the tiny training split
MAIN = ("obs.npy", "actions.npy", "links.npy", "states.npy", "dr.json")


def _files(root, names=None) -> dict[str, bytes]:
    """{relative path: bytes} of the shard files called `names` (None: every file)."""
    return {str(p.relative_to(root)): p.read_bytes()
            for p in sorted(root.glob("*/shard_*/*")) if names is None or p.name in names}


def _run(out: Path, seed: int) -> Path:
    from ropelab.models.registry import build_method
    from ropelab.train.checkpoint import checkpoint_path, save_checkpoint

    torch.manual_seed(seed)
    model = build_method("ours")
    save_checkpoint(checkpoint_path(out, "best"), model, torch.optim.Adam(model.parameters()),
                    epoch=0, step=0)
    return out


@pytest.fixture(scope="module")
def planner_config(tiny_config, untrained_plan_run):
    """tiny_config(**fields) with the last shard of the training split planner-driven."""
    return lambda **fields: tiny_config(**{"planner": str(untrained_plan_run),
                                           "planner_trajectories": PLANNED, **fields})


@pytest.fixture(scope="module")
def planner_data(tmp_path_factory, planner_config):
    return collect_with_planner(planner_config(), tmp_path_factory.mktemp("planner") / "p")


def test_random_shards_and_test_split_are_the_random_data_sets(planner_data, tiny_dataset,
                                                               untrained_plan_run):
    mine, random = _files(planner_data, MAIN), _files(tiny_dataset, MAIN)
    driven = {k for k in mine if k.startswith("train/shard_00002/")}
    assert len(driven) == len(MAIN)
    assert {k: v for k, v in mine.items() if k not in driven} == \
        {k: v for k, v in random.items() if k not in driven}
    assert all(mine[k] != random[k] for k in driven if not k.endswith("dr.json"))
    split, plain = (open_dataset(d).split("train") for d in (planner_data, tiny_dataset))
    rows = np.arange(8, 12)  # the same resets: the goal is drawn without moving the start
    assert np.array_equal(split.obs(rows, 0), plain.obs(rows, 0))
    m = read_json(planner_data / "manifest.json")
    record = m["config"]["planner"]
    assert record["sha256"] == sha256_file(untrained_plan_run / "checkpoints" / "best.pt")
    assert record["method"] == "ours" and record["plan"]["precision"] == "fp32"
    assert record["device"] == "cpu" and m["seeds"]["goals"]
    assert [e.get("policy") for e in m["splits"]["train"]["shards"]] == [None, None, "planner"]
    assert verify(planner_data) == []


def test_planner_shard_records_goals_and_who_chose(planner_data, tiny_config):
    d = planner_data / "train" / "shard_00002"
    n, T = PLANNED, tiny_config().data.length
    assert np.load(d / "goal_obs.npy").shape == (n, 64, 64, 3)
    assert np.load(d / "goal_links.npy").shape == (n, 25, 2)
    planned = np.load(d / "planned.npy")
    assert planned.dtype == bool and planned.shape == (n, T) and 0 < planned.sum() < n * T
    goals = read_json(d / "goals.json")
    assert {g["kind"] for g in goals} == {"state", "straight"}  # seed 0 draws both
    assert not (planner_data / "train" / "shard_00001" / "goals.json").exists()


def test_same_seed_gives_the_same_bytes(planner_data, planner_config, tmp_path):
    again = collect_with_planner(planner_config(workers=2), tmp_path / "again")
    assert _files(again) == _files(planner_data)
    assert read_json(again / "manifest.json")["splits"] == \
        read_json(planner_data / "manifest.json")["splits"]


def test_no_goal_is_an_evaluation_goal(planner_data, tiny_dataset):
    from ropelab.eval.episodes import make_episode_set

    d = planner_data / "train" / "shard_00002"
    goals, links = read_json(d / "goals.json"), np.load(d / "goal_links.npy")
    images, states = np.load(d / "goal_obs.npy"), np.load(d / "goal_states.npy")
    named = straight_goal_angles().values()
    test = open_dataset(planner_data).split("test")
    test_links = test.links(np.arange(test.n_trajectories)).reshape(-1, 25, 2)
    test_states = test.states(np.arange(test.n_trajectories)).reshape(-1, states.shape[-1])
    for goal, link in zip(goals, links):
        if goal["kind"] == "straight":
            assert min(angle_distance_deg(goal["angle_deg"], a) for a in named) >= 7.5
            assert geom_error(link, straight_links(goal["angle_deg"], 25, 0.02)) < 0.01
        else:  # a rollout of its own stream: no test-split state
            assert min(geom_error(link, other) for other in test_links) > 1e-3
    assert not any((s == test_states).all(axis=1).any() for s in states)
    # the evaluation episodes come from the test split: those of the random data set
    eval_cfg = EvalConfig(goals=("0", "45", "90", "135", "random"), episodes=2)
    episodes = make_episode_set(planner_data, eval_cfg)
    assert episodes.digest == make_episode_set(tiny_dataset, eval_cfg).digest
    assert not any(np.array_equal(e.goal_image, image) for e in episodes.episodes
                   for image in images)


def test_straight_goal_angles_keep_off_the_evaluation_angles():
    rng = np.random.default_rng(0)
    angles = np.array([straight_goal_angle(rng) for _ in range(4000)])
    gaps = [min(angle_distance_deg(a, b) for b in (0, 45, 90, 135)) for a in angles]
    assert min(gaps) >= STRAIGHT_GOAL_MARGIN_DEG and max(gaps) > 22.0
    assert np.all((angles >= 0) & (angles < 180))
    assert sorted(set((angles // 45).astype(int))) == [0, 1, 2, 3]  # every gap is used


def test_verify_catches_corruption_and_resume_repairs_it(planner_data, planner_config,
                                                         tmp_path, flip_byte):
    copy = tmp_path / "copy"
    shutil.copytree(planner_data, copy)
    d = copy / "train" / "shard_00002"
    flip_byte(d / "goal_obs.npy", -50)
    (d / "goals.json").write_text((d / "goals.json").read_text().replace("state", "straight"))
    (d / "planned.npy").unlink()
    problems = " | ".join(verify(copy))
    assert f"{d / 'goal_obs.npy'}: checksum mismatch" in problems
    assert f"{d / 'goals.json'}: checksum mismatch" in problems
    assert f"{d / 'planned.npy'}: missing" in problems
    collect_with_planner(planner_config(), copy, resume=True)
    assert verify(copy) == [] and _files(copy) == _files(planner_data)


def test_another_run_does_not_resume_into_the_directory(planner_data, planner_config,
                                                        tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(planner_data, copy)
    other = _run(tmp_path / "other", seed=1)
    with pytest.raises(UserError, match="planner.sha256"):
        collect_with_planner(planner_config(planner=str(other)), copy, resume=True)


def test_a_missing_or_broken_run_is_one_user_error_before_anything_is_written(
        untrained_plan_run, tiny_config, tmp_path, capsys):
    from ropelab.cli import main

    data = tiny_config().data
    flags = [f"--{k.replace('_', '-')}={getattr(data, k)}" for k in (
        "trajectories", "length", "test_trajectories", "shard_trajectories", "workers", "seed")]
    out = tmp_path / "out"
    broken = tmp_path / "broken"
    shutil.copytree(untrained_plan_run, broken)
    (broken / "checkpoints" / "best.pt").write_bytes(b"not a checkpoint")
    mismatched = tmp_path / "mismatched"
    shutil.copytree(untrained_plan_run, mismatched)
    ckpt = torch.load(mismatched / "checkpoints" / "best.pt", weights_only=True)
    ckpt["model"] = dict(list(ckpt["model"].items())[1:])  # a state dict that does not fit
    torch.save(ckpt, mismatched / "checkpoints" / "best.pt")
    for run, message in [(tmp_path / "nope", "has no checkpoint"),
                         (broken, "cannot read checkpoint"),
                         (mismatched, "cannot build a planner")]:
        code = main(["collect", "--out", str(out), *flags, "--planner", str(run),
                     "--planner-trajectories", str(PLANNED)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and message in err[0], err
        assert not out.exists()


@pytest.mark.parametrize("fields, message", [
    ({"planner_trajectories": 3}, "whole shards of data.shard_trajectories .4.*e.g. 4"),
    ({"planner_trajectories": 0}, "needs both data.planner"),
    ({"planner_trajectories": 16}, "exceeds data.trajectories"),
    ({"planner_epsilon": -0.1}, "data.planner_epsilon is a share"),
])
def test_bad_planner_settings_are_user_errors(fields, message, planner_config, tmp_path):
    with pytest.raises(UserError, match=message):
        collect_with_planner(planner_config(**fields), tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_random_collection_refuses_a_planner_config(planner_config, tiny_config, tmp_path):
    with pytest.raises(UserError, match="collect_with_planner"):
        collect(planner_config(), tmp_path / "out")
    with pytest.raises(UserError, match="needs both data.planner"):
        collect(tiny_config(planner_trajectories=4), tmp_path / "out")
    assert not (tmp_path / "out").exists()
