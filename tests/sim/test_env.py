"""The gymnasium environment: registration, check_env, seeded resets."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ropelab  # noqa: F401  (registers ropelab/Rope-v0)
from ropelab.sim import RopeEnv


def test_check_env_passes():
    env = gymnasium.make("ropelab/Rope-v0").unwrapped  # unwrapped, but with its spec
    assert isinstance(env, RopeEnv)
    try:
        check_env(env, skip_render_check=False)
    finally:
        env.close()


def test_registered_and_seeded():
    env = gymnasium.make("ropelab/Rope-v0")
    try:
        obs1, _ = env.reset(seed=3)
        obs2, _ = env.reset(seed=3)
        obs3, _ = env.reset(seed=4)
        assert obs1.dtype == np.uint8 and obs1.shape == (64, 64, 3)
        assert np.array_equal(obs1, obs2) and not np.array_equal(obs1, obs3)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and "link" in info
        base = env.unwrapped
        assert base.links().shape == (25, 2)
        assert base.render(128).shape == (128, 128, 3)
    finally:
        env.close()


def test_reset_from_stored_state():
    env = RopeEnv()
    try:
        env.reset(seed=1)
        state = env.get_state()
        image = env.render()
        env.reset(seed=2)
        obs, _ = env.reset(options={"state": state})
        assert np.array_equal(obs, image)
    finally:
        env.close()


@pytest.mark.parametrize("code", [
    "import gymnasium, ropelab; env = gymnasium.make('ropelab/Rope-v0')",  # import registers
    "import gymnasium; env = gymnasium.make('ropelab:ropelab/Rope-v0')",  # gymnasium imports it
])
def test_made_in_a_fresh_interpreter(code):
    r = subprocess.run([sys.executable, "-c", f"{code}; env.reset(seed=0); env.close()"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
