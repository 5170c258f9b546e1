"""Typed configuration: one dataclass per concern, loaded from YAML/JSON and CLI overrides.

Field comments are the documentation (`field_docs` hands them to the CLI's --help): units in
the name or the comment, paper-derived values cite their source (CFM =
wilson1yan/contrastive-forward-model and its rope_dr.{xml,py}). A profile in configs/ is a YAML
file with one section per dataclass; `load_profile` reads it, `apply_overrides` applies
`section.field=value` strings, `to_dict` / `from_dict` round-trip.

Methods own their settings: each method module (ropelab.models) declares a `MethodConfig`
subclass, and the method registry parses a `model:` section with the class of the method it
names. `model:` holds the settings of the method a run trains (`model.method`); `models:` holds
settings per method name for a config that runs several (the study) or switches (`--method`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import io
import json
import textwrap
import tokenize
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar, get_type_hints

import yaml

from ropelab.task import FIGURE5_GOAL, PAPER_GOALS, ROPE_RGB_THRESHOLD
from ropelab.utils.errors import UserError


def key_neutral(default: Any) -> Any:
    """A config field added after results were keyed by `config_hash`: at `default`, which must
    keep the behaviour from before the field existed, it is left out of the hash, so that study
    directories and runs made before it keep their keys (and are reused, not redone)."""
    return field(default=default, metadata={"key_neutral": True})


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


@dataclass
class RandomizationConfig:
    """Domain randomization ranges, drawn once per trajectory from the trajectory's seed.

    Whether DR is on is decided where it is used (`DataConfig.dr`, `EvalConfig.dr`); worlds
    take `randomization=None` for no DR.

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
    dr: bool = False  # domain randomization (see RandomizationConfig)


DEFAULT_METHOD = "ours"  # the paper's method


@dataclass
class MethodConfig:
    """A method's settings: the registry name, plus the fields of the method's own subclass.

    A method module subclasses this with the fields it reads (e.g. `ContrastiveConfig`); a
    method without settings of its own uses this class as is.
    """

    method: str = DEFAULT_METHOD  # registry name: a built-in method or a plugin's


@dataclass
class TrainConfig:
    """The one trainer (Adam; paper values)."""

    epochs: int = 30  # passes over the training split (paper: 30)
    batch_size: int = 128  # transitions per optimizer step (paper: 128, so 127 negatives)
    lr: float = 1e-3  # Adam learning rate (paper: 1e-3)
    weight_decay: float = 1e-6  # paper: 1e-6
    grad_clip: float = 20.0  # gradient-norm clip (CFM)
    warmup_steps: int = 0  # linear lr warm-up from 0 (measured: lengthens the contrastive start)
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
    precision: str = "auto"  # auto | fp32 | bf16 autocast for planning (bf16: ~4x on this CPU)
    project_predictions: bool = key_neutral(False)  # predictions onto the encoder's set (not paper)


@dataclass
class EvalConfig:
    """The paired evaluation: the same saved episode list for every method and controller."""

    goals: tuple[str, ...] = PAPER_GOALS  # goals: a list of 90,0,135,45,random (paper's order)
    episodes: int = 20  # episodes per goal (CFM: 1,000)
    seed: int = 0  # seeds the episode list
    workers: int = 0  # episode worker processes; 0 means all cores
    oracle_candidates: int = 100  # K for the (expensive) oracle controller
    oracle_cem_horizon: int = 3  # the oracle_cem controller: CEM over this many true-sim steps
    oracle_cem_iterations: int = 1  # its CEM rounds (each simulates K x horizon drags)
    # the oracle controllers on the first N episodes of each goal only (0 = all): a documented
    # subset when their cost would blow a budget; G is then normalised on that subset
    oracle_episodes: int = key_neutral(0)
    dr: bool = False  # draw the evaluation episodes under domain randomization


def _builtin_methods() -> tuple[str, ...]:
    from ropelab.models.registry import builtin_method_names

    return tuple(builtin_method_names())


def _default_model() -> MethodConfig:
    from ropelab.models.registry import default_config

    return default_config(DEFAULT_METHOD)


