"""Name -> object registries filled by decorators (dm_control's `@SUITE.add`), for the seams a
user extends: controllers, planner optimizers, goal shapes.

    @CONTROLLERS.add("noop", cost=...)
    def noop(...): ...

Another package adds an entry with the same decorator in a module of its own, named by an
entry point of the registry's group (`[project.entry-points."ropelab.controllers"] name =
"my_package.my_module"`): the module is imported the first time the name is looked up, and
must register that name. Listing names never imports a plugin.
"""

from __future__ import annotations

import functools
import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Generic, TypeVar

from ropelab.utils.errors import UserError

T = TypeVar("T")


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
    """Entries by name, in registration order; plugins from the entry-point group `group`."""

    def __init__(self, what: str, group: str, required: tuple[str, ...] = ()) -> None:
        self.what, self.group, self.required = what, group, required
        self._entries: dict[str, Entry[T]] = {}

    def add(self, name: str, **meta: Any) -> Callable[[T], T]:
        """Decorator: register the decorated object as `name` with `meta` (the keywords in
        `required` must be given). A name is taken once."""
        missing = [k for k in self.required if k not in meta]
        if missing:
            raise TypeError(f"{self.what} {name!r}: register it with {', '.join(missing)}")

        def register(obj: T) -> T:
            if name in self._entries:
                raise ValueError(f"{self.what} {name!r} is already registered")
            self._entries[name] = Entry(name, obj, meta)
            return obj

        return register

    def _plugins(self) -> dict[str, metadata.EntryPoint]:
        return _entry_points(self.group)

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
            try:
                importlib.import_module(ep.value.partition(":")[0])
            except Exception as e:
                raise UserError(f"{self.what} {name!r} (entry point {self.group} {name} = "
                                f"{ep.value}) failed to load: {e}") from None
            if name not in self._entries:
                raise UserError(f"{self.what} {name!r}: module {ep.value} did not register it")
        if name not in self._entries:
            raise UserError(f"unknown {self.what} {name!r}; known: {', '.join(self.names())}")
        return self._entries[name]


@functools.cache
def _entry_points(group: str) -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=group)}
