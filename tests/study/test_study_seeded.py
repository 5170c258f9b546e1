"""A seeded smoke study: two training seeds of one method against noop and the oracle, a
plan-only variant, the diagnostics and the latent oracle; the seeded tables of its report."""

import json

import pytest

from study_helpers import smoke_study

# Two training seeds of one method against noop and the oracle: the seeded tables.
SEEDED = ["study.methods=[cfm]", "study.controllers=[noop,oracle]", "study.dr=false",
          "study.seeds=[0,1]", "eval.goals=[90,random]", "eval.workers=1", "data.workers=1",
          "eval.episodes=2", "eval.oracle_episodes=1",  # the oracle on a sub-list
          'study.variants={"cfm cem h2": [model.method=cfm, plan.horizon=2, plan.optimizer=cem,'
          ' plan.cem_elites=2]}', "study.single_seed_methods=[cfm cem h2]",
          "study.diagnostics=true",
          "study.latent_oracle=true"]  # seeded rows that ran only the oracle's episodes


@pytest.fixture(scope="module")
def seeded_study(tmp_path_factory):
    return smoke_study(tmp_path_factory, "seeded", SEEDED)


def test_each_seed_is_a_stage_and_a_run(seeded_study):
    stages = json.loads((seeded_study / "stages.json").read_text())
    assert {"train/cfm/nodr", "train/cfm/nodr/seed1", "eval/cfm/nodr",
            "eval/cfm/nodr/seed1"} <= set(stages)
    seeds = sorted(json.loads((run / "run.json").read_text())["seeds"]["train"]
                   for run in (seeded_study / "runs").glob("cfm*"))
    assert seeds == [0, 1]


def test_a_plan_only_variant_reuses_the_run_and_gets_a_row(seeded_study):
    stages = json.loads((seeded_study / "stages.json").read_text())
    assert "eval/cfm cem h2/nodr" in stages and "eval/cfm cem h2/nodr/seed1" not in stages
    assert "train/cfm cem h2/nodr" not in stages  # the same run as train/cfm/nodr
    assert len(list((seeded_study / "runs").glob("cfm*"))) == 2  # seeds 0 and 1 only
    md = (seeded_study / "report.md").read_text()
    assert "| cfm cem h2 | " in md and "| G | " in md
    assert "variant: model.method=cfm, plan.horizon=2, plan.optimizer=cem" in md
    assert "| cfm cem h2 − cfm | " in md  # the variant against its own method


def test_seeded_report_has_nested_intervals_and_gap_closure(seeded_study):
    md = (seeded_study / "report.md").read_text()
    # the smoke profile shortens every method's sequence_length: the row says so
    assert "`cfm`: 2 training seeds (0, 1); settings: sequence_length=3" in md
    assert "two-level bootstrap over training seeds and start states" in md
    assert "Per-seed means of the final error over the episodes each row ran (m): `cfm` " in md
    assert "| cfm latent_oracle | " in md and "`cfm latent_oracle` " in md
    assert "Gap closure G = (noop − row) / (noop − oracle)" in md
    assert "| G | 90° | 0° | 135° | 45° | random | all |" in md and "| cfm − noop |" in md
    assert "| cfm − oracle |" in md
    # the oracle ran the first episode of each goal: G and "− oracle" use those, the rest all
    assert "`oracle`: the first 1 episodes of each goal (`eval.oracle_episodes`)" in md
    assert ("numerator and denominator alike (episodes and distinct start states: 90° 1 from "
            "1 start, random 1 from 1 start, all 2 from 1 start)") in md
    # G beside the absolute measures; the references get none of their own
    assert "| row | G (all) | success < 10 mm | success < 40 mm | chamfer (mm) | " in md
    assert "| noop | reference | " in md and "| oracle | reference | " in md
    assert "episodes per goal: 90° 2, random 2" in md
    assert "Seconds per 2-action episode" in md and "`cfm cem h2` 0." in md
    assert "Where the final ropes point" in md and "| row | 90° goal |" in md
    assert "Planning trace, actions 1–5" in md and "| cfm | 0." in md
    assert "Representation diagnostics (no planner" in md and "| method | random pairs ρ" in md
    lines = md.splitlines()
    header = next(i for i, line in enumerate(lines)
                  if line.startswith("| method | random pairs ρ"))
    assert lines[header].endswith(
        "| goal ρ | angle ρ | ⊥ rank | ⊥ rank, true | 15° / ⊥ | 15° / ⊥, true | rank ρ | "
        "rank ρ, true dyn. | regret | regret, true dyn. | rank ρ, anchored | regret, anchored |")
    cfm_row = lines[header + 2].split("|")
    assert cfm_row[1].strip() == "cfm" and all(float(c) >= -1 for c in cfm_row[-13:-3])
    assert [c.strip() for c in cfm_row[-3:-1]] == ["–", "–"]  # no descriptor head to anchor
    # the plan-only variant reuses cfm's seed-0 run, and so its diagnostics
    runs = [p for p in (seeded_study / "diagnostics" / "nodr").iterdir() if p.name != "ranking"]
    assert len(runs) == 2
    # one action-ranking simulation for the condition, shared by its runs
    assert len(list((seeded_study / "diagnostics" / "nodr" / "ranking").glob("*.npz"))) == 1
    # at the sizes of the study config (the smoke profile's: its test split's 4 states)
    for run in runs:
        ranking = json.loads((run / "diagnostics.json").read_text())["action_ranking"]
        assert (ranking["states"], ranking["candidates"]) == (4, 4)
