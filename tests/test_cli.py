"""The CLI: every verb has --help; bad usage is one stderr line and exit code 2."""

import subprocess
import sys
from typing import get_type_hints

import pytest

from ropelab.cli import CONFIG_FLAGS, DISPATCH, build_parser, config_from_args
from ropelab.config import Config, field_docs

VERBS = ["collect", "verify", "show", "doctor", "train", "eval", "diagnose", "plan", "reproduce",
         "report"]


def test_every_design_verb_is_dispatched():
    assert sorted(DISPATCH) == sorted(VERBS)


@pytest.mark.parametrize("verb", VERBS)
def test_help(verb, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args([verb, "--help"])
    assert e.value.code == 0
    assert "usage: ropelab " + verb in capsys.readouterr().out


@pytest.mark.parametrize("args", [
    ["collect", "--out", "x", "--trajectories", "0"],
    ["collect", "--out", "x", "--length", "-3"],
    ["nosuchverb"],
    ["train", "--data", "d"],
])
def test_bad_usage_is_one_line_exit_2(cli, args):
    code, _, err = cli(*args)
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err


def test_python_m_ropelab_exits_with_the_code_of_main(tmp_path):
    """The one launch of a fresh `python -m ropelab` the CLI tests need (the others call
    `main` in-process): bad usage (argparse) and a user error (a verb's UserError) each end
    the real process with exit code 2 and one stderr line, no traceback."""
    for args, words in ((["nosuchverb"], "invalid choice"),
                        (["report", str(tmp_path)], "not a study directory")):
        r = subprocess.run([sys.executable, "-m", "ropelab", *args], capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert words in r.stderr and "Traceback" not in r.stderr


def test_flags_override_set_override_config():
    args = build_parser().parse_args(["train", "--data", "d", "--out", "o", "--config", "smoke",
                                      "--set", "train.epochs=7", "--set", "train.lr=0.5",
                                      "--lr", "0.25"])
    cfg = config_from_args(args)
    assert cfg.train.epochs == 7  # --set beats the profile
    assert cfg.train.lr == 0.25  # the flag beats --set (a parsed literal, not a computed float)
    assert cfg.train.batch_size == 8  # from the smoke profile


def test_bad_config_file_is_user_error(cli, tmp_path):
    code, _, err = cli("train", "--data", "d", "--out", str(tmp_path / "o"), "--config",
                       str(tmp_path / "missing.yaml"))
    assert code == 2 and "config file not found" in err


def test_config_flags_take_their_help_from_the_config_fields(capsys):
    sections = get_type_hints(Config)
    for verb, flags in CONFIG_FLAGS.items():
        for flag, key, _ in flags:
            section, name = key.split(".")
            assert field_docs(sections[section]).get(name), f"{key} has no comment to show"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--help"])
    out = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert "--epochs EPOCHS train.epochs: passes over the training split (paper: 30)" in out


def test_cli_controller_choices_are_the_registry():
    from ropelab.cli import build_parser
    from ropelab.plan.controllers import CONTROLLERS

    eval_parser = build_parser()._subparsers._group_actions[0].choices["eval"]
    action = next(a for a in eval_parser._actions if a.dest == "controller")
    assert list(action.choices) == CONTROLLERS.names()
