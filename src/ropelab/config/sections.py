"""The config sections: one dataclass per concern, and `Config`, which holds them all.

Field comments are the documentation (`field_docs` hands them to the CLI's --help): units in
the name or the comment, paper-derived values cite their source (CFM =
wilson1yan/contrastive-forward-model and its rope_dr.{xml,py}; docs/paper.md).

Methods own their settings: `model:` holds the settings of the method a run trains
(`model.method`), parsed with that method's registered class (`config.methods`); `models:`
holds settings per method name for a config that runs several (the study) or switches
(`--method`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from ropelab.config import methods  # noqa: F401  (registers the built-in methods' settings)
from ropelab.config.base import (DEFAULT_METHOD, MethodConfig, builtin_method_names,
                                 default_method_config, key_neutral)
from ropelab.task import (FIGURE5_GOAL, GOAL_SETS, PAPER_GOALS, ROPE_RGB_THRESHOLD,
                          expand_goals)
from ropelab.utils.errors import UserError


@dataclass
class SimConfig:
    """The rope world (CFM's rope_dr.xml / rope_dr.py, re-derived, not copied)."""

    n_links: int = 25  # capsule links B0..B24
    link_radius_m: float = 0.008  # capsule radius (CFM size 0.008)
    link_half_length_m: float = 0.01  # capsule half-length (CFM size 0.01)
    link_spacing_m: float = 0.02  # distance between link centres
    link_mass_kg: float = 0.00563  # CFM's link mass
    joint_damping: float = 0.005  # CFM joint damping
    joint_stiffness: float = 0.0  # bending stiffness of inter-link joints (CFM: none)
    friction: tuple[float, float, float] = (1.0, 0.005, 0.001)  # slide, torsion, roll (CFM)
    timestep_s: float = 0.002  # MuJoCo default, as CFM's dm_control scene
    table_half_m: float = 0.3  # table is 0.6 x 0.6 m, walls at +-0.3 m (CFM)
    camera_height_m: float = 0.73  # fixed top-down camera (CFM)
    camera_fovy_deg: float = 45.0  # MuJoCo default fovy (CFM)
    image_size: int = 64  # observation is image_size x image_size RGB
    drag_scale_m: float = 0.075  # displacement (dx, dy) in [-1,1] times this (CFM)
    drag_tolerance_m: float = 0.025  # drag stops within this distance of the target (CFM)
    drag_max_steps: int = 40  # ... or after this many physics steps (CFM)
    drag_gain_n_per_m: float = 30.0  # xfrc = gain * (target - pos) on the picked link (CFM)
    settle_steps: int = 20  # physics steps with no force after a drag, so the image is at rest
    reset_force_n: float = 0.8  # reset: planar forces U(-f, f) on a few links (CFM)
    reset_force_links: tuple[int, ...] = (3, 8, 10, 20)  # links pushed at reset (CFM)
    reset_force_steps: int = 130  # steps with the reset forces on (CFM)
    reset_settle_steps: int = 50  # steps with no force after the reset forces (CFM)
    rope_rgb_threshold: int = ROPE_RGB_THRESHOLD  # rope mask: every channel > this (CFM)


RANDOMIZATION_LEVELS = ("none", "dr", "hard")  # mildest first (RandomizationConfig.level)


@dataclass
class RandomizationConfig:
    """Domain randomization ranges, drawn once per trajectory from the trajectory's seed.

    How much is randomized is a level (docs/evaluation.md, "Hard visuals"): `none`, `dr`
    (the ranges below, kept inside the colour bands that keep CFM's rope mask valid) or
    `hard` (rope and table colours over the full range, shadows, light outside the band,
    distractor objects: sim.randomize). `DataConfig.dr` and `EvalConfig.dr` are the older
    switch and mean "at least `dr`": a collection or an evaluation runs at the higher of
    `level` and what its `dr` asks for (`applied`), so `--dr` alone is today's DR and
    `--set randomization.level=hard` is hard with or without it. Worlds take the applied
    config, or None for no randomization.

    Ranges follow CFM's rope_dr.py where it has them; colours, texture and camera jitter are ours.
    """

    light_dir_jitter: float = 0.1  # +- on each light direction component (CFM)
    light_pos_jitter_m: float = 0.1  # +- on light position (CFM)
    light_diffuse_jitter: float = 0.3  # +- on diffuse intensity
    ambient_jitter: float = 0.5  # +- on ambient intensity around the default (CFM 0.5)
    specular_jitter: float = 0.1  # +- (CFM)
    rope_rgb_jitter: float = 0.1  # +- per channel on the rope colour, kept bright (see mask)
    table_rgb_jitter: float = 0.15  # +- per channel on the table colour
    table_texture: bool = True  # a random checker/noise texture on the table
    camera_pos_jitter_m: float = 0.01  # +- on camera x, y, z
    friction_jitter: tuple[float, float, float] = (0.5, 0.002, 0.0005)  # +- around friction (CFM)
    damping_extra_max: float = 1e-4  # damping += U(0, this) (CFM)
    mass_jitter_kg: float = 0.0005  # +- per link (CFM)
    inertia_jitter: float = 0.5e-7  # +- per link diagonal (CFM)
    level: str = key_neutral("none")  # none | dr | hard; the higher of this and a stage's `dr`

    def __post_init__(self) -> None:
        if self.level not in RANDOMIZATION_LEVELS:
            raise UserError(f"randomization.level {self.level!r}: use one of "
                            f"{', '.join(RANDOMIZATION_LEVELS)}")

    def applied(self, dr: bool) -> RandomizationConfig | None:
        """The config a world randomizes with when its stage's `dr` switch is `dr`: this one at
        the higher of `level` and (`dr` if dr else `none`), or None for no randomization."""
        rank = max(RANDOMIZATION_LEVELS.index(self.level), int(bool(dr)))
        return None if rank == 0 else replace(self, level=RANDOMIZATION_LEVELS[rank])


@dataclass
class DataConfig:
    """A collected data set: N trajectories of T random pick-and-drag actions."""

    out: str = "data/rope"  # data set directory
    trajectories: int = 20000  # training trajectories (paper: 20,000 x 10 = 200k transitions)
    length: int = 10  # actions per trajectory (paper: 10)
    test_trajectories: int = 0  # held-out trajectories; 0 means 10% of `trajectories`, >= 1
    shard_trajectories: int = 50  # trajectories per shard file (fixed: shards are seed-pure)
    workers: int = 0  # worker processes; 0 means all cores
    seed: int = 0  # base seed; shard i of split s uses child_seed(seed, s, i)
    dr: bool = False  # domain randomization: at least randomization.level dr (see there)
    # Same-state counterfactuals (data/collect.py): from every o_t with t < T, B - 1 drags
    # besides a_t, each from the restored state, stored as branch_*.npy (not in the paper)
    branches: int = key_neutral(1)  # B: drags simulated from each state (a_t, B-1 others); 1 = none
    branch_small: float = key_neutral(0.5)  # share of the B-1 drags made small (just above a no-op)
    # Planner-driven data (plan/collect.py): a trained run's MPC drives the last
    # planner_trajectories training trajectories toward goals drawn like training states
    planner: str = key_neutral("")  # run directory whose planner drives them; "" = random data
    planner_trajectories: int = key_neutral(0)  # N: the last N train trajectories, whole shards
    planner_epsilon: float = key_neutral(0.2)  # share of random drags in planner-driven ones
    # Held-out splits beyond `test` (data/splits.py), each from a seed stream of its own, so the
    # train and test bytes are those of a collection without them
    val_trajectories: int = key_neutral(0)  # validation split: checkpoint choice, screens; 0 = test
    confirm_trajectories: int = key_neutral(0)  # starts of the confirmation draw, one per episode
    # the simulator's rope segmentation of every frame, stored as masks.npy (privileged: for
    # training a perception part, never seen by a planner; docs/data-format.md)
    masks: bool = key_neutral(False)


DEFAULT_METHOD = "ours"  # the paper's method


@dataclass
class TrainConfig:
    """The one trainer (Adam; paper values)."""

    epochs: int = 30  # passes over the training split (paper: 30)
    batch_size: int = 128  # transitions per optimizer step (paper: 128, so 127 negatives)
    lr: float = 1e-3  # Adam learning rate (paper: 1e-3)
    weight_decay: float = 1e-6  # paper: 1e-6
    grad_clip: float = 20.0  # gradient-norm clip (CFM)
    warmup_steps: int = 0  # linear lr warm-up from 0 (delays the contrastive start: training.md)
    seed: int = 0  # training seed: model init and batch order
    device: str = "auto"  # auto (CUDA when present) | cpu | cuda
    precision: str = "auto"  # autocast: auto (bf16 where the hardware runs it) | fp32 | bf16
    channels_last: bool = True  # NHWC memory format for conv speed on CPU
    compile: bool = False  # torch.compile the model
    max_steps_per_epoch: int = 0  # 0 = full epoch; >0 caps steps (profiles that must be quick)
    num_workers: int = 0  # DataLoader worker processes
    figure_every: int = 1  # write the method's figure every this many epochs
    augment_shift: int = 0  # random-shift augmentation, pixels (DrQ: 4); 0 = off (the paper)
    augment_pairs: str = "same"  # same: one shift per transition or window | independent: per frame
    trajectories: int = key_neutral(0)  # train on the first N training trajectories; 0 = all


@dataclass
class PlanConfig:
    """Model-predictive control over a WorldModel."""

    candidates: int = 100  # K candidate actions per step (CFM: 100)
    horizon: int = 1  # planning horizon: 1 = the paper's one-step MPC; >1 = multi-step
    optimizer: str = "random"  # for horizon > 1: random (shooting) | cem
    cem_iterations: int = 3  # CEM refinement rounds
    cem_elites: int = 10  # CEM elite count
    actions: int = 20  # actions per episode (paper: 20)
    precision: str = "auto"  # auto | fp32 | bf16 autocast for planning (auto: bf16 where native)
    project_predictions: bool = key_neutral(False)  # predictions onto the encoder's set (not paper)
    # also offer "do nothing": when no candidate's predicted cost beats the current image's
    # (its outcome is known without a model), execute the zero action (VCD's no-op candidate)
    noop_candidate: bool = key_neutral(False)
    # a model that predicts a descriptor change (ours, cfm with the term change with a head, or
    # metric in mode descriptor): the cost of a candidate is the image cost's descriptor of
    # the current frame plus the change the model predicts, against the goal frame's own
    # descriptor; only the change is learned
    anchor_cost: bool = key_neutral(False)
    # a model with the part critic (model.terms.critic): a candidate's cost is the critic's
    # -phi(z_t, a) . psi(z_goal), from the current frame and its own drag (docs/training.md,
    # "The goal critic"); not with anchor_cost
    critic_cost: bool = key_neutral(False)


@dataclass
class EvalConfig:
    """The paired evaluation: the same saved episode list for every method and controller."""

    goals: tuple[str, ...] = PAPER_GOALS  # goals: a list of 90,0,135,45,random (paper's order)
    episodes: int = 20  # episodes per goal (CFM: 1,000)
    seed: int = 0  # seeds the episode list
    workers: int = 0  # episode worker processes; 0 means all cores
    # the oracle-K rule (study.plan): the reference searches at least as wide as any planner
    oracle_candidates: int = 0  # the oracles' K; 0 = the rows' largest plan.candidates
    # True: a row whose plan.candidates exceeds the oracle's K is normalised by an oracle
    # with its own K (the row "oracle K=N"); False: such a study is refused
    oracle_match: bool = key_neutral(False)  # G of such a row against an oracle of its K
    oracle_cem_horizon: int = 3  # the oracle_cem controller: CEM over this many true-sim steps
    oracle_cem_iterations: int = 1  # its CEM rounds (each simulates K x horizon drags)
    # the oracle controllers on the first N episodes of each goal only (0 = all): a documented
    # subset when their cost would blow a budget; G is then normalised on that subset
    oracle_episodes: int = key_neutral(0)
    dr: bool = False  # draw the evaluation episodes under domain randomization
    # success: the final geom error per link (mm) below a threshold (docs/evaluation.md,
    # "Success rates"): strict is about the greedy oracle's own finish on straight goals,
    # loose about the goal's shape roughly laid in place
    success_strict_mm: float = key_neutral(10.0)  # half the 20 mm link spacing
    success_loose_mm: float = key_neutral(40.0)  # two link spacings, 8% of the 0.5 m rope

    def success_thresholds_mm(self) -> tuple[float, float]:
        """(strict, loose) thresholds of the per-link final geom error, mm."""
        return self.success_strict_mm, self.success_loose_mm

    def oracle_k(self, plan_candidates: int) -> int:
        """The oracle's K: `oracle_candidates`, or `plan_candidates` when that is 0 (auto)."""
        return self.oracle_candidates or plan_candidates

    def __post_init__(self) -> None:
        # a goal set (task.GOAL_SETS, e.g. "shapes") stands for its goals, so that every
        # reader of `goals` (episodes, the cost estimate, the report) sees goal names
        self.goals = expand_goals(self.goals)


def _default_model() -> MethodConfig:
    return default_method_config(DEFAULT_METHOD)


STUDY_CONDITIONS = ("nodr", "dr", "hard")  # study.conditions: the randomization of each
NAMED_GOALS = "named"  # study.goal_sets: the profile's own eval.goals


@dataclass
class StudyConfig:
    """What `ropelab reproduce` runs: which methods, controllers and tables."""

    methods: tuple[str, ...] = field(  # default: the built-in ones
        default_factory=lambda: tuple(builtin_method_names()))
    controllers: tuple[str, ...] = ("random", "noop", "oracle")  # reference controllers
    dr: bool = True  # Table 2: also collect a DR data set, train on it, evaluate under DR
    figure_goal: str = FIGURE5_GOAL  # the goal of the report's Figure-5 grid
    seeds: tuple[int, ...] = (0,)  # training seeds of every method (train.seed is overridden)
    single_seed_methods: tuple[str, ...] = ()  # methods (or variants) trained with seeds[0] only
    # Extra rows beyond the paper's: label -> `section.field=value` overrides of this config,
    # one of them model.method=NAME, e.g. {"ours cem h3": ["model.method=ours",
    # "plan.horizon=3", "plan.optimizer=cem"]}. Trained (a run whose model and training
    # settings equal another's is reused) and evaluated like a method, on the same episodes.
    variants: dict[str, tuple[str, ...]] = field(default_factory=dict)
    diagnostics: bool = False  # also `ropelab diagnose` every run (cheap beside its training)
    # the diagnostics' action-ranking check (eval.ranking), as `ropelab diagnose
    # --ranking-states / --ranking-candidates` sets it
    ranking_states: int = key_neutral(120)  # held-out states (at most the test split's)
    ranking_candidates: int = key_neutral(32)  # simulated candidate drags per state
    # Training-set sizes (transitions) of a scaling study: every method also trains on the
    # data set's first N transitions for each N, as the rows "METHOD n=N" (study.plan;
    # the whole data set is the method's own row), with the same epochs, so gradient steps
    # per transition stay fixed; the report plots G against N. N must be a multiple of
    # data.length and at most the data set's size.
    scaling: tuple[int, ...] = ()
    scaling_methods: tuple[str, ...] = ()  # the methods of the scaling rows; () = all methods
    # also evaluate every trained row with the latent_oracle controller (the true simulator's
    # next frames scored by the row's own distance: the ceiling of its cost), as the row
    # "LABEL latent_oracle", on the oracle's episodes with the oracle's K
    latent_oracle: bool = key_neutral(False)
    # The confirmation draw (`ropelab reproduce --confirm`; docs/evaluation.md, "Selection and
    # confirmation"): these rows and controllers (() = all; noop and oracle always, for G) run
    # again, with the same trained runs, on episodes of eval seed `confirm_seed` whose starts
    # are the data set's confirm split, one start per episode
    confirm_rows: tuple[str, ...] = key_neutral(())
    confirm_seed: int = key_neutral(1)  # eval.seed of the confirmation draw (selection: eval.seed)
    # The row the report's benchmark table compares every row with: a column per table of
    # the paired difference of final errors on the same episodes, row minus this one ("" =
    # no such column), e.g. the threshold planner that a learned cost must beat
    benchmark_reference: str = key_neutral("")
    # The benchmark's axes (docs/evaluation.md, "The benchmark"). Conditions: each collects a
    # data set, trains every row on it and evaluates under it: nodr, dr (Table 2) and hard
    # (randomization.level hard, picks on the rope's segmentation); () = nodr, and dr when `dr`.
    conditions: tuple[str, ...] = key_neutral(())
    # Goal sets every row of every condition is also evaluated toward, each on an episode list
    # of its own in results/CONDITION-SET/: `named` is the profile's eval.goals, any other a
    # goal set's name (task.GOAL_SETS, e.g. shapes); () = named only
    goal_sets: tuple[str, ...] = key_neutral(())
    # the rows and controllers evaluated toward the goal sets beyond `named` (() = all; noop
    # and the oracles always, for G), so a study with many rows can keep them to its headline
    goal_set_rows: tuple[str, ...] = key_neutral(())

    def __post_init__(self) -> None:
        bad = [c for c in self.conditions if c not in STUDY_CONDITIONS]
        if bad:
            raise UserError(f"study.conditions {bad}: use some of {', '.join(STUDY_CONDITIONS)}")
        bad = [g for g in self.goal_sets if g != NAMED_GOALS and g not in GOAL_SETS]
        if bad:
            raise UserError(f"study.goal_sets {bad}: use {NAMED_GOALS} (the profile's "
                            f"eval.goals) or a goal set: {', '.join(GOAL_SETS)}")

    def study_conditions(self) -> tuple[str, ...]:
        """The conditions the study runs, in this order: `conditions`, or from `dr`."""
        return self.conditions or (("nodr", "dr") if self.dr else ("nodr",))

    def study_goal_sets(self) -> tuple[str, ...]:
        """The goal sets every condition is evaluated toward, `named` first."""
        return tuple(dict.fromkeys((NAMED_GOALS, *self.goal_sets)))

    def method_seeds(self, method: str) -> tuple[int, ...]:
        """The training seeds `method` runs with in the study."""
        return self.seeds[:1] if method in self.single_seed_methods else self.seeds


@dataclass
class Config:
    """Everything a stage needs; profiles fill it, the CLI overrides it."""

    sim: SimConfig = field(default_factory=SimConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    data: DataConfig = field(default_factory=DataConfig)
    model: MethodConfig = field(default_factory=_default_model)  # the method a run trains
    models: dict[str, MethodConfig] = field(default_factory=dict)  # settings per method name
    train: TrainConfig = field(default_factory=TrainConfig)
    plan: PlanConfig = field(default_factory=PlanConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    study: StudyConfig = field(default_factory=StudyConfig)

    def method_config(self, name: str) -> MethodConfig:
        """The settings method `name` runs with: `model` if it is the run's method, else its
        `models` entry, else its defaults (UserError for an unknown name)."""
        if name == self.model.method:
            return self.model
        return self.models.get(name) or default_method_config(name)
