"""`ropelab plan`: every promised file, and each bad input as one line with exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ropelab.config import Config, PlanConfig
from ropelab.plan.episode import plan_episode
from ropelab.sim import goal

ACTIONS = 3
CFG = Config(plan=PlanConfig(candidates=8, actions=ACTIONS))


def test_named_goal_writes_every_file(untrained_plan_run, tmp_path):
    out = plan_episode(CFG, untrained_plan_run, "90", "3", tmp_path / "p")
    for name in ("strip.png", "trajectory.gif", "frames.npy", "goal.png", "plan.json",
                 "errors.json", "errors.png"):
        assert (out / name).is_file(), name
    errors = json.loads((out / "errors.json").read_text())["errors"]
    assert len(errors) == ACTIONS + 1 and all(e > 0 for e in errors)
    with Image.open(out / "trajectory.gif") as gif:
        assert gif.n_frames == ACTIONS + 1 and gif.size == (256, 256)
    with Image.open(out / "strip.png") as im:
        assert im.size[1] == 128 and im.size[0] > (ACTIONS + 2) * 128  # frames + goal
    plan = json.loads((out / "plan.json").read_text())
    assert len(plan["actions"]) == ACTIONS and plan["method"] == "ours"
    assert np.load(out / "frames.npy").shape == (ACTIONS + 1, 64, 64, 3)


def test_png_goal_and_dataset_start(untrained_plan_run, tiny_dataset, tmp_path):
    png = tmp_path / "goal.png"
    Image.fromarray(goal("45").image).save(png)
    out = plan_episode(CFG, untrained_plan_run, str(png), f"{tiny_dataset}:1", tmp_path / "p")
    assert (out / "strip.png").is_file() and (out / "trajectory.gif").is_file()
    assert not (out / "errors.json").exists()  # a PNG goal has no known state
    frames = np.load(out / "frames.npy")
    from ropelab.data.readers import open_dataset

    np.testing.assert_array_equal(frames[0], open_dataset(tiny_dataset).split("test").obs(1, 0)[0])


def assert_one_line(returncode: int, stderr: str, *words: str) -> None:
    assert returncode == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    for w in words:
        assert w in lines[0], lines[0]


@pytest.fixture(scope="module")
def bad_pngs(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("pngs")
    big = d / "big.png"
    Image.fromarray(np.zeros((128, 128, 3), np.uint8)).save(big)
    rgba = d / "rgba.png"
    Image.fromarray(np.zeros((64, 64, 4), np.uint8), "RGBA").save(rgba)
    return {"big": big, "rgba": rgba}


def test_plan_of_a_run_without_checkpoint_exits_2(cli, tmp_path):
    (tmp_path / "empty").mkdir()
    code, _, err = cli("plan", "--run", str(tmp_path / "empty"), "--goal", "90",
                       "--out", str(tmp_path / "out"))
    assert_one_line(code, err, "no checkpoint")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", ["missing_run", "big_png", "rgba_png", "unknown_goal",
                                  "missing_png", "bad_start", "bad_start_index"])
def test_plan_bad_input(case, untrained_plan_run, bad_pngs, tiny_dataset, tmp_path, capsys):
    """The CLI's own main() (what `python -m ropelab` runs), in-process to save start-up."""
    from ropelab.cli import main

    run, goal_arg, start = str(untrained_plan_run), "90", "0"
    if case == "missing_run":
        run, words = str(tmp_path / "nope"), ("no checkpoint",)
    elif case == "big_png":
        goal_arg, words = str(bad_pngs["big"]), ("128x128", "64x64 RGB")
    elif case == "rgba_png":
        goal_arg, words = str(bad_pngs["rgba"]), ("RGBA",)
    elif case == "unknown_goal":
        goal_arg, words = "30", ("unknown goal",)
    elif case == "missing_png":
        goal_arg, words = str(tmp_path / "no.png"), ("not found",)
    elif case == "bad_start":
        start, words = "abc", ("--start",)
    else:
        start, words = f"{tiny_dataset}:99", ("INDEX",)
    code = main(["plan", "--run", run, "--goal", goal_arg, "--start", start,
                 "--out", str(tmp_path / "out"), "--actions", "1"])
    assert_one_line(code, capsys.readouterr().err, *words)
    assert not (tmp_path / "out").exists()  # nothing half-written
