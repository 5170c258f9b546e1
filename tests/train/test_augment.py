"""Random-shift augmentation: the pure batch function, its settings, and the trainer with it.

The synthetic frames store each pixel's own row and column in two channels, so the shift a
frame received is read off exactly: pixel (32, 32) holds (32 + dy, 32 + dx) after a shift that
moved the content by (-dy, -dx) (no clamping there for shifts below 32).
"""

from __future__ import annotations

import csv

import pytest
import torch

from train_helpers import SigtermAtStep, quick_config, state_equal
from ropelab.cli import main
from ropelab.train import train
from ropelab.train import loop
from ropelab.train.augment import MAX_SHIFT, augment_batch, check_augment, shift_images
from ropelab.train.checkpoint import checkpoint_path, load_checkpoint
from ropelab.utils.errors import UserError

H = 64
CENTRE = 32


def coordinate_frames(n: int, tag: int = 0) -> torch.Tensor:
    """(n, 64, 64, 3) uint8: channel 0 = row, channel 1 = column, channel 2 = `tag`."""
    rows = torch.arange(H).view(1, H, 1).expand(n, H, H)
    cols = torch.arange(H).view(1, 1, H).expand(n, H, H)
    return torch.stack([rows, cols, torch.full_like(rows, tag)], -1).to(torch.uint8)


def read_shift(frames: torch.Tensor) -> torch.Tensor:
    """(..., 64, 64, 3) coordinate frames -> (..., 2) the (dy, dx) each was read at."""
    return frames[..., CENTRE, CENTRE, :2].long() - CENTRE


def transition_batch(n: int = 64) -> dict[str, torch.Tensor]:
    return {"obs": coordinate_frames(n, 1), "action": torch.rand(n, 4, generator=_gen(9)),
            "next_obs": coordinate_frames(n, 2)}


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def _metrics(run) -> list[dict[str, str]]:
    with open(run / "metrics.csv") as f:
        return [{k: v for k, v in r.items() if k != "seconds"} for r in csv.DictReader(f)]


def test_shape_dtype_kept_and_shift_zero_is_the_identity():
    batch = transition_batch(8)
    out = augment_batch(batch, 4, "same", _gen(0))
    for key in batch:
        assert out[key].shape == batch[key].shape and out[key].dtype == batch[key].dtype
    assert out["action"] is batch["action"]
    assert augment_batch(batch, 0, "independent", _gen(0)) is batch
    centred = torch.full((8, 2), 4)  # offset = shift: the crop is the original window
    assert torch.equal(shift_images(batch["obs"], centred, 4), batch["obs"])


def test_padding_replicates_the_border():
    frames = coordinate_frames(1)
    out = shift_images(frames, torch.tensor([[0, 8]]), 4)  # content 4 down, 4 left
    assert torch.equal(out[0, :, 0, 0], torch.arange(H).sub(4).clamp(0, H - 1).to(torch.uint8))
    assert torch.equal(out[0, 0, :, 1], torch.arange(H).add(4).clamp(0, H - 1).to(torch.uint8))
    assert torch.equal(out[0, :5, 0, 0], torch.zeros(5, dtype=torch.uint8))  # row 0 repeated


def test_same_gives_both_frames_one_shift():
    batch = transition_batch()
    out = augment_batch(batch, 4, "same", _gen(1))
    dy_dx = read_shift(out["obs"])
    assert torch.equal(dy_dx, read_shift(out["next_obs"]))
    assert dy_dx.abs().max() <= 4 and len(torch.unique(dy_dx, dim=0)) > 10  # rows differ
    assert (out["obs"][..., 2] == 1).all() and (out["next_obs"][..., 2] == 2).all()


def test_independent_shifts_each_frame():
    out = augment_batch(transition_batch(), 4, "independent", _gen(1))
    a, b = read_shift(out["obs"]), read_shift(out["next_obs"])
    assert a.abs().max() <= 4 and b.abs().max() <= 4
    assert (a != b).any(dim=1).float().mean() > 0.5  # P(same) per row is 1/81


def test_sequence_windows_share_one_shift_under_same():
    window = coordinate_frames(6 * 4).view(6, 4, H, H, 3)
    batch = {"obs": window, "action": torch.zeros(6, 3, 4)}
    same = read_shift(augment_batch(batch, 3, "same", _gen(2))["obs"])  # (6, 4, 2)
    assert torch.equal(same, same[:, :1].expand_as(same))
    independent = read_shift(augment_batch(batch, 3, "independent", _gen(2))["obs"])
    assert not torch.equal(independent, independent[:, :1].expand_as(independent))


