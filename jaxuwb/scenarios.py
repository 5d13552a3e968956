"""TagBot motions as data (SPEC §7–8): one formula, many parameter sets.

Every motion — the randomised training sinusoid and each evaluation scenario — is a
:class:`TagMotion`, and :func:`tag_position` is the only place a motion is evaluated:

    p(t) = origin + A ⊙ (sin(2π f t' + φ) − sin φ) + polyline(t),   t' = max(t − still, 0)

with ``polyline`` the piecewise-linear offset through ``waypoints`` reached at ``times``.
Positions are in the world frame in which the AnchorBot starts at the origin with θ = 0
(metres, seconds, radians). Being a pytree of arrays, a batch of motions vmaps like any
other input, so different scenarios and distances run in one program.

=========  ==========================================================================
name       motion (D = spawn distance; all last ``duration`` = 30 s by default)
=========  ==========================================================================
front      static at (D, 0)
side       static at (0, D)
behind     static at (−D, 0)
line       from (D, 0), 2 m radially outward (+x) at constant speed
circle     one counter-clockwise revolution of radius D around the AnchorBot's start
square     1 m-side square from (D, 0), counter-clockwise: +x, +y, −x, −y
=========  ==========================================================================
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks

#: Waypoints per motion (fixed, so every motion has the same shapes and batches).
N_WAYPOINTS = 5

#: Largest spawn distance a scenario takes (m) — far beyond UWB range, well inside float32.
MAX_DISTANCE = 1000.0
#: Longest scenario (s).
MAX_DURATION = 86400.0

SCENARIOS: tuple[str, ...] = ("front", "side", "behind", "line", "circle", "square")
STATIC_SCENARIOS: tuple[str, ...] = ("front", "side", "behind")
DYNAMIC_SCENARIOS: tuple[str, ...] = ("line", "circle", "square")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TagMotion:
    """Parameters of one TagBot path (arrays; a leading batch axis is allowed).

    origin (2,) m · amplitude (2,) m · frequency (2,) Hz · phase (2,) rad · still () s ·
    waypoints (K, 2) m offsets from ``origin`` · times (K,) s, increasing.
    """

    origin: jax.Array
    amplitude: jax.Array
    frequency: jax.Array
    phase: jax.Array
    still: jax.Array
    waypoints: jax.Array
    times: jax.Array


def tag_position(motion: TagMotion, t: jax.Array) -> jax.Array:
    """World position (2,) of the TagBot at time ``t`` (seconds) for one motion."""
    tp = jnp.maximum(t - motion.still, 0.0)
    wave = motion.amplitude * (jnp.sin(2 * jnp.pi * motion.frequency * tp + motion.phase) - jnp.sin(motion.phase))
    # piecewise-linear interpolation as a sum over segments (no search; holds at both ends)
    frac = jnp.clip((t - motion.times[:-1]) / (motion.times[1:] - motion.times[:-1]), 0.0, 1.0)
    poly = motion.waypoints[0] + frac @ (motion.waypoints[1:] - motion.waypoints[:-1])
    return motion.origin + wave + poly


def _motion(origin, amplitude=(0.0, 0.0), frequency=(0.0, 0.0), phase=(0.0, 0.0), still=0.0, waypoints=None, times=None, duration=30.0) -> TagMotion:
    if waypoints is None:
        waypoints = np.zeros((1, 2))
        times = np.array([0.0])
    waypoints = np.asarray(waypoints, np.float32)
    times = np.asarray(times, np.float32)
    pad = N_WAYPOINTS - len(times)
    # hold the last waypoint: strictly increasing times after the path's end
    times = np.concatenate([times, max(times[-1], duration) + 1.0 + np.arange(pad, dtype=np.float32)])
    waypoints = np.concatenate([waypoints, np.repeat(waypoints[-1:], pad, 0)])
    f32 = lambda v: jnp.asarray(v, jnp.float32)  # noqa: E731
    return TagMotion(f32(origin), f32(amplitude), f32(frequency), f32(phase), f32(still), f32(waypoints), f32(times))


def scenario(name: str, distance: float, duration: float = 30.0) -> TagMotion:
    """The evaluation scenario ``name`` at spawn ``distance`` metres (SPEC §8)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(SCENARIOS)}")
    d = _checks.number("distance (m)", distance, minimum=0.0, maximum=MAX_DISTANCE, strict=True)
    duration = _checks.number("duration (s)", duration, minimum=0.0, maximum=MAX_DURATION, strict=True)
    if name == "front":
        return _motion((d, 0.0), duration=duration)
    if name == "side":
        return _motion((0.0, d), duration=duration)
    if name == "behind":
        return _motion((-d, 0.0), duration=duration)
    if name == "line":
        return _motion((d, 0.0), waypoints=[(0, 0), (2.0, 0)], times=[0.0, duration], duration=duration)
    if name == "circle":
        f = 1.0 / duration
        return _motion((d, 0.0), amplitude=(d, d), frequency=(f, f), phase=(np.pi / 2, 0.0), duration=duration)
    corners = [(0, 0), (1.0, 0), (1.0, 1.0), (0, 1.0), (0, 0)]
    return _motion((d, 0.0), waypoints=corners, times=np.linspace(0.0, duration, 5), duration=duration)


