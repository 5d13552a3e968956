"""A proximity channel independent of UWB: a ring of short-range sensors (ToF or ultrasonic class)
on the AnchorBot, and what each reads of the TagBot's body. Over an array namespace ``xp``: the
simulator draws it with ``jax.numpy``, a robot's own tests with numpy. This module imports numpy only.

Each sensor sits at a mounting pose on the body (x, y m in B, heading rad) and sees a cone of full
angle ``fov``. The TagBot is a disk of radius ``tag_radius`` centred on the tag. A sensor's return
is the distance from it to the nearest point of that disk inside its cone — along the cone's axis
side where the disk's centre is inside the cone, along the nearer edge of the cone where only the
disk's rim reaches into it — if that lies within ``[min_range, max_range]``. Its faults are its
own, drawn from uniforms that are not the UWB draws: Gaussian range noise of ``sigma``, a missed
detection (``miss_prob``, the target in view but no return), a spurious return (``spurious_prob``,
a return at a uniform range whatever is in view) and a lost reading (``dropout_prob``: no reading
at all this period, which a monitor counts towards its source timeout). A sensor listed ``dead``
never gives a reading. A reading with no return reads ``max_range``, as a ``sensor_msgs/Range``
does. A reading reaches the monitor ``latency_steps`` control periods after it was taken (the
simulator's delay line: :func:`jaxuwb.sim.dynamics.ring_reading`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import numpy as np

from jaxuwb import _checks, configio

#: uniforms one sensor draws per reading: noise, miss, spurious (whether), spurious (where), dropout
DRAWS = 5


@configio.register()
@dataclasses.dataclass(frozen=True)
class ProximityRing:
    """The ring: ``n`` sensors evenly round a circle of ``mount_radius`` m about B's origin, the first
    facing forward, each facing outward (or ``poses``: explicit (x m, y m, heading rad) per sensor),
    with a cone of full angle ``fov`` (rad), returns within ``[min_range, max_range]`` (m), range
    noise ``sigma`` (m), and per reading the probabilities of a missed detection, a spurious return
    and a lost reading; the TagBot's body is a disk of ``tag_radius`` (m); ``dead``: the indices of
    sensors that never give a reading (a fault); ``latency_steps``: how many control periods a
    reading takes to reach the monitor (structure). The ring reads once per control period."""

    n: int = 8
    mount_radius: float = 0.20
    poses: tuple[tuple[float, float, float], ...] = ()
    fov: float = math.radians(25.0)
    min_range: float = 0.02
    max_range: float = 2.0
    sigma: float = 0.01
    miss_prob: float = 0.01
    spurious_prob: float = 0.001
    dropout_prob: float = 0.0
    tag_radius: float = 0.10
    dead: tuple[int, ...] = ()
    latency_steps: int = 0

    def __post_init__(self):
        if not self.poses:
            object.__setattr__(self, "n", _checks.integer("ProximityRing.n", self.n, minimum=1, maximum=64))
            r = _checks.number("ProximityRing.mount_radius (m)", self.mount_radius, minimum=0.0, maximum=10.0)
            object.__setattr__(self, "mount_radius", r)
        else:
            if not isinstance(self.poses, (tuple, list)) or not 1 <= len(self.poses) <= 64:
                raise ValueError(f"ProximityRing.poses must hold 1 to 64 (x, y, heading) poses, got {self.poses!r:.80}")
            poses = []
            for i, p in enumerate(self.poses):
                if isinstance(p, (str, bytes)) or np.shape(p) != (3,):
                    raise ValueError(f"ProximityRing.poses[{i}] must be (x m, y m, heading rad), got {p!r}")
                x, y = (_checks.number(f"ProximityRing.poses[{i}] (m)", v, minimum=-10.0, maximum=10.0) for v in p[:2])
                h = _checks.number(f"ProximityRing.poses[{i}] heading (rad)", p[2], minimum=-10.0, maximum=10.0)
                poses.append((x, y, h))
            object.__setattr__(self, "poses", tuple(poses))
            object.__setattr__(self, "n", len(poses))
        object.__setattr__(
            self, "fov", _checks.number("ProximityRing.fov (rad)", self.fov, minimum=0.0, maximum=math.pi, strict=True)
        )
        lo = _checks.number("ProximityRing.min_range (m)", self.min_range, minimum=0.0, maximum=100.0)
        hi = _checks.number("ProximityRing.max_range (m)", self.max_range, minimum=0.0, maximum=100.0, strict=True)
        if not lo < hi:
            raise ValueError(f"ProximityRing: min_range ({lo}) must be below max_range ({hi})")
        object.__setattr__(self, "min_range", lo)
        object.__setattr__(self, "max_range", hi)
        object.__setattr__(
            self, "sigma", _checks.number("ProximityRing.sigma (m)", self.sigma, minimum=0.0, maximum=1.0)
        )
        for name in ("miss_prob", "spurious_prob", "dropout_prob"):
            value = _checks.number(f"ProximityRing.{name}", getattr(self, name), minimum=0.0, maximum=1.0)
            object.__setattr__(self, name, value)
        radius = _checks.number("ProximityRing.tag_radius (m)", self.tag_radius, minimum=0.0, maximum=5.0, strict=True)
        object.__setattr__(self, "tag_radius", radius)
        if isinstance(self.dead, (str, bytes)) or not isinstance(self.dead, (tuple, list)):
            raise ValueError(f"ProximityRing.dead must be a list of sensor indices, got {self.dead!r:.80}")
        dead = tuple(
            sorted({_checks.integer("ProximityRing.dead[]", i, minimum=0, maximum=self.n - 1) for i in self.dead})
        )
        object.__setattr__(self, "dead", dead)
        latency = _checks.integer("ProximityRing.latency_steps", self.latency_steps, minimum=0, maximum=50)
        object.__setattr__(self, "latency_steps", latency)

    def params(self) -> "ProximityParams":
        """The ring's numbers as float32 arrays (:class:`ProximityParams`): what the simulator reads as
        traced params, so that ``EnvConfig.vary`` can draw them per episode."""
        return ProximityParams(*(np.float32(getattr(self, f)) for f in ProximityParams._fields))

    def skeleton(self) -> "ProximityRing":
        """The ring's structure alone — its sensors' poses, its dead sensors and its latency — with
        the default numbers: rings that differ only in numbers compile to one program."""
        return ProximityRing(
            n=self.n, mount_radius=self.mount_radius, poses=self.poses, dead=self.dead, latency_steps=self.latency_steps
        )

    def mounts(self) -> np.ndarray:
        """Each sensor's pose (n, 3): x, y (m, in B) and heading (rad)."""
        if self.poses:
            return np.asarray(self.poses, np.float64)
        th = 2.0 * np.pi * np.arange(self.n) / self.n
        return np.stack([self.mount_radius * np.cos(th), self.mount_radius * np.sin(th), th], -1)


