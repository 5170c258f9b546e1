"""The trainer trains: on real data cfm's loss falls and its test accuracy beats chance.

cfm sits at chance for ~90 steps before the encoder spreads its latents (docs/training.md,
"The contrastive start"), so this check needs ~150 steps and is marked slow. No faster variant:
a 24-step run with the MLP forward model stayed at chance (the start is the model's, not
the trainer's; the trainer's steps are checked bit-for-bit by the resume and DDP tests).
"""

from __future__ import annotations

import csv
import math

import pytest

from train_helpers import quick_config
from ropelab.config import Config, DataConfig
from ropelab.data.collect import collect
from ropelab.train import train

BATCH = 20  # candidates per row: the positive and 19 negatives -> chance accuracy 1/20


def _rows(run, split: str, key: str) -> list[float]:
    with open(run / "metrics.csv") as f:
        return [float(r[key]) for r in csv.DictReader(f) if r["split"] == split]


@pytest.mark.slow
def test_cfm_loss_falls_and_test_accuracy_beats_chance(tmp_path):
    # 24 x 5 training and 16 x 5 test transitions: enough test rows to resolve accuracy.
    data = collect(Config(data=DataConfig(trajectories=24, length=5, test_trajectories=16,
                                          shard_trajectories=8, workers=1, seed=1)),
                   tmp_path / "data")
    cfg = quick_config(epochs=25, batch_size=BATCH, warmup_steps=0, max_steps_per_epoch=0,
                       figure_every=0)
    run = train(cfg, data, tmp_path / "run")  # 6 steps per epoch, 150 steps
    loss, acc = _rows(run, "train", "loss"), _rows(run, "test", "accuracy")
    chance_loss, chance_acc = math.log(BATCH), 1 / BATCH
    assert loss[0] > chance_loss - 0.1 and min(loss[-5:]) < chance_loss - 0.5
    assert max(acc[-5:]) >= 4 * chance_acc
