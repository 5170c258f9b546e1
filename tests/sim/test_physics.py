"""Physics sanity: drags move the rope as commanded, the rope neither explodes nor sinks."""

from __future__ import annotations

import numpy as np


def test_drag_moves_picked_link_and_neighbours(world, pick_action):
    sim = world.sim
    world.set_links_straight(90.0)  # rope along world y; drag the middle link along +x
    before = world.links()
    info = world.step(pick_action(world, 12, 1.0, 0.0))
    after = world.links()
    moved = after - before
    assert info["link"] == 12
    assert sim.settle_steps < info["physics_steps"] <= sim.drag_max_steps + sim.settle_steps
    # The link is released within drag_tolerance_m of the target, then coasts a little.
    assert abs(moved[12, 0] - sim.drag_scale_m) < 2 * sim.drag_tolerance_m
    assert moved[12, 0] > sim.drag_scale_m - sim.drag_tolerance_m
    # Neighbours follow, decreasingly with distance along the rope.
    assert moved[11, 0] > 0.5 * moved[12, 0] and moved[13, 0] > 0.5 * moved[12, 0]
    assert moved[0, 0] < moved[6, 0] < moved[12, 0]
    # Links stay connected: neighbour distances near the spacing.
    gaps = np.linalg.norm(np.diff(after, axis=0), axis=1)
    assert np.all(np.abs(gaps - sim.link_spacing_m) < 0.005)


def test_rope_stays_on_table_over_random_drags(world):
    sim = world.sim
    rng = np.random.default_rng(3)
    world.reset(rng)
    for _ in range(15):
        world.step(rng.uniform(-1, 1, size=4).astype(np.float32))
        xyz = world.links_xyz()
        assert np.all(np.isfinite(xyz))
        assert np.all(xyz[:, 2] > 0.5 * sim.link_radius_m)  # not through the table
        assert np.all(xyz[:, 2] < 4 * sim.link_radius_m)  # not flying
        assert np.all(np.abs(xyz[:, :2]) < sim.table_half_m)  # inside the walls
        gaps = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
        assert np.all(np.abs(gaps - sim.link_spacing_m) < 0.005)  # no explosion


def test_reset_shapes_vary_and_stay_in_view(world):
    shapes = []
    for seed in range(3):
        world.reset(np.random.default_rng(seed))
        assert world.in_view()
        shapes.append(world.links())
    assert np.abs(shapes[0] - shapes[1]).max() > 0.01