class ProximityParams(NamedTuple):
    """:class:`ProximityRing`'s numbers as arrays (rad, m, probabilities): the cone, the range
    limits, the noise, the three faults' rates and the TagBot's radius."""

    fov: Any
    min_range: Any
    max_range: Any
    sigma: Any
    miss_prob: Any
    spurious_prob: Any
    dropout_prob: Any
    tag_radius: Any


class ProximityReading(NamedTuple):
    """One reading of the ring: ``ranges`` (…, n) m (``max_range`` where there was no return),
    ``hit`` (…, n) True where there was a return, and ``valid`` (…, n) False where the reading
    was lost (the monitor's source timeout counts those)."""

    ranges: Any
    hit: Any
    valid: Any


def _wrap(a, xp):
    return xp.arctan2(xp.sin(a), xp.cos(a))


def surface_distance(ring: ProximityRing, tag, xp: Any = np, numbers: ProximityParams | None = None):
    """The noiseless return of each sensor for a TagBot centred at ``tag`` (…, 2) m in B: the
    distance (…, n) m from the sensor to the nearest point of the TagBot's disk inside its cone,
    and whether that point exists within ``[min_range, max_range]`` (…, n). ``numbers``: the ring's
    numbers (default: its own), traced in the simulator."""
    nb = ring if numbers is None else numbers
    m = xp.asarray(ring.mounts(), dtype=xp.asarray(tag).dtype)
    c = tag[..., None, :] - m[:, :2]  # (…, n, 2) sensor → tag centre
    dist = xp.sqrt(xp.sum(c * c, -1))
    off = xp.abs(_wrap(xp.arctan2(c[..., 1], c[..., 0]) - m[:, 2], xp))  # angle off the sensor's axis
    half, r = nb.fov / 2.0, nb.tag_radius
    inside = dist <= r  # the sensor is inside the TagBot: touching
    # the centre inside the cone: the nearest point is straight at it
    axial = dist - r
    # only the rim inside: along the nearer edge of the cone, at the ray's first crossing of the disk
    beyond = off - half
    along, across = dist * xp.cos(beyond), dist * xp.sin(beyond)
    reach = xp.sqrt(xp.maximum(r * r - across * across, 0.0))
    edge = along - reach
    d = xp.where(off <= half, axial, edge)
    seen = (off <= half) | ((across < r) & (along > 0))
    d = xp.where(inside, 0.0, d)
    seen = (seen | inside) & (d >= nb.min_range) & (d <= nb.max_range)
    return xp.where(seen, d, nb.max_range), seen


