"""Physical bounds on what the tracking filter takes, one check for every entry point.

The filter runs in four places — :func:`jaxuwb.estimation.tracking.runner.run` over whole tracks, the robot's
numpy :class:`~jaxuwb.deploy.inference.TagTracker`, the simulator's onboard filter
(:mod:`jaxuwb.estimation.tracking.onboard`) and the estimator ``"ekf"`` — and all of them step
:func:`jaxuwb.estimation.tracking.step`, which reads its ranges through :func:`usable`: a range
that no UWB radio reports (NaN, ±inf, negative, beyond :data:`MAX_RANGE`) counts as lost, as a
dropped one does, whatever its valid flag says. What is configuration rather than a reading is
refused with a ``ValueError`` where it enters: the odometry (:func:`odometry`), the control period
(:func:`periods`), the tuning's numbers (:class:`~jaxuwb.estimation.tracking.config.Tracker`, checked so
that they and their squares stay finite and normal in the float32 that runs) and the anchors
(at most :data:`jaxuwb._checks.MAX_ANCHORS`, :func:`jaxuwb.geometry.anchors.layout`).

numpy only: the robot's path imports it without JAX.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jaxuwb import _checks

#: The longest range a reading may hold (m): a UWB two-way range reaches a few hundred metres in
#: free space; beyond 1 km a number is not a range.
MAX_RANGE = 1e3
#: The fastest odometry the filter accepts: a ground robot's speed (m/s) and turn rate (rad/s),
#: the tops of :data:`jaxuwb._checks.ROBOT_BOUNDS`' ``v_max`` and ``omega_max``.
MAX_SPEED = _checks.ROBOT_BOUNDS["v_max"][1]
MAX_TURN_RATE = _checks.ROBOT_BOUNDS["omega_max"][1]
#: Bounds on a tuning's numbers (:class:`~jaxuwb.estimation.tracking.config.Tracker`): a strictly positive
#: std at least :data:`MIN_SIGMA`, every number at most :data:`MAX_TUNING`, so that each one and its
#: square are finite, normal float32 numbers (float32 is what the filter runs in).
MIN_SIGMA = 1e-6
MAX_TUNING = 1e4


def usable(ranges: Any, xp: Any = np) -> Any:
    """True where a range (…, N) m is one a radio could report: finite, ≥ 0 and ≤ :data:`MAX_RANGE`
    (``xp``: numpy or ``jax.numpy``; traceable)."""
    return xp.isfinite(ranges) & (ranges >= 0) & (ranges <= MAX_RANGE)


def _values(command: Any, name: str) -> np.ndarray:
    """``command`` as float64: an array of real numbers, or a sequence of Python/NumPy reals (no
    bools, strings or None)."""
    if isinstance(command, np.ndarray):
        if command.dtype.kind not in "iuf":
            raise ValueError(f"{name} must hold real numbers (v m/s, ω rad/s), got dtype {command.dtype}")
        return command.astype(np.float64)
    if isinstance(command, (list, tuple)) and all(np.ndim(c) == 0 for c in command):
        return np.array([_checks.number(f"{name}[{i}]", c, finite=False) for i, c in enumerate(command)], np.float64)
    try:
        v = np.asarray(command)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be real numbers (v m/s, ω rad/s), got {command!r:.80}") from None
    if v.dtype.kind not in "iuf":
        raise ValueError(f"{name} must hold real numbers (v m/s, ω rad/s), got {command!r:.80}")
    return v.astype(np.float64)


def odometry(command: Any, name: str = "odometry") -> np.ndarray:
    """Concrete odometry (…, 2) = (v m/s, ω rad/s) as float64, checked: real numbers, finite,
    \\|v\\| ≤ :data:`MAX_SPEED` and \\|ω\\| ≤ :data:`MAX_TURN_RATE`; ``ValueError`` naming ``name``
    otherwise. (A robot's odometry is configuration of the step, not a reading that may be lost: a
    filter propagated by a wrong motion has no way to tell.)"""
    v = _values(command, name)
    if v.ndim < 1 or v.shape[-1] != 2:
        raise ValueError(f"{name} must have shape (..., 2) = (v m/s, ω rad/s), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite (v m/s, ω rad/s), got NaN or inf")
    if v.size:
        speed, turn = float(np.abs(v[..., 0]).max()), float(np.abs(v[..., 1]).max())
        if speed > MAX_SPEED or turn > MAX_TURN_RATE:
            raise ValueError(
                f"{name} is beyond a ground robot's motion (|v| <= {MAX_SPEED:g} m/s, |ω| <= {MAX_TURN_RATE:g} "
                f"rad/s), got |v| up to {speed:g} and |ω| up to {turn:g}"
            )
    return v


def periods(t_s: Any, name: str = "t_s") -> np.ndarray:
    """Concrete control periods (any shape, s) as float64, each inside ``ROBOT_BOUNDS["t_s"]``;
    ``ValueError`` naming ``name`` otherwise."""
    v = _values(t_s if isinstance(t_s, np.ndarray) or np.ndim(t_s) else [t_s], name)
    lo, hi = _checks.ROBOT_BOUNDS["t_s"]
    if not np.all(np.isfinite(v)) or (v.size and (v.min() < lo or v.max() > hi)):
        raise ValueError(f"{name} (the control period) must be in [{lo:g}, {hi:g}] s, got {t_s!r:.80}")
    return v.reshape(np.shape(t_s))
