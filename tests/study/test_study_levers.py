"""The levers of the planning profile in a smoke study (branches, planner-collected data,
latent and image-cost oracles), and the study plan's rows and bad variants."""

import json

import pytest

from study_helpers import smoke_study

# The levers of the planning profile on the smoke budget: every trained row's latent oracle,
# an image-cost oracle, a row on same-state branches and one on planner-collected data.
LEVERS = ["study.methods=[cfm]", "study.controllers=[noop,oracle,oracle_sw]", "study.dr=false",
          "eval.goals=[90,random]", "eval.workers=1", "data.workers=1",
          "study.latent_oracle=true",
          'study.variants={"cfm br": [model.method=cfm, data.trajectories=3, data.branches=2,'
          ' model.branch_negatives=true], "cfm dagger": [model.method=cfm,'
          ' data.planner=@cfm, data.planner_trajectories=3]}']


def test_a_study_with_branches_planner_data_and_latent_oracles(tmp_path_factory):
    study = smoke_study(tmp_path_factory, "levers", LEVERS)
    stages = json.loads((study / "stages.json").read_text())
    assert {"collect/cfm br/nodr", "collect/cfm dagger/nodr", "eval/cfm latent_oracle/nodr",
            "eval/cfm br latent_oracle/nodr", "eval/oracle_sw/nodr"} <= set(stages)
    # the rows' own data sets: branches, and planner shards after cfm's run (its planner)
    data = {n: study / stages[n]["path"] for n in ("collect/nodr", "collect/cfm br/nodr",
                                                  "collect/cfm dagger/nodr")}
    assert len(set(data.values())) == 3
    manifest = json.loads((data["collect/cfm dagger/nodr"] / "manifest.json").read_text())
    assert manifest["config"]["planner"]["method"] == "cfm"
    # every row ran the condition's episodes
    digests = {json.loads(p.read_text())["episodes_digest"]
               for p in (study / "results" / "nodr").glob("*/results.json")}
    assert len(digests) == 1
    md = (study / "report.md").read_text()
    assert "| cfm − cfm latent_oracle |" in md and "| oracle_sw |" in md
    assert "| cfm br |" in md and "| cfm dagger |" in md


def test_a_variant_with_its_own_cost_gets_a_latent_oracle_a_search_option_does_not():
    """plan.anchor_cost changes the distance the latent oracle scores with, so such a
    variant has its own latent oracle row; plan.noop_candidate only changes the search, so
    that variant's latent oracle would repeat the row it varies."""
    from ropelab.study import StudyPlan, resolve_profile

    rows = StudyPlan(resolve_profile("planning")).latent_oracle_rows()
    assert rows["ours change anchored latent_oracle"] == "ours change anchored"
    assert "ours swd latent_oracle" in rows and "ours latent_oracle" in rows
    assert "ours swd noop latent_oracle" not in rows


@pytest.mark.parametrize("variants, message", [
    ('{"x": [plan.horizon=2]}', "model.method=NAME"),
    ('{"cfm": [model.method=cfm]}', "already a method"),
    ('{"x": [model.method=nope]}', "unknown method"),
])
def test_bad_variants_are_one_clear_error(tmp_path, variants, message):
    from ropelab.study import StudyPlan, resolve_profile
    from ropelab.utils.errors import UserError

    cfg = resolve_profile("smoke", ["study.methods=[cfm]", f"study.variants={variants}"])
    with pytest.raises(UserError, match=message):
        StudyPlan(cfg).stages
