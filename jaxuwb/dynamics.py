"""The UWB localization environment as pure functions (design §7), jax + numpy only.

``reset(key, config, motion)`` and ``step(state, action, config)`` are pure, so they
vmap over episodes and jit as one program; :class:`jaxuwb.env.UWBEnv` wraps them in the
Brax ``Env`` interface. Frames: the world frame W has the AnchorBot starting at its origin
with θ = 0; the body frame B (x forward, y left) moves with the AnchorBot. Metres, seconds,
radians throughout.

Observation (flat, ``3H + 3`` values; H = ``history``):

======================  ======================================================
entries                 meaning
======================  ======================================================
``[3k : 3k + 3]``       the N = 3 measured ranges (m) from k steps ago, k = 0..H−1
                        (newest first; at reset every slot holds the first reading)
``[3H]``, ``[3H + 1]``  x_t, y_t: the true tag position in B (m)  — privileged
``[3H + 2]``            θ: the AnchorBot heading in W, wrapped to (−π, π] (rad) — privileged
======================  ======================================================

The actor sees only the first 3H entries; the privileged tail is for the critic.

Action (2 values in [−1, 1], clipped): ``[0]`` forward speed v = a0·v_max (m/s),
``[1]`` turn rate ω = a1·ω_max (rad/s).
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Union

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks, configio, threefry
from jaxuwb import anchors as _anchors
from jaxuwb.loss import AdmissibleRegion, LossBounds, LossParams, alpha_for_minimum, loss_bounds, loss_value
from jaxuwb.params import ActuationParams, EnvParams, LossArrays
from jaxuwb.ranging import (
    FOOTPRINT,
    REALISTIC_FIELDS,
    EpisodeNoise,
    RandomizedNoise,
    RangeNoise,
    RealisticNoise,
    _gauss,
    draws_per_range,
    line_of_sight_blocked,
    noise_model,
    perturb,
    perturb_realistic,
)
from jaxuwb.scenarios import Scenario, TagMotion, TrainingMotion, tag_position

Motion = Union[TrainingMotion, Scenario]

#: Named reward objectives for :meth:`EnvConfig.with_reward`.
REWARDS: tuple[str, ...] = ("aligned", "paper")
#: Where the ``aligned`` reward's ℓ has its minimum: metres in front of the AnchorBot.
#: The closest 5 cm grid point that a controller holding the tag there keeps ≥ 5 cm clear of
#: the collision disk over 256 training-distribution episodes (experiments.choose_objective).
ALIGNED_HOLD_DISTANCE = 0.60
#: Outer radius (m) of the region the ``aligned`` reward normalises ℓ over.
ALIGNED_R_MAX = 1.5
#: The ``aligned`` reward's p in r_l = max(0, 1 − ℓ_s^p).
ALIGNED_REWARD_POWER = 0.5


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

    def params(self, t_s: float) -> ActuationParams:
        """The numbers one step of period ``t_s`` (s) uses (see :class:`~jaxuwb.params.ActuationParams`)."""
        f = np.float32
        gain = 1.0 - np.exp(-t_s / self.lag) if self.lag > 0 else 1.0
        return ActuationParams(
            f(gain),
            f(self.accel_max * t_s if self.accel_max else np.inf),
            f(self.alpha_max * t_s if self.alpha_max else np.inf),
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


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Every parameter of the environment; the defaults are design §7.

    anchors: layout name or ((x, y), …) in B, metres.     t_s: control period, s.
    v_max (m/s), omega_max (rad/s): action scales.         history: H range triplets observed.
    noise: range model ("paper" | "realistic" or one).    k_u, k_c: effort and collision weights.
    d_m: collision distance, m.                            episode_steps: steps per episode.
    motion: the TagBot (training sinusoid or a scenario).  terminate_on_collision: end episodes
    r_max: outer radius of ℓ's admissible region, m.       on collision (off in evaluation).
    loss: weights of ℓ.                                    reward_power: p in r_l = max(0, 1 − ℓ_s^p)
                                                           (1: design §7; < 1 sharpens the optimum).
    actuation: how the robot executes commands ("ideal" | "realistic" or an :class:`Actuation`).
    footprint: the AnchorBot's body (length along x, width along y, m, centred on B's origin):
    what shadows ranges under the realistic models.
    vary: domain randomisation of the numbers — every episode draws each number of
    :meth:`params` independently and uniformly between its value here and in ``vary`` (an
    EnvConfig of the same layout, H, episode length, footprint and ranging-model kind; a number
    unlimited at one end, such as an acceleration limit of 0, is one end or the other with
    probability ½, and so is the 0/1 latency). ``None``: the same numbers every episode.
    """

    anchors: Union[str, tuple[tuple[float, float], ...]] = "IS"
    t_s: float = 0.1
    v_max: float = 0.5
    omega_max: float = 2.0
    history: int = 10
    noise: Union[RangeNoise, RealisticNoise, RandomizedNoise] = RangeNoise()
    k_u: float = 0.1
    k_c: float = 10.0
    d_m: float = 0.35
    episode_steps: int = 300
    motion: Motion = TrainingMotion()
    terminate_on_collision: bool = True
    r_max: float = 3.0
    loss: LossParams = LossParams()
    reward_power: float = 1.0
    actuation: Actuation = Actuation()
    footprint: tuple[float, float] = FOOTPRINT
    vary: Optional["EnvConfig"] = None

    def __post_init__(self):
        for name in ("t_s", "v_max", "omega_max", "d_m", "r_max"):
            object.__setattr__(
                self, name, _checks.number(f"EnvConfig.{name}", getattr(self, name), minimum=0.0, strict=True)
            )
        object.__setattr__(
            self,
            "reward_power",
            _checks.number("EnvConfig.reward_power", self.reward_power, minimum=0.0, maximum=1.0, strict=False),
        )
        if self.reward_power == 0:
            raise ValueError("EnvConfig.reward_power must be in (0, 1], got 0")
        for name in ("k_u", "k_c"):
            object.__setattr__(self, name, _checks.number(f"EnvConfig.{name}", getattr(self, name), minimum=0.0))
        for name in ("history", "episode_steps"):
            object.__setattr__(self, name, _checks.integer(f"EnvConfig.{name}", getattr(self, name), minimum=1))
        if self.d_m >= self.r_max:
            raise ValueError(f"EnvConfig.d_m ({self.d_m}) must be < r_max ({self.r_max})")
        if isinstance(self.noise, str):
            object.__setattr__(self, "noise", noise_model(self.noise))
        if isinstance(self.actuation, str):
            object.__setattr__(self, "actuation", actuation_model(self.actuation))
        for name, kind in (
            ("noise", (RangeNoise, RealisticNoise, RandomizedNoise)),
            ("loss", LossParams),
            ("motion", (TrainingMotion, Scenario)),
            ("actuation", Actuation),
        ):
            if not isinstance(getattr(self, name), kind):
                valid = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
                raise ValueError(f"EnvConfig.{name} must be a {valid}, got {getattr(self, name)!r}")
        if not isinstance(self.terminate_on_collision, (bool, np.bool_)):
            raise ValueError(f"EnvConfig.terminate_on_collision must be a bool, got {self.terminate_on_collision!r}")
        object.__setattr__(self, "terminate_on_collision", bool(self.terminate_on_collision))
        fp = self.footprint
        if not isinstance(fp, (tuple, list)) or len(fp) != 2:
            raise ValueError(f"EnvConfig.footprint must be (length, width) in metres, got {fp!r}")
        object.__setattr__(
            self,
            "footprint",
            tuple(
                _checks.number(f"EnvConfig.footprint[{i}] (m)", v, minimum=0.0, maximum=100.0, strict=True)
                for i, v in enumerate(fp)
            ),
        )
        if isinstance(self.anchors, str):
            object.__setattr__(self, "anchors", _anchors.canonical_name(self.anchors))
        else:
            object.__setattr__(self, "anchors", tuple(tuple(float(c) for c in a) for a in self.anchors))
            _anchors.layout(self.anchors)
        if self.vary is not None:
            self._check_vary()

    def _check_vary(self) -> None:
        v = self.vary
        if not isinstance(v, EnvConfig):
            raise ValueError(f"EnvConfig.vary must be an EnvConfig (the other end of each number's range), got {v!r}")
        if v.vary is not None:
            raise ValueError("EnvConfig.vary must not vary itself")
        for name in ("anchors", "history", "episode_steps", "footprint", "terminate_on_collision"):
            if getattr(v, name) != getattr(self, name):
                raise ValueError(
                    f"EnvConfig.vary must keep the structure: its {name} {getattr(v, name)!r} differs "
                    f"from {getattr(self, name)!r}"
                )
        if v.noise.skeleton() != self.noise.skeleton():
            raise ValueError(
                "EnvConfig.vary must keep the kind of ranging model (paper with or without NLOS, "
                f"realistic or randomised, sequential or not): {v.noise!r} vs {self.noise!r}"
            )
        if jax.tree.structure(v.params()) != jax.tree.structure(self.params()):
            raise ValueError("EnvConfig.vary's numbers do not match this config's")

    @property
    def actuated(self) -> bool:
        """Structure: whether a step runs the actuation model (lag, limits, slip, latency) at all."""
        return not (self.actuation.ideal and (self.vary is None or self.vary.actuation.ideal))

    @property
    def slipping(self) -> bool:
        """Structure: whether a step draws wheel slip (at either end of ``vary``)."""
        return self.actuation.slip > 0 or (self.vary is not None and self.vary.actuation.slip > 0)

    def with_reward(self, name: str) -> "EnvConfig":
        """This config with the named reward objective (:data:`REWARDS`).

        ``"paper"``: design §7 as published — α = 10 (ℓ's minimum at 0.85 m for IS), ℓ
        normalised over 0.35–3 m, r_l = max(0, 1 − ℓ_s). ``"aligned"``: the same terms with
        α solved so that ℓ's minimum lies at :data:`ALIGNED_HOLD_DISTANCE` in front (where the
        simulated error is lowest with a collision margin), ℓ normalised over
        d_m–:data:`ALIGNED_R_MAX`, and r_l = max(0, 1 − √ℓ_s) (:data:`ALIGNED_REWARD_POWER`):
        ℓ is quadratic at its minimum, so the paper's r_l barely tells holding points apart
        (1.5 % for 10 cm); the square root makes it a cusp (≈ 12 % for 10 cm). The README's
        "Choosing the objective" gives the measurements.
        """
        if name == "paper":
            return dataclasses.replace(self, loss=LossParams(), r_max=3.0, reward_power=1.0)
        if name == "aligned":
            alpha = alpha_for_minimum(self.anchor_array, ALIGNED_HOLD_DISTANCE)
            return dataclasses.replace(
                self, loss=LossParams(alpha=round(alpha, 4)), r_max=ALIGNED_R_MAX, reward_power=ALIGNED_REWARD_POWER
            )
        raise ValueError(f"unknown reward {name!r}; valid: {', '.join(REWARDS)}")

    def params(self) -> EnvParams:
        """Every number of this config as float32 arrays (:class:`~jaxuwb.params.EnvParams`):
        what the dynamics read, and what jitted code takes as a traced argument."""
        f = np.float32
        b = self.loss_bounds()
        return EnvParams(
            t_s=f(self.t_s),
            v_max=f(self.v_max),
            omega_max=f(self.omega_max),
            k_u=f(self.k_u),
            k_c=f(self.k_c),
            d_m=f(self.d_m),
            reward_power=f(self.reward_power),
            loss=LossArrays(f(self.loss.alpha), f(self.loss.c1), f(self.loss.k1)),
            ell_min=f(b.min),
            ell_max=f(b.max),
            noise=self.noise.params(),
            actuation=self.actuation.params(self.t_s),
        )

    def skeleton(self, with_motion: bool = True) -> "EnvConfig":
        """This config's structure alone — layout, H, episode length, the ranging and actuation
        models' kinds, the training motion (dropped with ``with_motion=False``) — with every number
        of :meth:`params` set to ``None``. Configs that differ only in numbers have equal
        skeletons, so a program jitted on ``(skeleton, params)`` compiles once for all of them.
        A skeleton is for the dynamics' structure only: read its numbers and you get ``None``."""
        sk = object.__new__(EnvConfig)
        for f in dataclasses.fields(self):
            object.__setattr__(sk, f.name, getattr(self, f.name))
        for name in ("t_s", "v_max", "omega_max", "k_u", "k_c", "d_m", "r_max", "loss", "reward_power"):
            object.__setattr__(sk, name, None)
        object.__setattr__(sk, "noise", self.noise.skeleton())
        if self.actuated:
            canonical = ACTUATIONS["realistic"]
            object.__setattr__(
                sk, "actuation", dataclasses.replace(canonical, slip=canonical.slip if self.slipping else 0.0)
            )
        else:
            object.__setattr__(sk, "actuation", Actuation())
        if not with_motion:
            object.__setattr__(sk, "motion", TrainingMotion())
        return sk

    def to_dict(self) -> dict:
        """JSON-ready form (see :mod:`jaxuwb.configio`)."""
        return configio.to_dict(self)

    @staticmethod
    def from_dict(data: dict) -> "EnvConfig":
        """Inverse of :meth:`to_dict`; ``ValueError`` for anything that is not a valid EnvConfig."""
        return configio.from_dict(data, expect="EnvConfig")

    @property
    def anchor_array(self) -> np.ndarray:
        """The ``(N, 2)`` anchor layout, metres."""
        return _anchors.get(self.anchors) if isinstance(self.anchors, str) else _anchors.layout(self.anchors)

    @property
    def n_anchors(self) -> int:
        return self.anchor_array.shape[0]

    @property
    def observation_size(self) -> int:
        return self.n_anchors * self.history + 3

    @property
    def actor_observation_size(self) -> int:
        return self.n_anchors * self.history

    def loss_bounds(self) -> LossBounds:
        """ℓ_min, ℓ_max over d_m ≤ ‖p‖ ≤ r_max (cached per layout)."""
        return loss_bounds(self.anchor_array, self.loss, AdmissibleRegion(self.d_m, self.r_max))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EnvState:
    """One episode's state. pose = (x, y, θ) of the AnchorBot in W (m, m, rad, θ unwrapped);
    step: steps taken; motion: the TagBot's path; history (H, N): ranges, newest first;
    tag (2,): true tag position in B; key: the raw key (uint32 (2,)) the next step draws
    its range noise with (each draw also yields the key after it, see :func:`draw`);
    offsets (N,): the episode's per-anchor range offsets (m; 0 under the paper's noise);
    dropped (N,): True where the newest reading was lost and history[0] holds the last valid one;
    velocity (2,): the executed (v, ω) of the last step (m/s, rad/s); pending (2,): the command
    issued last step, executed this step under one period of latency; params: the episode's
    numbers under ``EnvConfig.vary`` (``None`` otherwise: the step's ``params`` argument); episode_noise (K,): the
    episode's ranging numbers under :class:`~jaxuwb.ranging.RandomizedNoise` (K = 0 otherwise)."""

    pose: jax.Array
    step: jax.Array
    motion: TagMotion
    history: jax.Array
    tag: jax.Array
    key: jax.Array
    offsets: jax.Array
    dropped: jax.Array
    velocity: jax.Array
    pending: jax.Array
    episode_noise: jax.Array
    params: Optional[EnvParams] = None


