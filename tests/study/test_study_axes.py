"""The benchmark's plan axes: study.conditions (hard: collected and evaluated at
randomization.level hard, picks on the rope's segmentation) and study.goal_sets (every row
again toward the shapes, on an episode list of its own), and that the profiles that do not
opt in plan exactly the stages they planned before the axes existed."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from ropelab.data.readers import open_dataset
from ropelab.data.splits import held_out_split
from ropelab.eval import ranking
from ropelab.eval.stats import NestedSummary
from ropelab.report import write_report
from ropelab.report.benchmark import Cell, benchmark_table
from ropelab.sim.world import RopeWorld
from ropelab.study import StudyPlan
from ropelab.study.run import resolve_profile
from ropelab.task import GOAL_SETS
from ropelab.utils.errors import UserError

from study_helpers import smoke_study

# sha256 of the (name, path, episodes) of every stage, and of every confirmation stage, with
# the MuJoCo release in the data keys pinned to FIXED_MUJOCO, as the plan gave them before the
# axes existed. planning's confirmation now also reruns its matched oracle (that normalises
# its K = 100 rows' G), so only its selection stages are pinned.
GOLDEN = {"smoke": ("663f3312a541", "abd3cfaf355f"), "demo": ("2169031c7a46", "fd7ac15c1158"),
          "planning": ("53b90fa15258", None)}
FIXED_MUJOCO = "mujoco-pinned-for-the-digest"
SHAPES = GOAL_SETS["shapes"]
# a tiny hard study toward the named goals and the shapes: noop and the oracle for G
HARD = ["study.methods=[cfm]", "study.controllers=[noop,oracle]", "study.conditions=[hard]",
        "study.goal_sets=[named,shapes]", "eval.goals=[90,random]", "eval.workers=1",
        "data.workers=1", "study.benchmark_reference=noop"]


def stage_digest(stages: list) -> str:
    listed = [(s.name, s.path, s.episodes) for s in stages]
    return hashlib.sha256(json.dumps(listed).encode()).hexdigest()[:12]


@pytest.fixture
def pinned_mujoco(monkeypatch):
    monkeypatch.setattr("ropelab.study.plan.installed_mujoco", lambda: FIXED_MUJOCO)


@pytest.mark.parametrize("profile", sorted(GOLDEN))
def test_profiles_that_do_not_opt_in_plan_the_stages_they_planned(profile, pinned_mujoco):
    # planning opts in to the shapes: its stages toward the named goals are the old ones
    plan = StudyPlan(resolve_profile(profile, ["study.goal_sets=[named]"]))
    selection, confirmation = GOLDEN[profile]
    assert stage_digest(plan.stages) == selection
    if confirmation is not None:
        assert stage_digest(plan.confirm_stages) == confirmation


def test_explicit_default_axes_plan_the_default_stages(pinned_mujoco):
    plain = StudyPlan(resolve_profile("quick"))
    spelled = StudyPlan(resolve_profile("quick", ["study.conditions=[nodr,dr]",
                                                  "study.goal_sets=[named]"]))
    assert stage_digest(spelled.stages + spelled.confirm_stages) == stage_digest(
        plain.stages + plain.confirm_stages)


def test_planning_opts_in_to_the_shapes():
    plan = StudyPlan(resolve_profile("planning"))
    assert plan.goal_sets == ("named", "shapes")
    assert any(s.table == "nodr-shapes" for s in plan.stages)


def test_hard_collects_and_evaluates_at_level_hard_and_leaves_nodr_alone():
    base = StudyPlan(resolve_profile("smoke", ["study.dr=false"]))
    plan = StudyPlan(resolve_profile("smoke", ["study.conditions=[nodr,hard]"]))
    nodr = [(s.name, s.path) for s in plan.stages if s.condition == "nodr"]
    assert nodr == [(s.name, s.path) for s in base.stages]
    hard = [s for s in plan.stages if s.condition == "hard"]
    assert {s.kind for s in hard} >= {"collect", "train", "eval"}
    for s in hard:
        dr = s.cfg.data.dr if s.kind in ("collect", "train") else s.cfg.eval.dr
        assert s.cfg.randomization.applied(dr).level == "hard", s.name
        assert s.path.startswith(("data/hard-", "runs/", "results/hard/"))
    assert all("-hard-" in s.path for s in hard if s.kind == "train")


def test_the_goal_set_axis_evaluates_every_row_on_a_shapes_list_of_its_own():
    plan = StudyPlan(resolve_profile("smoke", ["study.dr=false",
                                               "study.goal_sets=[named,shapes]"]))
    named = [s for s in plan.stages if s.kind == "eval" and s.goal_set == "named"]
    shapes = [s for s in plan.stages if s.kind == "eval" and s.goal_set == "shapes"]
    assert [s.label for s in shapes] == [s.label for s in named]
    assert [s.run for s in shapes] == [s.run for s in named]  # the same runs, no training
    assert all(s.cfg.eval.goals == SHAPES and s.path.startswith("results/nodr-shapes/")
               for s in shapes)
    assert shapes[0].label == "noop" and shapes[0].episodes == ""
    assert {s.episodes for s in shapes[1:]} == {f"{shapes[0].path}/episodes.json"}
    assert [s.path for s in plan.confirm_stages if s.kind == "episodes"][1].startswith(
        "results/nodr-shapes-confirm/episodes-")


@pytest.mark.parametrize("bad, message", [("study.conditions=[nodr,fog]", "study.conditions"),
                                          ("study.goal_sets=[letters]", "study.goal_sets")])
def test_a_bad_axis_value_is_one_clear_error(bad, message):
    with pytest.raises(UserError, match=message):
        resolve_profile("smoke", [bad])


@pytest.fixture(scope="module")
def hard_study(tmp_path_factory):
    return smoke_study(tmp_path_factory, "hard_study", HARD)


def test_a_hard_study_runs_toward_the_shapes_and_reports_both_tables(hard_study):
    results = [json.loads(p.read_text())
               for p in sorted(hard_study.glob("results/hard-shapes/*/results.json"))]
    assert {r["label"] for r in results} == {"noop", "oracle", "cfm"}
    for r in results:
        assert r["dr"]["episodes_level"] == "hard"
        if r["kind"] == "model":  # trained on the hard condition's data set
            assert r["dr"]["model_trained_level"] == "hard"
        assert {e["goal"] for e in r["episodes"]} == set(SHAPES)
    report = write_report(hard_study).read_text()
    assert "## Condition hard, shapes goals" in report
    assert "hard named: G" in report and "hard shapes: G" in report
    assert "segmentation of the rope" in report  # the pick assumption is stated
    # every row against the reference row, paired on the same episodes, and its training time
    lines = report.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("| row | hard named"))
    assert "hard named: − noop (m)" in lines[at] and lines[at].endswith("training (min) |")
    cells = [c.strip() for c in next(line for line in lines[at:] if line.startswith("| cfm |"))
             .strip("|").split("|")]
    errors = {}
    for r in results:  # hard shapes: cfm's and noop's final errors on the same episodes
        errors[r["label"]] = {e["id"]: e["final_error"] for e in r["episodes"]}
    mean = np.mean([errors["cfm"][i] - errors["noop"][i] for i in errors["cfm"]])
    assert cells[8].split(" ±")[0] == f"{mean:.2f}"  # hard shapes: cfm − noop
    seconds = json.loads((hard_study / "stages.json").read_text())["train/cfm/hard"]["seconds"]
    assert cells[-1] == f"{seconds / 60:.1f}"


def test_a_benchmark_reference_that_is_no_row_is_one_clear_error():
    with pytest.raises(UserError, match="study.benchmark_reference: 'ourz'"):
        StudyPlan(resolve_profile("smoke", ["study.benchmark_reference=ourz"])).stages


def test_ranking_under_hard_picks_on_the_segmentation(hard_study):
    dataset = open_dataset(next(hard_study.glob("data/hard-*")))
    rs = ranking.ranking_set(dataset, 2, 6, seed=0)
    test = dataset.split(held_out_split(dataset.manifest))
    world = RopeWorld(dataset.sim)
    try:
        for m, (traj, t, *_) in enumerate(ranking._draw(test, 2, 0)):
            world.apply_dr(test.dr(traj))
            world.set_state(test.states(traj, t)[0])
            mask = world.pick_mask()
            assert mask is not None  # hard: the segmentation, not the threshold
            size = mask.shape[0]
            cols = np.clip(((rs.actions[m, :, 0] + 1) * size / 2).astype(int), 0, size - 1)
            rows = np.clip(((rs.actions[m, :, 1] + 1) * size / 2).astype(int), 0, size - 1)
            assert mask[rows, cols].all()
    finally:
        world.close()


def _summary(mean: float, starts: int) -> NestedSummary:
    return NestedSummary(mean, mean - 0.1, mean + 0.1, 1, starts, (mean,), n_clusters=starts)


def test_the_benchmark_table_has_four_column_groups_and_a_flattery_footnote():
    columns = ["clean named", "clean shapes", "hard named", "hard shapes"]
    cell = Cell(_summary(0.5, 10), False, (_summary(20.0, 10), _summary(60.0, 10)), 10)
    chosen = Cell(_summary(0.7, 5), False, (_summary(30.0, 5), _summary(70.0, 5)), 5)
    table, notes = benchmark_table(columns, [{"ours": chosen}] * 4, [{"ours": cell}] * 4,
                                   ["ours"])
    head, _, row = table.splitlines()[:3]
    assert [h.strip() for h in head.strip("|").split("|")][1:] == [
        f"{c}: {part}" for c in columns for part in ("G", "success", "starts")]
    assert row.count("0.50 ± 0.10") == 4 and row.count("20 / 60 %") == 4
    assert notes == ["`ours`: " + ", ".join(f"{c} +0.20" for c in columns)]
