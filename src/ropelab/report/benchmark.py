"""The benchmark's sections of the report (docs/evaluation.md, "The benchmark"): the tables
the paper has no counterpart for (a condition x goal set such as hard-shapes), the
confirmation draw beside the selection, and one table of every row across the study's
conditions and goal sets.

A TABLE is one condition x goal set of the study plan (`StudyPlan.tables`), its results in
results/TABLE/ (the selection draw, eval seed `eval.seed`) and, after `ropelab reproduce
--confirm`, results/TABLE-confirm/ (the confirmation draw, whose episode list's meta says
`draw: confirmation`). G, success rates and start counts are those of `report.sections`: a
ratio of mean errors normalised by the oracle on the same episodes, intervals resampling
training seeds and then start states as clusters.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ropelab.eval import stats
from ropelab.eval.episodes import CONFIRMATION
from ropelab.eval.shape import succeeded
from ropelab.eval.tables import format_nested
from ropelab.report import sections
from ropelab.report.loaders import episode_starts, final_errors, load_rows
from ropelab.report.paper import TABLES, PaperTable
from ropelab.study.plan import CONFIRM_ALWAYS, CONFIRM_SUFFIX, StudyPlan, table_name

CONDITION_WORDS = {"nodr": "clean", "dr": "DR", "hard": "hard"}  # column heads
LEVEL_OF = {"nodr": "none", "dr": "dr", "hard": "hard"}  # randomization.level per condition
PICK_ASSUMPTION = (
    "Under the hard visuals the colour threshold no longer finds the rope, so every pick "
    "candidate is drawn on the simulator's segmentation of the rope (its geom ids), which "
    "stands for a robot's grasp module that finds the rope; every row and the oracle draw "
    "the same candidates, and no cost reads them as a picture of where the rope is.")


@dataclass
class Cell:
    """One row's entry in one table: G pooled (None for an end of G), the strict and loose
    success rates (%), and the distinct start states behind them."""

    gap: stats.NestedSummary | None
    reference: bool
    success: tuple[stats.NestedSummary | None, ...]
    starts: int


def column_label(condition: str, goal_set: str) -> str:
    """"clean named", "hard shapes": a table's name for a reader."""
    return f"{CONDITION_WORDS.get(condition, condition)} {goal_set}"


def load_table(study: Path, plan: StudyPlan, directory: str, title: str
               ) -> sections.Table | None:
    """The evaluations of results/`directory`/ as a report table (None when none ran),
    rows in the report's order: methods and variants, controllers, matched oracles."""
    found = load_rows(study, directory)
    if not found:
        return None
    kinds = {label: row.kind for label, row in found.items()}
    labels = sections.table_rows(kinds, [], set(), list(plan.cfg.study.methods), True,
                                 list(plan.matched_oracles()))
    rows = {label: found[label] for label in labels}
    goals, errors = final_errors(rows)
    return sections.Table(study, PaperTable(directory, title, False, {}), plan, rows, goals,
                          errors, study / "figures", directory, tuple(goals),
                          episode_starts(rows), final_errors(rows, "final_chamfer")[1])


def cells(t: sections.Table) -> dict[str, Cell]:
    """label -> its Cell in table `t`."""
    thresholds = t.plan.cfg.eval.success_thresholds_mm()
    n_links = int(t.rows[t.labels[0]].results[0]["config"]["sim"]["n_links"])
    out = {}
    for label in t.labels:
        errors = t.errors[label]
        rates = tuple(t.pooled({g: succeeded(e, n_links, x) * 100 for g, e in errors.items()},
                               errors) for x in thresholds)
        gap = (t.gaps or {}).get(label)
        out[label] = Cell(gap[stats.POOLED] if gap else None, t.is_reference(label), rates,
                          rates[0].n_clusters if rates[0] else 0)
    return out


def is_confirmation(t: sections.Table) -> bool:
    """Whether every evaluation of `t` ran on a confirmation draw's episode list."""
    return all(r.get("episodes_meta", {}).get("draw") == CONFIRMATION
               for row in t.rows.values() for r in row.results)


