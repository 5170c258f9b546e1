"""The study report: Tables 1-3 beside the paper, paired differences, Figure 5, curves, timings.

Built from a study directory's saved files alone (stages.json, config.yaml, results/*/*/
results.json, the runs' curves, the data sets), so `ropelab report STUDY` regenerates it and
every number can be traced to its raw episodes. Writes STUDY/report.md and a self-contained
STUDY/report.html (figures inlined as data URIs) that opens in any browser.
"""

from __future__ import annotations

import base64
import html
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ropelab.config import PROFILE_DIR, to_dict
from ropelab.data.storage import MANIFEST
from ropelab.eval.tables import goal_label
from ropelab.eval.trace import EARLY, trace_summary, trace_table
from ropelab.plan.controllers import CONTROLLERS, ORACLES
from ropelab.task import GOAL_ANGLES_DEG, PAPER_GOALS, rope_axis
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write, read_json

TABLES = {  # table -> (condition, paper file, title, with controllers, curves and Figure 5)
    "table1": ("nodr", "table1.yaml", "Table 1 — rope (no DR)", True),
    "table2": ("dr", "table2.yaml",
               "Table 2 — rope with domain randomization (trained on DR data, evaluated on DR "
               "episodes)", True),
    "table3": ("nodr", "table3.yaml",
               "Table 3 — encoder ablation (six-conv CFM encoder vs ResNet, all else equal)",
               False),
}


def paper_numbers(table_file: str) -> dict[str, dict[str, float]]:
    """The paper's values of one table: method -> goal -> geom, in the paper's row order."""
    spec = yaml.safe_load((PROFILE_DIR / table_file).read_text())
    return {m: dict(zip(spec["columns"], vals)) for m, vals in spec["rows"].items()}


def table_rows(kinds: dict[str, str], paper_rows: list[str], in_paper: set[str],
               study_methods: list[str], with_controllers: bool) -> list[str]:
    """The rows of one table, from the evaluations a study holds (label -> results "kind").

    The table's paper rows that were run, in the paper's order (baselines first, ours last);
    then every method run that no paper table has, in the study's order, so that a new
    method shows up in every table (beside "—" for the paper's number); then, in Tables 1-2,
    the reference controllers.
    """
    methods = [label for label, kind in kinds.items() if kind == "model"]
    order = {m: i for i, m in enumerate(study_methods)}
    new = sorted((m for m in methods if m not in in_paper),
                 key=lambda m: (order.get(m, len(order)), m))
    rows = [m for m in paper_rows if m in methods] + new
    if with_controllers:
        rows += [c for c in CONTROLLERS if kinds.get(c) == "controller"]
    return rows


@dataclass
class Row:
    """The evaluations behind one table row: one per training seed (a controller has one)."""

    kind: str  # "model" or "controller"
    results: list[dict[str, Any]] = field(default_factory=list)  # results.json, by seed
    dirs: list[Path] = field(default_factory=list)

    def seeds(self) -> list[int]:
        return [r.get("train_seed") or 0 for r in self.results]

    def errors(self, goal: str, ids: list[str]) -> np.ndarray:
        """Final geom errors [seed, episode] of a model (or [episode] of a controller), in the
        order of `ids`; nan for an episode the row did not run (the oracle on a subset,
        `eval.oracle_episodes`)."""
        rows = []
        for r in self.results:
            by_id = {e["id"]: e["final_error"] for e in r["episodes"] if e["goal"] == goal}
            rows.append([by_id.get(i, np.nan) for i in ids])
        return np.asarray(rows[0] if self.kind == "controller" else rows, dtype=float)


