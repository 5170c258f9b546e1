"""The scaling section: gap closure G against training transitions (study.scaling), per
condition, as a table and a figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ropelab.eval import stats
from ropelab.eval.tables import format_cell
from ropelab.report.loaders import episode_starts, final_errors, load_rows, ran
from ropelab.study.plan import StudyPlan, scaling_label
from ropelab.utils.io import atomic_write


def scaling_section(study: Path, figures: Path, plan: StudyPlan) -> list[str]:
    """Per condition with scaling rows, noop and the oracle: the table and the figure."""
    cfg = plan.cfg
    sizes = sorted(cfg.study.scaling)
    methods = list(cfg.study.scaling_methods or cfg.study.methods)
    full = cfg.data.trajectories * cfg.data.length
    labels = {(m, n): scaling_label(m, n, full) for m in methods for n in sizes}
    parts: list[str] = []
    for condition in plan.conditions:
        found = load_rows(study, condition)
        grid = {k: found[label] for k, label in labels.items() if label in found}
        if not grid or "noop" not in found or "oracle" not in found:
            continue
        oracles = {labels[k]: plan.gap_oracle(labels[k]) for k in grid}
        grid = {k: r for k, r in grid.items() if oracles[labels[k]] in found}
        rows = {**{labels[k]: r for k, r in grid.items()}, "noop": found["noop"],
                **{o: found[o] for o in sorted(set(oracles.values())) if o in found}}
        goals, errors = final_errors(rows)
        starts = episode_starts(rows)
        g = {}
        for k in grid:
            oracle = errors[oracles[labels[k]]]
            g[k] = stats.by_goal(stats.gap_closure, errors[labels[k]], errors["noop"], oracle,
                                 {goal: ran(oracle[goal]) for goal in goals}, goals=goals,
                                 clusters=starts)[stats.POOLED]
        lines = ["| method | " + " | ".join(f"{n:,}" for n in sizes) + " |",
                 "|---|" + "---|" * len(sizes)]
        for m in methods:
            cells = [format_cell(g[m, n]) if (m, n) in g else "–" for n in sizes]
            seeds = max((len(grid[m, n].results) for n in sizes if (m, n) in grid), default=0)
            lines.append(f"| {m} ({seeds} seed{'s' if seeds > 1 else ''}) | "
                         + " | ".join(cells) + " |")
        png = figures / f"scaling-{condition}.png"
        scaling_figure(g, methods, sizes, png, condition)
        parts += [f"## Scaling ({condition}): gap closure G against training transitions\n",
                  "Each row trains on the first N transitions of the same data set, for the "
                  "same number of epochs (so the same gradient steps per transition), and is "
                  "evaluated on the same episodes; G pooled over goals, mean ± 95% two-level "
                  "bootstrap interval over training seeds and start states (all the "
                  "episodes of one start together); G normalised on "
                  f"{_counts(g)}.\n",
                  "\n".join(lines) + "\n", f"\n![scaling]({png.relative_to(study)})\n"]
    return parts


def _counts(g: dict[tuple[str, int], Any]) -> str:
    """"50 episodes from 10 start states" behind the table's G (the same for every cell that
    shares the oracle's episodes)."""
    pairs = sorted({(s.n_episodes, s.n_clusters) for s in g.values()})
    return " or ".join(f"{e} episodes from {c} start states" for e, c in pairs) or "–"


def scaling_figure(g: dict[tuple[str, int], Any], methods: list[str], sizes: list[int],
                   png: Path, condition: str) -> None:
    """G (mean and interval) against the training-set size, one line per method."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    ax = fig.add_subplot()
    for m in methods:
        pts = [(n, g[m, n]) for n in sizes if (m, n) in g and np.isfinite(g[m, n].mean)]
        if not pts:
            continue
        x = np.array([n for n, _ in pts], dtype=float)
        y = np.array([s.mean for _, s in pts])
        # a bound of +-inf (the data cannot bound G) is drawn as a bar to the plot's edge
        lo = np.clip(y - np.array([s.low for _, s in pts]), 0, 10)
        hi = np.clip(np.array([s.high for _, s in pts]) - y, 0, 10)
        ax.errorbar(x, y, yerr=[lo, hi], marker="o", capsize=3, label=m)
    ax.axhline(0, color="grey", lw=0.8, ls="--")
    ax.axhline(1, color="grey", lw=0.8, ls=":")
    ax.set_xscale("log", base=2)
    ax.set_xticks(sizes, [f"{n // 1000}k" if n % 1000 == 0 else str(n) for n in sizes])
    ax.set_xlabel("training transitions")
    ax.set_ylabel("gap closure G (pooled)")
    ax.set_title(f"G vs data ({condition}); 0 = noop, 1 = oracle")
    ax.legend()
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(png) as f:
        fig.savefig(f, format="png", dpi=110)
