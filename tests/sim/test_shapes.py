"""The shape goals (task.GOAL_SETS["shapes"]): reachable, at rest, in view, and named."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from ropelab.config import EvalConfig, SimConfig
from ropelab.sim import camera, goal
from ropelab.task import (GOAL_SETS, GOALS, PAPER_GOALS, SHAPES_SET, expand_goals,
                          geom_error, goal_seed_key, laid_along)

SHAPES = GOAL_SETS[SHAPES_SET]
# Laid chain vs the intended shape, summed over the 25 links: a bent chain cannot put every
# centre on a curve whose centres are one spacing apart (sim.chain), and the corners of M and
# the zig-zag cost most; 0.04 m is under 2 mm per link, a fifth of a 64x64 pixel.
LAID_TOLERANCE_M = 0.04
# A goal must be a rest state: 0.4 s of free physics may move it by this much in all (the
# settled drift of every shape is about a tenth of it).
SETTLE_TOLERANCE_M = 0.005
SETTLE_STEPS = 200  # 0.4 s at the 2 ms time step
VIEW_MARGIN_M = 0.05  # every link centre this far inside the walls (and so the view)


def test_the_set_holds_softgyms_letters_and_the_benchmark_shapes():
    assert {"S", "O", "M", "C", "U", "zigzag"} <= set(SHAPES)
    assert any(s.startswith("arc") for s in SHAPES) and any(s.startswith("line") for s in SHAPES)
    assert all(GOALS.get(s).obj is not None for s in SHAPES)


@pytest.mark.parametrize("name", SHAPES)
def test_shape_is_reachable_at_rest_and_in_view(world, name):
    sim = SimConfig()
    want = GOALS.get(name).obj(sim.n_links, sim.link_spacing_m)
    g = goal(name)
    assert geom_error(g.links, want) < LAID_TOLERANCE_M
    world.set_state(np.asarray(g.state))
    mujoco.mj_step(world.model, world.data, SETTLE_STEPS)
    assert not world.unstable()
    assert geom_error(world.links(), g.links) < SETTLE_TOLERANCE_M
    assert np.abs(world.links_xyz()[:, 2] - sim.link_radius_m).max() < 1e-3  # flat
    assert np.abs(g.links).max() < sim.table_half_m - VIEW_MARGIN_M
    # the whole rope is in the picture: every link projects inside the image with a margin
    uv = camera.world_to_image(g.links, sim)
    assert np.abs(uv).max() < 1 - VIEW_MARGIN_M / sim.table_half_m
    world.set_state(np.asarray(g.state))
    assert world.rope_pixels().sum() > 60  # the goal image shows the rope (~90 pixels)


def test_shapes_are_distinct_and_centred():
    sim = SimConfig()
    links = {s: goal(s).links for s in SHAPES}
    for i, a in enumerate(SHAPES):
        for b in SHAPES[i + 1:]:
            assert geom_error(links[a], links[b]) > 0.5, (a, b)  # > 2 cm per link apart
    for s in ("S", "O", "M", "C", "U", "zigzag", "arc60", "arc120", "arc180"):
        box_centre = (links[s].min(axis=0) + links[s].max(axis=0)) / 2
        assert np.abs(box_centre).max() < 2 * sim.link_spacing_m, s


def test_laid_along_spaces_the_centres_like_the_chain():
    curve = np.stack([np.linspace(0, 1, 500), np.zeros(500)], axis=1)
    links = laid_along(curve, 25, 0.02)
    np.testing.assert_allclose(np.linalg.norm(np.diff(links, axis=0), axis=1), 0.02,
                               atol=1e-9)  # exact up to the bisection's round-off
    np.testing.assert_allclose(links[:, 0], np.arange(25) * 0.02 - 0.24, atol=1e-9)


def test_goal_set_expands_where_goals_are_parsed():
    cfg = EvalConfig(goals=("90", SHAPES_SET, "S"))
    assert cfg.goals == ("90", *SHAPES)  # in order, duplicates dropped
    assert EvalConfig().goals == PAPER_GOALS  # the default is untouched
    assert expand_goals(PAPER_GOALS) == PAPER_GOALS


def test_shape_seed_keys_come_from_their_names_and_leave_the_paper_goals_alone():
    assert [goal_seed_key(g) for g in ("0", "45", "90", "135", "random")] == [0, 1, 2, 3, 4]
    keys = [goal_seed_key(s) for s in SHAPES]
    assert min(keys) >= 2**32 and len(set(keys)) == len(keys)
