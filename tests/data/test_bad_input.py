"""Bad input through the CLI: exit code 2, one stderr line, nothing (half) written."""

from __future__ import annotations

import shutil

import pytest

from ropelab.cli import main


def run_cli(args, capsys) -> tuple[int, list[str]]:
    try:
        code = main([str(a) for a in args])
    except SystemExit as e:  # argparse usage errors
        code = e.code
    return code, capsys.readouterr().err.strip().splitlines()


def snapshot(root):
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file()}


@pytest.mark.parametrize("args, says", [
    (["--trajectories", "0"], "must be positive"),
    (["--length", "-2"], "must be positive"),
    (["--set", "data.shard_trajectories=0"], "data.shard_trajectories must be positive"),
    (["--set", "data.length=0"], "data.length must be positive"),
])
def test_non_positive_counts(args, says, tmp_path, capsys):
    out = tmp_path / "out"
    code, err = run_cli(["collect", "--out", out, *args], capsys)
    assert code == 2 and len(err) == 1 and says in err[0], err
    assert not out.exists()


def test_unwritable_directory(tmp_path, capsys, tiny_flags):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = blocker / "data"
    code, err = run_cli(["collect", "--out", out, *tiny_flags], capsys)
    assert code == 2 and len(err) == 1 and "cannot write" in err[0], err
    assert blocker.read_text() == "x"


def test_non_empty_directory_without_resume(tmp_path, capsys, tiny_flags):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, err = run_cli(["collect", "--out", out, *tiny_flags], capsys)
    assert code == 2 and len(err) == 1 and "not empty" in err[0] and "--resume" in err[0]
    assert snapshot(out) == {"notes.txt": b"mine"}


def test_resume_of_a_foreign_directory(tmp_path, capsys, tiny_flags):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    code, err = run_cli(["collect", "--out", out, *tiny_flags, "--resume"], capsys)
    assert code == 2 and len(err) == 1 and "not a ropelab data set" in err[0]
    assert snapshot(out) == {"notes.txt": b"mine"}


def test_resume_with_a_different_config(tiny_dataset, tmp_path, capsys, tiny_flags):
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    before = snapshot(copy)
    code, err = run_cli(["collect", "--out", copy, *tiny_flags, "--length", "7", "--resume"],
                        capsys)
    assert code == 2 and len(err) == 1 and "different config" in err[0], err
    assert "data.length: 5 -> 7" in err[0]
    assert snapshot(copy) == before


def test_verify_and_show_of_a_directory_that_is_not_a_data_set(tmp_path, capsys, shard_files):
    for verb in (["verify", tmp_path], ["show", tmp_path, "--out", tmp_path / "x.png"]):
        code, err = run_cli(verb, capsys)
        assert code == 2 and len(err) == 1 and str(tmp_path) in err[0], err
        assert "not a ropelab data set" in err[0]
    assert not (tmp_path / "x.png").exists()
    assert shard_files(tmp_path) == {}
