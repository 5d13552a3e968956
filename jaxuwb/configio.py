"""Configs to JSON and back: what run directories and checkpoints store.

A config (a frozen dataclass) becomes ``{"type": ClassName, field: value, …}``, nested
configs likewise, tuples as lists. Config classes register here where they are defined
(:func:`register`); :func:`from_dict` rebuilds only registered classes (a checkpoint is data,
never code) and turns lists back into tuples, so the rebuilt config is hashable and equal to
the one saved. This module imports no other jaxuwb module: the classes come to it.
"""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

T = TypeVar("T", bound=type)

#: registered config classes by the name a file stores (a renamed class keeps its old name here)
_TYPES: dict[str, type] = {}


def register(*aliases: str):
    """Class decorator: make a frozen-dataclass config readable by :func:`from_dict`, under its
    own name and ``aliases`` (names it was stored under before a rename)."""

    def deco(cls: T) -> T:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"{cls.__name__} is not a dataclass")
        for name in (cls.__name__, *aliases):
            if _TYPES.get(name, cls) is not cls:
                raise ValueError(f"config type {name!r} is registered twice")
            _TYPES[name] = cls
        return cls

    return deco


def registered() -> tuple[str, ...]:
    """The names :func:`from_dict` accepts now (each class once, by its own name)."""
    return tuple(sorted({c.__name__ for c in _TYPES.values()}))


def to_dict(obj: Any) -> Any:
    """A config (or a tuple/list of them, or a plain value) as JSON-ready data."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"type": type(obj).__name__, **{f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}}
    if isinstance(obj, (tuple, list)):
        return [to_dict(v) for v in obj]
    return obj


def _tuples(v: Any) -> Any:
    return tuple(_tuples(x) for x in v) if isinstance(v, list) else v


def from_dict(data: Any, expect: str | None = None) -> Any:
    """Rebuild what :func:`to_dict` wrote; ``expect`` names the top-level class required.

    Raises ``ValueError`` for an unknown type, an unknown or missing field, or a bad value.
    """
    if not isinstance(data, dict):
        raise ValueError(f"expected a config object, got {type(data).__name__}")
    name = data.get("type")
    cls = _TYPES.get(name) if isinstance(name, str) else None
    if cls is None or (expect is not None and cls.__name__ != expect):
        raise ValueError(f"expected a config of type {expect or ' | '.join(registered())}, got {name!r}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names - {"type"}
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown fields {sorted(unknown)}")
    kwargs = {k: from_dict(v) if isinstance(v, dict) else _tuples(v) for k, v in data.items() if k != "type"}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{cls.__name__}: {e}") from e
