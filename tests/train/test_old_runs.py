"""Run directories written with the flat model section (every method's fields in one config)
still load: their checkpoints rebuild the same networks, their config.yaml still parses.

tests/fixtures/old_run/ holds that format as ropelab wrote it for the smoke study: config.yaml
of a PlaNet run, and per method a checkpoint's `model_config` with the names, shapes and dtypes
of its state dict (the weights themselves would be megabytes; zeros of those shapes load the
same way, strictly).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch

from ropelab.config import load_config
from ropelab.config import default_method_config
from ropelab.config.base import FLAT_MODEL_FIELDS
from ropelab.models.registry import method_class
from ropelab.train.checkpoint import checkpoint_path, load_model

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "old_run"
OLD = json.loads((FIXTURE / "checkpoints.json").read_text())


def _old_run(tmp_path: Path, method: str) -> Path:
    """A run directory in the old layout: old config.yaml, old-format best.pt of `method`."""
    run = tmp_path / method
    run.mkdir()
    shutil.copy(FIXTURE / "config.yaml", run / "config.yaml")
    state = {k: torch.zeros(shape, dtype=getattr(torch, dtype))
             for k, (shape, dtype) in OLD[method]["state"].items()}
    path = checkpoint_path(run, "best")
    path.parent.mkdir()
    torch.save({"model": state, "method": method, "model_config": OLD[method]["model_config"],
                "epoch": 1, "step": 2}, path)
    return run


def test_the_fixture_is_the_flat_format():
    assert set(OLD) == {"ours", "cfm", "visual_forward", "autoencoder", "planet"}
    for record in OLD.values():
        assert set(record["model_config"]) == FLAT_MODEL_FIELDS


@pytest.mark.parametrize("method", sorted(OLD))
def test_old_checkpoints_load_with_their_own_config(method, tmp_path):
    model = load_model(_old_run(tmp_path, method))  # load_state_dict is strict
    assert isinstance(model, method_class(method))
    assert isinstance(model.cfg, type(default_method_config(method)))
    old, defaults = OLD[method]["model_config"], vars(default_method_config(method))
    for name, value in vars(model.cfg).items():  # what the method reads is what was saved,
        expected = old.get(name, defaults[name])  # or, for new fields, the old constants
        if isinstance(value, float):  # copied through JSON: only formatting could touch it
            assert value == pytest.approx(expected, rel=1e-12)
        else:
            assert value == expected


def test_old_config_yaml_parses_as_the_runs_method(tmp_path):
    cfg = load_config(_old_run(tmp_path, "planet") / "config.yaml")
    assert cfg.model.method == "planet" and cfg.model.sequence_length == 3
    assert not hasattr(cfg.model, "z_dim")  # the contrastive fields were dropped
    assert cfg.study.figure_goal == "90"