def test_deterministic_given_the_generator_seed():
    batch = transition_batch()
    a, b, c = (augment_batch(batch, 4, "independent", _gen(s)) for s in (5, 5, 6))
    assert torch.equal(a["obs"], b["obs"]) and torch.equal(a["next_obs"], b["next_obs"])
    assert not torch.equal(a["obs"], c["obs"])


@pytest.mark.parametrize("field, value, match", [
    ("augment_shift", -1, "augment_shift"), ("augment_shift", MAX_SHIFT + 1, "augment_shift"),
    ("augment_pairs", "both", "augment_pairs")])
def test_bad_settings_are_user_errors_before_any_file(tiny_dataset, tmp_path, field, value,
                                                      match):
    cfg = quick_config(**{field: value})
    with pytest.raises(UserError, match=match):
        check_augment(cfg.train)
    with pytest.raises(UserError, match=match):
        train(cfg, tiny_dataset, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_cli_rejects_a_negative_shift(tiny_dataset, tmp_path, capsys):
    code = main(["train", "--data", str(tiny_dataset), "--out", str(tmp_path / "run"),
                 "--set", "train.augment_shift=-2"])
    assert code == 2 and "augment_shift" in capsys.readouterr().err


def test_off_never_touches_the_batch(tiny_dataset, tmp_path, monkeypatch):
    def refuse(*args: object) -> None:
        raise AssertionError("augment_batch called with augmentation off")

    monkeypatch.setattr(loop, "augment_batch", refuse)
    default = train(quick_config(epochs=1), tiny_dataset, tmp_path / "default")
    other_mode = train(quick_config(epochs=1, augment_pairs="independent"), tiny_dataset,
                       tmp_path / "b")
    assert _metrics(default) == _metrics(other_mode)
    a, b = (load_checkpoint(checkpoint_path(r, "last")) for r in (default, other_mode))
    assert state_equal(a["model"], b["model"]) and torch.equal(a["rng"]["torch"],
                                                               b["rng"]["torch"])


def test_on_changes_training_and_is_reproducible(tiny_dataset, tmp_path):
    # one epoch of two steps: the first step's loss already reads the shifted frames
    off = train(quick_config(epochs=1), tiny_dataset, tmp_path / "off")
    on = [train(quick_config(epochs=1, augment_shift=4), tiny_dataset, tmp_path / f"on{i}")
          for i in range(2)]
    assert _metrics(on[0]) == _metrics(on[1])
    assert _metrics(on[0]) != _metrics(off)


@pytest.mark.slow  # fast cover: the mid-epoch resume with augmentation below
def test_resume_with_augmentation_is_exact(tiny_dataset, tmp_path):
    cfg = {"augment_shift": 4, "augment_pairs": "independent"}
    straight = train(quick_config(epochs=2, **cfg), tiny_dataset, tmp_path / "straight")
    split = train(quick_config(epochs=1, **cfg), tiny_dataset, tmp_path / "split")
    train(quick_config(epochs=2, **cfg), tiny_dataset, split, resume=True)
    a, b = (load_checkpoint(checkpoint_path(r, "last")) for r in (straight, split))
    assert (a["step"], b["step"]) == (4, 4) and state_equal(a["model"], b["model"])
    assert _metrics(straight) == _metrics(split)


def test_mid_epoch_resume_with_augmentation_is_exact(tiny_dataset, tmp_path):
    cfg = quick_config("cfm_sigterm_test", epochs=2, max_steps_per_epoch=3, augment_shift=3)
    SigtermAtStep.at = None
    reference = train(cfg, tiny_dataset, tmp_path / "reference")
    SigtermAtStep.at = 4
    try:
        with pytest.raises(SystemExit):
            train(cfg, tiny_dataset, tmp_path / "interrupted")
    finally:
        SigtermAtStep.at = None
    assert load_checkpoint(checkpoint_path(tmp_path / "interrupted", "last"))["step"] == 5
    train(cfg, tiny_dataset, tmp_path / "interrupted", resume=True)
    a, b = (load_checkpoint(checkpoint_path(r, "last"))
            for r in (reference, tmp_path / "interrupted"))
    assert state_equal(a["model"], b["model"])
    assert _metrics(reference) == _metrics(tmp_path / "interrupted")


def test_sequence_method_trains_with_augmentation(tiny_dataset, tmp_path):
    def planet(name: str, **train_fields: object):
        cfg = quick_config("planet", epochs=1, **train_fields)
        cfg.model.sequence_length = 3  # the tiny trajectories have 5 actions
        return train(cfg, tiny_dataset, tmp_path / name)

    off, on_a, on_b = planet("off"), planet("a", augment_shift=4), planet("b", augment_shift=4)
    assert _metrics(on_a) == _metrics(on_b) != _metrics(off)
