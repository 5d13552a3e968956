"""Estimators by name: how a track of ranges becomes tag positions.

An estimator takes a whole track — ranges (…, T, N) in metres, the anchors (N, 2) and the
robot's odometry (the commanded (v, ω) that drove each step, (…, T, 2), and the period t_s) —
and returns an :class:`Estimate` per step. It sees nothing a robot could not know. Each
estimator registers itself where it is defined (the per-step NLLS in
:mod:`~jaxuwb.estimation.nlls`); :func:`get` looks one up in any case.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax

from jaxuwb.registry import Registry


class Odometry(NamedTuple):
    """What the AnchorBot knows of its own motion: ``command`` (…, T, 2), the (v m/s, ω rad/s)
    it commanded for the step that ended at each reading (zeros at the first), and ``t_s`` (s)."""

    command: jax.Array
    t_s: jax.Array


class Estimate(NamedTuple):
    """Per step: ``position`` (…, T, 2) of the tag in the body frame (m) and ``converged`` (…, T)."""

    position: jax.Array
    converged: jax.Array


#: estimate(ranges (…, T, N), anchors (N, 2), odometry) → Estimate
Estimator = Callable[[jax.Array, jax.Array, Odometry], Estimate]

#: every estimator, by name (the estimation package's modules register theirs on first lookup)
ESTIMATORS: Registry[Estimator] = Registry("estimator", discover="jaxuwb.estimation")


def register(name: str, estimator: Estimator) -> Estimator:
    """Register ``estimator`` under ``name`` (see :data:`Estimator`)."""
    return ESTIMATORS.register(name, estimator)


def get(name: str) -> tuple[str, Estimator]:
    """``(canonical name, estimator)`` for ``name`` in any case; ``ValueError`` listing the valid names."""
    return ESTIMATORS.get(name)
