"""Explicit seeding: every random thing takes a seed or a `numpy.random.Generator`.

Child seeds come from `numpy.random.SeedSequence` so that, e.g., shard i of a data set is a
pure function of (base seed, split, i) and does not depend on how many workers produced it.
"""

from __future__ import annotations

import random

import numpy as np


def child_seed(seed: int, *key: int) -> int:
    """A 32-bit seed derived from `seed` and an integer path `key` (e.g. split, shard)."""
    ss = np.random.SeedSequence(seed, spawn_key=tuple(int(k) for k in key))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def make_rng(seed: int, *key: int) -> np.random.Generator:
    """A Generator for the stream `key` under `seed`."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=tuple(key)))


def seed_everything(seed: int) -> None:
    """Seed Python, NumPy's legacy global state and torch (for libraries that use them)."""
    random.seed(seed)
    np.random.seed(seed % (2**32))
    try:
        import torch

        torch.manual_seed(seed)
    except ImportError:  # torch is optional for the simulator alone
        pass
