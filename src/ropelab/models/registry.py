"""The method registry: name -> (WorldModel class, its config class), built-in or plugin.

A built-in method is one file in models/ and one line in `BUILTIN_METHODS`. A method from
another package is one file there and one entry point in its pyproject.toml, in the group
`ropelab.methods` (the way pytest finds its plugins), with the same `module:Class`
value:

    [project.entry-points."ropelab.methods"]
    my_method = "my_package.my_module:MyModel"

Classes are imported only when their name is used, so a broken or slow plugin costs nothing
until it is asked for. The class carries its settings as `config_class` (a `MethodConfig`
subclass), so the registry also parses config sections and checkpoints for it.
`register(name, cls)` adds a class in-process (tests, notebooks). Unknown names are a UserError
that lists every known one.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Mapping
from importlib import metadata
from typing import Any

from ropelab.config import DEFAULT_METHOD, MethodConfig, from_dict, to_dict
from ropelab.models.base import WorldModel
from ropelab.utils.errors import UserError
from ropelab.utils.log import get_logger

log = get_logger(__name__)

ENTRY_POINT_GROUP = "ropelab.methods"

# The built-in methods, in the order the study trains them (name -> "module:Class").
BUILTIN_METHODS = {
    "ours": "ropelab.models.contrastive:OursModel",
    "cfm": "ropelab.models.contrastive:CFMModel",
    "visual_forward": "ropelab.models.visual_forward:VisualForward",
    "autoencoder": "ropelab.models.autoencoder:Autoencoder",
    "planet": "ropelab.models.planet:PlaNet",
}

# Every field of the single model section older run directories hold in config.yaml and in
# their checkpoints' `model_config`, one dataclass for all methods. A section with all of
# them is that format: it is read by keeping the fields of the method it names.
FLAT_MODEL_FIELDS = frozenset({
    "method", "encoder", "z_dim", "dynamics", "hidden", "latent_norm", "negatives",
    "encode_once", "sequence_length", "free_nats", "kl_scale", "latent_loss_scale"})

_REGISTERED: dict[str, type[WorldModel]] = {}  # register() calls of this process
_LOADED: dict[str, type[WorldModel]] = {}  # classes imported so far, by name


def register(name: str, cls: type[WorldModel] | None = None) -> Any:
    """Add `cls` under `name` in this process; without `cls`, a class decorator."""

    def add(klass: type[WorldModel]) -> type[WorldModel]:
        if name in BUILTIN_METHODS or _REGISTERED.get(name, klass) is not klass:
            raise ValueError(f"method {name!r} is already registered")
        _check(name, klass, f"register({name!r})")
        _REGISTERED[name] = _LOADED[name] = klass
        return klass

    return add if cls is None else add(cls)


@functools.cache
def _plugins() -> dict[str, metadata.EntryPoint]:
    """Entry points of the group, by name; names taken by built-ins are skipped, with a note."""
    found: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in BUILTIN_METHODS or ep.name in found:
            log.warning("ignoring method %r of %s: the name is taken", ep.name, ep.value)
            continue
        found[ep.name] = ep
    return found


def builtin_method_names() -> list[str]:
    """The built-in methods (StudyConfig.methods' default), in the study's training order."""
    return list(BUILTIN_METHODS)


def method_names() -> list[str]:
    """Every known method: built-in ones, then registered in-process, then plugins (sorted)."""
    names = builtin_method_names() + list(_REGISTERED)
    return names + sorted(n for n in _plugins() if n not in names)


def _check(name: str, cls: Any, source: str) -> None:
    if not (isinstance(cls, type) and issubclass(cls, WorldModel)):
        raise UserError(f"method {name!r} ({source}) is not a ropelab WorldModel subclass")
    if not (isinstance(cls.config_class, type) and issubclass(cls.config_class, MethodConfig)):
        raise UserError(f"method {name!r} ({source}): config_class must subclass MethodConfig")


def method_class(name: str) -> type[WorldModel]:
    """The WorldModel class registered as `name` (imported on first use)."""
    if name in _LOADED:
        return _LOADED[name]
    if name in BUILTIN_METHODS:
        module, _, attr = BUILTIN_METHODS[name].partition(":")
        cls, source = getattr(importlib.import_module(module), attr), BUILTIN_METHODS[name]
    elif name in _plugins():
        ep = _plugins()[name]
        source = f"entry point {ENTRY_POINT_GROUP} {name} = {ep.value}"
        try:
            cls = ep.load()
        except Exception as e:  # a broken plugin is the user's to fix: say which and why
            raise UserError(f"method {name!r} ({source}) failed to load: {e}") from None
    else:
        raise UserError(f"unknown method {name!r}; known: {', '.join(method_names())}")
    _check(name, cls, source)
    _LOADED[name] = cls
    return cls


def default_config(name: str) -> MethodConfig:
    """The default settings of method `name`."""
    return method_class(name).config_class(method=name)


def parse_config(data: Mapping[str, Any], where: str = "model") -> MethodConfig:
    """A method's settings from a config section or a checkpoint's `model_config`.

    `data["method"]` (default: the paper's method) picks the config class; other keys must be
    its fields (UserError naming them). A section in the flat format of older run directories
    keeps only the fields of its method, so those runs still load and resume.
    """
    name = str(data.get("method", DEFAULT_METHOD))
    cls = method_class(name).config_class
    fields = {f.name for f in dataclasses.fields(cls)}
    if FLAT_MODEL_FIELDS <= set(data):
        data = {k: v for k, v in data.items() if k in fields}
    return from_dict(cls, {**data, "method": name}, f"{where} ({name})")


def build_method(name: str, cfg: MethodConfig | None = None, **overrides: Any) -> WorldModel:
    """Build method `name` from `cfg` (default: its default settings) with field `overrides`."""
    cls = method_class(name)
    base = to_dict(cfg) if cfg is not None else {}
    return cls(parse_config({**base, **overrides, "method": name}, f"build_method({name!r})"))
