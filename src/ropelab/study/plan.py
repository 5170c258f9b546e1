"""The study plan: every row and stage of `ropelab reproduce`, derived once from the config.

Pure: it runs nothing and writes nothing. `Study.run` (study.run) executes its stages,
`estimate` (study.estimate) prices them and the report (ropelab.report) reads the same names,
so the layout of a study directory is defined here only:

```
STUDY/data/{nodr,dr,hard}-KEY/                 collect/CONDITION
STUDY/runs/METHOD[-seedN]-CONDITION-KEY/       train/LABEL/CONDITION[/seedN]
STUDY/results/CONDITION/SLUG[-seedN]-KEY/      eval/LABEL/CONDITION[/seedN]
STUDY/results/CONDITION-SET/SLUG[-seedN]-KEY/  eval/LABEL/CONDITION-SET[/seedN]
STUDY/diagnostics/CONDITION/RUN/               diagnose/LABEL/CONDITION[/seedN]
STUDY/results/TABLE-confirm/episodes-KEY/      confirm/episodes/TABLE
STUDY/results/TABLE-confirm/SLUG[-seedN]-KEY/  confirm/eval/LABEL/TABLE[/seedN]
```

The conditions (`study.conditions`, else nodr and with `study.dr` dr) each collect a data set,
train every row on it and evaluate under it; `hard` collects and evaluates at
`randomization.level` hard. The goal sets (`study.goal_sets`): the profile's `eval.goals`
(`named`) and each further set (e.g. `shapes`), toward which every row of a condition is
evaluated again with the same runs, on an episode list of its own, in results/CONDITION-SET/.
A TABLE is one condition x goal set: CONDITION for the named goals, else CONDITION-SET
(`table_name`); every row and the oracles of a TABLE run the same episodes and candidates.

The last two are the confirmation draw (`confirm_stages`, run by `ropelab reproduce
--confirm`; docs/evaluation.md, "Selection and confirmation"): the selection's eval stages of
the `study.confirm_rows`, again with the same runs, on an episode list drawn from the data
set's confirm split with eval seed `study.confirm_seed`.

Each KEY hashes everything that decides the stage's output, so editing the profile reruns
exactly the stages it affects. Rows: the methods, the `study.variants` (a method with
overrides) and the `study.scaling` sizes; a row whose training equals an earlier row's
(a plan-only variant) reuses that run: its train stage is marked `reuses`.

The oracle-K rule: G's reference, the oracle, must search at least as wide as every planner it
normalises, or G measures a search handicap as model quality (a row with more candidates than
the oracle can exceed 1 without a better model). `eval.oracle_candidates` 0 takes the largest
`plan.candidates` among the rows; a K below a row's is refused, unless `eval.oracle_match`
asks for an oracle with each such row's own K (`matched_oracles`), which normalises that
row's G (`gap_oracle`) and shows in the report's tables as the row "oracle K=N".
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

from ropelab.config import Config, apply_overrides, config_hash
from ropelab.config.sections import NAMED_GOALS, RandomizationConfig
from ropelab.data.identity import key_view
from ropelab.data.sim_version import installed_mujoco
from ropelab.plan.controllers import CONTROLLERS
from ropelab.task import expand_goals
from ropelab.utils.errors import UserError

# plan settings that change the planner's cost, so that its latent oracle differs too
COST_PLAN_KEYS = ("plan.anchor_cost=",)

CONDITIONS = ("nodr", "dr")  # without and with domain randomization (Tables 1 and 2)
HARD = "hard"  # the condition of the hard visuals (randomization.level hard)
CONFIRM_SUFFIX = "-confirm"  # results/CONDITION-confirm/: the confirmation draw's results
CONFIRM_ALWAYS = ("noop", "oracle")  # confirmed with any row: G is normalised by them


def seed_suffix(seed: int, sep: str) -> str:
    """"" for training seed 0 (stage and directory names as in a one-seed study), else
    `sep` + "seed<N>"."""
    return f"{sep}seed{seed}" if seed else ""


def scaling_label(method: str, transitions: int, full: int = 0) -> str:
    """The row label of `method` trained on `transitions` of the data set's `full`
    transitions (study.scaling): the method's own label for the whole data set."""
    return method if transitions == full else f"{method} n={transitions}"