def _g(cell: Cell | None) -> str:
    if cell is None:
        return "–"
    if cell.gap is None:
        return "reference" if cell.reference else "–"
    return format_nested(cell.gap)


def _success(cell: Cell | None) -> str:
    if cell is None or any(s is None for s in cell.success):
        return "–"
    return " / ".join(f"{s.mean:.0f}" for s in cell.success) + " %"


def _delta(selection: Cell | None, confirmation: Cell | None) -> float | None:
    """Selection G minus confirmation G, where both exist."""
    if selection is None or confirmation is None or selection.gap is None \
            or confirmation.gap is None:
        return None
    d = selection.gap.mean - confirmation.gap.mean
    return d if np.isfinite(d) else None


def _level_line(t: sections.Table, condition: str) -> str:
    """Which randomization level the table's episodes ran under (results.json), and the
    pick assumption under hard."""
    levels = {r.get("dr", {}).get("episodes_level", LEVEL_OF.get(condition))
              for row in t.rows.values() for r in row.results}
    text = f"Randomization level of the episodes: {', '.join(sorted(map(str, levels)))}."
    return text + (" " + PICK_ASSUMPTION if "hard" in levels else "")


def table_sections(study: Path, plan: StudyPlan) -> list[str]:
    """G per goal and the absolute measures of every table the paper's tables do not show
    (the hard condition, other goal sets)."""
    shown = {spec.condition for spec in TABLES.values()}
    parts: list[str] = []
    for condition, goal_set in plan.tables:
        directory = table_name(condition, goal_set)
        if directory in shown:
            continue
        title = f"Condition {condition}, {goal_set} goals ({column_label(condition, goal_set)})"
        t = load_table(study, plan, directory, title)
        if t is None:
            continue
        parts += [f"## {title}\n", _level_line(t, condition) + "\n"]
        parts += sections.gap_section(t) + sections.absolute_section(t)
    return parts


def confirmation_section(study: Path, plan: StudyPlan) -> list[str]:
    """Per table with a confirmation draw: each confirmed row's G on the selection draw
    (where the rows were compared and chosen) beside its G on the confirmation draw (where
    nothing was chosen)."""
    parts: list[str] = []
    seed = plan.cfg.study.confirm_seed
    for condition, goal_set in plan.tables:
        directory = table_name(condition, goal_set)
        confirm = load_table(study, plan, directory + CONFIRM_SUFFIX, "")
        if confirm is None or not is_confirmation(confirm):
            continue
        select = load_table(study, plan, directory, "")
        chosen = cells(select) if select is not None else {}
        held = cells(confirm)
        lines = ["| row | selection G | confirmation G | selection − confirmation | "
                 "confirmation success | starts (selection / confirmation) |",
                 "|---|---:|---:|---:|---:|---:|"]
        for label, cell in held.items():
            d = _delta(chosen.get(label), cell)
            starts = chosen[label].starts if label in chosen else "–"
            lines.append(f"| {label} | {_g(chosen.get(label))} | {_g(cell)} | "
                         f"{'–' if d is None else f'{d:+.2f}'} | {_success(cell)} | "
                         f"{starts} / {cell.starts} |")
        parts += [f"## Confirmation: {column_label(condition, goal_set)}\n",
                  f"Selection: eval seed {plan.cfg.eval.seed}, the episodes the rows were "
                  f"compared and chosen on. Confirmation: eval seed {seed}, a start state of "
                  "its own for every episode from the data set's confirm split, which nothing "
                  "was chosen on (`ropelab reproduce --confirm`; docs/evaluation.md, "
                  "\"Selection and confirmation\"). G pooled over the goals, mean ± 95% "
                  "clustered interval; success: the share of episodes below "
                  + " / ".join(f"{x:g}" for x in plan.cfg.eval.success_thresholds_mm())
                  + " mm per link; a positive difference is what choosing on the selection "
                  "draw flattered the row by.\n", "\n".join(lines) + "\n"]
    return parts


