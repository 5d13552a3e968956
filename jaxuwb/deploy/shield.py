"""The safety layer: a control-barrier-function filter on the commanded (v, ω), shared by every
controller, learned or geometric. Written once over an array namespace ``xp``: the simulator runs
it in JAX (:mod:`jaxuwb.control.safety`), the robot in numpy (this module imports numpy only).

It sees only what the robot knows: the tag's estimated position p̂ in the body frame B (m), that
estimate's covariance P (m²), where a tracking filter gives one the tag's estimated velocity u
(m/s, in B), and the robot's own odometry (v₀, ω₀): what its wheels execute now. A drive train
with lag and latency keeps moving at v₀ for a reaction time τ after a command changes, then
brakes at most at a: the barrier is taken where the tag will be by then, p̃ = p̂ + τ·(u − (v₀, 0)),
less the braking distance, and measured from a point ℓ ahead of the robot's origin,

    h = ‖p̃ − (ℓ, 0)‖ − (d_m + margin + ℓ + k·σ_d) − max(0, v₀·n_x)² / (2a),
    σ_d = √(nᵀ P n),  n = (p̃ − (ℓ, 0)) / ‖·‖,

so h ≥ 0 keeps the tag outside d_m + margin + k·σ_d of the origin, and the margin grows with the
estimate's uncertainty along the line of sight. In B the tag moves as ṗ = u − (v, 0) − ω·J p, so
ḣ = n·u − v·n_x − ω·ℓ·n_y: with the point ahead (ℓ > 0) both v and ω move h, as a unicycle's
point ahead does. The filter keeps ḣ ≥ −α·h — the half-plane v·n_x + ω·ℓ·n_y ≤ α·h + n·u of
commands — and projects a command outside it onto it (the least change in the normalised
action), staying in the action box. A command that already keeps the barrier is unchanged.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from jaxuwb import _checks, configio

#: where the safety layer reads the tag: the tracking filter's estimate, covariance and velocity,
#: the per-step NLLS fix with its covariance σ²(HᵀH)⁻¹ (the tag taken as still), or ``both``:
#: at each step whichever of the two puts the tag nearer the barrier (a filter locked on a wrong
#: solution cannot then steer the robot into the tag)
ESTIMATES = ("ekf", "nlls", "both")


@configio.register()
@dataclasses.dataclass(frozen=True)
class SafetyLayer:
    """The safety layer's tuning (its numbers: :class:`SafetyNumbers`, from :meth:`numbers`).

    margin (m): the clearance kept beyond the collision distance d_m.
    sigmas: the margin grows by this many standard deviations of the estimated distance.
    rate (1/s): α, how fast the barrier may shrink (ḣ ≥ −α·h); smaller is more cautious.
    lookahead (m): ℓ, the point ahead of the origin whose distance is the barrier (> 0, so that
    turning moves it too).
    reaction (s): τ, how long the drive train keeps its present velocity after a new command
    (latency plus lag; 0 for an ideal robot).
    decel (m/s²): a, the braking the drive train can do (its acceleration limit).
    estimate: ``"ekf"`` (the tracking filter), ``"nlls"`` (the per-step fix) or ``"both"``
    (:data:`ESTIMATES`): structure.
    """

    margin: float = 0.05
    sigmas: float = 2.0
    rate: float = 1.0
    lookahead: float = 0.05
    reaction: float = 0.0
    decel: float = 1.0
    estimate: str = "ekf"

    def __post_init__(self):
        for name in ("margin", "sigmas", "reaction"):
            object.__setattr__(
                self, name, _checks.number(f"SafetyLayer.{name}", getattr(self, name), minimum=0.0, maximum=10.0)
            )
        for name in ("rate", "lookahead", "decel"):
            object.__setattr__(
                self,
                name,
                _checks.number(f"SafetyLayer.{name}", getattr(self, name), minimum=0.0, maximum=100.0, strict=True),
            )
        if self.estimate not in ESTIMATES:
            raise ValueError(f"unknown SafetyLayer.estimate {self.estimate!r}; valid: {', '.join(ESTIMATES)}")

    def numbers(self) -> "SafetyNumbers":
        """The tuning's numbers as float32."""
        return SafetyNumbers(*(np.float32(getattr(self, name)) for name in SafetyNumbers._fields))


class SafetyNumbers(NamedTuple):
    """:class:`SafetyLayer`'s numbers (scalars or arrays; traced under ``jit``)."""

    margin: Any
    sigmas: Any
    rate: Any
    lookahead: Any
    reaction: Any
    decel: Any


#: The safety layer's tuning, chosen by :func:`jaxuwb.assessment.tuning.tune_safety` on
#: training-distribution episodes under realistic ranging and the realistic drive train at twice
#: its lag — never on the evaluation scenarios (``python -m experiments.tune_safety``;
#: docs/safety-tuning/tuning.md)
TUNED = SafetyLayer(margin=0.15, sigmas=1.0, rate=1.0, reaction=0.2, estimate="both")


