"""The one trainer on a real tiny data set: run directory, checkpoints, exact resume, stops."""

from __future__ import annotations

import csv
import json
import math

import pytest
import torch

from train_helpers import NanFromStep, SigtermAtStep, quick_config, state_equal
from ropelab.train import load_model, train
from ropelab.train.checkpoint import checkpoint_path, load_checkpoint
from ropelab.train.loop import build_model, lr_at
from ropelab.utils.errors import UserError

CHECKPOINT_KEYS = {"model", "optimizer", "epoch", "step", "batch_in_epoch", "rng", "method",
                   "model_config", "best_test_loss", "test_loss", "partial_epoch"}


def _losses(run) -> list[tuple[str, str, str, str]]:
    with open(run / "metrics.csv") as f:
        return [(r["epoch"], r["split"], r["loss"], r["accuracy"]) for r in csv.DictReader(f)]


def test_lr_warmup_is_linear_then_constant():
    tcfg = quick_config(lr=1e-3, warmup_steps=4).train
    assert [lr_at(s, tcfg) for s in range(6)] == pytest.approx(
        [2.5e-4, 5e-4, 7.5e-4, 1e-3, 1e-3, 1e-3])
    assert lr_at(0, quick_config(warmup_steps=0).train) == 1e-3


def test_run_directory_and_checkpoint_round_trip(tiny_dataset, tmp_path):
    run = train(quick_config(), tiny_dataset, tmp_path / "run")
    for name in ("config.yaml", "run.json", "metrics.csv", "figures/curves.png"):
        assert (run / name).is_file(), name
    assert list((run / "tb").glob("events.out.tfevents.*"))
    info = json.loads((run / "run.json").read_text())
    assert info["method"] == "cfm" and len(info["data_manifest_sha256"]) == 64
    assert {"torch", "numpy", "python"} <= set(info["versions"])
    assert info["seeds"]["train"] == 0 and info["world_size"] == 1
    with open(run / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["epoch"], r["split"]) for r in rows] == [
        ("1", "train"), ("1", "test"), ("2", "train"), ("2", "test")]
    assert all(math.isfinite(float(r["loss"])) and 0 <= float(r["accuracy"]) <= 1 for r in rows)

    last = torch.load(checkpoint_path(run, "last"), weights_only=True)
    assert set(last) == CHECKPOINT_KEYS
    assert (last["epoch"], last["step"], last["method"]) == (2, 4, "cfm")
    best = load_checkpoint(checkpoint_path(run, "best"))
    test_losses = [float(r["loss"]) for r in rows if r["split"] == "test"]
    assert best["test_loss"] == pytest.approx(min(test_losses))

    model = load_model(run, "last")
    assert not model.training and state_equal(model.state_dict(), last["model"])
    obs = torch.zeros(3, 64, 64, 3, dtype=torch.uint8)
    assert model.encode(obs).shape == (3, 8)
    with pytest.raises(UserError, match="no checkpoint"):
        load_model(tmp_path / "nothing_here")


@pytest.mark.slow  # fast cover: the mid-epoch resume below (SIGTERM, resume, bit for bit)
def test_resume_continues_exactly(tiny_dataset, tmp_path):
    straight = train(quick_config(epochs=2), tiny_dataset, tmp_path / "straight")
    split = train(quick_config(epochs=1), tiny_dataset, tmp_path / "split")
    train(quick_config(epochs=2), tiny_dataset, split, resume=True)
    a, b = (load_checkpoint(checkpoint_path(r, "last")) for r in (straight, split))
    assert (a["epoch"], a["step"]) == (b["epoch"], b["step"]) == (2, 4)
    assert state_equal(a["model"], b["model"])
    assert all(state_equal(a["optimizer"]["state"][k], b["optimizer"]["state"][k])
               for k in a["optimizer"]["state"])
    assert torch.equal(a["rng"]["torch"], b["rng"]["torch"])
    assert json.loads((split / "run.json").read_text())["resumes"] == 1


