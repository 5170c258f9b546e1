"""The study report: Tables 1-3 beside the paper, paired differences, Figure 5, the
benchmark's tables (other conditions and goal sets, the confirmation draw), curves, timings.

Built from a study directory's saved files alone (stages.json, config.yaml, results/*/*/
results.json, diagnostics, the runs' curves, the data sets), with the row and directory names
of the study plan (ropelab.study.plan), so `ropelab report STUDY` regenerates it and every
number can be traced to its raw episodes. Writes STUDY/report.md and a self-contained
STUDY/report.html (figures inlined) that opens in any browser. Imports no torch.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ropelab.config import load_config
from ropelab.data.layout import MANIFEST
from ropelab.report import benchmark, sections
from ropelab.report.html import markdown_to_html
from ropelab.report.loaders import episode_starts, final_errors, load_rows
from ropelab.report.paper import TABLES, methods_in_paper
from ropelab.report.scaling import scaling_section
from ropelab.study.plan import StudyPlan
from ropelab.task import PAPER_GOALS
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write, read_json

__all__ = ["markdown_to_html", "write_report"]


def table_section(study: Path, name: str, figures: Path, plan: StudyPlan,
                  cfg: dict) -> list[str]:
    """Every section of one of the paper's tables, from the evaluations of its condition."""
    spec = TABLES[name]
    found = load_rows(study, spec.condition)
    kinds = {label: row.kind for label, row in found.items()}
    labels = sections.table_rows(kinds, list(spec.rows), methods_in_paper(),
                                 list(plan.cfg.study.methods), spec.full,
                                 list(plan.matched_oracles()))
    if not labels:
        return []
    rows = {label: found[label] for label in labels}
    goals, errors = final_errors(rows)
    columns = PAPER_GOALS + tuple(g for g in goals if g not in PAPER_GOALS)
    t = sections.Table(study, spec, plan, rows, goals, errors, figures, name, columns,
                       episode_starts(rows), final_errors(rows, "final_chamfer")[1])
    parts = sections.results_table(t) + sections.rows_section(t)
    if spec.full:
        parts += sections.seconds_section(t)
    parts += (sections.gap_section(t) + sections.absolute_section(t)
              + sections.differences_section(t))
    if spec.full:
        parts += (sections.trace_section(t) + sections.axis_section(t)
                  + sections.diagnostics_section(t) + sections.figures_section(t, cfg))
    return parts


def stages_section(study: Path) -> list[str]:
    records = read_json(study / "stages.json")
    total = sum(r["seconds"] for r in records.values())
    lines = ["## Wall time of every stage\n", "| stage | seconds | machine | finished |",
             "|---|---|---|---|"]
    lines += [f"| {name} | {r['seconds']:.0f} | {r['machine']} | {r['finished']} |"
              for name, r in records.items()]
    lines.append(f"\nTotal: {total / 60:.1f} min.\n")
    return lines


def data_section(study: Path, figures: Path) -> list[str]:
    from ropelab.data.show import show

    parts = ["## Data samples and goal images\n"]
    for d in sorted((study / "data").glob("*-*")):
        if not (d / MANIFEST).is_file():
            continue
        png = figures / f"samples-{d.name.split('-')[0]}.png"
        if not png.is_file():
            show(d, png, n=24, seed=0)
        counts = read_json(d / MANIFEST).get("counts", {})
        parts.append(f"`{d.name}`: {counts}\n\n![samples]({png.relative_to(study)})\n")
    return parts


def curves_section(study: Path, figures: Path) -> list[str]:
    parts = ["## Training curves\n"]
    for run in sorted((study / "runs").glob("*")):
        src = run / "figures" / "curves.png"
        if src.is_file():
            dst = figures / "curves" / f"{run.name}.png"
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
            parts.append(f"**{run.name}**\n\n![curves]({dst.relative_to(study)})\n")
    return parts


def header_section(cfg: dict, oracle_candidates: int) -> list[str]:
    return ["# ropelab study report\n",
            "Final geom error (sum over the 25 links of the distance to the goal's links, the "
            "smaller of the two rope orderings; metres; lower is better) after "
            f"{cfg['plan']['actions']} actions, on identical episodes for every row. Our "
            "simulator is not the paper's: compare the ordering of methods, not the absolute "
            "values (in parentheses: the paper's).\n",
            f"Profile: data {cfg['data']['trajectories']} x {cfg['data']['length']} "
            f"(seed {cfg['data']['seed']}), {cfg['train']['epochs']} epochs, batch "
            f"{cfg['train']['batch_size']}, K = {cfg['plan']['candidates']} candidates, "
            f"{cfg['eval']['episodes']} episodes per goal (seed {cfg['eval']['seed']}), oracle "
            f"K = {oracle_candidates}.\n"]


def write_report(study: Path) -> Path:
    """Write STUDY/report.md and STUDY/report.html from the saved files; returns report.md."""
    import yaml

    study = Path(study)
    if not (study / "stages.json").is_file():
        raise UserError(f"{study} is not a study directory (no stages.json): run "
                        "`ropelab reproduce --out` first")
    figures = study / "figures"
    figures.mkdir(exist_ok=True)
    cfg = yaml.safe_load((study / "config.yaml").read_text())
    plan = StudyPlan(load_config(study / "config.yaml"))
    parts = header_section(cfg, plan.oracle_candidates)
    for name in TABLES:
        parts += table_section(study, name, figures, plan, cfg)
    parts += (benchmark.table_sections(study, plan) + benchmark.confirmation_section(study, plan)
              + benchmark.benchmark_section(study, plan))
    parts += scaling_section(study, figures, plan)
    parts += curves_section(study, figures) + data_section(study, figures)
    parts += stages_section(study)
    text = "\n".join(parts)
    md = study / "report.md"
    with atomic_write(md, "w") as f:
        f.write(text)
    with atomic_write(study / "report.html", "w") as f:
        f.write(markdown_to_html(text, study))
    return md
