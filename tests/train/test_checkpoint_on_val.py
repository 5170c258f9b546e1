"""Checkpoint choice reads the val split where the data set has one (data/splits.py), so no
checkpoint is chosen on an evaluation episode's start or goal; training itself is unchanged."""

from __future__ import annotations

import csv
import json

import pytest

from train_helpers import quick_config
from ropelab.train import train
from ropelab.train.checkpoint import checkpoint_path, load_checkpoint


def _rows(run):
    with open(run / "metrics.csv") as f:
        return list(csv.DictReader(f))


def test_best_is_chosen_on_val_and_training_is_the_same(tiny_dataset, tiny_dataset_splits,
                                                         tmp_path):
    cfg = quick_config(epochs=2, figure_every=0)
    plain = train(cfg, tiny_dataset, tmp_path / "plain")
    split = train(cfg, tiny_dataset_splits, tmp_path / "split")
    rows, plain_rows = _rows(split), _rows(plain)
    assert [(r["epoch"], r["split"]) for r in rows] == [
        (str(e), s) for e in (1, 2) for s in ("train", "val")]
    train_cols = ("epoch", "step", "loss", "accuracy")
    # the same train bytes and seed: the same training, step for step
    assert [[r[c] for c in train_cols] for r in rows if r["split"] == "train"] == \
        [[r[c] for c in train_cols] for r in plain_rows if r["split"] == "train"]
    info = json.loads((split / "run.json").read_text())
    assert info["transitions"] == {"train": 60, "val": 15}  # 3 val trajectories x 5 actions
    assert json.loads((plain / "run.json").read_text())["transitions"] == \
        {"train": 60, "test": 20}
    val_losses = [float(r["loss"]) for r in rows if r["split"] == "val"]
    test_losses = [float(r["loss"]) for r in plain_rows if r["split"] == "test"]
    # metrics.csv holds the losses as written; 1e-6 relative covers its decimal rounding
    assert all(v != pytest.approx(t, rel=1e-6) for v, t in zip(val_losses, test_losses))
    best = load_checkpoint(checkpoint_path(split, "best"))
    assert best["test_loss"] == pytest.approx(min(val_losses), rel=1e-6)
    assert best["epoch"] == 1 + val_losses.index(min(val_losses))
