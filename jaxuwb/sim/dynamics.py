"""The UWB localization environment as pure functions (design §7), jax + numpy only.

``reset(key, config, motion)`` and ``step(state, action, config)`` are pure, so they
vmap over episodes and jit as one program; :class:`jaxuwb.learning.env.UWBEnv` wraps them in the
Brax ``Env`` interface. Frames: the world frame W has the AnchorBot starting at its origin
with θ = 0; the body frame B (x forward, y left) moves with the AnchorBot. Metres, seconds,
radians throughout.

Observation (flat, ``A + 3`` values; H = ``history``, K = ``command_history``, A = 3H + 2K,
+ 7 + N with ``actor_sees="filter"``, + 2 with ``phase_steps``: ``EnvConfig.actor_observation_size``):

======================  ======================================================
entries                 meaning
======================  ======================================================
``[3k : 3k + 3]``       the N = 3 measured ranges (m) from k steps ago, k = 0..H−1
                        (newest first; at reset every slot holds the first reading)
``[3H + 2j : 3H+2j+2]`` the action the actor issued j + 1 steps ago, j = 0..K−1, clipped to
                        [−1, 1] (NaN as 0: what the robot executes); zeros at reset
``[3H + 2K : A]``       with ``actor_sees="filter"``: the onboard filter's belief
                        (:func:`jaxuwb.estimation.tracking.belief.features`, 7 + N values); then, with
                        ``phase_steps`` P: sin, cos of 2π·step/P
``[A]``, ``[A + 1]``    x_t, y_t: the true tag position in B (m)  — privileged
``[A + 2]``             θ: the AnchorBot heading in W, wrapped to (−π, π] (rad) — privileged
``[A + 3 : A + 7]``     with ``onboard_filter`` only: the filter's error p̂ − p (m, in B) and
                        the standard deviations of its x̂, ŷ (m) — privileged
======================  ======================================================

The actor sees only the first A entries (:func:`actor_observation`); the privileged tail is for
the critic.

Action (2 values in [−1, 1], clipped): ``[0]`` forward speed v = a0·v_max (m/s),
``[1]`` turn rate ω = a1·ω_max (rad/s).
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.estimation.tracking import belief, onboard
from jaxuwb.estimation.tracking.config import TrackState
from jaxuwb.sensing import proximity, ranging
from jaxuwb.sensing.proximity import ProximityReading
from jaxuwb.sim import threefry
from jaxuwb.sim.actuation import SLIP_DRAWS, actuate, clean_action, command, integrate
from jaxuwb.sim.config import EnvConfig
from jaxuwb.sim.params import EnvParams, resolve
from jaxuwb.sim.reward import reward
from jaxuwb.sim.scenarios import TagMotion, tag_position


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
    issued last step, executed this step under one period of latency; commands (K, 2): the last K
    actions issued (clipped, newest first; K = ``command_history``, 0 by default); params: the episode's
    numbers under ``EnvConfig.vary`` (``None`` otherwise: the step's ``params`` argument); episode_noise (K,): the
    episode's ranging numbers under :class:`~jaxuwb.sensing.noise.RandomizedNoise` (K = 0 otherwise);
    link_error (2, N): each anchor's correlated range error, its drift and its burst excess (m;
    0 unless the ranging model's errors are correlated, :attr:`~jaxuwb.sensing.noise.RealisticNoise.correlated`);
    track: the onboard tracking filter under ``EnvConfig.onboard_filter`` (:mod:`jaxuwb.estimation.tracking.onboard`;
    ``None`` otherwise); proximity: the newest reading of ``EnvConfig.proximity``'s ring
    (:class:`~jaxuwb.sensing.proximity.ProximityReading`, drawn from a stream of its own, apart
    from the UWB draws; ``None`` without a ring), or for a ring with ``latency_steps`` L > 0 its
    delay line, L + 1 readings newest first (:func:`ring_reading`: the one the monitor has)."""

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
    commands: jax.Array
    episode_noise: jax.Array
    link_error: jax.Array
    params: Optional[EnvParams] = None
    track: Optional[TrackState] = None
    proximity: Optional[ProximityReading] = None


def wrap_angle(theta: jax.Array) -> jax.Array:
    """Wrap radians to (−π, π]."""
    return jnp.pi - jnp.mod(jnp.pi - theta, 2 * jnp.pi)


def numbers(state: EnvState, config: EnvConfig, params: EnvParams | None = None) -> EnvParams:
    """The numbers an episode runs on: its own, drawn at reset, under ``config.vary``;
    ``params`` (default ``config.params()``) otherwise."""
    return state.params if config.vary is not None else resolve(config, params)


