"""Compare several evaluations of the SAME episode list: table, paired differences, figures.

The study report (`ropelab.report`) calls `compare(...)` once per table;
`write_comparison` writes a self-contained `comparison.md` with the paper-layout table (with
the paper's numbers beside ours when given), paired differences against a reference row,
error-vs-action curves across methods and the Figure-5 grid toward the 90° goal.
Results of different episode lists are refused: they are not a paired comparison.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.eval.results import error_curves, load_results, load_summary
from ropelab.eval.figures import curves_by_method, figure5_grid
from ropelab.eval.stats import Summary, paired_difference
from ropelab.eval.tables import goal_label, markdown_table, paired_table
from ropelab.task import FIGURE5_GOAL, PAPER_GOALS
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write


@dataclass
class Comparison:
    """Loaded results, row label -> results.json dict (all on one episode digest)."""

    results: dict[str, dict[str, Any]]
    dirs: dict[str, Path]

    def summaries(self) -> dict[str, dict[str, Summary]]:
        return {label: {g: load_summary(s) for g, s in r["summary"].items()}
                for label, r in self.results.items()}

    def final_errors(self, label: str, goal: str) -> dict[str, float]:
        return {e["id"]: e["final_error"] for e in self.results[label]["episodes"]
                if e["goal"] == goal}

    def differences(self, reference: str, goals: Sequence[str] = PAPER_GOALS
                    ) -> dict[str, dict[str, Summary]]:
        """"<label> − <reference>" -> goal -> paired Summary of final-error differences."""
        out = {}
        for label in self.results:
            if label == reference:
                continue
            out[f"{label} − {reference}"] = {
                g: paired_difference(self.final_errors(label, g), self.final_errors(reference, g))
                for g in goals if g in self.results[label]["summary"]
                and g in self.results[reference]["summary"]}
        return out


def compare(results_dirs: Mapping[str, Path] | Sequence[Path]) -> Comparison:
    """Load evaluations (label -> dir, or dirs labelled by their results' label).

    UserError when they were not run on the same episode list (different digests).
    """
    if not isinstance(results_dirs, Mapping):
        loaded = [(load_results(d), Path(d)) for d in results_dirs]
        items = {r["label"]: (r, d) for r, d in loaded}
        if len(items) != len(loaded):
            raise UserError("two results share a label; pass a mapping label -> directory")
    else:
        items = {label: (load_results(d), Path(d)) for label, d in results_dirs.items()}
    digests = {label: r["episodes_digest"] for label, (r, _) in items.items()}
    if len(set(digests.values())) > 1:
        raise UserError("results were run on different episode lists (digests "
                        f"{digests}); rerun them with the same --episodes-file")
    return Comparison({k: r for k, (r, _) in items.items()}, {k: d for k, (_, d) in items.items()})


def _frames(cmp: Comparison, label: str, goal: str) -> np.ndarray | None:
    rel = cmp.results[label].get("frames", {}).get(goal)
    path = cmp.dirs[label] / rel if rel else None
    return np.load(path) if path is not None and path.is_file() else None


def write_comparison(cmp: Comparison, out: Path,
                     paper: Mapping[str, Mapping[str, float]] | None = None,
                     reference: str | None = None, title: str = "Evaluation",
                     goals: Sequence[str] = PAPER_GOALS,
                     figure_goal: str = FIGURE5_GOAL) -> Path:
    """Write out/comparison.md, out/curves.png and out/figure5.png; returns the .md path.

    reference: the row the paired differences are taken against (default: the last row, e.g.
    "ours" when rows follow the paper's order). figure_goal: the goal of the Figure-5 grid.
    """
    out = Path(out)
    labels = list(cmp.results)
    goals = [g for g in goals if any(g in r["summary"] for r in cmp.results.values())]
    reference = reference or labels[-1]
    if reference not in cmp.results:
        raise UserError(f"reference {reference!r} is not one of {labels}")
    digest = next(iter(cmp.results.values()))["episodes_digest"]
    parts = [f"# {title}\n", f"Episodes: digest `{digest}` (every row ran exactly these "
             "episodes).\n",
             markdown_table(cmp.summaries(), paper=paper, goals=goals)]
    diffs = cmp.differences(reference, goals)
    if diffs:
        parts += ["\n## Paired differences of the final geom error\n",
                  f"Per episode, row minus `{reference}`, mean ± 95% CI (t); bold: the interval "
                  "excludes 0.\n", paired_table(diffs, goals)]
    curves = {label: error_curves(r["episodes"]) for label, r in cmp.results.items()}
    curves_by_method(curves, goals, out / "curves.png")
    parts.append("\n![geom error vs action](curves.png)\n")
    rows = {label: f for label in labels if (f := _frames(cmp, label, figure_goal)) is not None}
    if rows:
        from ropelab.eval.episodes import load_episodes

        any_dir = cmp.dirs[labels[0]]
        goal_image = None
        if (any_dir / "episodes.json").is_file():
            eset = load_episodes(any_dir / "episodes.json")
            goal_image = eset.by_goal()[figure_goal][0].goal_image
        figure5_grid(rows, out / "figure5.png", goal_image=goal_image)
        parts.append(f"\n![Figure 5: toward the {goal_label(figure_goal)} goal, every 4 "
                     "actions](figure5.png)\n")
    path = out / "comparison.md"
    with atomic_write(path, "w") as f:
        f.write("\n".join(parts))
    return path