def table_name(condition: str, goal_set: str = NAMED_GOALS) -> str:
    """The results directory (and stage-name part) of `condition`'s evaluations toward
    `goal_set`: the condition itself for the profile's own goals, else CONDITION-SET."""
    return condition if goal_set == NAMED_GOALS else f"{condition}-{goal_set}"


def matched_oracle_label(candidates: int) -> str:
    """The row of the oracle run with `candidates` for the rows of that K (eval.oracle_match)."""
    return f"oracle K={candidates}"


def latent_oracle_label(label: str) -> str:
    """The row of `label`'s runs planned with the latent_oracle controller."""
    return f"{label} latent_oracle"


@dataclass(frozen=True)
class Row:
    """A table row that plans with a trained model: a method, a variant or a scaling size."""

    label: str  # "ours", "ours cem h3", "ours n=2000"
    method: str  # the registry name it trains
    cfg: Config  # the study's config with the row's overrides applied
    overrides: tuple[str, ...]  # `section.field=value` (empty for a method's own row)
    seeds: tuple[int, ...]  # training seeds
    kind: str  # "method" | "variant" | "scaling"


@dataclass(frozen=True)
class Stage:
    """One stage: its stages.json name, its output directory (relative to the study), and
    what it runs."""

    name: str
    kind: str  # "collect" | "train" | "eval" | "diagnose" | "episodes" (a confirmation draw)
    condition: str
    path: str
    cfg: Config  # the config the stage runs with
    label: str = ""  # the row or controller
    seed: int = 0
    method: str = ""  # train: the method trained
    run: str = ""  # eval / diagnose of a model: the run's path; train: its own
    controller: str = ""  # eval of a controller
    data: str = ""  # the condition's data set path
    episodes: str = ""  # eval: the episode list it reuses ("" for the first, which writes it)
    reuses: str = ""  # train: an earlier stage that makes the same run (nothing to do)
    goal_set: str = NAMED_GOALS  # eval, episodes: the goals it plans toward (study.goal_sets)

    @property
    def table(self) -> str:
        """The results directory its evaluation belongs to (`table_name`)."""
        return table_name(self.condition, self.goal_set)


