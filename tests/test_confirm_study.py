"""`ropelab reproduce --confirm`: the confirmation draw reruns the chosen rows on episodes of
their own, with the study's trained runs (no training again), into results/CONDITION-confirm/."""

import json
import subprocess
import sys

import pytest

from ropelab.config import apply_overrides, load_profile
from ropelab.stages import run_reproduce as reproduce
from ropelab.study import StudyPlan
from ropelab.utils.errors import UserError

# The smallest real study (test_study.py's), with a val split and a confirm split of one start
# per episode: 2 goals x 1 episode
TINY = ["study.methods=[cfm]", "study.controllers=[noop]", "study.dr=false",
        "eval.goals=[90,random]", "eval.workers=1", "data.workers=1",
        "data.val_trajectories=2", "data.confirm_trajectories=2"]


@pytest.fixture(scope="module")
def confirmed(tmp_path_factory):
    """(study dir, stages.json before --confirm, the run's checkpoint mtime before)."""
    out = tmp_path_factory.mktemp("confirm_study")
    reproduce("smoke", out, TINY)
    before = json.loads((out / "stages.json").read_text())
    best = next((out / "runs").glob("cfm-nodr-*/checkpoints/best.pt"))
    mtime = best.stat().st_mtime_ns
    reproduce("smoke", out, TINY, confirm=True)
    return out, before, best, mtime


def test_confirm_evaluates_on_the_same_runs_without_training(confirmed):
    out, before, best, mtime = confirmed
    after = json.loads((out / "stages.json").read_text())
    assert {k: after[k] for k in before} == before  # nothing of the selection ran again
    assert set(after) - set(before) == {"confirm/episodes/nodr", "confirm/eval/noop/nodr",
                                        "confirm/eval/cfm/nodr"}
    assert best.stat().st_mtime_ns == mtime
    selection = json.loads((out / before["eval/cfm/nodr"]["path"] / "results.json").read_text())
    confirm_dir = out / after["confirm/eval/cfm/nodr"]["path"]
    assert confirm_dir.parent.name == "nodr-confirm"
    result = json.loads((confirm_dir / "results.json").read_text())
    assert result["run"] == selection["run"]
    assert result["episodes_meta"]["draw"] == "confirmation"
    assert "draw" not in selection["episodes_meta"]  # a selection result reads as before
    assert result["config"]["eval"]["seed"] == 1
    assert result["episodes_digest"] != selection["episodes_digest"]
    episodes = json.loads((confirm_dir / "episodes.json").read_text())["episodes"]
    starts = [e["start_trajectory"] for e in episodes]
    assert len(starts) == len(set(starts)) == 2
    noop = json.loads((out / after["confirm/eval/noop/nodr"]["path"] / "results.json")
                      .read_text())
    assert noop["episodes_digest"] == result["episodes_digest"]  # paired on one list


def test_the_report_sets_the_confirmation_beside_the_selection(confirmed):
    report = (confirmed[0] / "report.md").read_text()
    section = report.split("## Confirmation: clean named", 1)[1].split("\n## ", 1)[0]
    # starts, selection / confirmation: both goals share one start, against one each
    assert next(line for line in section.splitlines() if line.startswith("| cfm |")
                ).endswith("| 1 / 2 |")
    assert "Paired differences" in section and "cfm − noop" in section  # on its episodes


def test_confirm_again_skips_everything(confirmed):
    out = confirmed[0]
    before = json.loads((out / "stages.json").read_text())
    reproduce("smoke", out, TINY, confirm=True)
    assert json.loads((out / "stages.json").read_text()) == before


def test_confirm_rows_are_checked_and_noop_oracle_always_confirmed():
    cfg = apply_overrides(load_profile("smoke"), ["study.dr=false",
                                                  "study.confirm_rows=[ours]"])
    plan = StudyPlan(cfg)
    assert plan.confirm_labels() == ["noop", "oracle", "ours"]
    assert [s.name for s in plan.confirm_stages] == [
        "confirm/episodes/nodr", "confirm/eval/noop/nodr", "confirm/eval/oracle/nodr",
        "confirm/eval/ours/nodr"]
    assert all(s.cfg.eval.seed == 1 for s in plan.confirm_stages)
    bad = StudyPlan(apply_overrides(cfg, ["study.confirm_rows=[nope]"]))
    with pytest.raises(UserError, match="study.confirm_rows"):
        bad.confirm_stages


def test_reproduce_help_names_confirm():
    r = subprocess.run([sys.executable, "-m", "ropelab", "reproduce", "--help"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "--confirm" in r.stdout and "confirm split" in r.stdout


def test_confirm_without_a_confirm_split_fails_before_any_stage(tmp_path):
    with pytest.raises(UserError, match="data.confirm_trajectories >= 2"):
        reproduce("smoke", tmp_path / "study", TINY[:-1], confirm=True)
    assert not (tmp_path / "study" / "stages.json").exists()