def read(ring: ProximityRing, tag, u, xp: Any = np, numbers: ProximityParams | None = None) -> ProximityReading:
    """One reading of the ring for a TagBot at ``tag`` (…, 2) m in B, from uniforms ``u`` (…, n,
    :data:`DRAWS`) in [0, 1): the noiseless return with its noise, a missed detection, a spurious
    return and a lost reading drawn per sensor (see the module docstring). ``numbers``: the ring's
    numbers (default: its own), traced in the simulator."""
    nb = ring if numbers is None else numbers
    d, seen = surface_distance(ring, tag, xp, numbers)
    lo = np.float32(1e-7)
    noise = np.sqrt(2.0) * _erfinv(2.0 * xp.clip(u[..., 0], lo, 1.0 - lo) - 1.0, xp)
    detected = seen & (u[..., 1] >= nb.miss_prob)
    spurious = u[..., 2] < nb.spurious_prob
    ghost = nb.min_range + u[..., 3] * (nb.max_range - nb.min_range)
    true = xp.clip(d + nb.sigma * noise, nb.min_range, nb.max_range)
    hit = detected | spurious
    ranges = xp.where(
        detected, xp.where(spurious, xp.minimum(true, ghost), true), xp.where(spurious, ghost, nb.max_range)
    )
    alive = np.ones(ring.n, bool)
    alive[list(ring.dead)] = False
    return ProximityReading(ranges, hit, (u[..., 4] >= nb.dropout_prob) & alive)


def _erfinv(x, xp):
    """erf⁻¹ in either namespace (jax.scipy's or scipy-free numpy's)."""
    if xp is np:
        # Giles' single-precision approximation (max rel. error ~1e-7 in float64 use here)
        w = -np.log((1.0 - x) * (1.0 + x))
        small = w < 5.0
        ws, wl = w - 2.5, np.sqrt(np.maximum(w, 5.0)) - 3.0
        ps = np.polyval(
            [
                2.81022636e-08,
                3.43273939e-07,
                -3.5233877e-06,
                -4.39150654e-06,
                0.00021858087,
                -0.00125372503,
                -0.00417768164,
                0.246640727,
                1.50140941,
            ],
            ws,
        )
        pl = np.polyval(
            [
                -0.000200214257,
                0.000100950558,
                0.00134934322,
                -0.00367342844,
                0.00573950773,
                -0.0076224613,
                0.00943887047,
                1.00167406,
                2.83297682,
            ],
            wl,
        )
        return np.where(small, ps, pl) * x
    import jax

    return jax.lax.erf_inv(x)