def _results_rows(study: Path, condition: str) -> dict[str, Row]:
    """label -> Row of one condition, its seeds in increasing order."""
    rows: dict[str, Row] = {}
    base = study / "results" / condition
    for path in sorted(base.glob("*/results.json")) if base.is_dir() else []:
        results = read_json(path)
        row = rows.setdefault(results["label"], Row(results["kind"]))
        row.results.append(results)
        row.dirs.append(path.parent)
    for row in rows.values():
        order = np.argsort(row.seeds(), kind="stable")
        row.results = [row.results[i] for i in order]
        row.dirs = [row.dirs[i] for i in order]
    return rows


def _episode_ids(rows: dict[str, Row]) -> dict[str, list[str]]:
    """goal -> episode ids of the table's (one, shared) episode list; UserError otherwise."""
    digests = {r["episodes_digest"] for row in rows.values() for r in row.results}
    if len(digests) > 1:
        raise UserError(f"the results of one table ran on {len(digests)} different episode "
                        "lists; rerun them with the same --episodes-file")
    # the longest result: the oracle may have run a sub-list only (eval.oracle_episodes)
    longest = max((r for row in rows.values() for r in row.results),
                  key=lambda r: len(r["episodes"]))
    ids: dict[str, list[str]] = {}
    for e in longest["episodes"]:
        ids.setdefault(e["goal"], []).append(e["id"])
    return ids


def _ran(errors: np.ndarray) -> np.ndarray:
    """Which episodes (last axis) a row has results for in every seed."""
    return np.isfinite(errors).reshape(-1, errors.shape[-1]).all(axis=0)


