"""`ropelab eval` bad input: one stderr line, exit code 2, nothing written."""

from __future__ import annotations

import shutil

import pytest

from ropelab.utils.io import read_json, write_json


@pytest.fixture(scope="module")
def no_test_split(tmp_path_factory, tiny_dataset):
    """A copy of the tiny data set whose manifest has no test split."""
    d = tmp_path_factory.mktemp("nosplit") / "data"
    shutil.copytree(tiny_dataset, d, ignore=shutil.ignore_patterns("test"))
    manifest = read_json(d / "manifest.json")
    manifest["splits"].pop("test")
    write_json(d / "manifest.json", manifest)
    return d


def check(code: int, err: str, *words: str) -> None:
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1, err
    assert all(w in lines[0] for w in words), lines[0]


def test_unknown_goal_exits_2(cli, tiny_dataset, tmp_path):
    code, _, err = cli("eval", "--controller", "random", "--data", str(tiny_dataset),
                       "--goals", "90,30", "--out", str(tmp_path / "out"))
    check(code, err, "unknown goal", "'30'")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", ["no_checkpoint", "no_test_split", "missing_episodes_file",
                                  "not_a_dataset"])
def test_eval_bad_input(case, tiny_dataset, no_test_split, tmp_path, capsys):
    from ropelab.cli import main

    args = ["eval", "--controller", "random", "--data", str(tiny_dataset), "--episodes", "1",
            "--out", str(tmp_path / "out")]
    if case == "no_checkpoint":
        (tmp_path / "run").mkdir()
        args[1:3] = ["--run", str(tmp_path / "run")]
        words = ("no checkpoint",)
    elif case == "no_test_split":
        args[4] = str(no_test_split)
        words = ("no test split",)
    elif case == "missing_episodes_file":
        args += ["--episodes-file", str(tmp_path / "missing.json")]
        words = ("episodes file not found",)
    else:
        args[4] = str(tmp_path)
        words = ("not a ropelab data set",)
    check(main(args), capsys.readouterr().err, *words)
    assert not (tmp_path / "out").exists()
