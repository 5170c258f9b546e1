"""Shared session fixtures: small, real collected data sets (MuJoCo physics and rendering).

`tiny_dataset` / `tiny_dataset_dr`: 12 train trajectories x 5 actions + 4 test trajectories,
seed 0, 4 trajectories per shard, collected in-process (workers 1) once per test session;
`tiny_config(dr=False, **data_fields)` builds their Config (for variations);
`tiny_dataset_splits`: the tiny data set with a val and a confirm split besides (SPLITS);
`cli(*args)` runs `ropelab ARGS` in this process.

ROPELAB_NOMINAL_CALIBRATION=1 (study.estimate.NOMINAL_ENV), set here for this process and the
`python -m ropelab` processes tests start: the doctor and every study price their stages with
nominal unit costs instead of seconds of timing; tests/test_estimate.py times the real
calibration once.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("ROPELAB_NOMINAL_CALIBRATION", "1")

TINY = {"trajectories": 12, "length": 5, "test_trajectories": 4, "shard_trajectories": 4,
        "workers": 1, "seed": 0}


def make_tiny_config(dr: bool = False, **data):
    """The Config of the tiny data sets (data fields overridable)."""
    from ropelab.config import Config, DataConfig

    return Config(data=DataConfig(**{**TINY, "dr": dr, **data}))


def _collect(tmp_path_factory: pytest.TempPathFactory, name: str, dr: bool) -> Path:
    from ropelab.data.collect import collect

    out = tmp_path_factory.mktemp("datasets") / name
    return collect(make_tiny_config(dr=dr), out)


@pytest.fixture(scope="session")
def tiny_config():
    """Factory `tiny_config(dr=False, **data_fields) -> Config` of the tiny data sets."""
    return make_tiny_config


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Path of a real tiny data set without domain randomization."""
    return _collect(tmp_path_factory, "tiny", dr=False)


@pytest.fixture(scope="session")
def tiny_dataset_dr(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Path of a real tiny data set with domain randomization."""
    return _collect(tmp_path_factory, "tiny_dr", dr=True)


SPLITS = {"val_trajectories": 3, "confirm_trajectories": 10}  # confirm: 5 goals x 2 episodes


@pytest.fixture(scope="session")
def tiny_dataset_splits(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny data set (same train and test bytes) with a val and a confirm split."""
    from ropelab.data.collect import collect

    out = tmp_path_factory.mktemp("datasets") / "tiny_splits"
    return collect(make_tiny_config(**SPLITS), out)
@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]):
    """`cli(*args) -> (exit code, stdout, stderr)` of `ropelab ARGS` run in this process:
    `main`'s return value, or the code of the SystemExit that argparse raises for bad usage
    (what `python -m ropelab` exits with either way)."""
    from ropelab.cli import main

    def run(*args: str) -> tuple[int, str, str]:
        capsys.readouterr()  # what earlier steps of the test printed is not this command's
        try:
            code = main(list(args))
        except SystemExit as e:
            code = e.code
        out, err = capsys.readouterr()
        return code, out, err

    return run


def _flip_byte(path: Path, offset: int = -100) -> None:
    """Corrupt one byte of `path` in place (a checksum must catch it)."""
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.fixture(scope="session")
def flip_byte():
    """`flip_byte(path, offset=-100)`: corrupt one byte of a file in place."""
    return _flip_byte
