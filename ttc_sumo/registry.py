"""Named registries: every extensible choice (observations, safety layers, policies, executors,
experiment methods) is one :class:`Registry`, and every list of choices (the env's validation, the
CLI's ``choices`` and help, JSON names, table labels) is read from it.

A new kind is one object plus one :meth:`Registry.register` call, in your own module. To make the
CLI see it, import that module first: ``ttc-sumo --plugin mypackage.mymodule run --obs mine``, or
declare it once in your package's metadata as an entry point of the group ``ttc_sumo.plugins``
(``[project.entry-points."ttc_sumo.plugins"] mine = "mypackage.mymodule"``): registries load those
the first time a name is looked up.
"""

from __future__ import annotations

import importlib
import logging
import os
from collections.abc import Iterator
from importlib.metadata import entry_points
from typing import Generic, TypeVar

log = logging.getLogger(__name__)
T = TypeVar("T")
PLUGIN_GROUP = "ttc_sumo.plugins"
#: ``--plugin`` modules, ``os.pathsep``-separated: child processes (``--workers``, Ray's local
#: workers) inherit the environment, so their registries know the plugin's names too.
PLUGIN_ENV = "TTC_SUMO_PLUGINS"
_plugins_loaded = False


class UnknownName(ValueError):
    """A name that is not registered; the message lists the registered ones."""


def load_plugins() -> None:
    """Import the modules declared as ``ttc_sumo.plugins`` entry points and those a parent
    process imported with ``--plugin`` (:data:`PLUGIN_ENV`), once per process."""
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    for ep in entry_points(group=PLUGIN_GROUP):
        try:
            ep.load()
        except Exception as exc:  # a broken plugin must not take the shipped choices down
            log.warning("plugin %s (%s) failed to load: %s", ep.name, ep.value, exc)
    for module in filter(None, os.environ.get(PLUGIN_ENV, "").split(os.pathsep)):
        try:
            importlib.import_module(module)
        except Exception as exc:
            log.warning("plugin %s (from %s) failed to load: %s", module, PLUGIN_ENV, exc)


def import_plugin(module: str) -> None:
    """Import ``module`` (``--plugin``): its ``register`` calls add its choices; it is also
    added to :data:`PLUGIN_ENV`, so worker processes started from here import it too."""
    try:
        importlib.import_module(module)
    except ImportError as exc:
        raise UnknownName(f"plugin module {module!r} cannot be imported: {exc}") from None
    known = [m for m in os.environ.get(PLUGIN_ENV, "").split(os.pathsep) if m]
    if module not in known:
        os.environ[PLUGIN_ENV] = os.pathsep.join([*known, module])


class Registry(Generic[T]):
    """Entries of one kind by name, in registration order.

    Args:
        kind: what the entries are, for messages (``"observation"``, ``"safety layer"``).
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, T] = {}

    def register(self, name: str, entry: T, *, replace: bool = False) -> T:
        """Add ``entry`` as ``name`` (a second entry of the same name needs ``replace=True``)."""
        if not name or not isinstance(name, str):
            raise ValueError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        if name in self._entries and not replace:
            raise ValueError(f"{self.kind} {name!r} is already registered (pass replace=True to replace it)")
        self._entries[name] = entry
        return entry

    def unregister(self, name: str) -> None:
        """Remove ``name`` (e.g. a test's toy entry)."""
        self._entries.pop(name, None)

    def get(self, name: str) -> T:
        """The entry of ``name``; :class:`UnknownName` listing the choices if there is none."""
        if name not in self._entries:
            load_plugins()
        try:
            return self._entries[name]
        except KeyError:
            raise UnknownName(f"unknown {self.kind} {name!r} (choices: {', '.join(self.names())})") from None

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order (plugins included)."""
        load_plugins()
        return tuple(self._entries)

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and name in self.names()

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def items(self) -> list[tuple[str, T]]:
        load_plugins()
        return list(self._entries.items())
