"""DDP smoke test: `torchrun --nproc_per_node 2 -m ropelab train` on CPU (gloo), no user change.

Two ranks with batch 10 see the same 20 samples as one process with batch 20 (the
DistributedSampler splits one permutation), and with negatives gathered across ranks the
contrastive loss over those 20 is the same number: so the first epoch's train loss must match
the single-process run's, which fails if the gather were missing (each rank would score 10).
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import pytest
import torch

from ropelab.cli import main
from ropelab.train.checkpoint import checkpoint_path, load_checkpoint

ARGS = ["--method", "cfm", "--epochs", "1", "--max-steps-per-epoch", "1", "--precision", "fp32",
        "--set", "train.warmup_steps=1", "--set", "train.figure_every=0"]


def _losses(run) -> dict[str, float]:
    with open(run / "metrics.csv") as f:
        return {r["split"]: float(r["loss"]) for r in csv.DictReader(f)}


def test_torchrun_two_cpu_ranks_match_one_process(tiny_dataset, tmp_path):
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    ddp, single = tmp_path / "ddp", tmp_path / "single"
    proc = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
         "-m", "ropelab", "train", *ARGS, "--batch-size", "10", "--data", str(tiny_dataset),
         "--out", str(ddp)], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # the single process is this one (one thread: tests/conftest.py sets OMP_NUM_THREADS)
    assert main(["train", *ARGS, "--batch-size", "20", "--data", str(tiny_dataset),
                 "--out", str(single)]) == 0

    assert json.loads((ddp / "run.json").read_text())["world_size"] == 2
    a, b = _losses(ddp), _losses(single)
    assert a["train"] == pytest.approx(b["train"], rel=1e-5)
    assert a["test"] == pytest.approx(b["test"], rel=1e-3)
    wa, wb = (load_checkpoint(checkpoint_path(r, "last"))["model"] for r in (ddp, single))
    # Adam's first step is ~ +-lr (1e-3) per weight, g / (|g| + eps): where a gradient is ~0
    # (the latent LayerNorm makes some exactly-balanced ones), summation order can flip its
    # sign. So: no weight moves by more than one such flip, and almost all agree to 1e-5.
    diffs = torch.cat([(wa[k].float() - wb[k].float()).abs().flatten() for k in wa])
    assert diffs.max() <= 2.1e-3
    assert (diffs > 1e-5).float().mean() < 1e-3, (diffs > 1e-5).float().mean()
