"""How the AnchorBot executes its commands (design §11): the actuation model and the unicycle.

:class:`Actuation` is the config (its numbers: :class:`ActuationParams`, from
:meth:`Actuation.params`); :func:`actuate` runs one control period of it. Metres, seconds,
radians.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks, configio
from jaxuwb.sensing.ranging import gauss

#: uniforms a step of a slipping robot draws for its slip
SLIP_DRAWS = 2


@configio.register()
@dataclasses.dataclass(frozen=True)
class Actuation:
    """How the AnchorBot executes its commands. The defaults are the paper's ideal robot.

    - ``lag`` (s): first-order velocity lag, v ← v + (v_cmd − v)·(1 − e^(−t_s/lag)); 0: instant.
    - ``accel_max`` (m/s²), ``alpha_max`` (rad/s²): limits on the change of v and ω per
      second; 0: none.
    - ``slip`` (dimensionless): the executed v and ω are the intended ones × (1 + slip·N(0, 1)),
      drawn every step — wheel slip that the robot's own dead-reckoning (which integrates the
      commands) does not see.
    - ``latency`` (steps, 0 or 1): a command is executed this many control periods after it
      was issued.

    :data:`ACTUATIONS` names ``"ideal"`` (these defaults) and ``"realistic"``: a GoPiGo3-class
    differential-drive base — 0.15 s lag, 1 m/s² and 4 rad/s², 3 % slip ("a few % of the
    commanded displacement"), one period of latency (a 10 Hz control loop over a serial link).
    """

    lag: float = 0.0
    accel_max: float = 0.0
    alpha_max: float = 0.0
    slip: float = 0.0
    latency: int = 0

    def __post_init__(self):
        for name in ("lag", "accel_max", "alpha_max", "slip"):
            object.__setattr__(
                self, name, _checks.number(f"Actuation.{name}", getattr(self, name), minimum=0.0, maximum=1e3)
            )
        object.__setattr__(self, "latency", _checks.integer("Actuation.latency", self.latency, minimum=0))
        if self.latency > 1:
            raise ValueError(f"Actuation.latency must be 0 or 1 steps, got {self.latency}")

    @property
    def ideal(self) -> bool:
        return self == Actuation()

    def params(self, t_s: float | None = None) -> "ActuationParams":
        """This model's numbers as traced arrays (see :class:`ActuationParams`); a step derives
        what it needs for its own period from them, so they hold for any t_s (``t_s`` is unused,
        kept for callers that pass it)."""
        del t_s
        f = np.float32
        return ActuationParams(
            f(self.lag),
            f(self.accel_max if self.accel_max else np.inf),
            f(self.alpha_max if self.alpha_max else np.inf),
            f(self.slip),
            f(self.latency),
        )


#: Actuation models by name.
ACTUATIONS = {
    "ideal": Actuation(),
    "realistic": Actuation(lag=0.15, accel_max=1.0, alpha_max=4.0, slip=0.03, latency=1),
}


def actuation_model(actuation) -> Actuation:
    """An actuation model from a name of :data:`ACTUATIONS` (any case) or an :class:`Actuation`."""
    if isinstance(actuation, Actuation):
        return actuation
    if isinstance(actuation, str) and actuation.lower() in ACTUATIONS:
        return ACTUATIONS[actuation.lower()]
    raise ValueError(f"unknown actuation {actuation!r}; valid: {', '.join(ACTUATIONS)} or an Actuation")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ActuationParams:
    """:class:`Actuation`'s numbers: ``lag`` (s, 0: instant), ``accel_max`` (m/s²) and
    ``alpha_max`` (rad/s²; inf without a limit), ``slip`` (dimensionless) and ``latency`` (0 or 1
    steps, as a float). A step derives its gain 1 − e^(−t_s/lag) and its largest change of v and
    ω from them and its own t_s (:func:`step_limits`), so an episode that draws its own t_s
    (``EnvConfig.vary``) keeps the lag and limits it drew."""

    lag: jax.Array
    accel_max: jax.Array
    alpha_max: jax.Array
    slip: jax.Array
    latency: jax.Array


def step_limits(ap: ActuationParams, t_s) -> tuple[jax.Array, jax.Array]:
    """``(gain, (dv_max, dw_max))`` of one period ``t_s`` s: the lag's gain 1 − e^(−t_s/lag)
    (1 without lag) and the largest change of v (m/s) and ω (rad/s) in it (inf without a limit)."""
    lagging = ap.lag > 0
    gain = jnp.where(lagging, -jnp.expm1(-t_s / jnp.where(lagging, ap.lag, 1.0)), 1.0)
    return gain, jnp.stack([ap.accel_max * t_s, ap.alpha_max * t_s])


def clean_action(action: jax.Array) -> jax.Array:
    """The action the robot executes: clipped to [−1, 1]; a NaN entry becomes 0 (stop that
    wheel command), since ``jnp.clip`` would pass NaN on and poison the whole episode."""
    return jnp.where(jnp.isnan(action), 0.0, jnp.clip(action, -1.0, 1.0))


def integrate(pose: jax.Array, velocity: jax.Array, t_s: float) -> jax.Array:
    """One Euler step of the unicycle at executed (v, ω) — not clipped: the actuation model decides."""
    v, w = velocity[0], velocity[1]
    return jnp.stack([pose[0] + t_s * v * jnp.cos(pose[2]), pose[1] + t_s * v * jnp.sin(pose[2]), pose[2] + t_s * w])


def command(action: jax.Array, p) -> jax.Array:
    """The commanded (v m/s, ω rad/s) of an action in [−1, 1]² (through :func:`clean_action`):
    what the robot's odometry knows it asked for. ``p``: the env's numbers (v_max, omega_max)."""
    a = clean_action(action)
    return jnp.stack([a[0] * p.v_max, a[1] * p.omega_max])


def actuate(
    pose: jax.Array,
    velocity: jax.Array,
    pending: jax.Array,
    action: jax.Array,
    u: jax.Array,
    p,
    *,
    actuated: bool,
    slipping: bool,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """One control period under the actuation model: ``(pose, velocity, pending)``.

    ``pose`` (x, y, θ) in the world frame; ``velocity`` the executed (v, ω) of the last step;
    ``pending`` the command issued last step; ``u``: :data:`SLIP_DRAWS` uniforms for the slip
    (none where not ``slipping``); ``p``: the env's numbers (``EnvParams``). ``actuated`` and
    ``slipping`` are structure: an ideal robot is exactly the unicycle at the command."""
    a = clean_action(action)
    if not actuated:
        return integrate(pose, command(a, p), p.t_s), velocity, pending
    ap = p.actuation
    gain, limits = step_limits(ap, p.t_s)
    issued = jnp.where(ap.latency >= 0.5, pending, a)
    cmd = issued * jnp.stack([p.v_max, p.omega_max])
    vel = jnp.where(gain >= 1.0, cmd, velocity + (cmd - velocity) * gain)
    vel = velocity + jnp.clip(vel - velocity, -limits, limits)
    executed = vel * (1.0 + ap.slip * gauss(u)) if slipping else vel
    return integrate(pose, executed, p.t_s), vel, a
