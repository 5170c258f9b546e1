"""The method registry: name -> WorldModel class, built-in or plugin, resolved on first use.

A method's settings are registered in the config layer (`ropelab.config`: the built-in ones
in `config.methods`, a plugin's as its model's `config_class`), so configs parse without
importing any model; this registry maps a name to its model class only when a model is
built or loaded. A built-in method is one model module here and one line in
`BUILTIN_METHODS` (its settings class in `config.methods`). A method from another package is
one file there and one entry point in its pyproject.toml, in the group `ropelab.methods`
(the way pytest finds its plugins), with the model class as its value:

    [project.entry-points."ropelab.methods"]
    my_method = "my_package.my_module:MyModel"

The class carries its settings as `config_class` (a `MethodConfig` subclass). `register(name,
cls)` adds a class in-process (tests, notebooks). Unknown names are a UserError that lists
every known one.
"""

from __future__ import annotations

import importlib
from typing import Any

from ropelab.config import (MethodConfig, builtin_method_names, method_config_class,
                            method_names, parse_method_config, register_method_config, to_dict)
from ropelab.config import base as config_base
from ropelab.models.base import WorldModel
from ropelab.utils.errors import UserError

__all__ = ["BUILTIN_METHODS", "build_method", "method_class", "method_names", "register"]

# The built-in methods' model classes (name -> "module:Class"); their settings classes are
# registered in ropelab.config.methods, in the order the study trains them.
BUILTIN_METHODS = {
    "ours": "ropelab.models.contrastive:OursModel",
    "cfm": "ropelab.models.contrastive:CFMModel",
    "visual_forward": "ropelab.models.visual_forward:VisualForward",
    "autoencoder": "ropelab.models.autoencoder:Autoencoder",
    "planet": "ropelab.models.planet:PlaNet",
}

_LOADED: dict[str, type[WorldModel]] = {}  # classes imported or registered so far, by name


def register(name: str, cls: type[WorldModel] | None = None) -> Any:
    """Add `cls` under `name` in this process; without `cls`, a class decorator."""

    def add(klass: type[WorldModel]) -> type[WorldModel]:
        if name in BUILTIN_METHODS or _LOADED.get(name, klass) is not klass:
            raise ValueError(f"method {name!r} is already registered")
        _check(name, klass, f"register({name!r})")
        register_method_config(name)(klass.config_class)
        _LOADED[name] = klass
        return klass

    return add if cls is None else add(cls)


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
    elif name in config_base.plugin_entry_points():
        cls = config_base.load_plugin(name)
        source = config_base.plugin_source(name)
    else:
        raise UserError(f"unknown method {name!r}; known: {', '.join(method_names())}")
    _check(name, cls, source)
    if cls.config_class is not method_config_class(name):
        raise UserError(f"method {name!r} ({source}): its config_class is not the settings "
                        f"class registered for it ({method_config_class(name).__name__})")
    _LOADED[name] = cls
    return cls


def build_method(name: str, cfg: MethodConfig | None = None, **overrides: Any) -> WorldModel:
    """Build method `name` from `cfg` (default: its default settings) with field `overrides`."""
    cls = method_class(name)
    base = to_dict(cfg) if cfg is not None else {}
    return cls(parse_method_config({**base, **overrides, "method": name},
                                   f"build_method({name!r})"))


def check_builtins() -> None:
    """The two halves of a built-in method agree: a model class and a settings class for the
    same names (tests call this)."""
    if list(BUILTIN_METHODS) != builtin_method_names():
        raise AssertionError(f"models {list(BUILTIN_METHODS)} vs configs "
                             f"{builtin_method_names()}")
