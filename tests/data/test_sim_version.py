"""The MuJoCo release is part of a data set's identity: every command that reads a data set or a
run stops (exit 2, one line naming both releases) when it was made under another release, unless
--allow-sim-mismatch turns the error into a warning."""

from __future__ import annotations

import shutil

import pytest

from ropelab.cli import main
from ropelab.config import config_hash
from ropelab.data.layout import MANIFEST, read_manifest
from ropelab.data.sim_version import installed_mujoco
from ropelab.utils.io import read_json, write_json

OTHER = "3.3.0"  # a release the lock does not install
TRAIN = ["--epochs", "1", "--batch-size", "8", "--max-steps-per-epoch", "1",
         "--set", "train.figure_every=0"]


def _retag(record_path, release: str) -> None:
    """Pretend the file was written under MuJoCo `release`."""
    record = read_json(record_path)
    record["versions"]["mujoco"] = release
    if "simulator" in record:
        record["simulator"]["mujoco"] = release
    write_json(record_path, record)


@pytest.fixture
def foreign_data(tiny_dataset, tmp_path):
    data = tmp_path / "foreign"
    shutil.copytree(tiny_dataset, data)
    _retag(data / MANIFEST, OTHER)
    return data


def _errors(capsys) -> str:
    return capsys.readouterr().err


def test_manifest_records_the_simulator(tiny_dataset):
    manifest = read_manifest(tiny_dataset)
    assert manifest["simulator"]["mujoco"] == installed_mujoco()
    assert manifest["simulator"]["sim_config_id"] == config_hash(manifest["config"]["sim"])


def test_train_stops_on_another_release_unless_allowed(foreign_data, tmp_path, capsys, caplog):
    have = installed_mujoco()
    run = tmp_path / "run"
    code = main(["train", "--method", "cfm", "--data", str(foreign_data), "--out", str(run),
                 *TRAIN])
    err = _errors(capsys)
    assert code == 2
    assert f"MuJoCo {OTHER}" in err and f"MuJoCo {have}" in err and "--allow-sim-mismatch" in err
    assert len(err.strip().splitlines()) == 1 and not (run / "checkpoints").exists()

    code = main(["train", "--method", "cfm", "--data", str(foreign_data), "--out", str(run),
                 *TRAIN, "--allow-sim-mismatch"])
    assert code == 0 and f"MuJoCo {OTHER}" in caplog.text and "continuing" in caplog.text
    assert read_json(run / "run.json")["simulator"]["mujoco"] == have


def test_eval_and_plan_check_data_and_run(foreign_data, tiny_dataset, tmp_path, capsys, caplog):
    quick_eval = ["--goals", "0", "--episodes", "1", "--actions", "1", "--workers", "1"]
    code = main(["eval", "--controller", "noop", "--data", str(foreign_data),
                 "--out", str(tmp_path / "res"), *quick_eval])
    assert code == 2 and f"MuJoCo {OTHER}" in _errors(capsys)
    code = main(["eval", "--controller", "noop", "--data", str(foreign_data),
                 "--out", str(tmp_path / "res"), *quick_eval, "--allow-sim-mismatch"])
    assert code == 0 and "continuing" in caplog.text

    run = tmp_path / "run"
    assert main(["train", "--method", "cfm", "--data", str(tiny_dataset), "--out", str(run),
                 *TRAIN]) == 0
    _retag(run / "run.json", OTHER)
    plan = ["plan", "--run", str(run), "--goal", "90", "--actions", "1", "--candidates", "4",
            "--out", str(tmp_path / "plan")]
    assert main(plan) == 2 and f"{run / 'run.json'} was made with MuJoCo {OTHER}" \
        in _errors(capsys)
    assert main([*plan, "--allow-sim-mismatch"]) == 0


def test_verify_prints_the_release(tiny_dataset, foreign_data, capsys):
    assert main(["verify", str(tiny_dataset)]) == 0
    out = capsys.readouterr().out
    assert f"collected with MuJoCo {installed_mujoco()}" in out and "mismatch" not in out
    assert main(["verify", str(foreign_data)]) == 0  # the shards are intact; it says so
    assert f"MuJoCo {OTHER}" in capsys.readouterr().out


def test_collect_resume_refuses_another_release(foreign_data, tiny_flags, capsys):
    code = main(["collect", "--out", str(foreign_data), *tiny_flags, "--resume"])
    assert code == 2 and f"MuJoCo {OTHER}" in _errors(capsys)


def test_study_collect_key_includes_the_release(tmp_path, monkeypatch):
    from ropelab.study import plan, resolve_profile

    cfg = resolve_profile("smoke")
    key = plan.StudyPlan(cfg).data_path("nodr")
    monkeypatch.setattr(plan, "installed_mujoco", lambda: OTHER)
    assert plan.StudyPlan(cfg).data_path("nodr") != key
