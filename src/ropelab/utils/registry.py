"""Name -> object registries filled by decorators (dm_control's `@SUITE.add`), for the seams a
user extends: controllers, planner optimizers, goal shapes; and the one loader of entry-point
plugins, which the method registry of the config layer uses too.

    @CONTROLLERS.add("noop", cost=...)
    def noop(...): ...

Another package adds an entry with the same decorator in a module of its own, named by an
entry point of the registry's group (`[project.entry-points."ropelab.controllers"] name =
"my_package.my_module"`): the module is imported the first time the name is looked up, and
must register that name. Listing names never imports a plugin.

The loader (`entry_points`, `load_entry_point`) is shared so that every plugin group lists
its names, resolves a name taken twice, and reports a broken plugin the same way.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Generic, TypeVar

from ropelab.utils.errors import UserError
from ropelab.utils.log import get_logger

log = get_logger(__name__)

T = TypeVar("T")


# ---- the one entry-point loader ---------------------------------------------------------------
@functools.cache
def entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    """The installed entry points of `group` by name, none imported. Of two with one name the
    first found wins (as `importlib.metadata.EntryPoints[name]`); the other is logged, since
    it will never load."""
    found: dict[str, metadata.EntryPoint] = {}
    for ep in metadata.entry_points(group=group):
        if ep.name in found:
            log.warning("ignoring %s: the name is taken", entry_point_source(ep))
            continue
        found[ep.name] = ep
    return found


def entry_point_source(ep: metadata.EntryPoint) -> str:
    """"entry point GROUP NAME = VALUE": how messages about a plugin name it."""
    return f"entry point {ep.group} {ep.name} = {ep.value}"


def load_entry_point(what: str, ep: metadata.EntryPoint) -> Any:
    """The object `ep` names, imported now: its module, or `module:attr`'s attribute.

    A broken plugin is the user's to fix, so any error while importing it becomes one
    UserError that says which plugin (`what` and name), where it is declared, and why.
    """
    try:
        return ep.load()
    except Exception as e:
        raise UserError(f"{what} {ep.name!r} ({entry_point_source(ep)}) failed to load: {e}"
                        ) from None


@dataclass(frozen=True)
class Entry(Generic[T]):
    """One registered object and the keyword facts it was registered with."""

    name: str
    obj: T
    meta: dict[str, Any] = field(default_factory=dict)

    def __getattr__(self, key: str) -> Any:
        try:
            return self.meta[key]
        except KeyError:
            raise AttributeError(f"{self.name!r} has no {key!r}") from None


class Registry(Generic[T]):
    """Entries by name, in registration order; plugins from the entry-point group `group`.

    `required`: the facts every entry must be registered with; `defaults`: optional facts and
    the value an entry that leaves one out has, so a caller reads `entry.fact` for every entry
    and never asks whether it exists.
    """

    def __init__(self, what: str, group: str, required: tuple[str, ...] = (),
                 defaults: Mapping[str, Any] | None = None) -> None:
        self.what, self.group, self.required = what, group, required
        self.defaults = dict(defaults or {})
        self._entries: dict[str, Entry[T]] = {}

    def add(self, name: str, **meta: Any) -> Callable[[T], T]:
        """Decorator: register the decorated object as `name` with `meta` (the keywords in
        `required` must be given; those of `defaults` left out take their default). A name
        is taken once."""
        missing = [k for k in self.required if k not in meta]
        if missing:
            raise TypeError(f"{self.what} {name!r}: register it with {', '.join(missing)}")

        def register(obj: T) -> T:
            if name in self._entries:
                raise ValueError(f"{self.what} {name!r} is already registered")
            self._entries[name] = Entry(name, obj, {**self.defaults, **meta})
            return obj

        return register

    def _plugins(self) -> dict[str, metadata.EntryPoint]:
        return entry_points(self.group)

    def names(self) -> list[str]:
        """Registered names in order, then plugin names not yet loaded (sorted)."""
        return list(self._entries) + sorted(n for n in self._plugins() if n not in self._entries)

    def __contains__(self, name: object) -> bool:
        return name in self._entries or name in self._plugins()

    def get(self, name: str) -> Entry[T]:
        """The entry `name`, importing its plugin module first if need be; UserError for an
        unknown name (listing the known ones) or a plugin that fails or does not register."""
        if name not in self._entries and name in self._plugins():
            ep = self._plugins()[name]
            load_entry_point(self.what, ep)  # the module registers `name` on import
            if name not in self._entries:
                raise UserError(f"{self.what} {name!r}: module {ep.value} did not register it")
        if name not in self._entries:
            raise UserError(f"unknown {self.what} {name!r}; known: {', '.join(self.names())}")
        return self._entries[name]
