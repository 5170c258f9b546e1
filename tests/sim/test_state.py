"""Determinism (same seed, same bytes) and exact physics-state round trips."""

from __future__ import annotations

import numpy as np
import pytest

from ropelab.config import RandomizationConfig
from ropelab.sim import RopeWorld, sample_actions


def _rollout(world: RopeWorld, seed: int, n: int = 3) -> tuple[list[bytes], list[bytes]]:
    rng = np.random.default_rng(seed)
    world.reset(rng)
    images, states = [world.render().tobytes()], [world.get_state().tobytes()]
    for _ in range(n):
        world.step(sample_actions(world.render(), rng, 1)[0])
        images.append(world.render().tobytes())
        states.append(world.get_state().tobytes())
    return images, states


@pytest.mark.parametrize("dr", [False, True])
def test_same_seed_same_bytes(dr):
    rcfg = RandomizationConfig() if dr else None
    a, b = RopeWorld(randomization=rcfg), RopeWorld(randomization=rcfg)
    try:
        first = _rollout(a, 7)
        assert _rollout(b, 7) == first  # a fresh world
        assert _rollout(a, 7) == first  # the same world, reused
        assert _rollout(a, 8)[1] != first[1]
    finally:
        a.close()
        b.close()


def test_state_round_trip_continues_bit_for_bit(world):
    rng = np.random.default_rng(5)
    world.reset(rng)
    world.step(np.array([0.1, 0.0, 0.5, -0.5], dtype=np.float32))
    state = world.get_state()
    action = sample_actions(world.render(), rng, 1)[0]
    world.step(action)
    expected = world.get_state(), world.links(), world.render()

    world.reset(np.random.default_rng(99))  # somewhere else entirely
    world.set_state(state)
    assert np.array_equal(world.get_state(), state)
    world.step(action)
    got = world.get_state(), world.links(), world.render()
    for e, g in zip(expected, got):
        assert np.array_equal(e, g)

    other = RopeWorld()  # a different world object with the same model
    try:
        other.set_state(state)
        other.step(action)
        assert np.array_equal(other.get_state(), expected[0])
    finally:
        other.close()


def test_set_state_rejects_wrong_size(world):
    with pytest.raises(ValueError, match="expects"):
        world.set_state(np.zeros(3))
