"""Shared sim fixtures: worlds are costly to build (GL context), so tests share a few."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.config import RandomizationConfig
from ropelab.sim import RopeWorld, camera


@pytest.fixture(scope="module")
def world():
    w = RopeWorld()
    yield w
    w.close()


@pytest.fixture(scope="module")
def dr_world():
    w = RopeWorld(randomization=RandomizationConfig())
    yield w
    w.close()


def _pick_action(world: RopeWorld, link: int, dx: float, dy: float) -> np.ndarray:
    uv = camera.world_to_image(world.links()[link], world.sim, cam_pos=world.camera_position())
    return np.array([uv[0], uv[1], dx, dy], dtype=np.float32)


@pytest.fixture(scope="session")
def pick_action():
    """`pick_action(world, link, dx, dy)`: an action picking at `link`'s projected centre."""
    return _pick_action
