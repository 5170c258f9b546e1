"""The sections of one table of the study report, each a function of a `Table`: the paper's
layout beside the paper's numbers, the rows' settings, the gap closure beside the absolute
measures (success rates, the chamfer distance), the paired differences, the planning trace,
where the ropes point, the diagnostics and the figures.

Every interval resamples start states as clusters (`Table.starts`: episode j of every goal
shares a start, so the goals of one start are drawn together; docs/evaluation.md,
"Intervals"), inside the training seeds."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, is_dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ropelab.config.base import known_method_config, parse_method_config, to_dict
from ropelab.eval import stats
from ropelab.eval.measures import QUANTITIES, Diagnostics
from ropelab.eval.shape import MM_PER_M, succeeded
from ropelab.eval.tables import format_nested, goal_label, markdown_table, paired_table
from ropelab.eval.trace import EARLY, trace_summary, trace_table
from ropelab.plan.controllers import CONTROLLERS
from ropelab.report.loaders import Errors, Evaluations, diagnostics_of, on_common, ran
from ropelab.report.paper import PaperTable
from ropelab.study.plan import StudyPlan
from ropelab.task import PAPER_GOALS, rope_axis, straight_goal_angles

MIN_RUNS_FOR_CORRELATION = 5  # fewer runs than this: a rank correlation says nothing
PERMUTATIONS = 10_000  # permutation test of a Spearman ρ: p resolved to ~0.01 at p = 0.05


def table_rows(kinds: dict[str, str], paper_rows: list[str], in_paper: set[str],
               study_methods: list[str], with_controllers: bool,
               matched_oracles: Sequence[str] = ()) -> list[str]:
    """The rows of one table, from the evaluations a study holds (label -> results "kind").

    The table's paper rows that were run, in the paper's order (baselines first, ours last);
    then every method run that no paper table has, in the study's order, so that a new
    method shows up in every table (beside "—" for the paper's number); then, in Tables 1-2,
    the reference controllers in the registry's order, and the oracles matched to some rows'
    K (study.plan, the oracle-K rule).
    """
    methods = [label for label, kind in kinds.items() if kind == "model"]
    order = {m: i for i, m in enumerate(study_methods)}
    new = sorted((m for m in methods if m not in in_paper),
                 key=lambda m: (order.get(m, len(order)), m))
    rows = [m for m in paper_rows if m in methods] + new
    if with_controllers:
        rows += [c for c in CONTROLLERS.names() if kinds.get(c) == "controller"]
        rows += [c for c in matched_oracles if kinds.get(c) == "controller"]
    return rows


@dataclass
class Table:
    """One table's evaluations and what every section derives from them."""

    study: Path
    spec: PaperTable
    plan: StudyPlan
    rows: dict[str, Evaluations]  # label -> evaluations, in table order
    goals: list[str]
    errors: Errors
    figures: Path
    name: str = ""
    columns: tuple[str, ...] = field(default=PAPER_GOALS)
    starts: dict[str, np.ndarray] = field(default_factory=dict)  # goal -> start per episode
    chamfers: Errors = field(default_factory=dict)  # label -> goal -> final chamfer (m)

    @property
    def labels(self) -> list[str]:
        return list(self.rows)

    @property
    def methods(self) -> list[str]:
        return [label for label, row in self.rows.items() if row.kind == "model"]

    @property
    def variants(self) -> dict[str, tuple[str, ...]]:
        """label -> overrides of the study's variants (not the scaling rows)."""
        return self.plan.variant_overrides()

    def is_reference(self, label: str) -> bool:
        """An end of G: a controller the registry marks `reference` (noop, the oracle), or
        an oracle matched to some rows' K (study.plan, the oracle-K rule)."""
        return ((label in CONTROLLERS and CONTROLLERS.get(label).meta.get("reference", False))
                or label in self.plan.matched_oracles())

    @property
    def gap_rows(self) -> list[str]:
        """The rows G is reported for: the methods and every controller that is no end of G."""
        return self.methods + [c for c in self.labels
                               if self.rows[c].kind == "controller" and not self.is_reference(c)]

    @cached_property
    def gaps(self) -> dict[str, dict[str, stats.NestedSummary]] | None:
        """label -> goal -> gap closure G, where noop and the row's oracle ran (the reference
        oracle, or the one matched to the row's K: `StudyPlan.gap_oracle`)."""
        if "noop" not in self.errors or "oracle" not in self.errors:
            return None
        out = {}
        for label in self.gap_rows:
            oracle = self.plan.gap_oracle(label)
            if oracle not in self.errors:  # its matched oracle has not run: no G yet
                continue
            done = {g: ran(self.errors[oracle][g]) for g in self.goals}
            out[label] = stats.by_goal(stats.gap_closure, self.errors[label],
                                       self.errors["noop"], self.errors[oracle], done,
                                       goals=self.goals, clusters=self.starts)
        return out

    def pooled(self, values: dict[str, np.ndarray], errors: dict[str, np.ndarray]
               ) -> stats.NestedSummary | None:
        """The mean of per-episode `values` (goal -> [seed, ]episode) over every goal's
        episodes the row ran (where `errors` is finite), with the clustered interval."""
        keep = {g: ran(errors[g]) for g in self.goals}
        if not any(k.any() for k in keep.values()):
            return None
        goals = [g for g in self.goals if keep[g].any()]
        return stats.by_goal(stats.nested_summary, {g: values[g][..., keep[g]] for g in goals},
                             goals=goals,
                             clusters={g: self.starts[g][keep[g]] for g in goals})[stats.POOLED]

    @cached_property
    def diagnostics(self) -> dict[str, list[Diagnostics | None]]:
        """Each method row's diagnostics per seed (None: not diagnosed), read once."""
        return {m: [diagnostics_of(self.study, self.spec.condition, r)
                    for r in self.rows[m].results] for m in self.methods}


def results_table(t: Table) -> list[str]:
    """The paper's layout: final error per goal, the paper's value in parentheses."""
    paper = t.spec.numbers()
    paper = {m: paper.get(m, {}) for m in t.methods}  # a method the paper lacks: "—"
    summaries = {label: {g: stats.nested_summary(e[..., ran(e)], clusters=t.starts[g][ran(e)])
                         for g, e in per_goal.items() if ran(e).any()}
                 for label, per_goal in t.errors.items()}
    return [f"## {t.spec.title}\n", markdown_table(summaries, paper=paper, goals=t.columns)]


def _plain(value: object) -> object:
    """A setting as its YAML spelling would read: dataclasses (the parts' settings, also
    inside the `terms` mapping) as dicts."""
    if is_dataclass(value):
        return to_dict(value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def settings_line(label: str, row: Evaluations, variants: dict[str, tuple[str, ...]]) -> str:
    """"`ours`: 3 training seeds (0, 1, 2); settings: the method's defaults", or the method
    fields that differ from its defaults, and a variant's overrides."""
    seeds = row.seeds()
    text = f"`{label}`: {len(seeds)} training seed{'s' if len(seeds) > 1 else ''} " \
           f"({', '.join(map(str, seeds))})"
    config, method = row.results[0].get("method_config"), row.results[0].get("method")
    defaults = known_method_config(method) if config and method else None
    if defaults is not None:  # a plugin's defaults would need its code: results.json has all
        # as the fields that key a run (MethodConfig.key_fields), so that settings respelled
        # since (the contrastive model's parts) list as they did
        base = defaults.key_fields()
        view = parse_method_config({**config, "method": method}).key_fields()
        changed = [f"{k}={_plain(v)}" for k, v in view.items()
                   if k not in base or base[k] != v]
        text += "; settings: " + (", ".join(changed) if changed else "the method's defaults")
    if label in variants:
        text += f"; variant: {', '.join(variants[label])}"
    return text


def rows_section(t: Table) -> list[str]:
    """Each row's seeds and settings, the oracles' episode subsets, and the seed spread."""
    subsets = [f"`{c}`: the first {n} episodes of each goal (`eval.oracle_episodes`)"
               for c in t.labels if (c in t.plan.matched_oracles() or (
                   c in CONTROLLERS and CONTROLLERS.get(c).meta.get("oracle")))
               and (n := t.rows[c].results[0]["config"]["eval"].get("oracle_episodes", 0))]
    parts = ["Rows: " + "; ".join([settings_line(m, t.rows[m], t.variants) for m in t.methods]
                                  + subsets) + ".\n"]
    spread = []
    for m in t.methods:
        if len(t.rows[m].results) > 1:
            pooled = np.concatenate([t.errors[m][g] for g in t.goals], axis=-1)
            means = stats.nested_summary(pooled[..., ran(pooled)]).seed_means
            spread.append(f"`{m}` " + ", ".join(f"{x:.2f}" for x in means))
    if spread:
        parts.append("Per-seed means of the final error over the episodes each row ran (m): "
                     + "; ".join(spread) + ".\n")
    return parts


def seconds_section(t: Table) -> list[str]:
    """What a planner setting costs: seconds per episode of every row."""
    seconds = {label: np.mean([e["seconds"] for e in row.episodes()])
               for label, row in t.rows.items()}
    first = t.rows[t.labels[0]].results[0]["config"]
    workers = first["eval"]["workers"] or "one per core"
    return [f"Seconds per {first['plan']['actions']}-action episode, mean over the row's "
            f"episodes and seeds (one episode worker's wall time; workers: {workers}): "
            + ", ".join(f"`{label}` {s:.2f}" for label, s in seconds.items()) + ".\n"]


def gap_label(t: Table, label: str) -> str:
    """A G row's label, naming its oracle where it is not the reference one."""
    oracle = t.plan.gap_oracle(label)
    return label if oracle == "oracle" else f"{label} (vs {oracle})"


def counts_line(summaries: dict[str, stats.NestedSummary], keys: list[str]) -> str:
    """"90° 10 from 10 starts, …, all 50 from 10 starts": episodes and distinct start states
    behind each entry."""
    return ", ".join(f"{goal_label(k)} {summaries[k].n_episodes} from "
                     f"{summaries[k].n_clusters} start{'s' if summaries[k].n_clusters != 1 else ''}"
                     for k in keys if k in summaries)


def gap_section(t: Table) -> list[str]:
    """Gap closure G per goal and pooled, normalised by the oracle on the same episodes."""
    if not t.gaps:
        return []
    first = next(iter(t.gaps.values()))
    matched = [label for label in t.gaps if t.plan.gap_oracle(label) != "oracle"]
    note = (" Rows marked *vs oracle K=N* plan with more candidates than the reference "
            "oracle's K = " f"{t.plan.oracle_candidates}" " and are normalised by an oracle "
            "that searches their own K instead (`eval.oracle_match`), the others by `oracle`."
            if matched else "")
    return ["\nGap closure G = (noop − row) / (noop − oracle): the share of the gap "
            "between doing nothing and the greedy one-step oracle that the row closes "
            "(1 = as good as the oracle, 0 = no better than noop, < 0 worse), a ratio of "
            "mean errors per goal and over all episodes pooled (*all*), mean ± 95% "
            "two-level bootstrap interval (training seeds, then start states with all the "
            "episodes that share one); **bold**: the interval excludes 0. "
            "Normalised by the oracle on the same episodes, numerator and denominator "
            f"alike (episodes and distinct start states: "
            f"{counts_line(first, list(t.goals) + [stats.POOLED])}).{note}\n",
            paired_table({gap_label(t, label): g for label, g in t.gaps.items()},
                         goals=t.columns + (stats.POOLED,), header="G")]


def _percent(s: stats.NestedSummary | None) -> str:
    return "–" if s is None else format_nested(s, 0) + " %"


def absolute_section(t: Table) -> list[str]:
    """G pooled beside the absolute measures: success rates at the two thresholds and the
    order-free chamfer distance, with the episodes and start states behind them."""
    if not t.gaps:
        return []
    thresholds = t.plan.cfg.eval.success_thresholds_mm()
    n_links = int(t.rows[t.labels[0]].results[0]["config"]["sim"]["n_links"])
    head = ["G (all)", *[f"success < {x:g} mm" for x in thresholds], "chamfer (mm)",
            "episodes (starts)"]
    lines = ["| row | " + " | ".join(head) + " |", "|---|" + "---:|" * len(head)]
    for label in t.labels:
        errors = t.errors[label]
        rates = [t.pooled({g: succeeded(e, n_links, x) * 100 for g, e in errors.items()},
                          errors) for x in thresholds]
        chamfer = t.chamfers.get(label, {})
        done = {g: chamfer[g][..., ran(errors[g])] for g in chamfer}
        complete = bool(chamfer) and all(np.isfinite(v).all() for v in done.values())
        mm = t.pooled({g: c * MM_PER_M for g, c in chamfer.items()}, errors) \
            if complete else None
        gap = t.gaps.get(label)
        g_cell = ("reference" if t.is_reference(label) else "–") if gap is None else \
            format_nested(gap[stats.POOLED])
        n = rates[0]
        lines.append(f"| {gap_label(t, label) if gap else label} | {g_cell} | "
                     + " | ".join(_percent(r) for r in rates)
                     + f" | {'–' if mm is None else format_nested(mm, 1)} | "
                     + (f"{n.n_episodes} ({n.n_clusters})" if n else "–") + " |")
    return [f"\nG beside absolute measures, pooled over the goals, each row on the episodes it "
            f"ran: the share of episodes whose final geom error per link is below "
            f"{' and '.join(f'{x:g} mm' for x in thresholds)} (`eval.success_strict_mm`, "
            "`eval.success_loose_mm`; docs/evaluation.md, \"Success rates\"), and the "
            "symmetric chamfer distance between the final and the goal links (mean distance "
            "to the nearest link of the other rope; blind to link order), mean ± 95% "
            "interval resampling training seeds and start states; the last column: episodes "
            "and distinct start states behind the success rates.\n", "\n".join(lines) + "\n"]


def difference_pairs(t: Table) -> list[tuple[str, str]]:
    """(row, reference): each method against noop and the oracle, ours against cfm, each
    variant against its own method, and each row against its latent oracle."""
    errors = t.errors
    refs = [c for c in CONTROLLERS.names() if c in errors and t.is_reference(c)]
    # against the oracle: the one that normalises the row's G (its own K when matched)
    pairs = [(m, t.plan.gap_oracle(m) if CONTROLLERS.get(ref).meta.get("oracle") else ref)
             for ref in refs for m in t.methods]
    pairs = [(m, ref) for m, ref in pairs if ref in errors]
    if "ours" in errors and "cfm" in errors:
        pairs.append(("ours", "cfm"))
    pairs += [(label, base) for label, overrides in t.variants.items() if label in errors
              for base in [o.split("=", 1)[1] for o in overrides
                           if o.startswith("model.method=")] if base in errors]
    # each row's true-dynamics ceiling against the row: what its own dynamics cost it
    pairs += [(row, oracle) for oracle, row in t.plan.latent_oracle_rows().items()
              if oracle in errors and row in errors]
    return pairs


def differences_section(t: Table) -> list[str]:
    """Paired differences of the final error on the same episodes."""
    diffs = {}
    for a, b in difference_pairs(t):
        ea, eb, starts = on_common(t.errors[a], t.errors[b], t.starts)
        diffs[f"{a} − {b}"] = stats.by_goal(stats.nested_difference, ea, eb, goals=t.goals,
                                            clusters=starts)
    if not diffs:
        return []
    return ["\nPaired differences of the final geom error on the same episodes (row "
            "minus reference; negative = the row ends closer to the goal), mean ± 95% "
            "two-level bootstrap interval (training seeds of each method drawn "
            "independently, start states drawn once for both: docs/evaluation.md); "
            "**bold**: the interval excludes 0; *all*: every episode of every goal "
            "pooled."
            + (" `− noop`: does the model beat doing nothing? `− oracle`: how far is it "
               "from the greedy one-step bound?" if t.spec.full else "") + "\n",
            paired_table(diffs, goals=t.columns + (stats.POOLED,))]


def trace_section(t: Table) -> list[str]:
    """What the learned planners predicted against what happened (eval.trace)."""
    traces = {m: s for m in t.methods if (s := trace_summary(
        t.rows[m].episodes(), t.rows[m].results[0]["config"]["sim"]["drag_scale_m"]))
        is not None}
    if not traces:
        return []
    return [f"\nPlanning trace, actions 1–{EARLY} / the rest (all seeds' episodes): the "
            "executed drag, the model's predicted and realised decrease of its own "
            "distance to the goal per action, the true decrease of the geom error, and "
            "how often the planner chose the smallest drag on offer or predicted no "
            "gain at all (why planning stalls: docs/results.md).\n", trace_table(traces)]


def axis_table(rows: dict[str, Evaluations], goals: list[str]) -> str:
    """Per row and straight goal, where the final ropes point: the mean axis angle (circular,
    over doubled angles, since an axis has no head), its resultant length R (1 = every episode
    the same way, 0 = no preferred way) and the median elongation (`task.rope_axis`)."""
    named = list(straight_goal_angles(goals))
    lines = ["| row | " + " | ".join(f"{goal_label(g)} goal" for g in named) + " |",
             "|---|" + "---|" * len(named)]
    for label, row in rows.items():
        cells = []
        for g in named:
            axes = [rope_axis(np.asarray(e["final_links"])) for e in row.episodes()
                    if e["goal"] == g]
            turn = np.mean(np.exp(2j * np.radians([a for a, _ in axes])))
            angle = round(np.degrees(np.angle(turn)) / 2) % 180  # 179.8 reads 0, not 180
            cells.append(f"{angle}° (R {abs(turn):.2f}), "
                         f"×{np.median([x for _, x in axes]):.1f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def axis_section(t: Table) -> list[str]:
    """Where the final ropes point, for the methods, noop and the oracle."""
    if not straight_goal_angles(t.goals):
        return []
    shown = {label: t.rows[label]
             for label in t.methods + [c for c in t.labels if t.is_reference(c)]}
    return ["\nWhere the final ropes point, per named goal: the mean angle of the rope's "
            "principal axis (0° = the world x axis, as the goals), its consistency R "
            "(1 = every episode the same way, 0 = none) and the median elongation (×: "
            "about 20 for a straight rope, 1–4 crumpled; `task.rope_axis`). Tells "
            "\"laid straight, but the wrong way\" from \"not straightened\".\n",
            axis_table(shown, t.goals)]


def diagnostics_table(diagnostics: dict[str, list[Diagnostics | None]]) -> str:
    """One line per method with diagnostics: each quantity's mean over its runs' seeds."""
    lines = ["| method | " + " | ".join(q.name for q in QUANTITIES) + " |",
             "|---|" + "---:|" * len(QUANTITIES)]
    for label, per_seed in diagnostics.items():
        found = [d for d in per_seed if d is not None]
        if not found:
            continue
        cells = []
        for q in QUANTITIES:
            values = [v for d in found if (v := d.value(q)) is not None]
            cells.append(f"{np.mean(values):.2f}" if values else "–")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n" if len(lines) > 2 else ""


DIAGNOSTICS_TEXT = (
    "\nRepresentation diagnostics (no planner; held-out test frames, "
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
    "⊥; far below the truth's means the latent is flat near the goal); the action-"
    "ranking check (the same simulated candidate drags from held-out states for every run): "
    "the mean per-state Spearman ρ of the planner's score with the true geom error after "
    "each drag and the top-1 regret, with the model's own prediction (rank ρ, regret) and "
    "with the true next frames (true dyn.: the model's cost alone), and for a model with a "
    "change head or a descriptor head its own prediction under the cost anchored at the "
    "observed frames (anchored: plan.anchor_cost); mean over the row's seeds.\n")


def diagnostics_vs_planning(rows: dict[str, Evaluations],
                            diagnostics: dict[str, list[Diagnostics | None]],
                            pooled_g: dict[str, tuple[float, ...]],
                            variants: dict[str, tuple[str, ...]]) -> str:
    """Across trained runs, the Spearman correlation of each diagnostic with the run's pooled
    G: which property of a representation goes with planning well. One point per run and
    training seed; a row that only changes the planner (a `plan.` override) reuses its
    method's run and is left out, so no run counts twice. The p-value is a two-sided
    permutation test (seeded, so the report is reproducible)."""
    points: dict[str, tuple[float, Diagnostics]] = {}  # run name -> (G, diagnostics)
    for label, row in rows.items():
        if any(o.startswith("plan.") for o in variants.get(label, ())):
            continue
        for result, d, g in zip(row.results, diagnostics.get(label, ()),
                                pooled_g.get(label, ())):
            if d is not None and np.isfinite(g):
                points.setdefault(Path(result["run"]).name, (float(g), d))
    if len(points) < MIN_RUNS_FOR_CORRELATION:
        return ""
    rng = np.random.default_rng(0)
    lines = ["| diagnostic | Spearman ρ with G | p (permutation) | runs |", "|---|---:|---:|---:|"]
    names = list(next(iter(points.values()))[1].unitless())
    for name in names:
        pairs = [(g, v) for g, d in points.values() if (v := d.unitless()[name]) is not None]
        if len(pairs) < MIN_RUNS_FOR_CORRELATION:
            continue
        g, v = (np.array(x) for x in zip(*pairs))
        rho, p = stats.permutation_spearman(v, g, PERMUTATIONS, rng)
        if np.isfinite(rho):  # a diagnostic with one value for every run ranks nothing
            lines.append(f"| {name} | {rho:+.2f} | {p:.3f} | {len(pairs)} |")
    return "\n".join(lines) + "\n"


def diagnostics_section(t: Table) -> list[str]:
    """The diagnostics table, and which diagnostic goes with G across the runs."""
    table = diagnostics_table(t.diagnostics)
    if not table:
        return []
    parts = [DIAGNOSTICS_TEXT, table]
    pooled = {m: g[stats.POOLED].seed_means for m in t.methods if (g := (t.gaps or {}).get(m))}
    across = diagnostics_vs_planning({m: t.rows[m] for m in t.methods}, t.diagnostics, pooled,
                                     t.variants)
    if across:
        parts += ["\nWhich diagnostic goes with planning well: across the trained runs "
                  "(one point per run and training seed; rows that change only the planner "
                  "reuse a run and are left out), the Spearman rank correlation of each "
                  "diagnostic with the run's pooled G, and a two-sided permutation p-value "
                  f"({PERMUTATIONS:,} shuffles of G).\n", across]
    return parts


def figures_section(t: Table, cfg: dict[str, Any]) -> list[str]:
    """The error curves and Figure 5 (the first training seed of each row)."""
    from ropelab.eval.report import compare, write_comparison

    goal = cfg["study"]["figure_goal"]
    out = t.figures / t.name
    cmp = compare({label: row.dirs[0] for label, row in t.rows.items()})
    write_comparison(cmp, out, paper={m: t.spec.numbers().get(m, {}) for m in t.methods},
                     title=t.spec.title, goals=t.columns, figure_goal=goal)
    parts = [f"\n![geom error vs action]({out.relative_to(t.study)}/curves.png)\n"]
    if (out / "figure5.png").is_file():
        parts.append(f"\n*Figure 5 ({t.spec.condition}): every method toward the "
                     f"{goal_label(goal)} goal, a frame every 4 actions (rows: methods, "
                     "first training seed; last column: the goal).*\n\n"
                     f"![Figure 5]({out.relative_to(t.study)}/figure5.png)\n")
    return parts