@dataclasses.dataclass(frozen=True)
class TrainingMotion:
    """The randomised training TagBot (SPEC §7): spawn at a uniform distance in
    ``spawn`` (m) and uniform bearing; still for ``still`` s; then a per-axis sinusoid with
    amplitude in ``amplitude`` (m), frequency in ``frequency`` (Hz), phase in [0, 2π)."""

    spawn: tuple[float, float] = (0.60, 1.00)
    still: float = 10.0
    amplitude: tuple[float, float] = (1.0, 2.5)
    frequency: tuple[float, float] = (0.008, 0.016)

    def __post_init__(self):
        for name in ("spawn", "amplitude", "frequency"):
            lo, hi = getattr(self, name)
            if not (0 <= lo <= hi):
                raise ValueError(f"{name} must be a range 0 <= lo <= hi, got {(lo, hi)}")
        if self.still < 0:
            raise ValueError(f"still must be >= 0 s, got {self.still}")

    #: uniforms one motion is drawn from: distance, bearing, amplitude (2), frequency (2), phase (2)
    n_uniforms = 8

    def sample(self, key: jax.Array) -> TagMotion:
        """Draw one random training motion."""
        return self.from_uniform(jax.random.uniform(key, (self.n_uniforms,)))

    def from_uniform(self, u: jax.Array) -> TagMotion:
        """The training motion for ``n_uniforms`` uniforms in [0, 1) (what :meth:`sample` draws)."""
        lerp = lambda lo_hi, v: lo_hi[0] + (lo_hi[1] - lo_hi[0]) * v  # noqa: E731
        r = lerp(self.spawn, u[0])
        bearing = jnp.pi * (2.0 * u[1] - 1.0)
        base = _motion((0.0, 0.0))
        return dataclasses.replace(
            base,
            origin=r * jnp.stack([jnp.cos(bearing), jnp.sin(bearing)]),
            amplitude=lerp(self.amplitude, u[2:4]),
            frequency=lerp(self.frequency, u[4:6]),
            phase=2.0 * jnp.pi * u[6:8],
            still=jnp.float32(self.still),
        )


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A fixed evaluation motion by name and spawn distance (metres)."""

    name: str = "front"
    distance: float = 0.85
    duration: float = 30.0

    def __post_init__(self):
        scenario(self.name, self.distance, self.duration)  # validates

    n_uniforms = 0

    def sample(self, key: jax.Array) -> TagMotion:
        """The scenario's motion (deterministic: ``key`` is unused)."""
        del key
        return self.from_uniform(None)

    def from_uniform(self, u) -> TagMotion:
        """The scenario's motion (it needs no random draws: ``u`` is unused)."""
        del u
        return scenario(self.name, self.distance, self.duration)
