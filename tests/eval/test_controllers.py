"""Reference controllers on real episodes: the oracle beats random, and only toward its goal."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.eval.rollout import run_episode
from ropelab.plan.controllers import NoopController, OracleController, RandomController
from ropelab.sim.world import RopeWorld
from ropelab.task import geom_error

ACTIONS = 5  # short episodes keep the oracle (K + 1 drags per action) cheap
K = 6


class RecordingOracle(OracleController):
    """The oracle, also remembering the true error it expected from each chosen action."""

    def reset(self, goal_image, goal_links=None):
        super().reset(goal_image, goal_links)
        self.expected: list[float] = []

    def act(self, world, image, rng):
        action = super().act(world, image, rng)
        self.expected.append(self.last_best_error)
        return action


@pytest.fixture(scope="module")
def runs(small_episodes):
    """Records of oracle, random and noop on the four small episodes."""
    world = RopeWorld(small_episodes.sim)
    oracle = RecordingOracle(K)
    out = {"oracle": [], "random": [], "noop": [], "oracle_expected": []}
    try:
        for ep in small_episodes.episodes:
            out["oracle"].append(run_episode(oracle, world, ep, ACTIONS))
            out["oracle_expected"].append(oracle.expected)
            out["random"].append(run_episode(RandomController(), world, ep, ACTIONS))
            out["noop"].append(run_episode(NoopController(), world, ep, ACTIONS))
    finally:
        world.close()
    return out


def test_oracle_final_error_below_random(runs):
    oracle = np.mean([r["final_error"] for r in runs["oracle"]])
    random = np.mean([r["final_error"] for r in runs["random"]])
    assert oracle < random
    # greedy search with the true simulator reduces the error from the start on average
    start = np.mean([r["errors"][0] for r in runs["oracle"]])
    assert oracle < start


def test_oracle_choice_replays_exactly(runs):
    """set_state restores the world exactly: the executed action reaches the predicted error."""
    for record, expected in zip(runs["oracle"], runs["oracle_expected"]):
        assert record["errors"][1:] == pytest.approx(expected, abs=1e-9)


def test_oracle_fails_with_wrong_goal(runs, small_episodes):
    """Toward goal 0 the oracle ends farther from goal 90 than the oracle aimed at 90."""
    by_id = {r["id"]: r for r in runs["oracle"]}
    for j in range(2):
        toward_0, toward_90 = by_id[f"0/{j:04d}"], by_id[f"90/{j:04d}"]
        goal_90 = next(e for e in small_episodes.episodes if e.id == f"90/{j:04d}").goal_links
        assert toward_90["final_error"] == pytest.approx(
            geom_error(np.array(toward_90["final_links"]), goal_90))
        assert geom_error(np.array(toward_0["final_links"]), goal_90) > toward_90["final_error"]


def test_noop_leaves_the_rope_nearly_unchanged(runs):
    for r in runs["noop"]:
        # the data's start states still settle a little (~2 mm per link over a few steps)
        assert r["final_error"] == pytest.approx(r["errors"][0], abs=0.1)  # metres, summed
        assert all(a == [0.0, 0.0, 0.0, 0.0] for a in r["actions"])


def test_rollouts_are_reproducible(runs, small_episodes):
    """Same episode, same controller -> the same actions and errors (rng = episode seed)."""
    world = RopeWorld(small_episodes.sim)
    try:
        again = run_episode(RandomController(), world, small_episodes.episodes[0], ACTIONS)
    finally:
        world.close()
    first = runs["random"][0]
    assert again["actions"] == first["actions"]
    assert again["errors"] == first["errors"]


def test_search_with_cem_never_loses_its_best_and_improves_a_smooth_cost():
    from ropelab.plan.optimizers import OPTIMIZERS, Search

    image = np.zeros((64, 64, 3), np.uint8)
    image[30:34, 10:54] = 255  # a horizontal "rope" for the pick sampler

    def cost(seqs):  # want every displacement at (0.5, -0.5)
        return ((seqs[:, :, 2:] - np.array([0.5, -0.5])) ** 2).sum(axis=(1, 2))

    shot, shot_cost = OPTIMIZERS.get("random").obj(image, np.random.default_rng(0),
                                                   Search(30, 3), cost)
    cem, cem_cost = OPTIMIZERS.get("cem").obj(image, np.random.default_rng(0),
                                              Search(30, 3, iterations=4, elites=5), cost)
    assert shot.shape == cem.shape == (3, 4)
    # the same first draw, and elites are kept: CEM's best is at most shooting's (+ rounding)
    assert cem_cost <= shot_cost + 1e-12 and cem_cost < 0.5 * shot_cost


def test_oracle_cem_with_one_step_and_no_rounds_is_the_greedy_oracle(small_episodes):
    episode = small_episodes.episodes[0]
    world = RopeWorld(small_episodes.sim)
    try:
        greedy = run_episode(OracleController(K), world, episode, 2)
        same = run_episode(OracleController(K, horizon=1, cem_iterations=0), world, episode, 2)
        cem = run_episode(OracleController(K, horizon=2, cem_iterations=1, cem_elites=2), world,
                          episode, 2)
    finally:
        world.close()
    assert same["actions"] == greedy["actions"] and same["errors"] == greedy["errors"]
    assert len(cem["actions"]) == 2 and np.isfinite(cem["final_error"])


def test_oracle_cem_rejects_more_elites_than_candidates():
    from ropelab.utils.errors import UserError

    with pytest.raises(UserError, match="cem_elites"):
        OracleController(4, horizon=3, cem_iterations=2, cem_elites=10)
