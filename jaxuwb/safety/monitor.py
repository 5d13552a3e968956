"""A collision monitor on the proximity ring (:mod:`jaxuwb.sensing.proximity`), in the sense of ROS 2
Nav2's ``collision_monitor``: a filter on the commanded (v, ω) that reads the raw short-range
returns, not the UWB belief, so that a common-cause failure of the UWB channel (seconds of ranging
gone wrong, during which the filter and the per-step fix are wrong together) cannot steer the robot
into the tag. It is composed after the UWB barrier (:mod:`jaxuwb.safety.barrier`) and serves every
controller. Written once over an array namespace ``xp``; this module imports numpy only.

Each sensor's last valid return, if it saw something, is a point in B: its mounting position plus
the range along its heading. The monitor holds every sensor's last valid reading and its age in
readings (:class:`MonitorState`, :func:`observe`), and drops a return older than
``timeout_steps``. Its zones, the most restrictive winning (:func:`limit`):

- **stop**: a return that puts the TagBot (its centre, a ``body`` radius beyond the surface seen)
  within ``stop`` m of the collision distance ``d_m``: no motion towards the nearest return (the
  forward speed set to 0 where it closes on it; turning in place and backing away pass), and with
  ``retreat`` > 0 the robot backs away from it at least at that fraction of its top speed — the
  TagBot moves, so a robot that only stands still can still be run into;
- **approach** (Nav2's ``time_before_collision``): the robot driving the command for
  ``approach_time`` s — plus its ``reaction`` time at the present command, then braking at
  ``decel`` — would bring a point, held still, inside the stop zone: the command is scaled by the
  fraction of ``approach_time`` it has left, so that the robot slows as it nears;
- **slowdown**: a return within ``slowdown`` m of it: the speed towards the nearest return is at
  most ``slowdown_ratio`` of its limit (backing away is not slowed);
- **timeout**: no sensor of the ring has given a valid reading for ``timeout_steps`` readings (the
  source went quiet): command (0, 0).

A dead sensor is a blind sector, not a timeout; the monitor then sees the tag only from its
neighbours. Non-finite commands or readings stop the robot, as the barrier does.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from jaxuwb import _checks, configio, tuned
from jaxuwb.safety import barrier

#: what :func:`limit` did, per command: nothing, slowed it, scaled it for an approaching return,
#: stopped for a return in the stop zone, stopped because the ring went quiet, stopped because the
#: command itself was not finite
ZONES = ("none", "slowdown", "approach", "stop", "timeout", "invalid")
#: samples of the approach horizon at which a point is checked against the stop zone
APPROACH_SAMPLES = 16
#: the age (readings) a sensor's last reading stops counting at: "never valid"
NEVER = 10_000.0
#: a return within this (m) of the robot's lateral axis is beside it: driving along the heading
#: neither nears it nor backs away from it
SIDE = 1e-3


@configio.register()
@dataclasses.dataclass(frozen=True)
class CollisionMonitor:
    """The monitor's zones (m beyond the collision distance d_m, s), ``reaction`` (s) and ``decel``
    (m/s²) as the barrier has them, ``timeout_steps``: readings with none valid after which the
    robot stops, and ``retreat``: the fraction of its top speed at which it backs away from a return
    in the stop zone (0: it only stops closing; see the module docstring)."""

    stop: float = 0.05
    slowdown: float = 0.15
    slowdown_ratio: float = 0.3
    approach_time: float = 0.5
    reaction: float = 0.2
    decel: float = 1.0
    timeout_steps: int = 3
    retreat: float = 0.0

    def __post_init__(self):
        for name, hi in (("stop", 10.0), ("slowdown", 10.0), ("approach_time", 60.0), ("reaction", 10.0)):
            object.__setattr__(
                self, name, _checks.number(f"CollisionMonitor.{name}", getattr(self, name), minimum=0.0, maximum=hi)
            )
        if self.slowdown < self.stop:
            raise ValueError(f"CollisionMonitor.slowdown ({self.slowdown}) must be at least stop ({self.stop})")
        ratio = _checks.number("CollisionMonitor.slowdown_ratio", self.slowdown_ratio, minimum=0.0, maximum=1.0)
        object.__setattr__(self, "slowdown_ratio", ratio)
        decel = _checks.number("CollisionMonitor.decel (m/s²)", self.decel, minimum=0.0, maximum=100.0, strict=True)
        object.__setattr__(self, "decel", decel)
        steps = _checks.integer("CollisionMonitor.timeout_steps", self.timeout_steps, minimum=1, maximum=1000)
        object.__setattr__(self, "timeout_steps", steps)
        back = _checks.number("CollisionMonitor.retreat", self.retreat, minimum=0.0, maximum=1.0)
        object.__setattr__(self, "retreat", back)

    def numbers(self, xp: Any = np) -> "MonitorNumbers":
        """The monitor's numbers as arrays of ``xp`` (float32): what :func:`limit` reads, as traced
        params in the simulator, so that every candidate of a tuning grid runs in one program."""
        return MonitorNumbers(*(xp.asarray(getattr(self, f), dtype=np.float32) for f in MonitorNumbers._fields))


class MonitorNumbers(NamedTuple):
    """:class:`CollisionMonitor`'s numbers as arrays (:meth:`CollisionMonitor.numbers`); :func:`limit`
    reads either."""

    stop: Any
    slowdown: Any
    slowdown_ratio: Any
    approach_time: Any
    reaction: Any
    decel: Any
    timeout_steps: Any
    retreat: Any


def _pair(fields: dict) -> tuple[barrier.SafetyLayer, CollisionMonitor]:
    return barrier.SafetyLayer(**fields["barrier"]), CollisionMonitor(**fields["monitor"])


#: The safety layer on a robot with a proximity ring, per ranging kind: the UWB barrier and the
#: monitor after it, chosen together by :func:`jaxuwb.safety.tuning.tune_monitor` on
#: training-distribution episodes and random fly-bys (``python -m studies.tune_monitor``; the
#: package's ``tunings/ring.json``, with its command, commit and inputs) — for any controller …
_RING = tuned.values("ring")
TUNED: dict[str, tuple[barrier.SafetyLayer, CollisionMonitor]] = {k: _pair(v["any"]) for k, v in _RING.items()}
#: … and each tuning controller's own (the learned policies' own keep no barrier margin at all:
#: the monitor catches what the barrier would, at less cost in accuracy)
TUNED_FOR: dict[str, dict[str, tuple[barrier.SafetyLayer, CollisionMonitor]]] = {
    k: {m: _pair(f) for m, f in v["own"].items()} for k, v in _RING.items()
}


def tuned_pair(method: str | None, kind: str = "realistic") -> tuple[barrier.SafetyLayer, CollisionMonitor]:
    """The barrier and the monitor for ``method`` on a ring robot with ranging of ``kind``: the
    method's own pair where the rule tuned one, else (and for ``method`` ``None``) the pair for any
    controller (:func:`jaxuwb.safety.barrier.own_or_any`); for a kind the ring's rule has not run
    (:data:`TUNED`'s keys), the barrier's own tuning (:func:`jaxuwb.safety.barrier.tuned`) and the
    default :class:`CollisionMonitor`."""
    kind = barrier.kind_of(kind)
    if kind not in TUNED:
        return barrier.tuned(method, kind), CollisionMonitor()
    return barrier.own_or_any(TUNED_FOR[kind], method, TUNED[kind])


class MonitorState(NamedTuple):
    """Each sensor's last valid ``ranges`` (…, n) m and ``hit`` (…, n), and ``age`` (…, n): readings
    since it was valid (0: this one)."""

    ranges: Any
    hit: Any
    age: Any


def start(n: int, xp: Any = np) -> MonitorState:
    """The state before any reading: nothing seen, every sensor as old as a timeout can count."""
    return MonitorState(xp.zeros(n), xp.zeros(n, bool), xp.full(n, NEVER))


def observe(state: MonitorState, reading, xp: Any = np) -> MonitorState:
    """The state after one ring reading (:class:`~jaxuwb.sensing.proximity.ProximityReading`): a valid
    sensor's reading replaces its last one, a lost one ages it. A non-finite range counts as lost."""
    valid = reading.valid & xp.isfinite(reading.ranges)
    return MonitorState(
        xp.where(valid, reading.ranges, state.ranges),
        xp.where(valid, reading.hit, state.hit),
        xp.where(valid, 0.0, xp.minimum(state.age + 1.0, NEVER)),
    )


def points(state: MonitorState, mounts, timeout_steps: int, xp: Any = np):
    """The returns as points (…, n, 2) m in B and whether each counts (…, n): a return (``hit``) no
    older than ``timeout_steps`` readings."""
    m = xp.asarray(mounts)
    p = m[:, :2] + state.ranges[..., None] * xp.stack([xp.cos(m[:, 2]), xp.sin(m[:, 2])], -1)
    return p, state.hit & (state.age < timeout_steps)


def limit(
    config: CollisionMonitor | MonitorNumbers,
    state: MonitorState,
    mounts,
    command,
    d_m: float,
    v_max: float,
    body: float = 0.0,
    xp: Any = np,
):
    """The command (…, 2) = (v m/s, ω rad/s) the monitor lets through, and its zone (…) as an index of
    :data:`ZONES`, for the ring's ``state`` on a robot whose sensors sit at ``mounts`` (n, 3), whose
    collision distance is ``d_m`` (m, robot centre to tag) and top speed ``v_max`` (m/s). ``body``
    (m): the TagBot's radius, by which its centre lies beyond the surface a sensor sees."""
    p, counts = points(state, mounts, config.timeout_steps, xp)
    reach = d_m - body  # a surface point this close to the origin puts the tag's centre at d_m
    gap = xp.where(counts, xp.sqrt(xp.sum(p * p, -1)) - reach, xp.inf)  # (…, n) m beyond the collision disk
    nearest = xp.min(gap, axis=-1)
    # the nearest return's x in B: motion along the heading closes on it where v·x > 0
    first = xp.argmin(gap, axis=-1)[..., None]
    ahead = xp.take_along_axis(p[..., 0], first, axis=-1)[..., 0]
    # the sign of a forward speed that backs away from it; 0 for a return beside the robot
    # (within SIDE m of its lateral axis), which motion along the heading neither nears nor leaves
    away = xp.where(ahead > SIDE, -1.0, xp.where(ahead < -SIDE, 1.0, 0.0))
    v, w = command[..., 0], command[..., 1]
    finite = xp.isfinite(v) & xp.isfinite(w)
    v, w = xp.where(finite, v, 0.0), xp.where(finite, w, 0.0)
    # approach: the robot keeps the command for the reaction time and t more, then brakes straight
    # ahead at decel; is a point, held still, then inside the stop zone?
    t = np.linspace(0.0, 1.0, APPROACH_SAMPLES + 1)[1:] * config.approach_time  # (K,)
    tau = config.reaction + t
    vk, wk = v[..., None], w[..., None]
    turning = xp.abs(wk) > 1e-6
    safe_w = xp.where(turning, wk, 1.0)
    heading = wk * tau
    x = xp.where(turning, vk * xp.sin(heading) / safe_w, vk * tau)
    y = xp.where(turning, vk * (1.0 - xp.cos(heading)) / safe_w, 0.0)
    brake = vk * xp.abs(vk) / (2.0 * config.decel)  # signed: along the heading, backwards when reversing
    x, y = x + brake * xp.cos(heading), y + brake * xp.sin(heading)
    dx, dy = p[..., None, :, 0] - x[..., :, None], p[..., None, :, 1] - y[..., :, None]  # (…, K, n)
    inside = counts[..., None, :] & (xp.sqrt(dx * dx + dy * dy) - reach < config.stop)
    first = xp.min(xp.where(xp.any(inside, -1), t, xp.inf), axis=-1)  # the first sampled time it would be
    approach = xp.isfinite(first) & (nearest >= config.stop)
    scale = xp.where(approach, xp.clip(first / config.approach_time, 0.0, 1.0), 1.0)
    slow = (nearest < config.slowdown) & (nearest >= config.stop)
    cap = config.slowdown_ratio * v_max
    closing = v * away < 0
    v_out = xp.where(slow & closing, xp.clip(v * scale, -cap, cap), v * scale)
    w_out = w * scale
    # the stop zone: nothing towards the nearest return; backing away at least at `retreat`·v_max
    near = nearest < config.stop
    backing = xp.maximum(xp.where(closing, 0.0, xp.abs(v)), config.retreat * v_max)
    v_out = xp.where(near, xp.where(away == 0.0, v_out, away * backing), v_out)
    w_out = xp.where(near, w, w_out)
    quiet = xp.min(state.age, axis=-1) >= config.timeout_steps
    stop = quiet | ~finite
    v_out, w_out = xp.where(stop, 0.0, v_out), xp.where(stop, 0.0, w_out)
    zone = xp.where(
        ~finite,
        5,
        xp.where(
            quiet,
            4,
            xp.where(
                nearest < config.stop,
                3,
                xp.where(approach & (scale < 1.0), 2, xp.where(slow & closing & (xp.abs(v * scale) > cap), 1, 0)),
            ),
        ),
    )
    return xp.stack([v_out, w_out], -1), zone