def unicycle(pose: jax.Array, action: jax.Array, config: EnvConfig, params: EnvParams | None = None) -> jax.Array:
    """One Euler step: x += t_s·v·cos θ, y += t_s·v·sin θ, θ += t_s·ω (action through :func:`clean_action`).

    ``params`` (default ``config.params()``): the numbers; ``config`` gives only the structure,
    so it may be a :meth:`EnvConfig.skeleton`. The same holds for every function below."""
    p = resolve(config, params)
    return integrate(pose, command(action, p), p.t_s)


def to_body(pose: jax.Array, p_world: jax.Array) -> jax.Array:
    """World point → AnchorBot body frame B."""
    dx, dy = p_world[0] - pose[0], p_world[1] - pose[1]
    c, s = jnp.cos(pose[2]), jnp.sin(pose[2])
    return jnp.stack([c * dx + s * dy, -s * dx + c * dy])


def actor_observation(state: EnvState, config: EnvConfig) -> jax.Array:
    """What the actor sees: [range history (newest first) | its last K commands (newest first)
    (| the filter's belief features, with ``config.actor_sees="filter"``) (| the phase clock, with
    ``config.phase_steps``)], (``config.actor_observation_size``,); every controller that reads
    an observation reads this one (``config`` may be a skeleton)."""
    parts = [state.history.reshape(-1), state.commands.reshape(-1)]
    if config.actor_sees == "filter":
        parts.append(belief.features(state.track, config.n_anchors, jnp))
    if config.phase_steps:
        parts.append(belief.phase(state.step, config.phase_steps, jnp))
    return jnp.concatenate(parts)


def observe(state: EnvState, config: EnvConfig) -> jax.Array:
    """The flat observation [actor observation | x_t, y_t, θ (| filter error, σx, σy)] (see
    the module table)."""
    parts = [actor_observation(state, config), state.tag, wrap_angle(state.pose[2:3])]
    if state.track is not None:
        position, cov = onboard.estimate(state.track)
        sd = jnp.sqrt(jnp.maximum(jnp.diagonal(cov), 0.0))
        parts += [jnp.clip(position - state.tag, -1.0, 1.0), jnp.minimum(sd, 1.0)]
    return jnp.concatenate(parts)


def draw(key: jax.Array, n: int) -> tuple[jax.Array, jax.Array]:
    """``(next_key, u)``: a fresh raw key and ``n`` uniforms in [0, 1), from ONE threefry call.

    Each random draw costs compile time (see :mod:`jaxuwb.sim.threefry`), so the environment
    draws all it needs for a step — and the key for the next — at once, as
    ``jax.random.split`` does for keys: words 0–1 of ``jax.random.bits(key)`` become the
    next key, the rest become floats by jax.random.uniform's own mantissa trick.
    """
    bits = threefry.bits(key, 2 + n)
    u = jax.lax.bitcast_convert_type((bits[2 : 2 + n] >> 9) | np.uint32(0x3F800000), jnp.float32) - 1.0
    return bits[:2], u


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


def _noise_uniforms(config: EnvConfig) -> int:
    return ranging.step_uniforms(config.noise, config.n_anchors)


def _episode_uniforms(config: EnvConfig) -> int:
    return ranging.episode_uniforms(config.noise, config.n_anchors)


def _measure(u, tags, offsets, episode_noise, link_error, config: EnvConfig, params: EnvParams, t_s=None):
    """The sensing layer's one call per step: measured ranges (N,), valid flags (N,), link errors (2, N)."""
    anchors = jnp.asarray(config.anchor_array, jnp.float32)
    return ranging.measure_step(
        u,
        tags,
        anchors,
        offsets,
        episode_noise,
        config.noise,
        params.noise,
        config.footprint,
        link_error,
        t_s,
        smooth=config.smooth,
    )


def _start(key: jax.Array, motion: TagMotion, u: jax.Array, config: EnvConfig, params: EnvParams) -> EnvState:
    n = config.n_anchors
    k = _episode_uniforms(config)
    drawn = None
    if config.vary is not None:  # this episode's numbers, from the last uniforms of the reset's draw
        drawn = params = episode_params(u[u.shape[0] - _vary_uniforms(config) :], params, config.vary.params())
    u = u[: k + _noise_uniforms(config)]
    offsets, episode_noise, link_error = ranging.episode(u[:k], config.noise, params.noise, n)
    pose = jnp.zeros(3, jnp.float32)
    tag = to_body(pose, tag_position(motion, jnp.float32(0.0)))
    first, _, _ = _measure(u[k:], tag, offsets, episode_noise, link_error, config, params)  # never dropped
    history = jnp.broadcast_to(first, (config.history, first.shape[0]))
    track = onboard.start(config, first) if config.onboard_filter else None
    zero2 = jnp.zeros(2, jnp.float32)
    ring = _delay_start(_proximity(key, tag, config, params), config)
    return EnvState(
        pose,
        jnp.int32(0),
        motion,
        history,
        tag,
        key,
        offsets,
        jnp.zeros(n, bool),
        zero2,
        zero2,
        jnp.zeros((config.command_history, 2), jnp.float32),
        episode_noise,
        link_error,
        drawn,
        track,
        ring,
    )


