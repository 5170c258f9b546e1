"""The machinery under every config section: typed parsing, hashing, field docs, and the
method-config registry.

A method's settings are a `MethodConfig` subclass registered by name
(`register_method_config`, lerobot's `register_subclass` pattern), so parsing a `model:`
section never imports a model: the built-in methods' settings live in `config.methods`, and
the model classes are resolved only when a model is built (`ropelab.models.registry`). A
plugin method (entry-point group `ropelab.methods`) is loaded only when its name is used, by
the loader every plugin group shares (`ropelab.utils.registry`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import inspect
import io
import json
import textwrap
import tokenize
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, TypeVar, get_type_hints

from ropelab.utils.errors import UserError
from ropelab.utils.log import get_logger
from ropelab.utils.registry import entry_point_source, entry_points, load_entry_point

log = get_logger(__name__)

DEFAULT_METHOD = "ours"  # the paper's method
ENTRY_POINT_GROUP = "ropelab.methods"  # where other packages register methods

T = TypeVar("T")


def key_neutral(default: Any) -> Any:
    """A config field added after results were keyed by `config_hash`: at `default`, which must
    keep the behaviour from before the field existed, it is left out of the hash, so that study
    directories and runs made before it keep their keys (and are reused, not redone)."""
    return field(default=default, metadata={"key_neutral": True})


@dataclass
class MethodConfig:
    """A method's settings: the registry name, plus the fields of the method's own subclass.

    A method subclasses this with the fields it reads (e.g. `ContrastiveConfig`); a method
    without settings of its own uses this class as is.
    """

    method: str = DEFAULT_METHOD  # registry name: a built-in method or a plugin's

    @classmethod
    def upgrade(cls, data: Mapping[str, Any]) -> Mapping[str, Any]:
        """`data`, a section of these settings, with fields of an older spelling rewritten
        into today's (parsing calls it first); as is by default."""
        return data

    def key_fields(self) -> dict[str, Any]:
        """The fields that key this method's runs (`config_hash`): all but the key-neutral
        ones at their default. Settings that respelled their fields override it, so that runs
        made before keep their keys."""
        return _key_fields(self)


# ---- the method-config registry -----------------------------------------------------------
_METHOD_CONFIGS: dict[str, type[MethodConfig]] = {}  # name -> settings class
_BUILTIN: list[str] = []  # built-in method names, in the order the study trains them


def register_method_config(*names: str, builtin: bool = False
                           ) -> Callable[[type[MethodConfig]], type[MethodConfig]]:
    """Class decorator: `cls` holds the settings of the methods `names`. A name may be
    registered once; re-registering the same class is a no-op."""

    def add(cls: type[MethodConfig]) -> type[MethodConfig]:
        if not (isinstance(cls, type) and issubclass(cls, MethodConfig)):
            raise UserError(f"methods {names}: config class must subclass MethodConfig")
        for name in names:
            if _METHOD_CONFIGS.get(name, cls) is not cls:
                raise ValueError(f"method {name!r} is already registered")
            _METHOD_CONFIGS[name] = cls
            if builtin and name not in _BUILTIN:
                _BUILTIN.append(name)
        return cls

    return add


def builtin_method_names() -> list[str]:
    """The built-in methods (StudyConfig.methods' default), in the study's training order."""
    return list(_BUILTIN)


@functools.cache
def plugin_entry_points() -> dict[str, metadata.EntryPoint]:
    """Entry points of `ENTRY_POINT_GROUP` by name (`utils.registry.entry_points`); a name
    taken by a built-in is skipped."""
    found: dict[str, metadata.EntryPoint] = {}
    for name, ep in entry_points(ENTRY_POINT_GROUP).items():
        if name in _BUILTIN:
            log.warning("ignoring method %r of %s: the name is taken", name, ep.value)
            continue
        found[name] = ep
    return found


def method_names() -> list[str]:
    """Every known method: built-in ones, then registered in-process, then plugins (sorted)."""
    names = builtin_method_names() + [n for n in _METHOD_CONFIGS if n not in _BUILTIN]
    return names + sorted(n for n in plugin_entry_points() if n not in names)


def load_plugin(name: str) -> Any:
    """The object the entry point `name` names (a plugin's WorldModel class), imported now;
    UserError for an unknown name or a plugin that fails to import."""
    ep = plugin_entry_points().get(name)
    if ep is None:
        raise UserError(f"unknown method {name!r}; known: {', '.join(method_names())}")
    return load_entry_point("method", ep)


