"""A scaling study on the smoke data set, and the report's diagnostics-against-planning
table."""

import json

from ropelab.report.loaders import Evaluations as Row
from study_helpers import smoke_study

# A scaling study on the smoke data set (6 trajectories x 3 actions = 18 transitions).
SCALING = ["study.methods=[cfm]", "study.controllers=[noop,oracle]", "study.dr=false",
           "eval.goals=[90,random]", "eval.workers=1", "data.workers=1",
           "study.scaling=[18,6,12]"]


def test_a_scaling_study_trains_on_prefixes_and_plots_g(tmp_path_factory):
    study = smoke_study(tmp_path_factory, "scaling", SCALING)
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
