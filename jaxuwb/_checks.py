"""Argument checks shared by the public functions.

Shapes are checked always (they are static under ``jit``); values only when the
argument is concrete, since a traced value cannot raise. JAX is not imported here: the number
checks serve the numpy-only robot path too.
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

#: Largest position coordinate accepted (m): squared distances stay far inside float32.
MAX_COORDINATE = 1e6


def is_concrete(x) -> bool:
    """True when ``x`` holds actual values (not a tracer inside ``jit``/``vmap``); without JAX
    loaded nothing is traced."""
    jax = sys.modules.get("jax")
    return jax is None or not isinstance(x, jax.core.Tracer)


def point_array(p, name: str = "p") -> Any:
    """Check a ``(..., 2)`` array of positions in metres; reject non-finite concrete values."""
    shape = np.shape(p)
    if len(shape) < 1 or shape[-1] != 2:
        raise ValueError(f"{name} must have shape (..., 2) (x, y in metres), got {shape}")
    if is_concrete(p):
        v = np.asarray(p)
        if v.dtype.kind not in "biuf":
            raise ValueError(f"{name} must hold real numbers (x, y in metres), got dtype {v.dtype}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"{name} contains NaN or inf")
        if v.size and np.abs(v).max() > MAX_COORDINATE:
            raise ValueError(
                f"{name} has coordinates beyond ±{MAX_COORDINATE:g} m (float32 geometry overflows), got "
                f"{np.abs(v).max():g}"
            )
    import jax.numpy as jnp  # the JAX geometry's check: jax is loaded by its caller

    return jnp.asarray(p, jnp.result_type(float))


def number(
    name: str,
    value,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict: bool = False,
    finite: bool = True,
) -> float:
    """``value`` as a Python float: accepts Python and NumPy real scalars (not bools), rejects
    None, strings, complex, NaN and (``finite``) ±inf, and values outside ``[minimum, maximum]``
    (``strict``: outside ``(minimum, maximum)``). Raises ``ValueError`` naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (finite and math.isinf(v)):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    lo_bad = minimum is not None and (v <= minimum if strict else v < minimum)
    hi_bad = maximum is not None and (v >= maximum if strict else v > maximum)
    if lo_bad or hi_bad:
        lo = "-inf" if minimum is None else f"{minimum:g}"
        hi = "inf" if maximum is None else f"{maximum:g}"
        interval = f"({lo}, {hi})" if strict else f"[{lo}, {hi}]"
        raise ValueError(f"{name} must be in {interval}, got {value!r}")
    return v


#: Physical bounds on a robot's numbers, ``(low, high)`` inclusive: one table for every way they
#: arrive (an ``EnvConfig``, a robot file, a checkpoint header). A control period under 10 ms
#: cannot get fresh ranges each step (one two-way range takes a few ms, and the anchors range in
#: turn); beyond 10 s nothing is tracked. Speeds are a ground robot's; the collision distance is
#: a body's.
ROBOT_BOUNDS = {
    "t_s": (0.01, 10.0),  # s
    "v_max": (1e-3, 10.0),  # m/s
    "omega_max": (1e-3, 50.0),  # rad/s
    "d_m": (0.01, 10.0),  # m
}
#: the most anchors one robot carries, and the longest range history a policy observes
MAX_ANCHORS, MAX_HISTORY = 16, 100


def robot_number(name: str, value, owner: str = "EnvConfig") -> float:
    """``value`` of the robot number ``name`` (a key of :data:`ROBOT_BOUNDS`) as a float inside its bounds."""
    lo, hi = ROBOT_BOUNDS[name]
    return number(f"{owner}.{name}", value, minimum=lo, maximum=hi)


def robot_anchors(anchors, d_m: float, owner: str = "EnvConfig") -> None:
    """At most :data:`MAX_ANCHORS` anchors (an ``(N, 2)`` array, m), every one inside the
    collision distance ``d_m``: an anchor outside it would let the tag sit on it, at range 0."""
    a = np.asarray(anchors, np.float64)
    if a.shape[0] > MAX_ANCHORS:
        raise ValueError(f"{owner}: at most {MAX_ANCHORS} anchors, got {a.shape[0]}")
    reach = float(np.max(np.hypot(a[:, 0], a[:, 1])))
    if not reach < d_m:
        raise ValueError(
            f"{owner}: every anchor must lie inside the collision distance d_m = {d_m} m (the body), "
            f"but one is {reach:.3f} m from the centre"
        )


def footprint(value, name: str = "footprint") -> tuple[float, float]:
    """A robot body's (length, width) in metres: two positive finite numbers, as a tuple of floats."""
    if isinstance(value, (str, bytes)) or np.shape(value) != (2,):
        raise ValueError(f"{name} must be (length, width) in metres, got {value!r}")
    return tuple(number(f"{name}[{i}] (m)", v, minimum=0.0, maximum=100.0, strict=True) for i, v in enumerate(value))


#: the largest seed: what both ``jax.random.PRNGKey`` and numpy's generators take on every platform
MAX_SEED = 2**32 - 1


def seed(value, name: str = "seed") -> int:
    """A random seed as a Python int in [0, :data:`MAX_SEED`] (not a bool or a float)."""
    v = integer(name, value, minimum=0)
    if v > MAX_SEED:
        raise ValueError(f"{name} must be an integer in [0, {MAX_SEED}], got {value!r}")
    return v


def integer(name: str, value, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as a Python int: accepts Python and NumPy integers (not bools or floats), within
    ``[minimum, maximum]`` where given."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name} must be an integer <= {maximum}, got {value!r}")
    return v