def barrier(position, covariance, velocity, odometry, numbers: SafetyNumbers, d_m, xp: Any = np):
    """``(h, n)``: the barrier h (m, ≥ 0 where safe; see the module docstring) for the estimate
    ``position`` (…, 2) m with ``covariance`` (…, 2, 2) m² and ``velocity`` (…, 2) m/s of the tag,
    and the robot's ``odometry`` (…, 2) (v m/s, ω rad/s); and the unit vector n (…, 2) from the
    point ahead to where the tag will be after the reaction time."""
    v0 = odometry[..., 0]
    ahead = position + numbers.reaction * (velocity - xp.stack([v0, 0.0 * v0], -1))
    q = ahead - xp.stack([numbers.lookahead, 0.0 * numbers.lookahead])
    dist = xp.sqrt(xp.maximum(xp.sum(q * q, -1), 1e-12))
    n = q / dist[..., None]
    var = xp.sum(n * xp.sum(covariance * n[..., None, :], -1), -1)
    sd = xp.sqrt(xp.maximum(var, 0.0))
    closing = xp.maximum(v0 * n[..., 0], 0.0)
    braking = closing * closing / (2.0 * numbers.decel)
    return dist - (d_m + numbers.margin + numbers.lookahead + numbers.sigmas * sd) - braking, n


def nearer(first, second, odometry, numbers: SafetyNumbers, d_m, xp: Any = np):
    """Of two beliefs ``(position, covariance, velocity)`` of the tag, the one whose barrier is
    lower, entry by entry: what the ``both`` estimate feeds :func:`shield`."""
    h1 = barrier(*first, odometry, numbers, d_m, xp)[0]
    h2 = barrier(*second, odometry, numbers, d_m, xp)[0]
    take = h1 <= h2
    return tuple(
        xp.where(xp.reshape(take, take.shape + (1,) * (a.ndim - take.ndim)), a, b) for a, b in zip(first, second)
    )


def shield(
    action, position, covariance, velocity, odometry, numbers: SafetyNumbers, v_max, omega_max, d_m, xp: Any = np
):
    """The safe action (…, 2) in [−1, 1]² near ``action`` (v/v_max, ω/ω_max): unchanged where it
    keeps ḣ ≥ −α·h; else projected onto that half-plane, and if the box clips the projection
    out of it again, v solved back into it at that ω — or, where no v can, the most opening v with
    ω solved; where nothing in the box keeps the barrier, the most opening v at the projection's
    ω (see the module docstring). ``position`` (…, 2) m and ``covariance`` (…, 2, 2) m² are the robot's
    estimate of the tag in B, ``velocity`` (…, 2) m/s its estimated velocity (zeros: still),
    ``odometry`` (…, 2) the (v, ω) its wheels execute now."""
    a = xp.clip(action, -1.0, 1.0)
    h, n = barrier(position, covariance, velocity, odometry, numbers, d_m, xp)
    g = xp.stack([n[..., 0] * v_max, n[..., 1] * numbers.lookahead * omega_max], -1)  # −∂ḣ/∂a
    bound = numbers.rate * h + xp.sum(n * velocity, -1)
    excess = lambda x: xp.sum(g * x, -1) - bound  # noqa: E731 — > 0: the barrier is broken
    step = xp.where(excess(a) > 0, excess(a) / xp.maximum(xp.sum(g * g, -1), 1e-12), 0.0)
    b = xp.clip(a - step[..., None] * g, -1.0, 1.0)
    # the box clipped it out of the half-plane: solve the constraint for v at that ω; where no v
    # can, drive at the most opening v and solve for ω (turning only where it must)
    safe = lambda x: xp.where(xp.abs(x) > 1e-9, x, xp.where(x < 0, -1e-9, 1e-9))  # noqa: E731 — sign kept
    fix_v = xp.stack([xp.clip((bound - g[..., 1] * b[..., 1]) / safe(g[..., 0]), -1.0, 1.0), b[..., 1]], -1)
    v_open = -xp.sign(g[..., 0])
    fix_w = xp.stack([v_open, xp.clip((bound - g[..., 0] * v_open) / safe(g[..., 1]), -1.0, 1.0)], -1)
    # where even that cannot, the most opening v at the planned ω: spinning would not get there
    reverse = xp.stack([v_open, b[..., 1]], -1)
    fix_w = xp.where((excess(fix_w) > 1e-6)[..., None], reverse, fix_w)
    fixed = xp.where((excess(fix_v) > 1e-6)[..., None], fix_w, fix_v)
    return xp.where((excess(b) > 1e-6)[..., None], fixed, b)