def wrap_angle(theta: jax.Array) -> jax.Array:
    """Wrap radians to (−π, π]."""
    return jnp.pi - jnp.mod(jnp.pi - theta, 2 * jnp.pi)


def clean_action(action: jax.Array) -> jax.Array:
    """The action the robot executes: clipped to [−1, 1]; a NaN entry becomes 0 (stop that
    wheel command), since ``jnp.clip`` would pass NaN on and poison the whole episode."""
    return jnp.where(jnp.isnan(action), 0.0, jnp.clip(action, -1.0, 1.0))


def safe_norm(x: jax.Array) -> jax.Array:
    """‖x‖ over the last axis with a finite gradient (0) at x = 0, where ``jnp.linalg.norm``'s is NaN."""
    sq = jnp.sum(x * x, axis=-1)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def numbers(state: EnvState, config: EnvConfig, params: EnvParams | None = None) -> EnvParams:
    """The numbers an episode runs on: its own, drawn at reset, under ``config.vary``;
    ``params`` (default ``config.params()``) otherwise."""
    return state.params if config.vary is not None else _params(config, params)


def _params(config: EnvConfig, params: EnvParams | None) -> EnvParams:
    if params is None:
        return config.params()
    if not isinstance(params, EnvParams):
        raise ValueError(
            f"params must be an EnvParams (config.params(), which holds ℓ's bounds too), got {type(params).__name__}"
        )
    return params


