"""Estimators by name: how a track of ranges becomes tag positions.

An estimator takes a whole :class:`Track` — ranges (…, T, N) in metres with their valid flags,
and the robot's odometry (the commanded (v, ω) that drove each step, and the period t_s) — the
anchors (N, 2), and :class:`Sensing`, what the robot knows of its own ranging hardware (the
model kind its tuning is for, and whether the N ranges of a step are taken one after another).
It returns an :class:`Estimate` per step and sees nothing a robot could not know. Each
estimator registers itself where it is defined (the per-step NLLS in
:mod:`~jaxuwb.estimation.nlls`, the tracking filter in :mod:`~jaxuwb.estimation.ekf`); :func:`get`
looks one up in any case.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple, Optional

import jax
import numpy as np

from jaxuwb.registry import Registry


class Track(NamedTuple):
    """One track (or a batch on leading axes): ``ranges`` (…, T, N) m — a dropped range holds the
    last valid one, as the robot's range history does — ``valid`` (…, T, N) False where it was
    dropped, ``command`` (…, T, 2) the commanded (v m/s, ω rad/s) of the step that ended at each
    reading (zeros at the first) and ``t_s`` (…) the control period (s)."""

    ranges: jax.Array
    valid: jax.Array
    command: jax.Array
    t_s: jax.Array


#: the kinds of ranging a robot's estimators know (``Sensing.kind``)
KINDS: tuple[str, ...] = ("paper", "realistic")


@dataclasses.dataclass(frozen=True)
class Sensing:
    """What the robot knows of its ranging and its body (structure, hashable): ``kind`` —
    ``"paper"`` (i.i.d. Gaussian ranges) or ``"realistic"`` (biased, outlier-prone, dropped
    ranges) — ``sequential``: anchor k ranges at (k + 1)/N of the period, ``footprint``: its
    body (length, width m, centred on B's origin), which can block a range, and ``correlated``:
    its ranges' errors drift and come in bursts, as real DW1000 two-way ranges do (the ``miluv``
    model), rather than being white."""

    kind: str = "paper"
    sequential: bool = False
    footprint: tuple[float, float] = (0.28, 0.35)
    correlated: bool = False

    def __post_init__(self):
        if not isinstance(self.kind, str) or self.kind.lower() not in KINDS:
            raise ValueError(f"unknown Sensing.kind {self.kind!r}; valid: {', '.join(KINDS)} (any case)")
        object.__setattr__(self, "kind", self.kind.lower())
        for name in ("sequential", "correlated"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"Sensing.{name} must be a bool, got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))

    @property
    def tuning(self) -> str:
        """The name of the tracking filter's tuning for this hardware
        (:data:`jaxuwb.estimation.tracker.TUNED`): ``"miluv"`` for realistic ranging with
        correlated errors, else the kind."""
        return "miluv" if self.kind == "realistic" and self.correlated else self.kind


class Estimate(NamedTuple):
    """Per step: ``position`` (…, T, 2) of the tag in the body frame (m), ``converged`` (…, T), and
    ``covariance`` (…, T, 2, 2) m² of the position where the estimator has one (else ``None``)."""

    position: jax.Array
    converged: jax.Array
    covariance: Optional[jax.Array] = None


#: estimate(track, anchors (N, 2), sensing) → Estimate
Estimator = Callable[[Track, jax.Array, Sensing], Estimate]

#: every estimator, by name (the estimation package's modules register theirs on first lookup)
ESTIMATORS: Registry[Estimator] = Registry("estimator", discover="jaxuwb.estimation")


def register(name: str, estimator: Estimator) -> Estimator:
    """Register ``estimator`` under ``name`` (see :data:`Estimator`)."""
    return ESTIMATORS.register(name, estimator)


def get(name: str) -> tuple[str, Estimator]:
    """``(canonical name, estimator)`` for ``name`` in any case; ``ValueError`` listing the valid names."""
    return ESTIMATORS.get(name)