def test_sigterm_saves_last_and_resume_mid_epoch_is_exact(tiny_dataset, tmp_path):
    # 3 steps per epoch; the signal arrives during step 4 (the first of epoch 2), the loop
    # notices it at its check in step 5, finishes that step and saves.
    cfg = quick_config("cfm_sigterm_test", epochs=2, max_steps_per_epoch=3)
    SigtermAtStep.at = None
    reference = train(cfg, tiny_dataset, tmp_path / "reference")
    SigtermAtStep.at = 4
    try:
        with pytest.raises(SystemExit) as stop:
            train(cfg, tiny_dataset, tmp_path / "interrupted")
    finally:
        SigtermAtStep.at = None
    assert stop.value.code == 128 + 15
    saved = load_checkpoint(checkpoint_path(tmp_path / "interrupted", "last"))
    assert (saved["epoch"], saved["batch_in_epoch"], saved["step"]) == (1, 2, 5)
    # curves.png is drawn when a run stops, not only every CURVES_EVERY_S: epoch 1 is in it
    assert (tmp_path / "interrupted" / "figures" / "curves.png").is_file()
    train(cfg, tiny_dataset, tmp_path / "interrupted", resume=True)
    a, b = (load_checkpoint(checkpoint_path(r, "last"))
            for r in (reference, tmp_path / "interrupted"))
    assert b["step"] == 6 and state_equal(a["model"], b["model"])
    logged = [_losses(r) for r in (reference, tmp_path / "interrupted")]
    assert logged[0] == logged[1]  # the resumed epoch's train mean includes the first batches


def test_nan_loss_stops_and_keeps_last_good_checkpoint(tiny_dataset, tmp_path):
    NanFromStep.at = 3  # steps 1-3 are finite, step 4 (the 2nd of epoch 2) is NaN
    try:
        with pytest.raises(UserError, match=r"non-finite loss at step 4 \(epoch 2"):
            train(quick_config("cfm_nan_test", epochs=3), tiny_dataset, tmp_path / "run")
    finally:
        NanFromStep.at = 1 << 30
    last = load_checkpoint(checkpoint_path(tmp_path / "run", "last"))
    assert (last["epoch"], last["step"]) == (1, 2)
    assert all(torch.isfinite(t).all() for t in last["model"].values())


def test_compiled_loss_is_the_loss_module_traced_whole(tiny_dataset):
    """The fast half of `train.compile` (the slow test below trains both ways, compiling for
    real): `compile_loss` wraps the trainer's loss module in torch.compile with scalar outputs
    captured, and dynamo traces a real training batch's loss as one graph, without a break."""
    from ropelab.train.distributed import LossModule
    from ropelab.train.loop import build_datasets, compile_loss

    cfg = quick_config(precision="fp32")
    model = build_model(cfg, torch.device("cpu"))
    loss_module = LossModule(model)
    compiled = compile_loss(loss_module)
    assert isinstance(compiled, torch._dynamo.eval_frame.OptimizedModule)
    assert compiled._orig_mod is loss_module and torch._dynamo.config.capture_scalar_outputs
    train_set = build_datasets(model, tiny_dataset, 0)["train"]
    batch = train_set.__getitems__(list(range(cfg.train.batch_size)))
    explained = torch._dynamo.explain(loss_module)(batch)
    assert explained.graph_count == 1 and explained.graph_break_count == 0


@pytest.mark.slow  # torch.compile's inductor: the slowest test of the suite by far
def test_compiled_training_matches_eager(tiny_dataset, tmp_path):
    """`train.compile` runs the same loss through torch.compile: the same weight updates up to
    rounding (the losses alone would not show it: two steps stay near chance). fp32, so that
    rounding stays small against Adam's first, nearly sign-sized steps."""
    cfg = quick_config(epochs=1, figure_every=0, precision="fp32")
    eager = train(cfg, tiny_dataset, tmp_path / "eager")
    compiled = train(quick_config(epochs=1, figure_every=0, precision="fp32", compile=True),
                     tiny_dataset, tmp_path / "compiled")
    init = build_model(cfg, torch.device("cpu")).state_dict()
    w_e = load_checkpoint(checkpoint_path(eager, "last"))["model"]
    w_c = load_checkpoint(checkpoint_path(compiled, "last"))["model"]
    step_e = torch.cat([(w_e[k] - init[k]).flatten() for k in init])
    step_c = torch.cat([(w_c[k] - init[k]).flatten() for k in init])
    assert step_e.norm() > 0
    # Adam's first steps are ~lr * sign(g): an element whose gradient is within rounding of 0
    # may flip by 2 lr when inductor reorders a reduction, so the relative difference depends
    # on the vector width: measured 5e-4 on AVX-512 (Xeon), 1.3e-2 on AVX2 (AMD EPYC Zen 3).
    # A real bug (a missing loss term, other data) moves the step by O(1): two unrelated steps
    # differ by ~1.4x their norm, so 5% keeps a 28x margin below that and 4x above AVX2's.
    assert (step_c - step_e).norm() < 0.05 * step_e.norm()
    for (_, split, loss_e, _), (_, _, loss_c, _) in zip(_losses(eager), _losses(compiled)):
        assert float(loss_c) == pytest.approx(float(loss_e), rel=1e-3), split
