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
from ropelab.report.loaders import episode_starts, final_errors, load_rows, on_common
from ropelab.report.paper import TABLES, PaperTable
from ropelab.study.plan import CONFIRM_ALWAYS, CONFIRM_SUFFIX, StudyPlan, table_name
from ropelab.utils.io import read_json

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
    success rates (%), the distinct start states behind them, and the paired difference of
    final errors from `study.benchmark_reference` (None: no reference, or the reference)."""

    gap: stats.NestedSummary | None
    reference: bool
    success: tuple[stats.NestedSummary | None, ...]
    starts: int
    versus: stats.NestedSummary | None = None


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


def versus(t: sections.Table, label: str, reference: str) -> stats.NestedSummary | None:
    """Row `label` minus row `reference`: final error pooled over the goals (metres), paired
    on the episodes both ran, start states resampled as clusters; None when either is
    missing or they are one row."""
    if not reference or label == reference or reference not in t.errors:
        return None
    a, b, starts = on_common(t.errors[label], t.errors[reference], t.starts)
    goals = [g for g in t.goals if a[g].shape[-1]]
    if not goals:
        return None
    return stats.by_goal(stats.nested_difference, a, b, goals=goals,
                         clusters=starts)[stats.POOLED]


def cells(t: sections.Table) -> dict[str, Cell]:
    """label -> its Cell in table `t`."""
    thresholds = t.plan.cfg.eval.success_thresholds_mm()
    n_links = int(t.rows[t.labels[0]].results[0]["config"]["sim"]["n_links"])
    reference = t.plan.cfg.study.benchmark_reference
    out = {}
    for label in t.labels:
        errors = t.errors[label]
        rates = tuple(t.pooled({g: succeeded(e, n_links, x) * 100 for g, e in errors.items()},
                               errors) for x in thresholds)
        gap = (t.gaps or {}).get(label)
        out[label] = Cell(gap[stats.POOLED] if gap else None, t.is_reference(label), rates,
                          rates[0].n_clusters if rates[0] else 0, versus(t, label, reference))
    return out


def training_minutes(study: Path, t: sections.Table) -> dict[str, float]:
    """label -> minutes its training stage took (mean over its seeds), from stages.json: the
    record of the stage that wrote the row's run (a row that reuses another's run, e.g. a
    planning variant, shows that run's time)."""
    seconds = {r["path"]: r["seconds"] for r in read_json(study / "stages.json").values()}
    out = {}
    for label, row in t.rows.items():
        runs = [f"runs/{Path(r['run']).name}" for r in row.results if r.get("run")]
        took = [seconds[run] for run in runs if run in seconds]
        if took:
            out[label] = float(np.mean(took)) / 60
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
    nothing was chosen), then the confirmation draw's paired differences (ours − cfm, each
    variant − its method, each row − noop and − the oracle)."""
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
        parts += sections.differences_section(confirm)  # ours − cfm, variants − method
    return parts


def benchmark_rows(tables: list[dict[str, Cell]], plan: StudyPlan) -> list[str]:
    """The rows of the benchmark table: `study.confirm_rows` where set, else every row, and
    the ends of G (noop, the oracles: their success rates are the floor and the ceiling), in
    the order the tables first list them."""
    labels = list(dict.fromkeys(label for t in tables for label in t))
    keep = set(plan.cfg.study.confirm_rows) | set(CONFIRM_ALWAYS) | set(plan.matched_oracles())
    return [label for label in labels if not plan.cfg.study.confirm_rows or label in keep]


def benchmark_table(columns: list[str], selection: list[dict[str, Cell]],
                    confirmation: list[dict[str, Cell] | None], rows: list[str],
                    reference: str = "", training: dict[str, str] | None = None
                    ) -> tuple[str, list[str]]:
    """The Markdown table (per column group: G, success, starts and, with a `reference`
    row, the difference from it; each from the confirmation draw where it ran, else the
    selection; then each row's `training` time where given) and the footnote lines
    (selection G minus confirmation G per row and column)."""
    parts = ("G", "success", "starts") + ((f"− {reference} (m)",) if reference else ())
    head = [f"{c}: {part}" for c in columns for part in parts]
    head += ["training (min)"] if training is not None else []
    lines = ["| row | " + " | ".join(head) + " |", "|---|" + "---:|" * len(head)]
    notes = []
    for label in rows:
        cells_, deltas = [], []
        for column, sel, conf in zip(columns, selection, confirmation):
            cell = (conf or {}).get(label) or sel.get(label)
            mark = "" if cell is None or (conf and label in conf) else " (sel.)"
            cells_ += [_g(cell) + mark, _success(cell), str(cell.starts) if cell else "–"]
            if reference:
                cells_.append(format_nested(cell.versus) if cell and cell.versus else "–")
            d = _delta(sel.get(label), (conf or {}).get(label))
            if d is not None:
                deltas.append(f"{column} {d:+.2f}")
        if training is not None:
            cells_.append(training.get(label, "–"))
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
    minutes: dict[str, dict[str, float]] = {}  # label -> condition -> training minutes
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
        for label, m in training_minutes(study, select).items():
            minutes.setdefault(label, {})[CONDITION_WORDS.get(condition, condition)] = m
    if not columns:
        return []
    rows = benchmark_rows(selection, plan)
    reference = study_cfg.benchmark_reference
    training = {label: " / ".join(f"{m:.1f}" for m in per.values())
                for label, per in minutes.items()} or None
    table, notes = benchmark_table(columns, selection, confirmation, rows, reference, training)
    conditions = " / ".join(dict.fromkeys(CONDITION_WORDS.get(c, c) for c, _ in plan.tables))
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
             f"distinct start states behind them"
             + (f"; `− {reference}`: the row's final geom error minus that row's on the same "
                "episodes, pooled over the goals (metres, summed over the links; negative = "
                "closer to the goal), with the same clustered interval" if reference else "")
             + f"; training: minutes of the row's training stage per condition ({conditions}; "
             "a row planned on another row's run shows that run's); from "
             f"{draw}. " + PICK_ASSUMPTION + "\n",
             table]
    if notes:
        parts.append("Selection G − confirmation G (how much choosing on the selection "
                     "draw would have flattered each number): " + "; ".join(notes) + ".\n")
    return parts