@dataclass
class StudyConfig:
    """What `ropelab reproduce` runs: which methods, controllers and tables."""

    methods: tuple[str, ...] = field(default_factory=_builtin_methods)  # default: built-in ones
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
    diagnostics: bool = False  # also `ropelab diagnose` every run (~20 s each on 2 cores)
    # Training-set sizes (transitions) of a scaling study: every method also trains on the
    # data set's first N transitions for each N, as the rows "METHOD n=N" (`scaling_label`;
    # the whole data set is the method's own row), with the same epochs, so gradient steps
    # per transition stay fixed; the report plots G against N. N must be a multiple of
    # data.length and at most the data set's size.
    scaling: tuple[int, ...] = ()
    scaling_methods: tuple[str, ...] = ()  # the methods of the scaling rows; () = all methods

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
        from ropelab.models.registry import default_config

        if name == self.model.method:
            return self.model
        return self.models.get(name) or default_config(name)

    def study_variants(self) -> dict[str, tuple[str, ...]]:
        """Every extra row: the scaling rows, then `study.variants` (label -> overrides)."""
        return {**self.scaling_variants(), **self.study.variants}

    def scaling_variants(self) -> dict[str, tuple[str, ...]]:
        """The `study.scaling` rows, smallest size first: label -> overrides (UserError for a
        size that is not a whole number of trajectories or exceeds the data set)."""
        out = {}
        full = self.data.trajectories * self.data.length
        for n in sorted(self.study.scaling):
            if n <= 0 or n % self.data.length or n > full:
                raise UserError(f"study.scaling: {n} transitions must be a positive multiple of "
                                f"data.length ({self.data.length}) and at most the data set's "
                                f"{full}")
            if n == full:
                continue  # the method's own row is that size
            for method in self.study.scaling_methods or self.study.methods:
                out[scaling_label(method, n)] = (f"model.method={method}",
                                                 f"train.trajectories={n // self.data.length}")
        return out


def scaling_label(method: str, transitions: int, full: int = 0) -> str:
    """The row label of `method` trained on `transitions` of the data set's `full`
    transitions (study.scaling): the method's own label for the whole data set."""
    return method if transitions == full else f"{method} n={transitions}"


T = TypeVar("T")


def to_dict(cfg: Any) -> dict[str, Any]:
    """A plain-JSON dict of a (nested) config dataclass; tuples become lists."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def _method_section(value: Any, where: str, name: str | None = None) -> MethodConfig:
    """A `model:` section (or the `models:` entry of method `name`), parsed by the registry
    with the config class of the method it names."""
    from ropelab.models.registry import parse_config

    if not isinstance(value, dict):
        raise UserError(f"config {where}: expected a mapping, got {value!r}")
    if name is not None:
        if value.get("method", name) != name:
            raise UserError(f"config {where}: method {value['method']!r} under {name!r}")
        value = {**value, "method": name}
    return parse_config(value, where)


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = getattr(tp, "__origin__", None)
    if tp is MethodConfig:
        return _method_section(value, where)
    if origin is dict:
        if not isinstance(value, dict):
            raise UserError(f"config {where}: expected a mapping, got {value!r}")
        if tp.__args__[1] is MethodConfig:  # `models:`, method name -> its settings
            return {str(k): _method_section(v, f"{where}.{k}", str(k)) for k, v in value.items()}
        return {str(k): _coerce(tp.__args__[1], v, f"{where}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise UserError(f"config {where}: expected a mapping, got {value!r}")
        return from_dict(tp, value, where)
    if origin is tuple:
        if isinstance(value, str):
            value = [v for v in value.split(",") if v]
        elif not isinstance(value, (list, tuple)):
            value = [value]  # one item, e.g. `--goals 90`, which YAML reads as the int 90
        args = tp.__args__
        inner = args[0]
        return tuple(_coerce(inner, v, where) for v in value)
    if tp is bool:
        if isinstance(value, str):
            if value.lower() in ("1", "true", "yes", "on"):
                return True
            if value.lower() in ("0", "false", "no", "off"):
                return False
            raise UserError(f"config {where}: expected true/false, got {value!r}")
        return bool(value)
    try:
        if tp is int:
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            return int(value)
        if tp is float:
            return float(value)
        if tp is str:
            return str(value)
    except (TypeError, ValueError):
        raise UserError(f"config {where}: expected {tp.__name__}, got {value!r}") from None
    return value


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Build `cls` from a dict, type-checking fields; unknown keys are an error."""
    hints = get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = set(data) - set(names)
    if unknown:
        raise UserError(f"config {where or cls.__name__}: unknown field(s) {sorted(unknown)}; "
                        f"fields: {', '.join(names)}")
    if cls is Config:
        data = _layer_model_section(data)
    kwargs = {k: _coerce(hints[k], v, f"{where}.{k}".lstrip(".")) for k, v in data.items()}
    return cls(**kwargs)