def benchmark_rows(tables: list[dict[str, Cell]], plan: StudyPlan) -> list[str]:
    """The rows of the benchmark table: `study.confirm_rows` where set, else every row, and
    the ends of G (noop, the oracles: their success rates are the floor and the ceiling), in
    the order the tables first list them."""
    labels = list(dict.fromkeys(label for t in tables for label in t))
    keep = set(plan.cfg.study.confirm_rows) | set(CONFIRM_ALWAYS) | set(plan.matched_oracles())
    return [label for label in labels if not plan.cfg.study.confirm_rows or label in keep]


def benchmark_table(columns: list[str], selection: list[dict[str, Cell]],
                    confirmation: list[dict[str, Cell] | None], rows: list[str]
                    ) -> tuple[str, list[str]]:
    """The Markdown table (per column group: G, success, starts; each from the confirmation
    draw where it ran, else the selection) and the footnote lines (selection G minus
    confirmation G per row and column)."""
    head = [f"{c}: {part}" for c in columns for part in ("G", "success", "starts")]
    lines = ["| row | " + " | ".join(head) + " |", "|---|" + "---:|" * len(head)]
    notes = []
    for label in rows:
        cells_, deltas = [], []
        for column, sel, conf in zip(columns, selection, confirmation):
            cell = (conf or {}).get(label) or sel.get(label)
            mark = "" if cell is None or (conf and label in conf) else " (sel.)"
            cells_ += [_g(cell) + mark, _success(cell), str(cell.starts) if cell else "–"]
            d = _delta(sel.get(label), (conf or {}).get(label))
            if d is not None:
                deltas.append(f"{column} {d:+.2f}")
        lines.append(f"| {label} | " + " | ".join(cells_) + " |")
        if deltas:
            notes.append(f"`{label}`: " + ", ".join(deltas))
    return "\n".join(lines) + "\n", notes


def benchmark_section(study: Path, plan: StudyPlan) -> list[str]:
    """One table of the confirmed rows across every condition x goal set of a study that
    sets the benchmark's axes (study.conditions or study.goal_sets) and has more than one,
    and how much the selection draw flattered each (the paper's studies keep their report)."""
    study_cfg = plan.cfg.study
    if len(plan.tables) < 2 or not (study_cfg.conditions or study_cfg.goal_sets):
        return []
    columns, selection, confirmation, levels = [], [], [], []
    for condition, goal_set in plan.tables:
        directory = table_name(condition, goal_set)
        select = load_table(study, plan, directory, "")
        if select is None:
            continue
        confirm = load_table(study, plan, directory + CONFIRM_SUFFIX, "")
        columns.append(column_label(condition, goal_set))
        selection.append(cells(select))
        confirmation.append(cells(confirm) if confirm is not None
                            and is_confirmation(confirm) else None)
        levels.append(f"{columns[-1]}: level {LEVEL_OF.get(condition, condition)}")
    if not columns:
        return []
    rows = benchmark_rows(selection, plan)
    table, notes = benchmark_table(columns, selection, confirmation, rows)
    strict, loose = plan.cfg.eval.success_thresholds_mm()
    draw = ("the confirmation draw (eval seed "
            f"{plan.cfg.study.confirm_seed}) where it ran, else the selection draw (eval "
            f"seed {plan.cfg.eval.seed}), marked (sel.)" if any(confirmation)
            else f"the selection draw (eval seed {plan.cfg.eval.seed}); no confirmation "
            "draw has run (`ropelab reproduce --confirm`)")
    parts = ["## Benchmark: every row across conditions and goal sets\n",
             f"Per condition and goal set ({'; '.join(levels)}): G pooled over the goals "
             "(mean ± 95% interval resampling training seeds, then start states as "
             f"clusters), the success rate below {strict:g} / {loose:g} mm per link, and the "
             f"distinct start states behind them; from {draw}. " + PICK_ASSUMPTION + "\n",
             table]
    if notes:
        parts.append("Selection G − confirmation G (how much choosing on the selection "
                     "draw would have flattered each number): " + "; ".join(notes) + ".\n")
    return parts
