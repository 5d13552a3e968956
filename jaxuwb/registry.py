"""Named registries: methods, estimators and the like are registered where they are defined
and looked up by name, in any case (brax's ``register_environment``, rejax's ``get_algo``).

A registry names its *providers*, the modules whose registrations fill it: on the first lookup it
imports each of them, so their own registrations run (an entry is registered in the module that
defines it, and the list says where to look: no package is scanned). The layer test reads these
lists. This module imports no other jaxuwb module.
"""

from __future__ import annotations

import importlib
from typing import Generic, Iterator, TypeVar

T = TypeVar("T")


class Registry(Generic[T]):
    """Entries of one ``kind`` by name (unique without regard to case)."""

    def __init__(self, kind: str, providers: tuple[str, ...] = ()):
        if isinstance(providers, str) or not all(isinstance(p, str) and p for p in providers):
            raise ValueError(f"a {kind} registry's providers are module names, got {providers!r}")
        self.kind = kind
        self.providers = tuple(providers)
        self._pending = self.providers
        self._entries: dict[str, tuple[str, T]] = {}

    def register(self, name: str, entry: T) -> T:
        """Add ``entry`` under ``name``; ``ValueError`` if the name (in any case) is taken."""
        if not isinstance(name, str) or not name:
            raise ValueError(f"a {self.kind} name must be a non-empty string, got {name!r}")
        key = name.upper()
        if key in self._entries and self._entries[key][1] is not entry:
            raise ValueError(f"{self.kind} {name!r} is registered twice")
        self._entries[key] = (name, entry)
        return entry

    def _load(self) -> None:
        pending, self._pending = self._pending, ()
        for module in pending:
            importlib.import_module(module)

    def names(self) -> tuple[str, ...]:
        """Every registered name, in its own case, once each, sorted (whatever order modules loaded in)."""
        self._load()
        return tuple(name for _, (name, _) in sorted(self._entries.items()))

    def find(self, name) -> tuple[str, T] | None:
        """``(canonical name, entry)`` for ``name`` in any case, or ``None``."""
        self._load()
        return self._entries.get(name.upper()) if isinstance(name, str) else None

    def get(self, name) -> tuple[str, T]:
        """``(canonical name, entry)``; ``ValueError`` listing every valid name once otherwise."""
        found = self.find(name)
        if found is None:
            raise ValueError(f"unknown {self.kind} {name!r}; valid: {', '.join(self.names())}")
        return found

    def __contains__(self, name) -> bool:
        return self.find(name) is not None

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())