def _layer_model_section(data: dict[str, Any]) -> dict[str, Any]:
    """The `model:` section over the `models:` entry of the method it names: a profile's
    per-method settings apply to `ropelab train` too, and what `model:` says wins."""
    model, models = data.get("model") or {}, data.get("models") or {}
    if not isinstance(model, dict) or not isinstance(models, dict):
        return data  # _coerce names the bad section
    base = models.get(model.get("method", DEFAULT_METHOD)) or {}
    return {**data, "model": {**base, **model}} if isinstance(base, dict) else data


def load_config(path: str | Path) -> Config:
    """Load a Config from YAML or JSON (sections may be partial; the rest stays default)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"config file not found: {path}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise UserError(f"config file {path} is not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise UserError(f"config file {path}: expected a mapping of sections")
    data.pop("profile", None)
    return from_dict(Config, data)


PROFILE_DIR = Path(__file__).resolve().parents[2] / "configs"


def load_profile(name_or_path: str) -> Config:
    """Load a profile by name (configs/<name>.yaml) or by path."""
    path = Path(name_or_path)
    if not path.suffix:
        path = PROFILE_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            known = sorted(p.stem for p in PROFILE_DIR.glob("*.yaml")
                           if not p.stem.startswith("table"))
            raise UserError(f"unknown profile {name_or_path!r}; known: {', '.join(known)}")
    return load_config(path)


def apply_overrides(cfg: Config, overrides: list[str]) -> Config:
    """Apply `section.field=value` strings to a copy of `cfg`: `train.epochs=3`, the run's
    method `model.z_dim=16`, a named method's `models.planet.free_nats=1`.

    `model.method=NAME` (the `--method` flag) naming another method than `cfg.model.method`
    starts the model section afresh, from NAME's `models` entry or its defaults: the settings
    of one method are not another's. Model fields are checked against the method's own.
    """
    data = to_dict(cfg)
    model: dict[str, Any] = {}
    per_method: list[tuple[str, str, Any]] = []
    for item in overrides:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise UserError(f"override {item!r}: expected section.field=value")
        key, text = item.split("=", 1)
        section, name = key.split(".", 1)
        value = yaml.safe_load(text) if text else text
        if section == "model":
            model[name] = value
        elif section == "models":
            method, _, name = name.partition(".")
            if not name:
                raise UserError(f"override {item!r}: expected models.METHOD.field=value")
            per_method.append((method, name, value))
        elif section not in data or name not in data[section]:
            raise UserError(f"override {item!r}: no config field {key}")
        else:
            data[section][name] = value
    for method, name, value in per_method:
        data["models"].setdefault(method, {})[name] = value
    method = model.get("method", cfg.model.method)
    if method != cfg.model.method:
        data["model"] = {}  # from_dict starts it from the `models` entry of `method`
    else:  # the run's own method: its `models` overrides are its settings too
        data["model"].update({n: v for m, n, v in per_method if m == method})
    data["model"].update(model)
    return from_dict(Config, data)


def field_docs(cls: type) -> dict[str, str]:
    """Field name -> the comment on its line in the class source (and its bases'): the
    documentation of a config field, which the CLI's --help reuses (CleanRL's pattern)."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):  # no source (a frozen build): --help goes without
            continue
        names = {f.name for f in dataclasses.fields(klass)}
        first: dict[int, str] = {}  # line -> its first name token
        for tok in tokenize.generate_tokens(io.StringIO(source).readline):
            if tok.type == tokenize.NAME:
                first.setdefault(tok.start[0], tok.string)
            elif tok.type == tokenize.COMMENT and first.get(tok.start[0]) in names:
                docs[first[tok.start[0]]] = tok.string.lstrip("#").strip()
    return docs


def save_config(cfg: Any, path: str | Path) -> None:
    """Write a config dataclass as YAML, atomically."""
    from ropelab.utils.io import atomic_write

    with atomic_write(path, "w") as f:
        yaml.safe_dump(to_dict(cfg), f, sort_keys=False)


def _hash_view(obj: Any) -> Any:
    """`to_dict`'s plain JSON, without the key-neutral fields that are at their default."""
    if dataclasses.is_dataclass(obj):
        return {f.name: _hash_view(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if not (f.metadata.get("key_neutral") and getattr(obj, f.name) == f.default)}
    if isinstance(obj, dict):
        return {str(k): _hash_view(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_hash_view(v) for v in obj]
    return obj


def config_hash(*parts: Any) -> str:
    """A short stable hash of config dataclasses/dicts: keys stages and resume checks."""
    blob = json.dumps([_hash_view(p) for p in parts], sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]
