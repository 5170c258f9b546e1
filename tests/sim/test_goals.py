"""Goals: straight ropes at the four angles, and segmentation of their images."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.config import SimConfig
from ropelab.task import geom_error
from ropelab.sim import camera, goal, rope_mask
from ropelab.utils.errors import UserError


@pytest.mark.parametrize("name", ["0", "45", "90", "135"])
def test_goal_is_straight_at_its_angle(name):
    g = goal(name)
    assert g.links.shape == (25, 2) and g.image.shape == (64, 64, 3)
    assert np.allclose(g.links.mean(axis=0), 0.0, atol=1e-9)  # centred on the table
    direction = g.links[-1] - g.links[0]
    angle = np.degrees(np.arctan2(direction[1], direction[0])) % 180
    assert abs(angle - float(name)) < 1e-6
    # In the image the angle is counter-clockwise from image right (v points down).
    uv = camera.world_to_image(g.links, SimConfig())
    image_angle = np.degrees(np.arctan2(-(uv[-1, 1] - uv[0, 1]), uv[-1, 0] - uv[0, 0])) % 180
    assert abs(image_angle - float(name)) < 1e-6


@pytest.mark.parametrize("name", ["0", "45", "90", "135"])
def test_goal_image_segments_the_rope(name):
    g = goal(name)
    mask = rope_mask(g.image)
    rows, cols = camera.uv_to_pixel(camera.world_to_image(g.links, SimConfig()), 64)
    on_rope = mask[rows, cols].mean()
    assert on_rope > 0.8, f"only {on_rope:.0%} of link centres on mask pixels"
    # Every mask pixel lies on the rope: within a link radius plus a pixel of a link axis.
    mrows, mcols = np.nonzero(mask)
    xy = camera.image_to_world(camera.pixel_to_uv(mrows, mcols, 64), SimConfig())
    dist = np.min(np.linalg.norm(xy[:, None, :] - g.links[None], axis=2), axis=1)
    assert dist.max() < 0.02
    # The border (table edges, walls) is never rope.
    assert not mask[[0, -1], :].any() and not mask[:, [0, -1]].any()


def test_goal_symmetry_and_unknown_name():
    g = goal("45")
    # the same positions in reverse order: 0 up to float64 rounding of a sum of 25 norms
    assert geom_error(g.links[::-1], g.links) == pytest.approx(0.0, abs=1e-12)
    assert geom_error(goal("135").links, g.links) > 1.0
    with pytest.raises(UserError, match="unknown goal"):
        goal("30")
