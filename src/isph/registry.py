"""Registries of interchangeable methods, keyed by the name a case file uses (docs/plugins.md).

A :class:`Registry` maps names to plug-in classes (or objects). A plug-in joins with one line,
``@REGISTRY.register("name")`` above its class; the case schema (:mod:`isph.setup.config`) reads its
allowed values from the registry when it checks a case, so a plug-in registered at any time - in a test,
in a user's script before the case is loaded - is a valid case value at once.

Layer 0: imports nothing of isph; every layer may use it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any


class UnknownChoiceError(ValueError):
    """A name that is not registered; the message names the choices."""


class Registry(Mapping):
    """Name -> plug-in, in registration order. ``family`` and ``key`` (the case key that selects it)
    name the registry in messages and in docs/plugins.md."""

    def __init__(self, family: str, key: str = ""):
        self.family = family
        self.key = key
        self._entries: dict[str, Any] = {}

    def register(self, name: str) -> Callable:
        """Decorator: ``@REGISTRY.register("name")`` adds the class (or function) under ``name``."""

        def add(obj):
            self.add(name, obj)
            return obj

        return add

    def add(self, name: str, obj) -> None:
        """Register ``obj`` as ``name`` (a name is taken once)."""
        if name in self._entries and self._entries[name] is not obj:
            raise ValueError(f"{self.family}: the name {name!r} is already registered")
        self._entries[name] = obj
        if isinstance(obj, type):
            obj.name = name  # the case-file name, for messages and reports

    def remove(self, name: str) -> None:
        """Unregister ``name`` (a test's toy plug-in)."""
        del self._entries[name]

    def get(self, name: str):  # noqa: D102 - unlike Mapping.get, an unknown name is an error
        """The plug-in registered as ``name``; :class:`UnknownChoiceError` naming the choices otherwise."""
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            where = f" ({self.key})" if self.key else ""
            raise UnknownChoiceError(f"unknown {self.family} {name!r}{where}; choose one of "
                                     f"{', '.join(self._entries)}") from None

    def names(self) -> tuple[str, ...]:
        return tuple(self._entries)

    def __getitem__(self, name: str):
        return self._entries[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.family!r}: {', '.join(self._entries)})"
