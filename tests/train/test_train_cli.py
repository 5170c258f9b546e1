"""Bad input to `ropelab train`: one clear stderr line and exit code 2, nothing trained."""

from __future__ import annotations

import pytest

from ropelab.cli import main
from ropelab.config import Config, DataConfig, SimConfig
from ropelab.data.collect import collect

QUICK = ["--epochs", "1", "--batch-size", "20", "--max-steps-per-epoch", "1",
         "--set", "train.figure_every=0"]


def _train(capsys, *args: str) -> tuple[int, str]:
    code = main(["train", *args])
    return code, capsys.readouterr().err


def test_wrong_data_path_exits_2(tmp_path, capsys):
    code, err = _train(capsys, "--method", "cfm", "--data", str(tmp_path / "missing"),
                       "--out", str(tmp_path / "run"))
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "not a ropelab data set" in err and "Traceback" not in err
    assert not (tmp_path / "run").exists()


def test_unknown_method(tiny_dataset, tmp_path, capsys):
    code, err = _train(capsys, "--method", "nope", "--data", str(tiny_dataset),
                       "--out", str(tmp_path / "run"), *QUICK)
    assert code == 2 and "unknown method 'nope'" in err and "cfm" in err


def test_images_of_another_size(tmp_path, capsys):
    small = Config(sim=SimConfig(image_size=32), data=DataConfig(
        trajectories=1, length=1, test_trajectories=1, workers=1))
    data = collect(small, tmp_path / "small")
    code, err = _train(capsys, "--method", "cfm", "--data", str(data),
                       "--out", str(tmp_path / "run"), *QUICK)
    assert code == 2 and "32x32" in err


@pytest.mark.parametrize("change, message", [
    (["--method", "ours"], "is a 'cfm' run"),
    (["--method", "cfm", "--lr", "0.01"], "train.lr=0.01"),
])
def test_resume_mismatch_and_existing_run(tiny_dataset, tmp_path, capsys, change, message):
    run = tmp_path / "run"
    assert _train(capsys, "--method", "cfm", "--data", str(tiny_dataset), "--out", str(run),
                  *QUICK)[0] == 0
    before = (run / "checkpoints" / "last.pt").read_bytes()
    code, err = _train(capsys, "--method", "cfm", "--data", str(tiny_dataset),
                       "--out", str(run), *QUICK)
    assert code == 2 and "--resume" in err  # no overwrite without --resume
    code, err = _train(capsys, *change, "--data", str(tiny_dataset), "--out", str(run),
                       *QUICK, "--epochs", "2", "--resume")
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert (run / "checkpoints" / "last.pt").read_bytes() == before


def test_resume_without_a_run(tiny_dataset, tmp_path, capsys):
    code, err = _train(capsys, "--method", "cfm", "--data", str(tiny_dataset),
                       "--out", str(tmp_path / "empty"), *QUICK, "--resume")
    assert code == 2 and "no checkpoints/last.pt" in err
