"""Plan fixtures: a run directory holding an untrained model in the trainer's real layout."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch


@pytest.fixture(scope="session")
def untrained_plan_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """RUN/checkpoints/best.pt of a seeded, freshly initialised "ours" model."""
    from ropelab.models.registry import build_method
    from ropelab.train.checkpoint import checkpoint_path, save_checkpoint

    torch.manual_seed(0)
    out = tmp_path_factory.mktemp("plan_runs") / "ours"
    model = build_method("ours")
    save_checkpoint(checkpoint_path(out, "best"), model, torch.optim.Adam(model.parameters()),
                    epoch=0, step=0)
    return out
