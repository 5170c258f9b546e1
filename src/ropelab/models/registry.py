"""The method registry: a new method is one file in models/ and one `@register` line.

`build_method(name, cfg=None, **overrides)` builds a registered WorldModel from a ModelConfig
(and field overrides); unknown names raise ValueError naming the known ones.
"""

from __future__ import annotations

import dataclasses
import importlib

from ropelab.config import ModelConfig
from ropelab.models.base import WorldModel

# Modules that register methods when imported; imported on first use of the registry.
METHOD_MODULES = ("contrastive", "visual_forward", "autoencoder", "planet")

_REGISTRY: dict[str, type[WorldModel]] = {}


def register(name: str):
    """Class decorator: register a WorldModel subclass under `name`."""

    def wrap(cls: type[WorldModel]) -> type[WorldModel]:
        if name in _REGISTRY and _REGISTRY[name] is not cls:
            raise ValueError(f"method {name!r} registered twice")
        cls.method_name = name
        _REGISTRY[name] = cls
        return cls

    return wrap


def _load() -> None:
    for mod in METHOD_MODULES:
        importlib.import_module(f"ropelab.models.{mod}")


def method_names() -> list[str]:
    """Registered method names, in registration order."""
    _load()
    return list(_REGISTRY)


def build_method(name: str, cfg: ModelConfig | None = None, **overrides) -> WorldModel:
    """Build method `name` from `cfg` (default ModelConfig) with field `overrides` applied."""
    _load()
    if name not in _REGISTRY:
        raise ValueError(f"unknown method {name!r}; known: {', '.join(_REGISTRY)}")
    cfg = dataclasses.replace(cfg or ModelConfig(), method=name, **overrides)
    return _REGISTRY[name](cfg)
