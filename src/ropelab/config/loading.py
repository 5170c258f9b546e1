"""Reading and writing configs: YAML/JSON files, the profiles that ship with ropelab, and
`section.field=value` overrides.

A profile is a YAML file with one section per dataclass of `config.sections`; the built-in
ones are package data (`ropelab/profiles/*.yaml`), so an installed ropelab has them too.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from ropelab.config.base import DEFAULT_METHOD, from_dict, to_dict
from ropelab.config.sections import Config
from ropelab.utils.errors import UserError
from ropelab.utils.io import atomic_write

PROFILES = "profiles"  # the package-data folder of the built-in profiles


def config_from_dict(data: dict[str, Any]) -> Config:
    """A Config from plain sections; the `model:` section is laid over the `models:` entry of
    the method it names, so a profile's per-method settings apply to `ropelab train` too, and
    what `model:` says wins."""
    model, models = data.get("model") or {}, data.get("models") or {}
    if isinstance(model, dict) and isinstance(models, dict):  # else from_dict names the error
        base = models.get(model.get("method", DEFAULT_METHOD)) or {}
        if isinstance(base, dict):
            data = {**data, "model": {**base, **model}}
    return from_dict(Config, data)


def load_config(path: str | Path) -> Config:
    """Load a Config from YAML or JSON (sections may be partial; the rest stays default)."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"config file not found: {path}")
    return _parse(path.read_text(), str(path))


def _parse(text: str, where: str) -> Config:
    try:
        data = yaml.safe_load(text) or {}
    except yaml.YAMLError as e:
        raise UserError(f"config file {where} is not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise UserError(f"config file {where}: expected a mapping of sections")
    data.pop("profile", None)
    return config_from_dict(data)


def profile_names() -> list[str]:
    """The built-in profiles, sorted."""
    folder = resources.files("ropelab") / PROFILES
    return sorted(p.name.removesuffix(".yaml") for p in folder.iterdir()
                  if p.name.endswith(".yaml"))


def load_profile(name_or_path: str) -> Config:
    """Load a built-in profile by name (`smoke`, `demo`, `quick`, ...) or a YAML file by path."""
    if Path(name_or_path).suffix:
        return load_config(name_or_path)
    if name_or_path not in profile_names():
        raise UserError(f"unknown profile {name_or_path!r}; known: {', '.join(profile_names())}")
    text = (resources.files("ropelab") / PROFILES / f"{name_or_path}.yaml").read_text()
    return _parse(text, f"profile {name_or_path}")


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
        value = _value(text)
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
        data["model"] = {}  # config_from_dict starts it from the `models` entry of `method`
    else:  # the run's own method: its `models` overrides are its settings too
        data["model"].update({n: v for m, n, v in per_method if m == method})
    data["model"].update(model)
    return config_from_dict(data)


def _value(text: str) -> Any:
    """An override's value as YAML reads it (`3`, `true`, `[90, 0]`); text that is no YAML
    value (e.g. `@ours`) stays a string, for the field's type check to judge."""
    try:
        return yaml.safe_load(text) if text else text
    except yaml.YAMLError:
        return text


def save_config(cfg: Any, path: str | Path) -> None:
    """Write a config dataclass as YAML, atomically."""
    with atomic_write(path, "w") as f:
        yaml.safe_dump(to_dict(cfg), f, sort_keys=False)
