"""Markdown tables in the paper's layout: rows = methods, columns 90°, 0°, 135°, 45°, random.

Cells are "mean ± half-width of the 95% CI" of the final geom error (for a seed-level bootstrap
interval, `format_nested`, the longer of its two sides); when the paper's numbers are passed in,
each cell also shows the paper's value in parentheses ("—" for a method the paper does not
have), so a reader compares orderings between methods (our simulator is not the paper's;
absolute values differ).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from ropelab.eval.stats import NestedSummary, Summary
from ropelab.task import PAPER_GOALS, goal_label

PAPER_MISSING = "—"  # the paper's number of a method the paper does not report


def format_cell(s: Summary | NestedSummary | None, digits: int = 2) -> str:
    """"1.07 ± 0.12"; a single episode has no interval; a missing goal is "–"."""
    if isinstance(s, NestedSummary):
        return format_nested(s, digits)
    if s is None or s.n == 0:
        return "–"
    if math.isnan(s.ci95):
        return f"{s.mean:.{digits}f}"
    return f"{s.mean:.{digits}f} ± {s.ci95:.{digits}f}"


def format_nested(s: NestedSummary, digits: int = 2) -> str:
    """"0.35 ± 0.08" for a percentile bootstrap interval, with ± max(mean − low, high − mean).

    The tables keep one cell style (mean ± half-width), and a percentile interval need not be
    symmetric (gap closure, a ratio, is skewed): the longer side never displays the interval
    narrower than it is on either side. The exact endpoints are in `low` / `high`. An undefined
    statistic is "n/a" (its `reason` says why); no interval (one episode) shows the mean alone.
    """
    if math.isnan(s.mean):
        return "n/a"
    if math.isnan(s.low) or math.isnan(s.high):
        return f"{s.mean:.{digits}f}"
    half = s.half_width
    return f"{s.mean:.{digits}f} ± " + ("∞" if math.isinf(half) else f"{half:.{digits}f}")


def _excludes_zero(s: Summary | NestedSummary | None) -> bool:
    """The 95% interval exists and lies on one side of 0."""
    return s is not None and not math.isnan(s.low) and (s.low > 0 or s.high < 0)


def markdown_table(rows: Mapping[str, Mapping[str, Summary | NestedSummary]],
                   paper: Mapping[str, Mapping[str, float]] | None = None,
                   goals: Sequence[str] = PAPER_GOALS, digits: int = 2,
                   show_n: bool = True) -> str:
    """A Markdown table: one row per entry of `rows` (label -> goal -> Summary), in order.

    `paper` maps labels to the paper's value per goal; a value it lacks (a method the paper
    does not have) shows "(—)", and a label it lacks (a reference controller) no parenthesis.
    `show_n` appends the episode count per goal (taken from the first row).
    """
    header = "| method | " + " | ".join(goal_label(g) for g in goals) + " |"
    lines = [header, "|---|" + "---|" * len(goals)]
    for label, per_goal in rows.items():
        cells = []
        for g in goals:
            cell = format_cell(per_goal.get(g), digits)
            if paper is not None and label in paper:
                ref = paper[label].get(g)
                cell += f" ({ref:.{digits}f})" if ref is not None else f" ({PAPER_MISSING})"
            cells.append(cell)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    if show_n and rows:
        first = next(iter(rows.values()))
        nested = any(isinstance(s, NestedSummary) for s in first.values())
        counts = ", ".join(f"{goal_label(g)} "
                           f"{first[g].n_episodes if nested else first[g].n}"
                           for g in goals if g in first)
        interval = ("two-level bootstrap over training seeds and start states, the mean of "
                    "per-seed means" if nested else "t")
        text += f"\nGeom error after the last action (lower is better), mean ± 95% CI " \
                f"({interval}); episodes per goal: {counts}."
        if paper:
            text += " Parentheses: the paper's value."
        text += "\n"
    return text


def paired_table(diffs: Mapping[str, Mapping[str, Summary | NestedSummary]],
                 goals: Sequence[str] = PAPER_GOALS, digits: int = 2,
                 header: str = "difference") -> str:
    """Paired differences (label "A − B" -> goal -> Summary) with a verdict per cell.

    A cell is bold when its 95% interval excludes 0 (the difference is resolved on these
    episodes).
    """
    lines = [f"| {header} | " + " | ".join(goal_label(g) for g in goals) + " |",
             "|---|" + "---|" * len(goals)]
    for label, per_goal in diffs.items():
        cells = []
        for g in goals:
            s = per_goal.get(g)
            cell = format_cell(s, digits)
            if _excludes_zero(s):
                cell = f"**{cell}**"
            cells.append(cell)
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
