"""The environment's numbers as a pytree (gymnax ``EnvParams`` style).

An :class:`~jaxuwb.sim.config.EnvConfig` mixes two kinds of setting:

- *structure* — anchor layout (N and positions), history H, episode length, which ranging
  model (paper, with or without NLOS; realistic or randomised, sequential or not) and whether
  the robot's actuation is ideal. Changing it changes the program: it stays static;
- *numbers* — control limits, t_s, reward weights and ℓ's bounds, every ranging and actuation
  parameter. :meth:`EnvConfig.params` gives them as an :class:`EnvParams` of float32 arrays,
  which the dynamics read and jitted code takes as an ordinary (traced) argument.

So one compiled rollout serves every config of one structure (``EnvConfig.skeleton()``), a
sweep can ``vmap`` over a batch of params, and a domain-randomised env can draw them per
episode. Units: metres, seconds, radians; probabilities in [0, 1].
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Union

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.geometry.loss import LossWeightsParams
from jaxuwb.sensing.noise import RandomizedNoiseParams, RangeNoiseParams, RealisticNoiseParams
from jaxuwb.sensing.proximity import ProximityParams
from jaxuwb.sim.actuation import ActuationParams

NoiseParams = Union[RangeNoiseParams, RealisticNoiseParams, RandomizedNoiseParams]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EnvParams:
    """Every number the dynamics use (float32 scalars unless noted).

    t_s (s) · v_max (m/s) · omega_max (rad/s) · k_u, k_c (reward weights) · d_m (m) ·
    reward_power · loss (ℓ's weights) · ell_min, ell_max (ℓ's bounds on the admissible region) ·
    noise (the ranging model's numbers) · actuation (the robot's) · proximity (its proximity
    ring's, :class:`~jaxuwb.sensing.proximity.ProximityParams`; ``None`` without a ring).
    """

    t_s: jax.Array
    v_max: jax.Array
    omega_max: jax.Array
    k_u: jax.Array
    k_c: jax.Array
    d_m: jax.Array
    reward_power: jax.Array
    loss: LossWeightsParams
    ell_min: jax.Array
    ell_max: jax.Array
    noise: NoiseParams
    actuation: ActuationParams
    proximity: Optional[ProximityParams] = None


def stack(params: list[EnvParams], repeat: int = 1) -> EnvParams:
    """A batch of params (one structure) → one EnvParams with a leading axis, for ``vmap``; each
    entry ``repeat`` times in a row (``[a, b]``, 2 → a, a, b, b: one value per realization)."""
    if not params:
        raise ValueError("stack needs at least one EnvParams")
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ValueError(f"repeat must be an integer >= 1, got {repeat!r}")
    return jax.tree.map(lambda *xs: jnp.repeat(jnp.stack(xs), repeat, axis=0), *params)


def check(params: EnvParams) -> None:
    """``ValueError`` unless concrete ``params`` hold numbers a robot can have: every one finite
    (an unlimited acceleration step may be +inf), t_s, v_max, omega_max and d_m inside
    :data:`jaxuwb._checks.ROBOT_BOUNDS`, every probability in [0, 1], every other ranging and
    actuation number ≥ 0 (but the signed constant ``bias``). Traced params are not checked."""
    leaves = jax.tree_util.tree_flatten_with_path(params)[0]
    if not all(_checks.is_concrete(v) for _, v in leaves):
        return
    for path, leaf in leaves:
        name = jax.tree_util.keystr(path)
        field = name.rsplit(".", 1)[-1]
        v = np.asarray(leaf, np.float64)
        unlimited = field in ("accel_max", "alpha_max")
        bad = np.isnan(v) | (np.isinf(v) & ~(unlimited & (v > 0)))
        if field in _checks.ROBOT_BOUNDS and not name.startswith(".actuation"):
            lo, hi = _checks.ROBOT_BOUNDS[field]
            bad |= (v < lo) | (v > hi)
        elif field.endswith("_prob") or field == "latency":
            bad |= (v < 0) | (v > 1)
        elif name.startswith((".noise", ".actuation", ".proximity")) and field != "bias":
            bad |= v < 0
        if np.any(bad):
            raise ValueError(f"env_params{name} holds {v[bad].ravel()[:3].tolist()}: not a number a robot can have")


def resolve(config, params: EnvParams | None) -> EnvParams:
    """The numbers a dynamics function runs on: ``params``, or ``config.params()`` when None
    (``config`` then must be a full :class:`~jaxuwb.sim.config.EnvConfig`, not a skeleton)."""
    if params is None:
        return config.params()
    if not isinstance(params, EnvParams):
        raise ValueError(
            f"params must be an EnvParams (config.params(), which holds ℓ's bounds too), got {type(params).__name__}"
        )
    return params