def plugin_source(name: str) -> str:
    """"entry point GROUP NAME = VALUE", for messages about a plugin."""
    return entry_point_source(plugin_entry_points()[name])


def method_config_class(name: str) -> type[MethodConfig]:
    """The settings class of method `name` (a plugin is imported on first use)."""
    if name not in _METHOD_CONFIGS:
        cls = getattr(load_plugin(name), "config_class", None)
        if not (isinstance(cls, type) and issubclass(cls, MethodConfig)):
            raise UserError(f"method {name!r} ({plugin_source(name)}) is not a ropelab "
                            "WorldModel subclass with a MethodConfig config_class")
        _METHOD_CONFIGS[name] = cls
    return _METHOD_CONFIGS[name]


def default_method_config(name: str) -> MethodConfig:
    """The default settings of method `name`."""
    return method_config_class(name)(method=name)


def known_method_config(name: str) -> MethodConfig | None:
    """The default settings of `name` if its settings class is at hand (a built-in method, or
    one registered in this process), else None: never imports a plugin."""
    cls = _METHOD_CONFIGS.get(name)
    return cls(method=name) if cls is not None else None


# Every field of the single model section older run directories hold in config.yaml and in
# their checkpoints' `model_config`, one dataclass for all methods. A section with all of
# them is that format: it is read by keeping the fields of the method it names.
FLAT_MODEL_FIELDS = frozenset({
    "method", "encoder", "z_dim", "dynamics", "hidden", "latent_norm", "negatives",
    "encode_once", "sequence_length", "free_nats", "kl_scale", "latent_loss_scale"})


def parse_method_config(data: Mapping[str, Any], where: str = "model") -> MethodConfig:
    """A method's settings from a config section or a checkpoint's `model_config`.

    `data["method"]` (default: the paper's method) picks the config class; other keys must be
    its fields (UserError naming them). A section in the flat format of older run directories
    keeps only the fields of its method, so those runs still load and resume.
    """
    name = str(data.get("method", DEFAULT_METHOD))
    cls = method_config_class(name)
    data = cls.upgrade(data)
    fields = {f.name for f in dataclasses.fields(cls)}
    if FLAT_MODEL_FIELDS <= set(data):
        data = {k: v for k, v in data.items() if k in fields}
    return from_dict(cls, {**data, "method": name}, f"{where} ({name})")


def _method_section(value: Any, where: str, name: str | None = None) -> MethodConfig:
    """A `model:` section (or the `models:` entry of method `name`)."""
    if not isinstance(value, dict):
        raise UserError(f"config {where}: expected a mapping, got {value!r}")
    if name is not None:
        if value.get("method", name) != name:
            raise UserError(f"config {where}: method {value['method']!r} under {name!r}")
        value = {**value, "method": name}
    return parse_method_config(value, where)


# ---- typed parsing --------------------------------------------------------------------------
def to_dict(cfg: Any) -> dict[str, Any]:
    """A plain-JSON dict of a (nested) config dataclass; tuples become lists."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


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
        return tuple(_coerce(tp.__args__[0], v, where) for v in value)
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
    kwargs = {k: _coerce(hints[k], v, f"{where}.{k}".lstrip(".")) for k, v in data.items()}
    return cls(**kwargs)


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


# ---- hashing --------------------------------------------------------------------------------
def _hash_view(obj: Any) -> Any:
    """`to_dict`'s plain JSON, without the key-neutral fields that are at their default (a
    method's settings: its `key_fields`)."""
    if isinstance(obj, MethodConfig):
        return {k: _hash_view(v) for k, v in obj.key_fields().items()}
    if dataclasses.is_dataclass(obj):
        return {k: _hash_view(v) for k, v in _key_fields(obj).items()}
    if isinstance(obj, dict):
        return {str(k): _hash_view(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_hash_view(v) for v in obj]
    return obj


def _key_fields(obj: Any) -> dict[str, Any]:
    """A config dataclass's fields by name, less the key-neutral ones at their default."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)
            if not (f.metadata.get("key_neutral") and getattr(obj, f.name) == f.default)}


def config_hash(*parts: Any) -> str:
    """A short stable hash of config dataclasses/dicts: keys stages and resume checks."""
    blob = json.dumps([_hash_view(p) for p in parts], sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]
