"""The paired episode list: deterministic, self-contained, identical for every method."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.config import EvalConfig, RandomizationConfig
from ropelab.eval.episodes import load_episodes, make_episode_set, save_episodes
from ropelab.sim import goal
from ropelab.utils.errors import UserError


def test_same_config_same_episodes_and_sublists(tiny_dataset, small_episodes):
    again = make_episode_set(tiny_dataset, EvalConfig(goals=("0", "90"), episodes=2))
    assert again.digest == small_episodes.digest
    # a list with fewer goals/episodes is a sub-list: episode (goal, j) depends on (seed, goal, j)
    sub = make_episode_set(tiny_dataset, EvalConfig(goals=("90",), episodes=1))
    assert sub.episodes[0].to_json() == small_episodes.by_goal()["90"][0].to_json()
    # episode j of every goal starts from the same test trajectory
    e0, e90 = small_episodes.by_goal()["0"], small_episodes.by_goal()["90"]
    assert [e.start_trajectory for e in e0] == [e.start_trajectory for e in e90]
    assert len({e.seed for e in small_episodes.episodes}) == len(small_episodes.episodes)


def test_named_goal_matches_sim_goal(small_episodes):
    g = goal("90", small_episodes.sim)
    ep = small_episodes.by_goal()["90"][0]
    np.testing.assert_allclose(ep.goal_links, g.links)
    np.testing.assert_array_equal(ep.goal_image, g.image)  # no DR: rendered alike
    assert ep.dr is None


def test_random_goal_is_another_test_trajectory(tiny_dataset):
    from ropelab.data.readers import open_dataset

    eset = make_episode_set(tiny_dataset, EvalConfig(goals=("random",), episodes=4))
    test = open_dataset(tiny_dataset).split("test")
    for ep in eset.episodes:
        assert ep.goal_trajectory is not None and ep.goal_trajectory != ep.start_trajectory
        np.testing.assert_array_equal(ep.goal_state, test.states(ep.goal_trajectory,
                                                                 test.length)[0])
        np.testing.assert_array_equal(ep.start_state, test.states(ep.start_trajectory, 0)[0])


def test_dr_episodes_draw_params_and_render_goal_under_them(tiny_dataset):
    eset = make_episode_set(tiny_dataset, EvalConfig(goals=("90",), episodes=2, dr=True),
                            randomization=RandomizationConfig())
    assert all(ep.dr is not None for ep in eset.episodes)
    assert eset.episodes[0].dr != eset.episodes[1].dr
    assert not np.array_equal(eset.episodes[0].goal_image, goal("90", eset.sim).image)
    assert eset.meta["test_split_dr"] is False


def test_save_load_round_trip_and_tamper_check(tmp_path, small_episodes):
    path = save_episodes(tmp_path / "episodes.json", small_episodes)
    back = load_episodes(path)
    assert back.digest == small_episodes.digest
    for a, b in zip(back.episodes, small_episodes.episodes):
        np.testing.assert_array_equal(a.start_state, b.start_state)  # float64 exact
        np.testing.assert_array_equal(a.goal_image, b.goal_image)
    path.write_text(path.read_text().replace('"index": 1', '"index": 7', 1))
    with pytest.raises(UserError, match="digest"):
        load_episodes(path)


def test_unknown_goal_is_a_user_error(tiny_dataset):
    with pytest.raises(UserError, match="unknown goal"):
        make_episode_set(tiny_dataset, EvalConfig(goals=("30",), episodes=1))


# Digests of the tiny data set's episode lists, recorded before goals became a registry (same
# lock, MuJoCo 4.0.1): the built-in goals keep their child_seed keys, so every existing
# episode of every existing goal stays byte-identical.
PINNED = {(("90", "0", "135", "45", "random"), 2): "489b8c4c1821ce17",
          (("0", "random"), 3): "e84cafd317f47875"}
PINNED_SEEDS = {"0": 476252562, "45": 3952790413, "90": 2579685521, "135": 3515168162,
                "random": 2704398335}  # child_seed(0, 1, key, 0) of each goal's episode 0


@pytest.mark.parametrize("goals, n", list(PINNED))
def test_episode_lists_are_pinned(tiny_dataset, goals, n):
    eset = make_episode_set(tiny_dataset, EvalConfig(goals=goals, episodes=n))
    assert eset.digest == PINNED[goals, n]
    for e in eset.episodes:
        if e.index == 0:
            assert e.seed == PINNED_SEEDS[e.goal]


def test_a_new_goal_moves_no_existing_episode(tiny_dataset, monkeypatch):
    """A registered shape gets a seed key of its own (hashed from its name): the episodes of
    the other goals are those of a list without it."""
    from ropelab.task import GOALS, goal_seed_key, straight_links

    monkeypatch.setattr(GOALS, "_entries", dict(GOALS._entries))
    GOALS.add("test_bent")(lambda n, s: straight_links(30.0, n, s) * [1.0, 0.5])
    assert goal_seed_key("test_bent") >= 2**32  # never a built-in's key
    with_it = make_episode_set(tiny_dataset, EvalConfig(goals=("90", "test_bent", "random"),
                                                        episodes=2))
    without = make_episode_set(tiny_dataset, EvalConfig(goals=("90", "random"), episodes=2))
    kept = [e.to_json() for e in with_it.episodes if e.goal != "test_bent"]
    assert kept == [e.to_json() for e in without.episodes]
    bent = with_it.by_goal()["test_bent"]
    assert len(bent) == 2 and bent[0].seed not in {e.seed for e in without.episodes}