def unicycle(pose: jax.Array, action: jax.Array, config: EnvConfig, params: EnvParams | None = None) -> jax.Array:
    """One Euler step: x += t_s·v·cos θ, y += t_s·v·sin θ, θ += t_s·ω (action through :func:`clean_action`).

    ``params`` (default ``config.params()``): the numbers; ``config`` gives only the structure,
    so it may be a :meth:`EnvConfig.skeleton`. The same holds for every function below."""
    p = _params(config, params)
    a = clean_action(action)
    return _integrate(pose, jnp.stack([a[0] * p.v_max, a[1] * p.omega_max]), p.t_s)


#: uniforms a step of a non-ideal robot draws for its slip
SLIP_DRAWS = 2


def actuate(
    state: EnvState, action: jax.Array, u: jax.Array, config: EnvConfig, params: EnvParams | None = None
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The step's motion under the actuation model: ``(pose, velocity, pending)``; ``u``:
    :data:`SLIP_DRAWS` uniforms for the slip (none for the ideal robot, which is exactly
    :func:`unicycle`, or a robot without slip)."""
    p = _params(config, params)
    a = clean_action(action)
    if not config.actuated:
        return unicycle(state.pose, a, config, p), state.velocity, state.pending
    ap = p.actuation
    issued = jnp.where(ap.latency >= 0.5, state.pending, a)
    cmd = issued * jnp.stack([p.v_max, p.omega_max])
    vel = jnp.where(ap.gain >= 1.0, cmd, state.velocity + (cmd - state.velocity) * ap.gain)
    limits = jnp.stack([ap.dv_max, ap.dw_max])
    vel = state.velocity + jnp.clip(vel - state.velocity, -limits, limits)
    executed = vel * (1.0 + ap.slip * _gauss(u)) if config.slipping else vel
    return _integrate(state.pose, executed, p.t_s), vel, a


def _integrate(pose: jax.Array, velocity: jax.Array, t_s: float) -> jax.Array:
    """One Euler step of the unicycle at executed (v, ω) — not clipped: the actuation model decides."""
    v, w = velocity[0], velocity[1]
    return jnp.stack([pose[0] + t_s * v * jnp.cos(pose[2]), pose[1] + t_s * v * jnp.sin(pose[2]), pose[2] + t_s * w])


def to_body(pose: jax.Array, p_world: jax.Array) -> jax.Array:
    """World point → AnchorBot body frame B."""
    dx, dy = p_world[0] - pose[0], p_world[1] - pose[1]
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    return jnp.stack([c * dx + s * dy, -s * dx + c * dy])


def in_collision(tag: jax.Array, params: "EnvParams | EnvConfig") -> jax.Array:
    """True where the tag (in B, metres) is inside the collision distance ``params.d_m``."""
    return jnp.linalg.norm(tag, axis=-1) < params.d_m


def reward(
    tag: jax.Array, action: jax.Array, config: EnvConfig, params: EnvParams | None = None
) -> tuple[jax.Array, jax.Array]:
    """design §7 reward and the collision flag for tag position ``tag`` in B and ``action``."""
    p = _params(config, params)
    norm_a = safe_norm(clean_action(action))
    r_u = norm_a / (1.0 + norm_a)
    ell = loss_value(tag, jnp.asarray(config.anchor_array, jnp.float32), p.loss)
    ell_s = (ell - p.ell_min) / (p.ell_max - p.ell_min)
    # ℓ_s can dip just below 0 between grid points: clamp before the power (p = 1: ℓ_s as it is)
    ell_s = jnp.where(p.reward_power == 1.0, ell_s, jnp.maximum(ell_s, 0.0) ** p.reward_power)
    r_l = jnp.maximum(0.0, 1.0 - ell_s)
    in_front = (tag[0] > 0) & (jnp.abs(jnp.arctan2(tag[1], tag[0])) < jnp.pi / 4)
    collision = in_collision(tag, p)
    r = jnp.where(collision, -p.k_c, jnp.where(in_front, r_l, 0.0) - p.k_u * r_u)
    return r, collision


def observe(state: EnvState) -> jax.Array:
    """The flat observation [history (newest first) | x_t, y_t, θ] (see the module table)."""
    return jnp.concatenate([state.history.reshape(-1), state.tag, wrap_angle(state.pose[2:3])])


def draw(key: jax.Array, n: int) -> tuple[jax.Array, jax.Array]:
    """``(next_key, u)``: a fresh raw key and ``n`` uniforms in [0, 1), from ONE threefry call.

    Each random draw costs compile time (see :mod:`jaxuwb.threefry`), so the environment
    draws all it needs for a step — and the key for the next — at once, as
    ``jax.random.split`` does for keys: words 0–1 of ``jax.random.bits(key)`` become the
    next key, the rest become floats by jax.random.uniform's own mantissa trick.
    """
    bits = threefry.bits(key, 2 + n)
    u = jax.lax.bitcast_convert_type((bits[2 : 2 + n] >> 9) | np.uint32(0x3F800000), jnp.float32) - 1.0
    return bits[:2], u


def _noise_uniforms(config: EnvConfig) -> int:
    return draws_per_range(config.noise) * config.n_anchors


def _episode_uniforms(config: EnvConfig) -> int:
    """Uniforms a reset draws for the episode's own numbers: the randomised ranging parameters
    and the per-anchor offsets (none under the paper's noise)."""
    if isinstance(config.noise, RandomizedNoise):
        return RandomizedNoise.n_params + config.n_anchors
    return config.n_anchors if isinstance(config.noise, RealisticNoise) else 0


def _ranges(
    u: jax.Array, tags: jax.Array, offsets: jax.Array, episode_noise: jax.Array, config: EnvConfig, params: EnvParams
) -> tuple[jax.Array, jax.Array]:
    """Measured ranges (N,) and their valid flags from the step's noise uniforms; ``tags`` is the
    tag in B (2,), or (N, 2): where it was when each anchor ranged."""
    anchors = jnp.asarray(config.anchor_array, jnp.float32)
    n = config.n_anchors
    true = jnp.linalg.norm(tags - anchors, axis=-1)
    if isinstance(config.noise, (RealisticNoise, RandomizedNoise)):
        blocked = line_of_sight_blocked(jnp.broadcast_to(tags, (n, 2)), anchors, config.footprint)
        model = EpisodeNoise.from_vector(episode_noise) if isinstance(config.noise, RandomizedNoise) else params.noise
        return perturb_realistic(u.reshape(-1, n), true, blocked, offsets, model)
    return perturb(u.reshape(-1, n), true, params.noise), jnp.ones(n, bool)


def _vary_uniforms(config: EnvConfig) -> int:
    """Uniforms a reset draws for the episode's numbers under ``config.vary``: one per number."""
    return 0 if config.vary is None else len(jax.tree.leaves(config.vary.params()))


def episode_params(u: jax.Array, low: EnvParams, high: EnvParams) -> EnvParams:
    """Each number uniformly between its ``low`` and ``high`` value (one uniform each, in leaf
    order); a number infinite at one end — an unlimited acceleration — is one end or the other
    (u < ½), and so is the 0/1 latency, since the step reads it as on from ½."""
    leaves_lo, treedef = jax.tree.flatten(low)
    leaves_hi = jax.tree.leaves(high)
    out = []
    for i, (lo, hi) in enumerate(zip(leaves_lo, leaves_hi)):
        lo, hi = jnp.asarray(lo, jnp.float32), jnp.asarray(hi, jnp.float32)
        both = jnp.isfinite(lo) & jnp.isfinite(hi)
        mid = lo + u[i] * jnp.where(both, hi - lo, 0.0)
        out.append(jnp.where(lo == hi, lo, jnp.where(both, mid, jnp.where(u[i] < 0.5, lo, hi))))
    return jax.tree.unflatten(treedef, out)


def _start(key: jax.Array, motion: TagMotion, u: jax.Array, config: EnvConfig, params: EnvParams) -> EnvState:
    n = config.n_anchors
    k = _episode_uniforms(config)
    drawn = None
    if config.vary is not None:  # this episode's numbers, from the last uniforms of the reset's draw
        drawn = params = episode_params(u[u.shape[0] - _vary_uniforms(config) :], params, config.vary.params())
    u = u[: k + _noise_uniforms(config)]
    noise = config.noise
    episode_noise = jnp.zeros(0, jnp.float32)
    if isinstance(noise, RandomizedNoise):
        episode_noise = RandomizedNoise.episode(u[: noise.n_params], params.noise)
        offsets = episode_noise[REALISTIC_FIELDS.index("offset_sigma")] * _gauss(u[noise.n_params : k])
    elif isinstance(noise, RealisticNoise):
        offsets = params.noise.offset_sigma * _gauss(u[:k])
    else:
        offsets = jnp.zeros(n, jnp.float32)
    pose = jnp.zeros(3, jnp.float32)
    tag = to_body(pose, tag_position(motion, jnp.float32(0.0)))
    first, _ = _ranges(u[k:], tag, offsets, episode_noise, config, params)  # the first reading is never dropped
    history = jnp.broadcast_to(first, (config.history, first.shape[0]))
    zero2 = jnp.zeros(2, jnp.float32)
    return EnvState(
        pose, jnp.int32(0), motion, history, tag, key, offsets, jnp.zeros(n, bool), zero2, zero2, episode_noise, drawn
    )


def reset_with_motion(
    key: jax.Array, motion: TagMotion, config: EnvConfig, params: EnvParams | None = None
) -> EnvState:
    """A fresh episode for a given TagBot motion: AnchorBot at the origin, θ = 0."""
    key, u = draw(key, _episode_uniforms(config) + _noise_uniforms(config) + _vary_uniforms(config))
    return _start(key, motion, u, config, _params(config, params))


def reset(key: jax.Array, config: EnvConfig, params: EnvParams | None = None) -> EnvState:
    """A fresh episode with the TagBot motion drawn from ``config.motion`` (one random draw)."""
    m = config.motion.n_uniforms
    key, u = draw(key, m + _episode_uniforms(config) + _noise_uniforms(config) + _vary_uniforms(config))
    return _start(key, config.motion.from_uniform(u[:m]), u[m:], config, _params(config, params))


def _ranging_tags(state: EnvState, pose: jax.Array, tag: jax.Array, config: EnvConfig, params: EnvParams) -> jax.Array:
    """Where the tag was (in B) when each anchor ranged during the step: all at its end, or —
    sequential ranging — anchor k at (k + 1)/N of the period, the robot's pose interpolated
    along its (straight, Euler) step."""
    if not (isinstance(config.noise, (RealisticNoise, RandomizedNoise)) and config.noise.sequential):
        return tag
    n = config.n_anchors
    frac = (jnp.arange(n, dtype=jnp.float32) + 1.0) / n
    poses = state.pose + frac[:, None] * (pose - state.pose)
    times = (state.step + frac) * params.t_s
    world = jax.vmap(lambda t: tag_position(state.motion, t))(times)
    return jax.vmap(to_body)(poses, world)


def step(
    state: EnvState, action: jax.Array, config: EnvConfig, params: EnvParams | None = None
) -> tuple[EnvState, jax.Array, jax.Array]:
    """Advance one control period. Returns ``(state, reward, collision)``. ``config``: the
    structure (an :class:`EnvConfig` or its :meth:`~EnvConfig.skeleton`); ``params``: the
    numbers (default ``config.params()``; traced under ``jit``, batched under ``vmap``), or —
    with ``config.vary`` — the episode's own, drawn at reset (``state.params``)."""
    if jnp.shape(action) != (2,):
        raise ValueError(f"action must have shape (2,) = (v, ω) in [−1, 1], got {jnp.shape(action)}")
    p = numbers(state, config, params)
    slip = SLIP_DRAWS if config.slipping else 0
    key, u = draw(state.key, _noise_uniforms(config) + slip)
    pose, velocity, pending = actuate(state, action, u[:slip], config, p)
    n = state.step + 1
    tag = to_body(pose, tag_position(state.motion, n * p.t_s))
    measured, valid = _ranges(
        u[slip:], _ranging_tags(state, pose, tag, config, p), state.offsets, state.episode_noise, config, p
    )
    ranges = jnp.where(valid, measured, state.history[0])  # a dropped range holds the last valid one
    history = jnp.concatenate([ranges[None], state.history[:-1]], axis=0)
    r, collision = reward(tag, action, config, p)
    return (
        EnvState(
            pose,
            n,
            state.motion,
            history,
            tag,
            key,
            state.offsets,
            ~valid,
            velocity,
            pending,
            state.episode_noise,
            state.params,
        ),
        r,
        collision,
    )
