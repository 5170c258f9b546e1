"""Helpers for the data tests (fixtures, so that no test imports another test module)."""

from __future__ import annotations

import pytest


def _shard_files(root) -> dict[str, bytes]:
    """{relative path: bytes} of every shard file of a data set."""
    return {str(p.relative_to(root)): p.read_bytes()
            for p in sorted(root.glob("*/shard_*/*")) if p.is_file()}


@pytest.fixture
def shard_files():
    """`shard_files(root) -> {relative path: bytes}` of every shard file."""
    return _shard_files


@pytest.fixture
def tiny_flags(tiny_config) -> list[str]:
    """The `ropelab collect` flags of the tiny data sets."""
    data = tiny_config().data
    return [f"--trajectories={data.trajectories}", f"--length={data.length}",
            f"--test-trajectories={data.test_trajectories}",
            f"--shard-trajectories={data.shard_trajectories}", f"--workers={data.workers}",
            f"--seed={data.seed}"]
