"""Pixel <-> world conversions and the axis convention (see ropelab.sim's docstring)."""

from __future__ import annotations

import numpy as np

from ropelab.config import SimConfig
from ropelab.sim import camera, rope_mask


def test_pixel_uv_round_trip():
    size = 64
    rows, cols = np.meshgrid(np.arange(size), np.arange(size), indexing="ij")
    uv = camera.pixel_to_uv(rows, cols, size)
    assert uv[0, 0].tolist() == [-1 + 1 / size, -1 + 1 / size]  # top-left pixel centre
    back_rows, back_cols = camera.uv_to_pixel(uv, size)
    assert np.array_equal(back_rows, rows) and np.array_equal(back_cols, cols)


def test_world_image_round_trip():
    sim = SimConfig()
    xy = np.random.default_rng(0).uniform(-0.3, 0.3, size=(100, 2))
    cam = np.array([0.004, -0.007, 0.735])
    for cam_pos in (None, cam):
        uv = camera.world_to_image(xy, sim, cam_pos=cam_pos)
        assert np.allclose(camera.image_to_world(uv, sim, cam_pos=cam_pos), xy, atol=1e-12)


def test_axis_convention_static():
    sim = SimConfig()
    uv = camera.world_to_image(np.array([[0.1, 0.0], [0.0, 0.1]]), sim)
    assert uv[0, 0] > 0 and abs(uv[0, 1]) < 1e-12  # world +x is image right
    assert uv[1, 1] < 0 and abs(uv[1, 0]) < 1e-12  # world +y is image up
    assert np.allclose(camera.displacement_to_world(np.array([1.0, 1.0]), sim),
                       [sim.drag_scale_m, -sim.drag_scale_m])


def test_projection_matches_rendered_image(world):
    """Every link of a straight rope projects onto (or next to) a rope pixel."""
    world.set_links_straight(30.0)
    mask = rope_mask(world.render())
    rows, cols = camera.uv_to_pixel(camera.world_to_image(world.links(), world.sim), 64)
    near = [mask[max(r - 1, 0):r + 2, max(c - 1, 0):c + 2].any() for r, c in zip(rows, cols)]
    assert all(near)
    assert mask[rows, cols].mean() > 0.8


def test_drag_axes_in_image(world, pick_action):
    """+dx moves the picked link right in the image (+u), +dy moves it down (+v)."""
    for dx, dy, axis, sign in [(1, 0, 0, 1), (-1, 0, 0, -1), (0, 1, 1, 1), (0, -1, 1, -1)]:
        world.set_links_straight(0.0 if axis == 1 else 90.0)
        before = camera.world_to_image(world.links()[12], world.sim)
        info = world.step(pick_action(world, 12, dx, dy))
        assert info["link"] == 12
        after = camera.world_to_image(world.links()[12], world.sim)
        moved = after - before
        assert sign * moved[axis] > 0.15  # 0.075 m is ~0.25 in u/v
        assert abs(moved[1 - axis]) < 0.5 * abs(moved[axis])