def _on_common(a: dict[str, np.ndarray], b: dict[str, np.ndarray]
               ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Two rows' goal -> errors cut to the episodes both ran, for a paired difference."""
    keep = {g: _ran(a[g]) & _ran(b[g]) for g in a}
    return ({g: a[g][..., keep[g]] for g in a}, {g: b[g][..., keep[g]] for g in a})


def _final_errors(rows: dict[str, Row]) -> tuple[list[str], dict[str, dict[str, np.ndarray]]]:
    """The goals of the rows' one shared episode list (paper order) and label -> goal -> final
    errors ([seed, episode], or [episode] for a controller); UserError for mixed lists."""
    ids = _episode_ids(rows)
    goals = [g for g in PAPER_GOALS if g in ids]
    return goals, {label: {g: row.errors(g, ids[g]) for g in goals}
                   for label, row in rows.items()}


def settings_line(label: str, row: Row, variants: dict[str, list[str]]) -> str:
    """"`ours`: 3 training seeds (0, 1, 2); settings: the method's defaults", or the method
    fields that differ from its defaults, and a variant's overrides."""
    from ropelab.models.registry import default_config

    seeds = row.seeds()
    text = f"`{label}`: {len(seeds)} training seed{'s' if len(seeds) > 1 else ''} " \
           f"({', '.join(map(str, seeds))})"
    config, method = row.results[0].get("method_config"), row.results[0].get("method")
    if config and method:
        defaults = to_dict(default_config(method))
        changed = [f"{k}={v}" for k, v in config.items() if k in defaults and defaults[k] != v]
        text += "; settings: " + (", ".join(changed) if changed else "the method's defaults")
    if label in variants:
        text += f"; variant: {', '.join(variants[label])}"
    return text


def axis_table(rows: dict[str, Row], goals: list[str]) -> str:
    """Per row and named goal, where the final ropes point: the mean axis angle (circular,
    over doubled angles, since an axis has no head), its resultant length R (1 = every episode
    the same way, 0 = no preferred way) and the median elongation (`task.rope_axis`)."""
    named = [g for g in goals if g in GOAL_ANGLES_DEG]
    lines = ["| row | " + " | ".join(f"{goal_label(g)} goal" for g in named) + " |",
             "|---|" + "---|" * len(named)]
    for label, row in rows.items():
        cells = []
        for g in named:
            axes = [rope_axis(np.asarray(e["final_links"])) for r in row.results
                    for e in r["episodes"] if e["goal"] == g]
            turn = np.mean(np.exp(2j * np.radians([a for a, _ in axes])))
            angle = round(np.degrees(np.angle(turn)) / 2) % 180  # 179.8 reads 0, not 180
            cells.append(f"{angle}° (R {abs(turn):.2f}), "
                         f"×{np.median([x for _, x in axes]):.1f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


DIAGNOSTICS = (("random pairs ρ", ("distance_vs_geom_error", "random", "spearman")),
               ("near pairs ρ", ("distance_vs_geom_error", "near", "spearman")),
               ("probe R²", ("probe", "r2_test")),
               ("one-step probe R²", ("one_step", "probe_r2_predicted")),
               ("one-step ρ", ("one_step", "spearman")),
               ("one-step error", ("one_step", "error", "predicted")),
               ("projected", ("one_step", "error", "projected")),
               ("no-move error", ("one_step", "error", "no_move")),
               ("goal ρ", ("angle_sweep", "mean", "test_frames_spearman")),
               ("angle ρ", ("angle_sweep", "mean", "spearman")),
               ("⊥ rank", ("angle_sweep", "mean", "perpendicular_rank_latent")),
               ("⊥ rank, true", ("angle_sweep", "mean", "perpendicular_rank_true")),
               ("15° / ⊥", ("angle_sweep", "mean", "step_over_perpendicular_latent")),
               ("15° / ⊥, true", ("angle_sweep", "mean", "step_over_perpendicular_true")))


def _diagnostics_of(study: Path, condition: str, result: dict[str, Any]) -> dict | None:
    """The diagnostics.json of the run behind one evaluation, if that run was diagnosed."""
    path = (study / "diagnostics" / condition / Path(result["run"]).name / "diagnostics.json"
            if result.get("run") else None)
    return read_json(path) if path is not None and path.is_file() else None


def _diagnostic_value(diagnostics: dict, keys: tuple[str, ...]) -> float | None:
    """One quantity of a diagnostics.json by its key path; None where the run lacks it."""
    d: Any = diagnostics
    for k in keys:
        d = d.get(k) if isinstance(d, dict) else None
    return float(d) if isinstance(d, (int, float)) else None


def _diagnostics_table(diagnostics: dict[str, list[dict | None]]) -> str:
    """One line per method with diagnostics: each quantity's mean over its runs' seeds."""
    lines = ["| method | " + " | ".join(name for name, _ in DIAGNOSTICS) + " |",
             "|---|" + "---:|" * len(DIAGNOSTICS)]
    for label, per_seed in diagnostics.items():
        found = [d for d in per_seed if d is not None]
        if not found:
            continue
        cells = []
        for _, keys in DIAGNOSTICS:
            values = [v for d in found if (v := _diagnostic_value(d, keys)) is not None]
            cells.append(f"{np.mean(values):.2f}" if values else "–")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n" if len(lines) > 2 else ""


# The one-step errors are in each model's own distance (a pixel MSE for visual_forward, a
# latent distance for the contrastive models): across methods only their ratio to 'nothing
# moves' compares. The truth's columns are the same for every run.
UNIT_BEARING = ("one-step error", "projected", "no-move error")


def _unitless_diagnostics() -> list[tuple[str, Any]]:
    """(name, diagnostics.json -> value or None) for every diagnostic that compares across
    methods: the unit-free columns, and the one-step errors over 'nothing moves'."""
    keys = dict(DIAGNOSTICS)
    out: list[tuple[str, Any]] = [
        (name, lambda d, k=k: _diagnostic_value(d, k)) for name, k in DIAGNOSTICS
        if name not in UNIT_BEARING and not name.endswith("true")]

    def ratio(num: str) -> Any:
        def value(d: dict) -> float | None:
            a, b = _diagnostic_value(d, keys[num]), _diagnostic_value(d, keys["no-move error"])
            return a / b if a is not None and b else None
        return value

    return out + [(f"{num} / no-move", ratio(num)) for num in UNIT_BEARING[:2]]


MIN_RUNS_FOR_CORRELATION = 5  # fewer runs than this: a rank correlation says nothing
PERMUTATIONS = 10_000  # permutation test of a Spearman ρ: p resolved to ~0.01 at p = 0.05


def diagnostics_vs_planning(rows: dict[str, Row], diagnostics: dict[str, list[dict | None]],
                            pooled_g: dict[str, tuple[float, ...]],
                            variants: dict[str, list[str]]) -> str:
    """Across trained runs, the Spearman correlation of each diagnostic with the run's pooled
    G: which property of a representation goes with planning well. One point per run and
    training seed; a row that only changes the planner (a `plan.` override) reuses its
    method's run and is left out, so no run counts twice. The p-value is a two-sided
    permutation test (seeded, so the report is reproducible). `diagnostics` holds each row's
    diagnostics.json per seed (None: not diagnosed), in the order of its results."""
    from ropelab.eval.diagnostics import rank_average

    points: dict[str, tuple[float, dict]] = {}  # run name -> (G, diagnostics)
    for label, row in rows.items():
        if any(o.startswith("plan.") for o in variants.get(label, [])):
            continue
        for result, d, g in zip(row.results, diagnostics.get(label, ()),
                                pooled_g.get(label, ())):
            if d is not None and np.isfinite(g):
                points.setdefault(Path(result["run"]).name, (float(g), d))
    if len(points) < MIN_RUNS_FOR_CORRELATION:
        return ""
    rng = np.random.default_rng(0)
    lines = ["| diagnostic | Spearman ρ with G | p (permutation) | runs |", "|---|---:|---:|---:|"]
    for name, value in _unitless_diagnostics():
        pairs = [(g, v) for g, d in points.values() if (v := value(d)) is not None]
        if len(pairs) < MIN_RUNS_FOR_CORRELATION:
            continue
        g, v = (np.array(x) for x in zip(*pairs))
        # Spearman is Pearson on centred ranks; the shuffles permute G's ranks, all at once
        rg, rv = (r - r.mean() for r in (rank_average(g), rank_average(v)))
        norm = float(np.sqrt((rv @ rv) * (rg @ rg)))
        if norm == 0:
            continue  # a diagnostic with one value for every run ranks nothing
        rho = float(rv @ rg) / norm
        shuffled = rng.permuted(np.broadcast_to(rg, (PERMUTATIONS, rg.size)), axis=1)
        null = shuffled @ rv / norm
        # 1e-9 absorbs float rounding, so a shuffle tying the observed ρ counts as extreme
        p = (1 + int((np.abs(null) >= abs(rho) - 1e-9).sum())) / (PERMUTATIONS + 1)
        lines.append(f"| {name} | {rho:+.2f} | {p:.3f} | {len(pairs)} |")
    return "\n".join(lines) + "\n"


def _table_section(study: Path, table: str, figures: Path, cfg: dict[str, Any]) -> list[str]:
    from ropelab.eval import stats
    from ropelab.eval.report import compare
    from ropelab.eval.tables import markdown_table, paired_table

    condition, paper_file, title, full = TABLES[table]
    found = _results_rows(study, condition)
    paper = paper_numbers(paper_file)
    in_paper = {m for _, f, _, _ in TABLES.values() for m in paper_numbers(f)}
    kinds = {label: row.kind for label, row in found.items()}
    labels = table_rows(kinds, list(paper), in_paper, list(cfg["study"]["methods"]), full)
    if not labels:
        return []
    rows = {label: found[label] for label in labels}
    goals, errors = _final_errors(rows)
    methods = [label for label in labels if kinds[label] == "model"]
    paper = {m: paper.get(m, {}) for m in methods}  # a method the paper lacks: "—"
    summaries = {label: {g: stats.nested_summary(e[..., _ran(e)]) for g, e in per_goal.items()
                         if _ran(e).any()} for label, per_goal in errors.items()}
    parts = [f"## {title}\n", markdown_table(summaries, paper=paper)]
    variants = cfg["study"].get("variants") or {}
    subsets = [f"`{c}`: the first {n} episodes of each goal (`eval.oracle_episodes`)"
               for c in labels if c in ORACLES
               and (n := rows[c].results[0]["config"]["eval"].get("oracle_episodes", 0))]
    parts.append("Rows: " + "; ".join([settings_line(m, rows[m], variants) for m in methods]
                                      + subsets) + ".\n")
    spread = []
    for m in methods:
        if len(rows[m].results) > 1:
            pooled = np.concatenate([errors[m][g] for g in goals], axis=-1)
            means = stats.nested_summary(pooled).seed_means
            spread.append(f"`{m}` " + ", ".join(f"{x:.2f}" for x in means))
    if spread:
        parts.append("Per-seed means of the final error over all episodes (m): "
                     + "; ".join(spread) + ".\n")
    if full:  # what a planner setting costs: e.g. a CEM horizon against one-step shooting
        seconds = {label: np.mean([e["seconds"] for r in rows[label].results
                                   for e in r["episodes"]]) for label in labels}
        first = rows[labels[0]].results[0]["config"]
        workers = first["eval"]["workers"] or "one per core"
        parts.append(f"Seconds per {first['plan']['actions']}-action episode, mean over the "
                     f"row's episodes and seeds (one episode worker's wall time; workers: "
                     f"{workers}): "
                     + ", ".join(f"`{label}` {s:.2f}" for label, s in seconds.items()) + ".\n")
    if "noop" in errors and "oracle" in errors:
        ran = {g: _ran(errors["oracle"][g]) for g in goals}
        gaps = {label: stats.by_goal(stats.gap_closure, errors[label], errors["noop"],
                                     errors["oracle"], ran, goals=goals)
                for label in methods + [c for c in labels if c == "random"]}
        n = ", ".join(f"{goal_label(g)} {int(ran[g].sum())}" for g in goals)
        parts += ["\nGap closure G = (noop − row) / (noop − oracle): the share of the gap "
                  "between doing nothing and the greedy one-step oracle that the row closes "
                  "(1 = as good as the oracle, 0 = no better than noop, < 0 worse), a ratio of "
                  "mean errors per goal and over all episodes pooled (*all*), mean ± 95% "
                  "two-level bootstrap interval; **bold**: the interval excludes 0. "
                  "Normalised by the oracle on the same episodes, numerator and denominator "
                  f"alike ({n}).\n",
                  paired_table(gaps, goals=PAPER_GOALS + (stats.POOLED,), header="G")]
    pairs = [(m, ref) for ref in ("noop", "oracle") if ref in errors for m in methods]
    if "ours" in errors and "cfm" in errors:
        pairs.append(("ours", "cfm"))
    # each variant against its own method: what the setting changes, on the same episodes
    pairs += [(label, base) for label, overrides in variants.items() if label in errors
              for base in [o.split("=", 1)[1] for o in overrides
                           if o.startswith("model.method=")] if base in errors]
    diffs = {f"{a} − {b}": stats.by_goal(stats.nested_difference,
                                         *_on_common(errors[a], errors[b]), goals=goals)
             for a, b in pairs}
    if diffs:
        parts += ["\nPaired differences of the final geom error on the same episodes (row "
                  "minus reference; negative = the row ends closer to the goal), mean ± 95% "
                  "two-level bootstrap interval (training seeds of each method drawn "
                  "independently, episodes drawn once for both: docs/evaluation.md); "
                  "**bold**: the interval excludes 0; *all*: every episode of every goal "
                  "pooled."
                  + (" `− noop`: does the model beat doing nothing? `− oracle`: how far is it "
                     "from the greedy one-step bound?" if full else "") + "\n",
                  paired_table(diffs, goals=PAPER_GOALS + (stats.POOLED,))]
    traces = {m: s for m in methods if (s := trace_summary(
        [e for r in rows[m].results for e in r["episodes"]],
        rows[m].results[0]["config"]["sim"]["drag_scale_m"])) is not None}
    if traces and full:
        parts += [f"\nPlanning trace, actions 1–{EARLY} / the rest (all seeds' episodes): the "
                  "executed drag, the model's predicted and realised decrease of its own "
                  "distance to the goal per action, the true decrease of the geom error, and "
                  "how often the planner chose the smallest drag on offer or predicted no "
                  "gain at all (why planning stalls: docs/results.md).\n", trace_table(traces)]
    if full and any(g in GOAL_ANGLES_DEG for g in goals):
        shown = {label: rows[label] for label in methods + [c for c in labels
                                                            if c in ("noop", "oracle")]}
        parts += ["\nWhere the final ropes point, per named goal: the mean angle of the rope's "
                  "principal axis (0° = the world x axis, as the goals), its consistency R "
                  "(1 = every episode the same way, 0 = none) and the median elongation (×: "
                  "about 20 for a straight rope, 1–4 crumpled; `task.rope_axis`). Tells "
                  "\"laid straight, but the wrong way\" from \"not straightened\".\n",
                  axis_table(shown, goals)]
    # each row's diagnostics.json per seed, read once for both tables
    diagnostics = {m: [_diagnostics_of(study, condition, r) for r in rows[m].results]
                   for m in methods}
    diag = _diagnostics_table(diagnostics)
    if diag and full:
        parts += ["\nRepresentation diagnostics (no planner; held-out test frames, "
                  "docs/evaluation.md): Spearman rank correlation of the planner's latent "
                  "distance with the true geom error over random pairs and near pairs (< 1 m), "
                  "R² of a ridge probe from the latent to the 25 × 2 link positions, and for "
                  "the one-step prediction the probe's R², the Spearman correlation, and its "
                  "error in the model's distance to the encoded next frame: as predicted, put "
                  "on the encoder's set (`model.project`), and for 'nothing moves' (the "
                  "current latent); toward the four named goals: the Spearman correlation of "
                  "the latent distance from the goal to each test frame with its geom error "
                  "(goal ρ), and the angle sweep (straight ropes every 15°): the Spearman "
                  "correlation of the latent distance to each named goal with the "
                  "geom error along the sweep (angle ρ), and the fraction of test frames "
                  "nearer the goal than the straight rope perpendicular to it, in the latent "
                  "(⊥ rank) and in geom error (⊥ rank, true): a ⊥ rank far below the true "
                  "one means 'straight, the wrong way' looks near the goal; and the distance "
                  "to the ropes 15° off the goal over that to the perpendicular one (15° / "
                  "⊥; far below the truth's means the latent is flat near the goal); mean "
                  "over the row's seeds.\n", diag]
        across = diagnostics_vs_planning(
            {m: rows[m] for m in methods}, diagnostics,
            {m: gaps[m][stats.POOLED].seed_means for m in methods} if "noop" in errors
            and "oracle" in errors else {}, variants)
        if across:
            parts += ["\nWhich diagnostic goes with planning well: across the trained runs "
                      "(one point per run and training seed; rows that change only the planner "
                      "reuse a run and are left out), the Spearman rank correlation of each "
                      "diagnostic with the run's pooled G, and a two-sided permutation p-value "
                      f"({PERMUTATIONS:,} shuffles of G).\n", across]
    if full:
        from ropelab.eval.report import write_comparison

        goal = cfg["study"]["figure_goal"]
        out = figures / table
        # the curves and Figure 5 show one model per method: its first training seed
        cmp = compare({label: row.dirs[0] for label, row in rows.items()})
        write_comparison(cmp, out, paper=paper, title=title, figure_goal=goal)
        parts.append(f"\n![geom error vs action]({out.relative_to(study)}/curves.png)\n")
        if (out / "figure5.png").is_file():
            parts.append(f"\n*Figure 5 ({condition}): every method toward the "
                         f"{goal_label(goal)} goal, a frame every 4 actions (rows: methods, "
                         "first training seed; last column: the goal).*\n\n"
                         f"![Figure 5]({out.relative_to(study)}/figure5.png)\n")
    return parts


def _scaling_section(study: Path, figures: Path, cfg: dict[str, Any]) -> list[str]:
    """G against training transitions (study.scaling), per condition: a table and a figure."""
    from ropelab.config import scaling_label
    from ropelab.study import CONDITIONS
    from ropelab.eval import stats
    from ropelab.eval.tables import format_cell

    sizes = sorted(cfg["study"].get("scaling") or [])
    methods = list(cfg["study"].get("scaling_methods") or cfg["study"]["methods"])
    full = cfg["data"]["trajectories"] * cfg["data"]["length"]
    parts: list[str] = []
    labels = {(m, n): scaling_label(m, n, full) for m in methods for n in sizes}
    for condition in CONDITIONS:
        found = _results_rows(study, condition)
        grid = {k: found[label] for k, label in labels.items() if label in found}
        if not grid or "noop" not in found or "oracle" not in found:
            continue
        goals, errors = _final_errors({**{labels[k]: r for k, r in grid.items()},
                                       "noop": found["noop"], "oracle": found["oracle"]})
        ran = {g: _ran(errors["oracle"][g]) for g in goals}
        g = {k: stats.by_goal(stats.gap_closure, errors[labels[k]], errors["noop"],
                              errors["oracle"], ran, goals=goals)[stats.POOLED] for k in grid}
        lines = ["| method | " + " | ".join(f"{n:,}" for n in sizes) + " |",
                 "|---|" + "---|" * len(sizes)]
        for m in methods:
            cells = [format_cell(g[m, n]) if (m, n) in g else "–" for n in sizes]
            seeds = max((len(grid[m, n].results) for n in sizes if (m, n) in grid), default=0)
            lines.append(f"| {m} ({seeds} seed{'s' if seeds > 1 else ''}) | "
                         + " | ".join(cells) + " |")
        png = figures / f"scaling-{condition}.png"
        _scaling_figure(g, methods, sizes, png, condition)
        parts += [f"## Scaling ({condition}): gap closure G against training transitions\n",
                  "Each row trains on the first N transitions of the same data set, for the "
                  "same number of epochs (so the same gradient steps per transition), and is "
                  "evaluated on the same episodes; G pooled over goals, mean ± 95% two-level "
                  "bootstrap interval over training seeds and episodes.\n",
                  "\n".join(lines) + "\n", f"\n![scaling]({png.relative_to(study)})\n"]
    return parts


def _scaling_figure(g: dict[tuple[str, int], Any], methods: list[str], sizes: list[int],
                    png: Path, condition: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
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
    plt.close(fig)


def _stages_section(study: Path) -> list[str]:
    records = read_json(study / "stages.json")
    total = sum(r["seconds"] for r in records.values())
    lines = ["## Wall time of every stage\n", "| stage | seconds | machine | finished |",
             "|---|---|---|---|"]
    lines += [f"| {name} | {r['seconds']:.0f} | {r['machine']} | {r['finished']} |"
              for name, r in records.items()]
    lines.append(f"\nTotal: {total / 60:.1f} min.\n")
    return lines


def _data_section(study: Path, figures: Path) -> list[str]:
    from ropelab.data.show import show

    parts = ["## Data samples and goal images\n"]
    for d in sorted((study / "data").glob("*-*")):
        if not (d / MANIFEST).is_file():
            continue
        png = figures / f"samples-{d.name.split('-')[0]}.png"
        if not png.is_file():
            show(d, png, n=24, seed=0)
        m = read_json(d / MANIFEST)
        counts = m.get("counts", {})
        parts.append(f"`{d.name}`: {counts}\n\n![samples]({png.relative_to(study)})\n")
    return parts


def _curves_section(study: Path, figures: Path) -> list[str]:
    parts = ["## Training curves\n"]
    for run in sorted((study / "runs").glob("*")):
        src = run / "figures" / "curves.png"
        if src.is_file():
            dst = figures / "curves" / f"{run.name}.png"
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
            parts.append(f"**{run.name}**\n\n![curves]({dst.relative_to(study)})\n")
    return parts


def write_report(study: Path) -> Path:
    """Write STUDY/report.md and STUDY/report.html from the saved files; returns report.md."""
    study = Path(study)
    if not (study / "stages.json").is_file():
        raise UserError(f"{study} is not a study directory (no stages.json)")
    figures = study / "figures"
    figures.mkdir(exist_ok=True)
    cfg: dict[str, Any] = yaml.safe_load((study / "config.yaml").read_text())
    parts = ["# ropelab study report\n",
             "Final geom error (sum over the 25 links of the distance to the goal's links, the "
             "smaller of the two rope orderings; metres; lower is better) after "
             f"{cfg['plan']['actions']} actions, on identical episodes for every row. Our "
             "simulator is not the paper's: compare the ordering of methods, not the absolute "
             "values (in parentheses: the paper's).\n",
             f"Profile: data {cfg['data']['trajectories']} x {cfg['data']['length']} "
             f"(seed {cfg['data']['seed']}), {cfg['train']['epochs']} epochs, batch "
             f"{cfg['train']['batch_size']}, K = {cfg['plan']['candidates']} candidates, "
             f"{cfg['eval']['episodes']} episodes per goal (seed {cfg['eval']['seed']}), oracle "
             f"K = {cfg['eval']['oracle_candidates']}.\n"]
    for table in TABLES:
        parts += _table_section(study, table, figures, cfg)
    parts += _scaling_section(study, figures, cfg)
    parts += _curves_section(study, figures)
    parts += _data_section(study, figures)
    parts += _stages_section(study)
    text = "\n".join(parts)
    md = study / "report.md"
    with atomic_write(md, "w") as f:
        f.write(text)
    with atomic_write(study / "report.html", "w") as f:
        f.write(markdown_to_html(text, study))
    return md


# ---- a small Markdown -> HTML converter (headings, tables, images, paragraphs, bold, code) ----
_CSS = ("body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;"
        "color:#222}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:4px 8px;text-align:right}td:first-child,th:first-child{text-align:left}"
        "img{max-width:100%;border:1px solid #eee}code{background:#f4f4f4;padding:0 3px}")


def _inline(text: str, root: Path) -> str:
    def image(m: re.Match) -> str:
        path = root / m.group(2)
        if not path.is_file():
            return html.escape(m.group(0))
        data = base64.b64encode(path.read_bytes()).decode()
        return f'<img alt="{html.escape(m.group(1))}" src="data:image/png;base64,{data}">'

    out = html.escape(text, quote=False)
    out = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", image, out)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", out)
    out = re.sub(r"(?<!\w)\*(.+?)\*(?!\w)", r"<i>\1</i>", out)
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", out)


def markdown_to_html(text: str, root: Path) -> str:
    """The report's Markdown as one self-contained HTML page (images inlined)."""
    body: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line.lstrip('#').strip(), root)}</h{level}>")
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            head, rest = rows[0], [r for r in rows[1:] if not set("".join(r)) <= set("-: ")]
            body.append("<table><tr>" + "".join(f"<th>{_inline(c, root)}</th>" for c in head)
                        + "</tr>" + "".join("<tr>" + "".join(f"<td>{_inline(c, root)}</td>"
                                                             for c in r) + "</tr>" for r in rest)
                        + "</table>")
            continue
        elif line.strip():
            body.append(f"<p>{_inline(line, root)}</p>")
        i += 1
    return ("<!doctype html><html><head><meta charset='utf-8'><title>ropelab report</title>"
            f"<style>{_CSS}</style></head><body>" + "\n".join(body) + "</body></html>\n")
