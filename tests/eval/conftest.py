"""Eval fixtures: a run directory holding an untrained model (real weights, real checkpoint
format) and the small paired episode list the eval tests share."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from ropelab.config import EvalConfig


def make_untrained_run(out: Path, data_dir: Path, method: str = "ours") -> Path:
    """A run dir in the trainer's layout with a freshly initialised `method` (seeded)."""
    from ropelab.models.registry import build_method
    from ropelab.train.checkpoint import checkpoint_path, save_checkpoint
    from ropelab.utils.io import write_json

    torch.manual_seed(0)
    model = build_method(method)
    save_checkpoint(checkpoint_path(out, "best"), model, torch.optim.Adam(model.parameters()),
                    epoch=0, step=0)
    write_json(out / "run.json", {"method": method, "data_dir": str(Path(data_dir).resolve())})
    return out


@pytest.fixture(scope="session")
def untrained_run_of():
    """`untrained_run_of(out, data_dir, method="ours") -> Path` (make_untrained_run): a
    fixture, since a test module importing `conftest` gets whichever conftest came first."""
    return make_untrained_run


@pytest.fixture(scope="session")
def untrained_run(tmp_path_factory: pytest.TempPathFactory, tiny_dataset: Path) -> Path:
    return make_untrained_run(tmp_path_factory.mktemp("runs") / "ours", tiny_dataset)


SMALL_EVAL = EvalConfig(goals=("0", "90"), episodes=2, seed=0, workers=1, oracle_candidates=6)


@pytest.fixture(scope="session")
def small_episodes(tiny_dataset: Path):
    """Goals 0 and 90, two episodes each (episode j of both goals shares its start)."""
    from ropelab.eval.episodes import make_episode_set

    return make_episode_set(tiny_dataset, SMALL_EVAL)