class StudyPlan:
    """The rows and stages of the study `cfg`. Resolving them (`rows`, `stages`) checks every
    name and override (UserError for a bad one) and loads the methods' settings; the layout
    facts (`conditions`, `controllers`, `variant_overrides`) read the config alone, so the
    report needs no method's code."""

    def __init__(self, cfg: Config) -> None:
        self.cfg = cfg

    @property
    def conditions(self) -> tuple[str, ...]:
        return self.cfg.study.study_conditions()

    @property
    def goal_sets(self) -> tuple[str, ...]:
        """`named` (the profile's eval.goals) first, then the study's other goal sets."""
        return self.cfg.study.study_goal_sets()

    def goals_of(self, goal_set: str) -> tuple[str, ...]:
        """The goals of `goal_set`: the profile's eval.goals for `named`."""
        return self.cfg.eval.goals if goal_set == NAMED_GOALS else expand_goals((goal_set,))

    @property
    def tables(self) -> list[tuple[str, str]]:
        """(condition, goal set) of every results table, in plan order."""
        return [(c, g) for c in self.conditions for g in self.goal_sets]

    @property
    def controllers(self) -> list[str]:
        """The reference controllers, noop first (it writes the episode list)."""
        return ["noop"] + [c for c in self.cfg.study.controllers if c != "noop"]

    # ---- rows --------------------------------------------------------------------------
    def scaling_overrides(self) -> dict[str, tuple[str, ...]]:
        """The `study.scaling` rows, smallest size first: label -> overrides."""
        cfg, out = self.cfg, {}
        full = cfg.data.trajectories * cfg.data.length
        for n in sorted(cfg.study.scaling):
            if n <= 0 or n % cfg.data.length or n > full:
                raise UserError(f"study.scaling: {n} transitions must be a positive multiple of "
                                f"data.length ({cfg.data.length}) and at most the data set's "
                                f"{full}")
            if n == full:
                continue  # the method's own row is that size
            for method in cfg.study.scaling_methods or cfg.study.methods:
                out[scaling_label(method, n)] = (f"model.method={method}",
                                                 f"train.trajectories={n // cfg.data.length}")
        return out

    def _variant(self, label: str, overrides: tuple[str, ...], kind: str) -> Row:
        study = self.cfg.study
        if label in study.methods or label in study.controllers:
            raise UserError(f"study.variants: {label!r} is already a method or controller")
        methods = [o.split("=", 1)[1] for o in overrides if o.startswith("model.method=")]
        if not methods:
            raise UserError(f"study.variants.{label}: name its method with model.method=NAME")
        cfg = apply_overrides(self.cfg, list(overrides))
        cfg.method_config(cfg.model.method)
        return Row(label, cfg.model.method, cfg, tuple(overrides), study.method_seeds(label),
                   kind)

    def variant_overrides(self) -> dict[str, tuple[str, ...]]:
        """label -> overrides of the study's variants (not the scaling rows)."""
        return {label: tuple(o) for label, o in self.cfg.study.variants.items()}

    def latent_oracle_rows(self) -> dict[str, str]:
        """The latent_oracle row of each method and variant -> that row's label. A variant
        that changes how the planner searches (a `plan.` override other than the cost's
        `plan.anchor_cost`) scores true next frames as the row it varies does: no row of its
        own."""
        if not self.cfg.study.latent_oracle:
            return {}
        variants = [label for label, o in self.variant_overrides().items()
                    if not any(x.startswith("plan.") and not x.startswith(COST_PLAN_KEYS)
                               for x in o)]
        return {latent_oracle_label(label): label
                for label in list(self.cfg.study.methods) + variants}

    @cached_property
    def rows(self) -> list[Row]:
        """Scaling rows (smallest first, so an interrupted scaling study has its cheap sizes
        done), the methods, then the other variants."""
        study = self.cfg.study
        for method in study.methods:  # an unknown name fails before any stage runs
            self.cfg.method_config(method)
        for name in study.controllers:
            CONTROLLERS.get(name)
        scaling = [self._variant(label, o, "scaling")
                   for label, o in self.scaling_overrides().items()]
        variants = [self._variant(label, tuple(o), "variant")
                    for label, o in study.variants.items()]
        methods = [Row(m, m, self.cfg, (), study.method_seeds(m), "method")
                   for m in study.methods]
        return scaling + methods + variants

    def row(self, label: str) -> Row | None:
        return next((r for r in self.rows if r.label == label), None)

    # ---- the oracle-K rule -----------------------------------------------------------------
    def row_candidates(self) -> dict[str, int]:
        """Each planning row's K (`plan.candidates`, a variant's override of it included), from
        the config alone (the report reads it without the methods' code)."""
        cfg = self.cfg
        labels = (list(self.scaling_overrides()) + list(cfg.study.methods)
                  + list(self.variant_overrides()))
        out = {}
        for label in labels:
            k = cfg.plan.candidates
            for o in self.variant_overrides().get(label, ()):
                if o.startswith("plan.candidates="):
                    try:
                        k = int(o.split("=", 1)[1])
                    except ValueError:
                        raise UserError(f"study.variants.{label}: {o!r} is not a whole "
                                        "number of candidates") from None
            out[label] = k
        return out

    @property
    def oracle_candidates(self) -> int:
        """The reference oracle's K: `eval.oracle_candidates`, or with 0 the rows' largest K
        (`plan.candidates` in a study without rows)."""
        widest = max(self.row_candidates().values(), default=self.cfg.plan.candidates)
        return self.cfg.eval.oracle_k(widest)

    def check_oracle_k(self) -> None:
        """UserError when the oracle searches fewer candidates than a row's planner and the
        profile did not opt in to matched oracles (`eval.oracle_match`)."""
        if "oracle" not in self.controllers or self.cfg.eval.oracle_match:
            return
        k = self.oracle_candidates
        wider = {label: n for label, n in self.row_candidates().items() if n > k}
        if wider:
            label, n = max(wider.items(), key=lambda item: item[1])
            raise UserError(f"eval.oracle_candidates={k} is below plan.candidates={n} of row "
                            f"{label!r}: G's oracle must search at least as wide as every "
                            f"planner; set eval.oracle_candidates={n} (or 0, the rows' largest "
                            "K), or eval.oracle_match=true for an oracle of each row's own K")

    def matched_oracles(self) -> dict[str, int]:
        """With `eval.oracle_match`: the label of an extra oracle for each row K above the
        reference oracle's -> that K, smallest first."""
        if "oracle" not in self.controllers or not self.cfg.eval.oracle_match:
            return {}
        k = self.oracle_candidates
        return {matched_oracle_label(n): n
                for n in sorted({n for n in self.row_candidates().values() if n > k})}

    def gap_oracle(self, label: str) -> str:
        """The oracle row that normalises `label`'s G: its matched oracle where it searches
        wider than the reference (`matched_oracles`), else "oracle"."""
        n = self.row_candidates().get(label, 0)
        matched = matched_oracle_label(n)
        return matched if matched in self.matched_oracles() else "oracle"

    # ---- paths -------------------------------------------------------------------------
    def condition_cfg(self, condition: str) -> Config:
        """The study's config with `condition`'s randomization: `hard` raises
        randomization.level to hard (nodr and dr keep the profile's, so their keys stay)."""
        if condition != HARD:
            return self.cfg
        return dataclasses.replace(self.cfg, randomization=dataclasses.replace(
            self.cfg.randomization, level=HARD))

    def data_cfg(self, condition: str) -> Config:
        """The config a condition's data set is collected with."""
        cfg = self.condition_cfg(condition)
        return dataclasses.replace(cfg, data=dataclasses.replace(cfg.data, dr=condition == "dr"))

    def data_path(self, condition: str, cfg: Config | None = None) -> str:
        """Named by a hash of what decides its bytes (`identity.key_view`: not the worker
        count or the output path) and the MuJoCo release, so an upgraded install collects
        anew (and so retrains and re-evaluates: those keys include this name). `cfg`: a
        row's own data config (`row_data_cfg`), else the condition's."""
        cfg = cfg or self.data_cfg(condition)
        key = config_hash(cfg.sim, key_view(cfg.data), randomized(cfg, cfg.data.dr),
                          installed_mujoco())
        return f"data/{condition}-{key}"

    def row_data_cfg(self, row: Row, condition: str) -> Config | None:
        """The collection config of a row whose overrides change the data (`data.branches`,
        planner-driven data), or None when it trains on the condition's data set. A planner
        `data.planner=@LABEL` names the first training seed's run of the row LABEL, which
        must come before this row."""
        base = self.data_cfg(condition)
        data = dataclasses.replace(row.cfg.data, dr=condition == "dr")
        if data.planner.startswith("@"):
            ref = self.row(data.planner[1:])
            if ref is None or self.rows.index(ref) >= self.rows.index(row):
                raise UserError(f"study.variants.{row.label}: data.planner={data.planner} must "
                                "name a row before it (a method or an earlier variant)")
            data = dataclasses.replace(data, planner=self.run_path(ref, condition, ref.seeds[0]))
        if key_view(data) == key_view(base.data):
            return None
        # no confirm split: the confirmation draw, like the selection's, is the condition's
        return dataclasses.replace(base, data=dataclasses.replace(data, confirm_trajectories=0))

    def train_cfg(self, row: Row, condition: str, seed: int) -> Config:
        base = row.cfg
        return dataclasses.replace(self.row_data_cfg(row, condition) or self.data_cfg(condition),
                                   model=base.method_config(row.method),
                                   train=dataclasses.replace(base.train, seed=seed))

    def run_path(self, row: Row, condition: str, seed: int) -> str:
        cfg = self.train_cfg(row, condition, seed)
        data_name = self.data_path(condition, cfg).rsplit("/", 1)[1]
        key = config_hash(cfg.model, cfg.train, data_name)
        return f"runs/{row.method}{seed_suffix(seed, '-')}-{condition}-{key}"

    def eval_cfg(self, condition: str, plan_from: Config | None = None,
                 oracle_candidates: int = 0) -> Config:
        """The study's config under `condition`, planning with `plan_from`'s plan settings,
        the oracles searching `oracle_candidates` (default: the reference oracle's K)."""
        cfg = self.condition_cfg(condition)
        return dataclasses.replace(cfg, plan=(plan_from or cfg).plan,
                                   eval=dataclasses.replace(
                                       cfg.eval, dr=condition == "dr",
                                       oracle_candidates=oracle_candidates
                                       or self.oracle_candidates))

    def eval_path(self, label: str, condition: str, cfg: Config, who: str,
                  seed: int = 0, oracle: bool = False, goal_set: str = NAMED_GOALS) -> str:
        """`who`: the run's directory name or the controller. `eval.oracle_episodes` only
        changes what a true-simulator search runs: out of the other keys. The condition's
        data set name in the key stands for its randomization (`data_path`)."""
        eval_key = cfg.eval if oracle else dataclasses.replace(cfg.eval, oracle_episodes=0)
        data_name = self.data_path(condition).rsplit("/", 1)[1]
        key = config_hash(eval_key, cfg.plan, data_name, who)
        slug = label.replace(" ", "_")
        return f"results/{table_name(condition, goal_set)}/{slug}{seed_suffix(seed, '-')}-{key}"

    def toward(self, s: Stage, goal_set: str, episodes: str) -> Stage:
        """The named goals' eval stage `s` toward `goal_set` instead, with the same run or
        controller and settings, on the goal set's episode list `episodes`."""
        cfg = dataclasses.replace(s.cfg, eval=dataclasses.replace(
            s.cfg.eval, goals=self.goals_of(goal_set)))
        who = s.run.rsplit("/", 1)[1] if s.run else s.controller
        oracle = bool(s.controller) and CONTROLLERS.get(s.controller).meta.get("oracle", False)
        return dataclasses.replace(
            s, name=f"eval/{s.label}/{table_name(s.condition, goal_set)}"
                    f"{seed_suffix(s.seed, '/')}",
            path=self.eval_path(s.label, s.condition, cfg, who, s.seed, oracle, goal_set),
            cfg=cfg, episodes=episodes, goal_set=goal_set)

    # ---- stages ------------------------------------------------------------------------
    @cached_property
    def stages(self) -> list[Stage]:
        """Every stage in the order `Study.run` executes them (UserError when the oracle-K
        rule refuses the study)."""
        self.check_oracle_k()
        out: list[Stage] = []
        made: dict[str, str] = {}  # run path -> the train stage that makes it
        for condition in self.conditions:
            data = self.data_path(condition)
            first = len(out)
            out.append(Stage(f"collect/{condition}", "collect", condition, data,
                             self.data_cfg(condition), data=data))
            episodes = ""
            for c in self.controllers:
                cfg = self.eval_cfg(condition)
                oracle = CONTROLLERS.get(c).meta.get("oracle", False)
                path = self.eval_path(c, condition, cfg, c, oracle=oracle)
                out.append(Stage(f"eval/{c}/{condition}", "eval", condition, path, cfg,
                                 label=c, controller=c, data=data, episodes=episodes))
                episodes = episodes or f"{path}/episodes.json"
            for label, k in self.matched_oracles().items():
                cfg = self.eval_cfg(condition, oracle_candidates=k)
                out.append(Stage(f"eval/{label}/{condition}", "eval", condition,
                                 self.eval_path(label, condition, cfg, "oracle", oracle=True),
                                 cfg, label=label, controller="oracle", data=data,
                                 episodes=episodes))
            for row in self.rows:
                own = self.row_data_cfg(row, condition)
                row_data = self.data_path(condition, own) if own else data
                if own:  # a data set of the row's own: collected before its first training
                    out.append(Stage(f"collect/{row.label}/{condition}", "collect", condition,
                                     row_data, own, label=row.label, data=row_data,
                                     reuses=made.get(row_data, "")))
                    made.setdefault(row_data, out[-1].name)
                for seed in row.seeds:
                    suffix = seed_suffix(seed, "/")
                    run = self.run_path(row, condition, seed)
                    out.append(Stage(f"train/{row.label}/{condition}{suffix}", "train",
                                     condition, run, self.train_cfg(row, condition, seed),
                                     label=row.label, seed=seed, method=row.method, run=run,
                                     data=row_data, reuses=made.get(run, "")))
                    made.setdefault(run, out[-1].name)
                    cfg = self.eval_cfg(condition, row.cfg)
                    out.append(Stage(f"eval/{row.label}/{condition}{suffix}", "eval",
                                     condition, self.eval_path(row.label, condition, cfg,
                                                               run.rsplit("/", 1)[1], seed),
                                     cfg, label=row.label, seed=seed, method=row.method,
                                     run=run, data=row_data, episodes=episodes))
                    if latent_oracle_label(row.label) in self.latent_oracle_rows():
                        label = latent_oracle_label(row.label)
                        path = self.eval_path(label, condition, cfg, run.rsplit("/", 1)[1],
                                              seed, oracle=True)
                        out.append(Stage(f"eval/{label}/{condition}{suffix}", "eval",
                                         condition, path, cfg, label=label, seed=seed,
                                         method=row.method, run=run,
                                         controller="latent_oracle", data=row_data,
                                         episodes=episodes))
                    if self.cfg.study.diagnostics:  # of the run: a reused run's are reused
                        path = f"diagnostics/{condition}/{run.rsplit('/', 1)[1]}"
                        out.append(Stage(f"diagnose/{row.label}/{condition}{suffix}",
                                         "diagnose", condition, path, self.cfg,
                                         label=row.label, seed=seed, method=row.method,
                                         run=run, data=row_data, reuses=made.get(path, "")))
                        made.setdefault(path, out[-1].name)
            keep = self.goal_set_labels()
            named = [s for s in out[first:] if s.kind == "eval" and (keep is None
                                                                    or s.label in keep)]
            for goal_set in self.goal_sets[1:]:  # the same evaluations toward other goals
                own = ""  # the first (noop) draws the goal set's episode list
                for s in named:
                    out.append(self.toward(s, goal_set, own))
                    own = own or f"{out[-1].path}/episodes.json"
        reference = self.cfg.study.benchmark_reference
        if reference and reference not in {s.label for s in out if s.kind == "eval"}:
            raise UserError(f"study.benchmark_reference: {reference!r} is not among this "
                            "study's rows and controllers: "
                            + ", ".join(dict.fromkeys(s.label for s in out if s.kind == "eval")))
        return out

    def goal_set_labels(self) -> set[str] | None:
        """The rows and controllers evaluated toward the goal sets beyond `named`:
        `study.goal_set_rows` with noop and the oracles that normalise G (None: all)."""
        asked = self.cfg.study.goal_set_rows
        if not asked:
            return None
        references = set(CONFIRM_ALWAYS) | set(self.matched_oracles())
        return set(asked) | references

    # ---- the confirmation draw ---------------------------------------------------------
    def confirm_episodes(self, goal_set: str) -> int:
        """Episodes per goal of `goal_set`'s confirmation draw: `eval.episodes`, for a goal
        set beyond `named` at most as many as give each episode a start of its own from
        the confirm split (`data.confirm_trajectories`), so that the split, part of the data
        sets' keys, is sized for the named goals alone."""
        episodes = self.cfg.eval.episodes
        if goal_set == NAMED_GOALS:
            return episodes
        return min(episodes, self.cfg.data.confirm_trajectories // len(self.goals_of(goal_set)))

    def confirm_labels(self) -> list[str]:
        """The eval rows and controllers the confirmation draw reruns, in plan order:
        `study.confirm_rows` (all when empty), CONFIRM_ALWAYS and the matched oracles (both
        normalise G); UserError for a name that is not one of the study's."""
        labels = list(dict.fromkeys(s.label for s in self.stages if s.kind == "eval"))
        asked = self.cfg.study.confirm_rows
        unknown = [label for label in asked if label not in labels]
        if unknown:
            raise UserError(f"study.confirm_rows: {unknown} not among this study's rows and "
                            f"controllers: {', '.join(labels)}")
        keep = set(asked or labels) | set(CONFIRM_ALWAYS) | set(self.matched_oracles())
        return [label for label in labels if label in keep]

    def confirm_cfg(self, cfg: Config) -> Config:
        """`cfg` with the confirmation draw's eval seed."""
        return dataclasses.replace(cfg, eval=dataclasses.replace(
            cfg.eval, seed=self.cfg.study.confirm_seed))

    @cached_property
    def confirm_stages(self) -> list[Stage]:
        """The confirmation draw's stages, to run after `stages`: per table (condition x goal
        set) its episode list, then each confirmed eval stage of that table again on it, with
        the same run (no training), into results/TABLE-confirm/ under its selection key
        rehashed with the seed."""
        keep = set(self.confirm_labels())
        out: list[Stage] = []
        for condition, goal_set in self.tables:
            data = self.data_path(condition)
            cfg = self.confirm_cfg(self.eval_cfg(condition))
            cfg = dataclasses.replace(cfg, eval=dataclasses.replace(
                cfg.eval, goals=self.goals_of(goal_set),
                episodes=self.confirm_episodes(goal_set)))
            draw_key = config_hash(dataclasses.replace(cfg.eval, oracle_episodes=0),
                                   randomized(cfg, cfg.eval.dr), data.rsplit("/", 1)[1])
            table = table_name(condition, goal_set)
            root = f"results/{table}{CONFIRM_SUFFIX}"
            episodes = f"{root}/episodes-{draw_key}"
            out.append(Stage(f"confirm/episodes/{table}", "episodes", condition, episodes,
                             cfg, data=data, goal_set=goal_set))
            for s in self.stages:
                if s.kind != "eval" or s.table != table or s.label not in keep:
                    continue
                prefix, key = s.path.rsplit("/", 1)[1].rsplit("-", 1)
                path = f"{root}/{prefix}-{config_hash(key, self.cfg.study.confirm_seed)}"
                run_cfg = self.confirm_cfg(s.cfg)
                run_cfg = dataclasses.replace(run_cfg, eval=dataclasses.replace(
                    run_cfg.eval, episodes=cfg.eval.episodes))  # the list's count, as it runs
                out.append(dataclasses.replace(s, name=f"confirm/{s.name}", path=path,
                                               cfg=run_cfg, episodes=f"{episodes}/episodes.json"))
        return out


def randomized(cfg: Config, dr: bool) -> RandomizationConfig | None:
    """`cfg.randomization` where a stage with the `dr` switch `dr` randomizes (its level or
    `dr` above none: `RandomizationConfig.applied`), else None: what keys a data set or an
    episode draw, so that the unrandomized ones keep the keys they had before levels."""
    return cfg.randomization if cfg.randomization.applied(dr) else None
