"""Configs to JSON and back: what run directories and checkpoints store.

A config (a frozen dataclass) becomes ``{"type": ClassName, field: value, …}``, nested
configs likewise, tuples as lists. :func:`from_dict` accepts only the config classes
named in :data:`TYPES` (a checkpoint is data, never code) and turns lists back into
tuples, so the rebuilt config is hashable and equal to the one saved.
"""

from __future__ import annotations

import dataclasses
from typing import Any


def _types() -> dict[str, type]:
    from jaxuwb.dynamics import Actuation, EnvConfig
    from jaxuwb.loss import LossParams
    from jaxuwb.ranging import RandomizedNoise, RangeNoise, RealisticNoise
    from jaxuwb.scenarios import Scenario, TrainingMotion

    return {
        c.__name__: c
        for c in (
            Actuation,
            EnvConfig,
            LossParams,
            RandomizedNoise,
            RangeNoise,
            RealisticNoise,
            Scenario,
            TrainingMotion,
        )
    }


#: the config classes :func:`from_dict` rebuilds
TYPES = (
    "Actuation",
    "EnvConfig",
    "LossParams",
    "RandomizedNoise",
    "RangeNoise",
    "RealisticNoise",
    "Scenario",
    "TrainingMotion",
    "TrainConfig",
    "Robot",
)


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
    types = _types()
    if name == "TrainConfig":  # only a run directory holds one; the training stack loads for it alone
        from jaxuwb.training import TrainConfig

        types["TrainConfig"] = TrainConfig
    if name == "Robot":
        from jaxuwb.robot import Robot

        types["Robot"] = Robot
    if name not in types or (expect is not None and name != expect):
        raise ValueError(f"expected a config of type {expect or ' | '.join(TYPES)}, got {name!r}")
    cls = types[name]
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names - {"type"}
    if unknown:
        raise ValueError(f"{name}: unknown fields {sorted(unknown)}")
    kwargs = {k: from_dict(v) if isinstance(v, dict) else _tuples(v) for k, v in data.items() if k != "type"}
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: {e}") from e
