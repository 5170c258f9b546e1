"""`ropelab reproduce` end to end on a toy budget, its resumption, and `ropelab report`."""

import json
import subprocess
import sys

import pytest

from ropelab.stages import run_reproduce as reproduce
from ropelab.report import markdown_to_html
from ropelab.report.loaders import Evaluations as Row
from ropelab.report.paper import TABLES, methods_in_paper
from ropelab.report.sections import table_rows

# The smallest real study: one method, one controller, no DR.
TINY = ["study.methods=[cfm]", "study.controllers=[noop]", "study.dr=false",
        "eval.goals=[90,random]", "eval.workers=1", "data.workers=1"]


def _smoke_study(tmp_path_factory, name: str, overrides: list[str]):
    out = tmp_path_factory.mktemp(name)
    reproduce("smoke", out, overrides)
    return out


@pytest.fixture(scope="module")
def tiny_study(tmp_path_factory):
    return _smoke_study(tmp_path_factory, "study", TINY)


def test_study_writes_report_with_table_and_timings(tiny_study):
    md = (tiny_study / "report.md").read_text()
    assert "Table 1" in md and "| cfm |" in md and "| noop |" in md
    assert "(1.89)" in md  # the paper's value beside ours (cfm, 90°)
    assert "Wall time of every stage" in md and "train/cfm/nodr" in md
    html = (tiny_study / "report.html").read_text()
    assert html.startswith("<!doctype html>") and "data:image/png;base64," in html
    stages = json.loads((tiny_study / "stages.json").read_text())
    assert set(stages) == {"collect/nodr", "train/cfm/nodr", "eval/noop/nodr", "eval/cfm/nodr"}


def test_rerun_skips_finished_stages(tiny_study):
    before = json.loads((tiny_study / "stages.json").read_text())
    reproduce("smoke", tiny_study, TINY)
    assert json.loads((tiny_study / "stages.json").read_text()) == before


