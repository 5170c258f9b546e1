"""The two draws (docs/evaluation.md, "Selection and confirmation"): the selection draw is
unchanged by the extra splits, the confirmation draw gives every episode a start of its own,
and no screen or choice reads an evaluation start."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.config import EvalConfig
from ropelab.data.storage import open_dataset
from ropelab.eval.episodes import (CONFIRMATION, SELECTION, load_episodes, make_episode_set,
                                   save_episodes)
from ropelab.utils.errors import UserError

ALL_GOALS = ("90", "0", "135", "45", "random")
# The tiny data set's selection list for every goal, two episodes each (also pinned in
# test_episodes.py, recorded before the val and confirm splits existed)
SELECTION_DIGEST = "489b8c4c1821ce17"


def test_the_selection_draw_is_unchanged_by_val_and_confirm_splits(tiny_dataset,
                                                                   tiny_dataset_splits):
    cfg = EvalConfig(goals=ALL_GOALS, episodes=2)
    plain = make_episode_set(tiny_dataset, cfg)
    split = make_episode_set(tiny_dataset_splits, cfg)
    assert plain.digest == split.digest == SELECTION_DIGEST
    assert split.draw == SELECTION and "draw" not in split.meta  # its meta as before, too
    assert set(split.meta) == set(plain.meta)


def test_every_confirmation_episode_has_a_start_of_its_own(tiny_dataset_splits, tmp_path):
    cfg = EvalConfig(goals=ALL_GOALS, episodes=2, seed=1)
    eset = make_episode_set(tiny_dataset_splits, cfg, draw=CONFIRMATION)
    starts = [e.start_trajectory for e in eset.episodes]
    assert len(set(starts)) == len(starts) == 10
    assert len(np.unique(np.stack([e.start_state for e in eset.episodes]), axis=0)) == 10
    confirm = open_dataset(tiny_dataset_splits).split("confirm")
    for e in eset.episodes:
        np.testing.assert_array_equal(e.start_state, confirm.states(e.start_trajectory, 0)[0])
        if e.goal == "random":
            assert e.goal_trajectory != e.start_trajectory
            np.testing.assert_array_equal(e.goal_state,
                                          confirm.states(e.goal_trajectory, confirm.length)[0])
    assert eset.draw == CONFIRMATION and eset.meta["confirm_trajectories"] == 10
    # the oracle's subset (the first episode per goal) and a shorter list are sub-lists
    shorter = make_episode_set(tiny_dataset_splits, EvalConfig(goals=ALL_GOALS, episodes=1,
                                                               seed=1), draw=CONFIRMATION)
    assert [e.to_json() for e in shorter.episodes] == \
        [e.to_json() for e in eset.head(1).episodes]
    back = load_episodes(save_episodes(tmp_path / "episodes.json", eset))
    assert back.digest == eset.digest and back.draw == CONFIRMATION


def test_a_confirm_split_too_small_or_missing_is_one_clear_error(tiny_dataset,
                                                                 tiny_dataset_splits):
    with pytest.raises(UserError, match=r"data.confirm_trajectories=15"):
        make_episode_set(tiny_dataset_splits, EvalConfig(goals=ALL_GOALS, episodes=3),
                         draw=CONFIRMATION)
    with pytest.raises(UserError, match="no confirm split"):
        make_episode_set(tiny_dataset, EvalConfig(goals=("90",), episodes=1),
                         draw=CONFIRMATION)


def test_no_val_trajectory_is_an_evaluation_start_or_goal(tiny_dataset_splits):
    val = open_dataset(tiny_dataset_splits).split("val")
    idx = np.arange(val.n_trajectories)
    val_states = np.concatenate([val.states(idx, 0), val.states(idx, val.length)])
    for draw, seed in ((SELECTION, 0), (CONFIRMATION, 1)):
        eset = make_episode_set(tiny_dataset_splits, EvalConfig(goals=ALL_GOALS, episodes=2,
                                                                seed=seed), draw=draw)
        used = np.stack([e.start_state for e in eset.episodes] +
                        [e.goal_state for e in eset.episodes if e.goal == "random"])
        assert not (used[:, None] == val_states[None]).all(-1).any()


def test_the_action_ranking_check_reads_the_val_split(tiny_dataset_splits):
    from ropelab.eval.ranking import ranking_set

    ds = open_dataset(tiny_dataset_splits)
    rs = ranking_set(ds, states=2, candidates=2, seed=0)
    val = ds.split("val").obs(np.arange(3))  # (3, T+1, H, W, 3)
    for image in rs.images:
        assert (val == image).all(axis=(-3, -2, -1)).any()


def test_diagnose_measures_on_the_val_split(untrained_run, tiny_dataset_splits, tmp_path):
    import json

    from ropelab.eval.diagnostics import diagnose
    from ropelab.eval.measures import DiagnoseOptions

    options = DiagnoseOptions(pairs=20, ranking_states=2, ranking_candidates=2)
    out = diagnose(untrained_run, tiny_dataset_splits, tmp_path / "diag", options)
    frames = json.loads((out / "diagnostics.json").read_text())["frames"]
    assert frames["split"] == "val" and frames["test_trajectories"] == 3