#: the stream the proximity ring draws from: its faults are independent of the UWB draws
PROXIMITY_STREAM = 0x52494E47


def _proximity(key: jax.Array, tag: jax.Array, config: EnvConfig, params: EnvParams) -> ProximityReading | None:
    """The ring's reading of the TagBot at ``tag`` (B) with the step's key folded into its own
    stream, with the episode's ring numbers ``params.proximity`` (``None`` without a ring)."""
    if config.proximity is None:
        return None
    ring = config.proximity
    u = jax.random.uniform(jax.random.fold_in(key, PROXIMITY_STREAM), (ring.n, proximity.DRAWS))
    return proximity.read(ring, tag, u, xp=jnp, numbers=params.proximity)


def _delay_start(reading: ProximityReading | None, config: EnvConfig) -> ProximityReading | None:
    """The ring's delay line at reset: the first reading, and ``latency_steps`` older slots with
    nothing yet delivered (no reading). Without latency the state holds the reading itself."""
    if reading is None or config.proximity.latency_steps == 0:
        return reading
    lag = config.proximity.latency_steps
    lost = ProximityReading(reading.ranges, jnp.zeros_like(reading.hit), jnp.zeros_like(reading.valid))
    return jax.tree.map(lambda a, b: jnp.concatenate([a[None], jnp.broadcast_to(b, (lag,) + b.shape)]), reading, lost)


def _delay(line: ProximityReading | None, reading: ProximityReading | None, config: EnvConfig):
    """The delay line after one reading: the newest first, the oldest dropped."""
    if reading is None or config.proximity.latency_steps == 0:
        return reading
    return jax.tree.map(lambda q, r: jnp.concatenate([r[None], q[:-1]]), line, reading)


def ring_reading(state: EnvState, config: EnvConfig) -> ProximityReading | None:
    """The ring's reading the monitor has at ``state``: the one taken ``latency_steps`` periods
    ago (``None`` without a ring)."""
    if config.proximity is None or config.proximity.latency_steps == 0:
        return state.proximity
    return jax.tree.map(lambda q: q[-1], state.proximity)


def reset_with_motion(
    key: jax.Array, motion: TagMotion, config: EnvConfig, params: EnvParams | None = None
) -> EnvState:
    """A fresh episode for a given TagBot motion: AnchorBot at the origin, θ = 0."""
    key, u = draw(key, _episode_uniforms(config) + _noise_uniforms(config) + _vary_uniforms(config))
    return _start(key, motion, u, config, resolve(config, params))


def reset(key: jax.Array, config: EnvConfig, params: EnvParams | None = None) -> EnvState:
    """A fresh episode with the TagBot motion drawn from ``config.motion`` (one random draw)."""
    m = config.motion.n_uniforms
    key, u = draw(key, m + _episode_uniforms(config) + _noise_uniforms(config) + _vary_uniforms(config))
    return _start(key, config.motion.from_uniform(u[:m]), u[m:], config, resolve(config, params))


def _ranging_tags(state: EnvState, pose: jax.Array, tag: jax.Array, config: EnvConfig, params: EnvParams) -> jax.Array:
    """Where the tag was (in B) when each anchor ranged during the step: all at its end, or —
    sequential ranging — anchor k at (k + 1)/N of the period, the robot's pose interpolated
    along its (straight, Euler) step."""
    if not (ranging.realistic(config.noise) and config.noise.sequential):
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
    pose, velocity, pending = actuate(
        state.pose,
        state.velocity,
        state.pending,
        action,
        u[:slip],
        p,
        actuated=config.actuated,
        slipping=config.slipping,
    )
    n = state.step + 1
    tag = to_body(pose, tag_position(state.motion, n * p.t_s))
    tags = _ranging_tags(state, pose, tag, config, p)
    measured, valid, link_error = _measure(
        u[slip:], tags, state.offsets, state.episode_noise, state.link_error, config, p, p.t_s
    )
    ranges = jnp.where(valid, measured, state.history[0])  # a dropped range holds the last valid one
    history = jnp.concatenate([ranges[None], state.history[:-1]], axis=0)
    track, estimate = None, None
    if config.onboard_filter:  # what the wheels executed, before slip: the robot's odometry
        odometry = velocity if config.actuated else command(action, p)
        track = onboard.advance(config, state.track, ranges, valid, odometry, p.t_s)
        estimate = onboard.estimate(track)[0]
    r, collision = reward(tag, action, config, p, estimate)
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
            jnp.concatenate([clean_action(action).astype(jnp.float32)[None], state.commands])[: config.command_history],
            state.episode_noise,
            link_error,
            state.params,
            track,
            _delay(state.proximity, _proximity(key, tag, config, p), config),
        ),
        r,
        collision,
    )
