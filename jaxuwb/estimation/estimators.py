"""Estimators by name: how a track of ranges becomes tag positions.

An estimator takes a whole :class:`Track` — ranges (…, T, N) in metres with their valid flags,
and the robot's odometry (the commanded (v, ω) that drove each step, and the period t_s) — the
anchors (N, 2), and :class:`Sensing`, what the robot knows of its own ranging hardware (the
model kind its tuning is for, and whether the N ranges of a step are taken one after another).
It returns an :class:`Estimate` per step and sees nothing a robot could not know. Each
estimator registers itself where it is defined (the per-step NLLS in
:mod:`~jaxuwb.estimation.nlls`, the tracking filter in :mod:`~jaxuwb.estimation.tracking.runner`); :func:`get`
looks one up in any case.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple, Optional

import jax
import numpy as np

from jaxuwb import _checks
from jaxuwb.estimation import bounds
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


def checked_track(track: Track, n_anchors: int) -> Track:
    """``track`` for ``n_anchors`` anchors as float32 arrays, checked: a :class:`Track` whose ranges
    are (…, T ≥ 1, N), ``valid`` the same shape, ``command`` (…, T, 2) and ``t_s`` broadcasting to the
    leading axes; where concrete, the odometry and periods inside a robot's bounds
    (:func:`~jaxuwb.estimation.bounds.odometry`, :func:`~jaxuwb.estimation.bounds.periods`) and the
    first reading usable (it starts the filter). Later ranges that no radio reports count as lost
    (:func:`~jaxuwb.estimation.bounds.usable`). ``ValueError`` naming the field otherwise."""
    import jax.numpy as jnp

    if not isinstance(track, Track):
        raise ValueError(f"track must be an estimators.Track(ranges, valid, command, t_s), got {type(track).__name__}")
    shape = np.shape(track.ranges)
    if len(shape) < 2 or shape[-1] != n_anchors or shape[-2] < 1:
        raise ValueError(f"track.ranges must be (..., T >= 1, {n_anchors}) metres, got {shape}")
    if np.shape(track.valid) != shape:
        raise ValueError(f"track.valid must have the ranges' shape {shape}, got {np.shape(track.valid)}")
    if np.shape(track.command) != shape[:-1] + (2,):
        raise ValueError(
            f"track.command must be {shape[:-1] + (2,)} = (v m/s, ω rad/s) per step, got {np.shape(track.command)}"
        )
    lead = shape[:-2]
    try:
        fits = np.broadcast_shapes(np.shape(track.t_s), lead) == lead
    except ValueError:
        fits = False
    if not fits:
        raise ValueError(f"track.t_s must broadcast to the leading axes {lead}, got {np.shape(track.t_s)}")
    if _checks.is_concrete(track.command):
        bounds.odometry(np.asarray(track.command), "track.command")
    if _checks.is_concrete(track.t_s):
        bounds.periods(np.asarray(track.t_s), "track.t_s")
    if _checks.is_concrete(track.ranges) and not np.all(bounds.usable(np.asarray(track.ranges)[..., 0, :])):
        raise ValueError(
            "track.ranges: the first reading starts the filter and must hold every range (finite, >= 0, "
            f"<= {bounds.MAX_RANGE:g} m)"
        )
    return Track(
        jnp.asarray(track.ranges, jnp.float32),
        jnp.asarray(track.valid, bool),
        jnp.asarray(track.command, jnp.float32),
        jnp.asarray(track.t_s, jnp.float32),
    )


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
        object.__setattr__(self, "footprint", _checks.footprint(self.footprint, "Sensing.footprint"))

    @property
    def tuning(self) -> str:
        """The name of the tracking filter's tuning for this hardware
        (:data:`jaxuwb.estimation.tracking.config.TUNED`): ``"miluv"`` for realistic ranging with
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

#: the modules that register estimators: the per-step NLLS fix and the tracking filter
ESTIMATORS: Registry[Estimator] = Registry(
    "estimator", providers=("jaxuwb.estimation.nlls", "jaxuwb.estimation.tracking.runner")
)


def register(name: str, estimator: Estimator) -> Estimator:
    """Register ``estimator`` under ``name`` (see :data:`Estimator`)."""
    return ESTIMATORS.register(name, estimator)


def get(name: str) -> tuple[str, Estimator]:
    """``(canonical name, estimator)`` for ``name`` in any case; ``ValueError`` listing the valid names."""
    return ESTIMATORS.get(name)
