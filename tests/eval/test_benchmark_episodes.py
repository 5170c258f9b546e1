"""Episode lists of the benchmark: the shape goals move no existing episode, and the hard
visuals are drawn per episode from its seed like DR."""

from __future__ import annotations

import numpy as np

from ropelab.config import EvalConfig, RandomizationConfig
from ropelab.eval.episodes import make_episode_set
from ropelab.task import GOAL_SETS, SHAPES_SET

PAPER_LIST = ("90", "0", "135", "45", "random")


def test_adding_the_shapes_changes_no_paper_episode(tiny_dataset):
    without = make_episode_set(tiny_dataset, EvalConfig(goals=PAPER_LIST, episodes=2))
    with_shapes = make_episode_set(tiny_dataset, EvalConfig(goals=(*PAPER_LIST, SHAPES_SET),
                                                            episodes=2))
    assert without.digest == "489b8c4c1821ce17"  # test_episodes.PINNED, before the shapes
    shapes = GOAL_SETS[SHAPES_SET]
    assert [e.goal for e in with_shapes.episodes] == \
        [g for g in (*PAPER_LIST, *shapes) for _ in range(2)]
    old = {e.id: e.to_json() for e in without.episodes}
    for e in with_shapes.episodes:
        if e.goal in PAPER_LIST:
            assert e.to_json() == old[e.id]
    seeds = [e.seed for e in with_shapes.episodes]
    assert len(set(seeds)) == len(seeds)


def test_hard_episodes_are_seeded_and_replayable(tiny_dataset):
    hard = RandomizationConfig(level="hard")
    cfg = EvalConfig(goals=("90", "S"), episodes=2)
    a = make_episode_set(tiny_dataset, cfg, randomization=hard)
    b = make_episode_set(tiny_dataset, cfg, randomization=hard)
    plain = make_episode_set(tiny_dataset, cfg)
    assert a.digest == b.digest != plain.digest
    assert all(e.dr["level"] == "hard" for e in a.episodes)
    assert a.meta["randomization"]["level"] == "hard"
    # the same starts and goals, other pictures
    for e, p in zip(a.episodes, plain.episodes):
        np.testing.assert_array_equal(e.start_state, p.start_state)
        assert not np.array_equal(e.goal_image, p.goal_image)
    # eval.dr alone is today's DR; with the hard level set, the higher level wins
    dr_only = make_episode_set(tiny_dataset, EvalConfig(goals=("90",), episodes=1, dr=True))
    both = make_episode_set(tiny_dataset, EvalConfig(goals=("90",), episodes=1, dr=True),
                            randomization=hard)
    assert "level" not in dr_only.episodes[0].dr and both.episodes[0].dr["level"] == "hard"


def test_rollout_picks_on_the_rope_segmentation_under_hard(tiny_dataset):
    from ropelab.config import PlanConfig
    from ropelab.eval.rollout import run_episode
    from ropelab.plan.controllers import build_controller
    from ropelab.sim import RopeWorld, camera

    eset = make_episode_set(tiny_dataset, EvalConfig(goals=("C",), episodes=1),
                            randomization=RandomizationConfig(level="hard"))
    episode = eset.episodes[0]
    world = RopeWorld(eset.sim)
    try:
        record = run_episode(build_controller("random", PlanConfig(), EvalConfig()), world,
                             episode, actions=4)
        world.apply_dr(episode.dr)  # replay: every executed pick was on the rope's pixels
        world.set_state(episode.start_state)
        for action in record["actions"]:
            row, col = camera.uv_to_pixel(np.asarray(action[:2]), eset.sim.image_size)
            assert world.pick_mask()[row, col]
            world.step(np.asarray(action, dtype=np.float32))
        np.testing.assert_allclose(world.links(), record["final_links"], atol=0)  # exact replay
    finally:
        world.close()
