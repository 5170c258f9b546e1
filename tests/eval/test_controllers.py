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


def test_image_cost_oracles_and_the_latent_oracle_plan(small_episodes, untrained_run):
    """True dynamics with a cost: the sw oracle beats doing nothing toward its goals, and the
    latent oracle (an untrained model's cost) draws the oracle's own first candidates."""
    from ropelab.config import EvalConfig, PlanConfig
    from ropelab.plan.controllers import build_controller

    plan, ev = PlanConfig(candidates=8), EvalConfig(oracle_candidates=K)
    world = RopeWorld(small_episodes.sim)
    try:
        sw = [run_episode(build_controller("oracle_sw", plan, ev), world, ep, ACTIONS)
              for ep in small_episodes.episodes]
        noop = [run_episode(NoopController(), world, ep, ACTIONS) for ep in small_episodes.episodes]
        latent = build_controller("latent_oracle", plan, ev, run=untrained_run)
        oracle = OracleController(K)
        episode = small_episodes.episodes[0]
        first_latent = run_episode(latent, world, episode, 1)["actions"][0]
        first_oracle = run_episode(oracle, world, episode, 1)["actions"][0]
    finally:
        world.close()
    assert np.mean([r["final_error"] for r in sw]) < np.mean([r["final_error"] for r in noop])
    from ropelab.plan.samplers import sample_candidates
    from ropelab.utils.seeding import make_rng

    offered = sample_candidates(episode_image(small_episodes, world_for=episode), make_rng(
        episode.seed), K)
    for chosen in (first_latent, first_oracle):  # both chose among the same K candidates
        assert np.any(np.all(np.isclose(offered, np.asarray(chosen, np.float32)), axis=1))


def episode_image(eset, world_for):
    """The start frame of an episode, rendered in its world."""
    world = RopeWorld(eset.sim)
    try:
        world.apply_dr(world_for.dr)
        world.set_state(world_for.start_state)
        return world.render()
    finally:
        world.close()


def test_the_latent_oracle_needs_a_run():
    from ropelab.config import EvalConfig, PlanConfig
    from ropelab.plan.controllers import build_controller
    from ropelab.utils.errors import UserError

    with pytest.raises(UserError, match="trained model"):
        build_controller("latent_oracle", PlanConfig(), EvalConfig())
