"""Golden trajectory: a fixed seed and action sequence reproduce stored link positions.

Any change to the scene, the drag or the reset shows up here. If the change is intended,
regenerate the file with `python tests/sim/test_golden.py` and say why in the commit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ropelab.sim import RopeWorld

GOLDEN = Path(__file__).with_name("golden_links.npy")
SEED = 1234
ACTIONS = np.array([  # (u, v, dx, dy); picks near the rope's middle and ends
    [0.0, 0.0, 1.0, 0.0],
    [-0.5, 0.0, 0.0, 1.0],
    [0.5, 0.1, -0.7, -0.7],
    [0.0, 0.0, 0.3, -1.0],
    [-0.3, 0.2, 1.0, 1.0],
], dtype=np.float32)
TOLERANCE_M = 1e-4  # 1/100 of a pixel: far above float noise, far below any physics change


def rollout(world: RopeWorld) -> np.ndarray:
    """(len(ACTIONS) + 1, 25, 2) link positions after the reset and after each action."""
    world.reset(np.random.default_rng(SEED))
    links = [world.links()]
    for action in ACTIONS:
        world.step(action)
        links.append(world.links())
    return np.stack(links)


def test_golden_trajectory(world):
    got = rollout(world)
    expected = np.load(GOLDEN)
    assert got.shape == expected.shape
    err = np.abs(got - expected).max()
    assert err < TOLERANCE_M, f"links differ from the golden trajectory by up to {err:.2e} m"
    assert np.abs(got[-1] - got[0]).max() > 0.05  # the actions did move the rope


if __name__ == "__main__":
    w = RopeWorld()
    np.save(GOLDEN, rollout(w))
    w.close()
    print(f"wrote {GOLDEN}")