def test_report_regenerates_from_saved_files(tiny_study):
    (tiny_study / "report.md").unlink()
    r = subprocess.run([sys.executable, "-m", "ropelab", "report", str(tiny_study)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "| cfm |" in (tiny_study / "report.md").read_text()


def test_report_of_a_non_study_is_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ropelab", "report", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "not a study directory" in r.stderr


def test_markdown_to_html_tables_and_missing_images(tmp_path):
    page = markdown_to_html("# T\n\n| a | b |\n|---|---|\n| 1 | **2** |\n\n![x](nope.png)\n",
                            tmp_path)
    assert "<h1>T</h1>" in page and "<td><b>2</b></td>" in page and "nope.png" in page


def test_table_rows_come_from_the_methods_run():
    """The paper's rows in its order, then methods the paper lacks (every table), then the
    controllers (Tables 1-2): a method that ran is never left out."""
    kinds = {"oracle": "controller", "mine": "model", "ours": "model", "noop": "controller",
             "cfm": "model", "planet": "model", "other": "model"}
    in_paper = methods_in_paper()
    table1 = list(TABLES["table1"].rows)
    assert table_rows(kinds, table1, in_paper, ["other", "mine"], True) == [
        "planet", "cfm", "ours", "other", "mine", "noop", "oracle"]
    table3 = list(TABLES["table3"].rows)
    assert table_rows(kinds, table3, in_paper, ["mine"], False) == ["cfm", "ours", "mine",
                                                                    "other"]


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
    return _smoke_study(tmp_path_factory, "seeded", SEEDED)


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


# A scaling study on the smoke data set (6 trajectories x 3 actions = 18 transitions).
SCALING = ["study.methods=[cfm]", "study.controllers=[noop,oracle]", "study.dr=false",
           "eval.goals=[90,random]", "eval.workers=1", "data.workers=1",
           "study.scaling=[18,6,12]"]


def test_a_scaling_study_trains_on_prefixes_and_plots_g(tmp_path_factory):
    study = _smoke_study(tmp_path_factory, "scaling", SCALING)
    stages = list(json.loads((study / "stages.json").read_text()))
    # the controllers, then the sizes smallest first; the whole data set is cfm's own row
    assert [s for s in stages if s.startswith("train/")] == [
        "train/cfm n=6/nodr", "train/cfm n=12/nodr", "train/cfm/nodr"]
    sizes = sorted(json.loads((run / "run.json").read_text())["transitions"]["train"]
                   for run in (study / "runs").glob("cfm*"))
    assert sizes == [6, 12, 18]
    md = (study / "report.md").read_text()
    assert "## Scaling (nodr): gap closure G against training transitions" in md
    assert "| method | 6 | 12 | 18 |" in md and "| cfm (1 seed) | " in md
    assert (study / "figures" / "scaling-nodr.png").stat().st_size > 1000


def _diagnosed_runs(tmp_path, values: list[float]) -> dict:
    """One Row per value: a run whose diagnostics say `value` for the probe R² and
    0.5 * value for its one-step error (and 1.0 for 'nothing moves')."""
    from ropelab.utils.io import write_json

    rows = {}
    for i, v in enumerate(values):
        run = f"m{i}-nodr-x"
        write_json(tmp_path / "diagnostics" / "nodr" / run / "diagnostics.json",
                   {"probe": {"r2_test": v},
                    "one_step": {"error": {"predicted": 0.5 * v, "no_move": 1.0}}})
        rows[f"m{i}"] = Row("model", [{"run": f"runs/{run}"}])
    return rows


def test_diagnostics_vs_planning_ranks_runs_and_skips_plan_only_rows(tmp_path):
    """A diagnostic that orders the runs exactly as G gets ρ = +1 and a small permutation p
    (exact p for 6 runs: 2/720 = 0.003); a plan-only variant reuses a run and is not a point;
    with fewer than 5 runs there is no table."""
    from ropelab.report.loaders import diagnostics_of as _diagnostics_of
    from ropelab.report.sections import diagnostics_vs_planning

    values = [0.1, 0.3, 0.2, 0.6, 0.5, 0.4]
    rows = _diagnosed_runs(tmp_path, values)
    g = {label: (v,) for label, v in zip(rows, values)}
    # first in the table, so it would claim m0's run (and break the ranking) if counted
    rows = {"m0 cem": Row("model", [{"run": "runs/m0-nodr-x"}]), **rows}
    g["m0 cem"] = (5.0,)
    diagnostics = {label: [_diagnostics_of(tmp_path, "nodr", r) for r in row.results]
                   for label, row in rows.items()}
    md = diagnostics_vs_planning(rows, diagnostics, g, {"m0 cem": ["plan.horizon=3"]})
    line = next(x for x in md.splitlines() if x.startswith("| probe R² |"))
    rho, p, n = (c.strip() for c in line.split("|")[2:5])
    assert rho == "+1.00" and n == "6" and float(p) < 0.02
    # the one-step error over 'nothing moves' is unit-free, so it is correlated too
    assert "| one-step error / no-move | +1.00 |" in md
    few = {k: rows[k] for k in list(rows)[:4]}
    assert diagnostics_vs_planning(few, diagnostics, g, {}) == ""


# The levers of the planning profile on the smoke budget: every trained row's latent oracle,
# an image-cost oracle, a row on same-state branches and one on planner-collected data.
LEVERS = ["study.methods=[cfm]", "study.controllers=[noop,oracle,oracle_sw]", "study.dr=false",
          "eval.goals=[90,random]", "eval.workers=1", "data.workers=1", "eval.episodes=2",
          "study.latent_oracle=true",
          'study.variants={"cfm br": [model.method=cfm, data.trajectories=3, data.branches=2,'
          ' model.branch_negatives=true], "cfm dagger": [model.method=cfm,'
          ' data.planner=@cfm, data.planner_trajectories=3]}']


def test_a_study_with_branches_planner_data_and_latent_oracles(tmp_path_factory):
    study = _smoke_study(tmp_path_factory, "levers", LEVERS)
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
