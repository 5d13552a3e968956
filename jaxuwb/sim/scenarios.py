"""TagBot motions as data (design §7–8): one formula, many parameter sets.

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

from jaxuwb import _checks, configio

#: Waypoints per motion (fixed, so every motion has the same shapes and batches).
N_WAYPOINTS = 5

#: Largest spawn distance a scenario takes (m) — far beyond UWB range, well inside float32.
MAX_DISTANCE = 1000.0
#: Longest and shortest scenario (s).
MAX_DURATION, MIN_DURATION = 86400.0, 0.01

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


def _motion(
    origin,
    amplitude=(0.0, 0.0),
    frequency=(0.0, 0.0),
    phase=(0.0, 0.0),
    still=0.0,
    waypoints=None,
    times=None,
    duration=30.0,
) -> TagMotion:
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


def _pair(name: str, v, minimum: float | None = None) -> tuple[float, float]:
    if np.shape(v) != (2,):
        raise ValueError(f"{name} must be a pair (x, y), got shape {np.shape(v)}")
    return tuple(_checks.number(f"{name}[{i}]", v[i], minimum=minimum, maximum=MAX_DISTANCE) for i in range(2))


def custom(
    origin,
    waypoints=None,
    times=None,
    amplitude=(0.0, 0.0),
    frequency=(0.0, 0.0),
    phase=(0.0, 0.0),
    still: float = 0.0,
    duration: float = 30.0,
) -> TagMotion:
    """A TagBot motion from the formula every scenario uses (world frame, metres, seconds, radians):

        p(t) = origin + A ⊙ (sin(2π f t′ + φ) − sin φ) + polyline(t),   t′ = max(t − still, 0)

    ``waypoints`` (K, 2) are offsets from ``origin`` reached at ``times`` (K,), strictly
    increasing, ≥ 0 (K ≤ :data:`N_WAYPOINTS`; the path holds its last point afterwards, and
    before ``times[0]`` its first). ``amplitude`` (m), ``frequency`` (Hz, ≥ 0) and ``phase``
    (rad) are per-axis pairs. Raises ``ValueError`` on anything malformed.
    """
    origin = _pair("origin", origin)
    amplitude = _pair("amplitude", amplitude, minimum=-MAX_DISTANCE)
    frequency = _pair("frequency", frequency, minimum=0.0)
    phase = _pair("phase", phase, minimum=-MAX_DISTANCE)
    still = _checks.number("still (s)", still, minimum=0.0, maximum=MAX_DURATION)
    duration = _checks.number("duration (s)", duration, minimum=MIN_DURATION, maximum=MAX_DURATION)
    if (waypoints is None) != (times is None):
        raise ValueError("give waypoints and times together")
    if waypoints is not None:
        w = np.asarray(waypoints, np.float64)
        t = np.asarray(times, np.float64)
        if w.ndim != 2 or w.shape[1] != 2 or not 1 <= w.shape[0] <= N_WAYPOINTS:
            raise ValueError(f"waypoints must have shape (K, 2) with 1 <= K <= {N_WAYPOINTS}, got {w.shape}")
        if t.shape != (w.shape[0],):
            raise ValueError(f"times must have shape ({w.shape[0]},) to match the waypoints, got {t.shape}")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(t))) or np.abs(w).max() > MAX_DISTANCE:
            raise ValueError("waypoints and times must be finite (and waypoints within ±1 km)")
        if t[0] < 0 or np.any(np.diff(t) <= 0) or t[-1] > MAX_DURATION:
            raise ValueError(f"times must be >= 0 and strictly increasing, got {t.tolist()}")
        waypoints, times = w, t
    return _motion(origin, amplitude, frequency, phase, still, waypoints, times, duration)


#: Held-out motions (never trained on, not in the paper): name → (motion at spawn distance D,
#: what it tests). All start at (D, 0) unless said.
HELDOUT_SCENARIOS: tuple[str, ...] = ("figure8", "zigzag", "approach", "fast_circle", "far")
HELDOUT_DESCRIPTIONS = {
    "figure8": "a figure-eight of 1 m × 0.5 m half-widths around (D, 0), one loop per 20 s (up to 0.4 m/s)",
    "zigzag": "from (D, 0), four 0.85 m legs at ±45° outward, 0.11 m/s",
    "approach": "from (D + 1 m, 0) straight through the AnchorBot's start to (−2 m, 0) in 15 s (0.26 m/s at D = 85 "
    "cm), then still",
    "fast_circle": "two counter-clockwise revolutions of radius D around the start in 30 s (0.36 m/s at D = 85 cm)",
    "far": "spawned 2.5 m away behind-left, at (−1.77 m, 1.77 m), then 1 m towards +y over 30 s",
}


def _heldout(name: str, d: float, duration: float) -> TagMotion:
    if name == "figure8":
        f = 1.0 / 20.0
        return custom((d, 0.0), amplitude=(1.0, 0.5), frequency=(f, 2 * f), duration=duration)
    if name == "zigzag":
        legs = [(0.0, 0.0), (0.6, 0.6), (1.2, 0.0), (1.8, 0.6), (2.4, 0.0)]
        return custom((d, 0.0), waypoints=legs, times=np.linspace(0.0, duration, 5), duration=duration)
    if name == "approach":
        return custom(
            (d + 1.0, 0.0),
            waypoints=[(0.0, 0.0), (-(d + 3.0), 0.0)],
            times=[0.0, min(15.0, duration)],
            duration=duration,
        )
    if name == "fast_circle":
        f = 2.0 / duration
        return custom((d, 0.0), amplitude=(d, d), frequency=(f, f), phase=(np.pi / 2, 0.0), duration=duration)
    r = 2.5 / np.sqrt(2.0)
    return custom((-r, r), waypoints=[(0.0, 0.0), (0.0, 1.0)], times=[0.0, duration], duration=duration)


def scenario(name: str, distance: float, duration: float = 30.0) -> TagMotion:
    """The evaluation scenario ``name`` at spawn ``distance`` metres (design §8), or a held-out
    motion of :data:`HELDOUT_SCENARIOS` (``far`` ignores ``distance``)."""
    if name not in SCENARIOS + HELDOUT_SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(SCENARIOS + HELDOUT_SCENARIOS)}")
    d = _checks.number("distance (m)", distance, minimum=0.0, maximum=MAX_DISTANCE, strict=True)
    duration = _checks.number("duration (s)", duration, minimum=MIN_DURATION, maximum=MAX_DURATION)
    if name in HELDOUT_SCENARIOS:
        return _heldout(name, d, duration)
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


@configio.register()
@dataclasses.dataclass(frozen=True)
class TrainingMotion:
    """The randomised training TagBot (design §7): spawn at a uniform distance in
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


@configio.register()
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


#: The robust preset's training TagBot: spawns 0.6–2.5 m away; sinusoids up to 2π·0.02·2.5 =
#: 0.31 m/s per axis (0.44 m/s together) — random smooth paths, none of the evaluation scenarios.
ROBUST_MOTION = TrainingMotion(spawn=(0.6, 2.5), frequency=(0.008, 0.02))
