"""The safety layer: a control-barrier-function filter on the commanded (v, ω), shared by every
controller, learned or geometric. Written once over an array namespace ``xp``: the simulator runs
it in JAX (:mod:`jaxuwb.safety.shielding`), the robot in numpy (this module imports numpy only).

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
commands — and moves a command outside it to the nearest command of the action box inside it
(the least change in the normalised action; :func:`nearest_feasible`). A command that already
keeps the barrier is unchanged. With several beliefs of the tag (:func:`shield_all`) the command
keeps every one's half-plane.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from jaxuwb import _checks, configio, tuned
from jaxuwb.estimation import tracking

#: where the safety layer reads the tag: the tracking filter's estimate, covariance and velocity,
#: the per-step NLLS fix with its covariance σ²(HᵀH)⁻¹ (the tag taken as still), or ``both``:
#: the command must keep both beliefs' barriers (:func:`shield_all`), so that a filter locked on a
#: wrong solution — the tag behind when it is ahead — cannot steer the robot into the tag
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
    fix_gate: the filter the layer reads checks each reading's own fix against its estimate at
    this χ²(2) gate and restarts on the fixes once they disagree for its tuning's ``reset_after``
    readings in a row (``Tracker.fix_gate``), and is then the belief trusted in a contradiction
    (:func:`trusted`; the simulator's filter with it: :func:`jaxuwb.estimation.tracking.onboard.tuning`); 0 (the
    default, what every tuning here uses): the estimator's filter as tuned. Measured with
    χ²₀.₉₉₉(2) and not adopted: it moved the rare collisions to other cells rather than removing
    them (docs/safety.md).
    """

    margin: float = 0.05
    sigmas: float = 2.0
    rate: float = 1.0
    lookahead: float = 0.05
    reaction: float = 0.0
    decel: float = 1.0
    estimate: str = "ekf"
    fix_gate: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "fix_gate", _checks.number("SafetyLayer.fix_gate", self.fix_gate, minimum=0.0))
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


#: The ranging kinds the safety layer has a tuning for: the library's one list
#: (:data:`jaxuwb.estimation.tracking.config.KINDS`), as the tracking filter's tuning is per kind
KINDS = tracking.KINDS

#: The safety layer's tuning for any controller, per ranging kind, chosen by
#: :func:`jaxuwb.safety.tuning.tune_safety` over all its tuning controllers on
#: training-distribution episodes and random fly-bys under that ranging and the realistic drive
#: train at twice its lag — never on the evaluation scenarios (``python -m studies.tune_safety``;
#: the package's ``tunings/safety.json``, with each run's command, commit and inputs)
_RECORD = tuned.values("safety")
TUNED: dict[str, SafetyLayer] = {kind: SafetyLayer(**v["any"]) for kind, v in _RECORD.items()}
#: Each tuning controller's own tuning per ranging kind, by the same rule on its own runs: a
#: controller that holds the tag farther off or reacts faster needs less margin, and pays less
#: error for it
TUNED_FOR: dict[str, dict[str, SafetyLayer]] = {
    kind: {method: SafetyLayer(**fields) for method, fields in v["own"].items()} for kind, v in _RECORD.items()
}


def kind_of(kind: str) -> str:
    """``kind`` checked against :data:`KINDS`, in any case (``ValueError`` listing them otherwise)."""
    if not isinstance(kind, str) or kind.lower() not in KINDS:
        raise ValueError(f"unknown ranging kind {kind!r}; valid: {', '.join(KINDS)} (any case)")
    return kind.lower()


def checks_fixes(tracker) -> bool:
    """Whether a tracking filter tuned as ``tracker`` (a
    :class:`~jaxuwb.estimation.tracking.config.Tracker`) checks every reading's own fix against its
    estimate and restarts on the fix once they disagree for ``reset_after`` readings in a row."""
    return tracker.fix_gate > 0 and tracker.reset_after > 0


def trusted(tracker) -> int:
    """Which of the beliefs ``[per-step fix, filter]`` :func:`shield_all` trusts where they
    contradict each other, for a filter tuned as ``tracker``: the filter (1) where it checks the
    fixes (:func:`checks_fixes`; :attr:`SafetyLayer.fix_gate`) — a fix that contradicts it for a
    step or two is an outlier, and one that keeps doing so restarts it, so it cannot stay on a
    wrong solution — otherwise the per-step fix (0), so that a filter locked on a wrong solution
    (the tag behind while it is ahead) cannot steer the robot into the tag step after step.
    Trusting the fix with a checked filter made the robot chatter: a fix that flips to the
    mirror every other reading sent full-speed forward and reverse commands in turn, which a
    lagging drive train averages into creeping forward."""
    return 1 if checks_fixes(tracker) else 0


def own_or_any(own: dict[str, Any], method: str | None, default: Any) -> Any:
    """``own[method]`` (the method's name in any case) where the rule tuned one for it, else
    ``default``, the tuning for any controller; ``method`` ``None``: no method of its own."""
    mine = {name.lower(): value for name, value in own.items()}
    return default if method is None else mine.get(str(method).lower(), default)


def tuned(method: str | None, kind: str = "realistic") -> SafetyLayer:
    """The safety layer's tuning for controller ``method`` on a robot whose ranging is of ``kind``
    (:data:`KINDS`): its own (:data:`TUNED_FOR`) where the rule tuned one for it, else — and for
    ``method`` ``None`` — :data:`TUNED` (:func:`own_or_any`)."""
    kind = kind_of(kind)
    return own_or_any(TUNED_FOR[kind], method, TUNED[kind])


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


#: the four faces of the action box |a| ≤ 1, as half-planes e·a ≤ 1
_BOX = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])


def nearest_feasible(action, g, bound, xp: Any = np):
    """``(x, ok)``: the point x (…, 2) of the box |x| ≤ 1 nearest ``action`` (…, 2) that keeps
    every half-plane g_k·x ≤ bound_k (``g`` (…, m, 2), ``bound`` (…, m)), and whether one exists.
    The nearest point of a convex polygon is the action itself, its projection on one face, or a
    vertex: every such candidate is formed and the nearest feasible one kept (closed form, the
    same arithmetic in numpy and JAX; 2 + m faces' worth, a handful for the safety layer's one or
    two beliefs). Where none is feasible, ``x`` is the action clipped to the box."""
    box = xp.asarray(_BOX, g.dtype) if xp is not np else _BOX
    faces = xp.concatenate([g, xp.broadcast_to(box, g.shape[:-2] + box.shape)], -2)
    rhs = xp.concatenate([bound, xp.ones(bound.shape[:-1] + (4,), bound.dtype)], -1)
    a = action[..., None, :]
    norm2 = xp.maximum(xp.sum(faces * faces, -1), 1e-12)
    proj = a - ((xp.sum(faces * a, -1) - rhs) / norm2)[..., None] * faces
    i, j = np.triu_indices(faces.shape[-2], 1)  # every pair of faces meets at a candidate vertex
    fi, fj, ri, rj = faces[..., i, :], faces[..., j, :], rhs[..., i], rhs[..., j]
    det = fi[..., 0] * fj[..., 1] - fi[..., 1] * fj[..., 0]
    parallel = xp.abs(det) < 1e-9
    det = xp.where(parallel, 1.0, det)
    vert = xp.stack([(ri * fj[..., 1] - rj * fi[..., 1]) / det, (fi[..., 0] * rj - fj[..., 0] * ri) / det], -1)
    vert = xp.where(parallel[..., None], 1e3, vert)  # parallel faces meet nowhere: never feasible
    cand = xp.concatenate([a, proj, vert], -2)  # (…, C, 2)
    slack = xp.max(xp.sum(faces[..., None, :, :] * cand[..., :, None, :], -1) - rhs[..., None, :], -1)
    feasible = slack <= 1e-5
    dist = xp.where(feasible, xp.sum((cand - a) ** 2, -1), xp.inf)
    best = xp.argmin(dist, -1)
    x = xp.take_along_axis(cand, best[..., None, None], -2)[..., 0, :]
    ok = xp.any(feasible, -1)
    return xp.where(ok[..., None], xp.clip(x, -1.0, 1.0), xp.clip(action, -1.0, 1.0)), ok


def constraint(position, covariance, velocity, odometry, numbers: SafetyNumbers, v_max, omega_max, d_m, xp: Any = np):
    """``(g, bound, h)``: one belief's barrier as the half-plane g·a ≤ bound of normalised actions
    a = (v/v_max, ω/ω_max) that keep ḣ ≥ −α·h (g = −∂ḣ/∂a), and h itself (see the module docstring)."""
    h, n = barrier(position, covariance, velocity, odometry, numbers, d_m, xp)
    g = xp.stack([n[..., 0] * v_max, n[..., 1] * numbers.lookahead * omega_max], -1)
    return g, numbers.rate * h + xp.sum(n * velocity, -1), h


def shield(
    action, position, covariance, velocity, odometry, numbers: SafetyNumbers, v_max, omega_max, d_m, xp: Any = np
):
    """The safe action (…, 2) in [−1, 1]² nearest ``action`` (v/v_max, ω/ω_max): unchanged where it
    keeps ḣ ≥ −α·h; else the nearest command in the box that does; where nothing in the box keeps
    the barrier, the most opening v at the planned ω, clipped (spinning would not get there; see
    the module docstring). ``position`` (…, 2) m and ``covariance`` (…, 2, 2) m² are the robot's
    estimate of the tag in B, ``velocity`` (…, 2) m/s its estimated velocity (zeros: still),
    ``odometry`` (…, 2) the (v, ω) its wheels execute now. :func:`shield_all` keeps several
    beliefs' barriers at once."""
    return shield_all(action, [(position, covariance, velocity)], odometry, numbers, v_max, omega_max, d_m, xp)


def shield_all(action, beliefs, odometry, numbers: SafetyNumbers, v_max, omega_max, d_m, xp: Any = np, trust=0):
    """:func:`shield` for several beliefs ``[(position, covariance, velocity), …]`` of the tag at
    once: the nearest command that keeps *every* belief's barrier (the robot cannot tell which is
    right, and escaping one must not drive into another). Where no command keeps them all, the
    beliefs contradict each other, and belief number ``trust`` (an int, or one per command) is
    trusted: the most opening v for it, at the planned ω. Which to trust is
    :func:`trusted`'s rule.

    It fails safe: a non-finite ``action`` is shielded as the zero action, and a non-finite
    belief, odometry or number — or a command that the arithmetic cannot make finite — gives the
    zero command, a stop (the drive train brakes). In numpy, a number of the wrong sign or not
    finite (``numbers``, ``v_max``, ``omega_max``, ``d_m``) is a ``ValueError``; ``beliefs`` must
    hold at least one."""
    if not beliefs:
        raise ValueError("shield_all needs at least one belief (position, covariance, velocity) of the tag")
    if xp is np:
        _check_scalars(numbers, v_max, omega_max, d_m)
    # fail safe: a non-finite action is the zero action; a non-finite belief, odometry or number
    # (or arithmetic that overflows) stops the robot — the zero command — below
    action = xp.asarray(action)
    a = xp.clip(xp.where(xp.all(xp.isfinite(action), -1, keepdims=True), action, 0.0), -1.0, 1.0)
    known = _finite(odometry, -1, xp) & _finite_numbers(numbers, v_max, omega_max, d_m, xp)
    clean = []
    for position, covariance, velocity in beliefs:
        known = known & _finite(position, -1, xp) & _finite(covariance, (-2, -1), xp) & _finite(velocity, -1, xp)
        clean.append(tuple(xp.where(xp.isfinite(x), x, 0.0) for x in (position, covariance, velocity)))
    odometry = xp.where(xp.isfinite(odometry), odometry, 0.0)
    parts = [constraint(*b, odometry, numbers, v_max, omega_max, d_m, xp) for b in clean]
    g = xp.stack([p[0] for p in parts], -2)
    bound = xp.stack([p[1] for p in parts], -1)
    x, ok = nearest_feasible(a, g, bound, xp)
    gx = parts[0][0][..., 0]
    for k in range(1, len(parts)):
        gx = xp.where(trust == k, parts[k][0][..., 0], gx)
    reverse = xp.stack([-xp.sign(gx), a[..., 1]], -1)
    out = xp.where(ok[..., None], x, reverse)
    known = known & xp.all(xp.isfinite(out), -1)
    return xp.where(known[..., None], out, 0.0)


def _finite(x, axes, xp):
    """Whether every entry of ``x`` over ``axes`` is finite."""
    return xp.all(xp.isfinite(xp.asarray(x)), axes)


def _scalars(numbers: SafetyNumbers, v_max, omega_max, d_m) -> list[tuple[str, Any, bool]]:
    """The layer's numbers and the robot's limits as (name, value, strictly positive); the others
    must be ≥ 0. Every one must be finite."""
    named = [(f"SafetyNumbers.{k}", getattr(numbers, k), False) for k in ("margin", "sigmas", "reaction")]
    named += [(f"SafetyNumbers.{k}", getattr(numbers, k), True) for k in ("rate", "lookahead", "decel")]
    return named + [("v_max", v_max, True), ("omega_max", omega_max, True), ("d_m", d_m, True)]


def _finite_numbers(numbers: SafetyNumbers, v_max, omega_max, d_m, xp):
    """Whether the layer's numbers and the robot's limits are finite and of the right sign (traced
    under JAX, where a bad number cannot raise: it stops the robot instead)."""
    ok = True
    for _, x, strict in _scalars(numbers, v_max, omega_max, d_m):
        x = xp.asarray(x)
        ok = ok & xp.isfinite(x) & ((x > 0) if strict else (x >= 0))
    return ok


def _check_scalars(numbers: SafetyNumbers, v_max, omega_max, d_m) -> None:
    """``ValueError`` naming the first of the layer's numbers or the robot's limits that is not
    finite or of the wrong sign (the numpy path: the robot's own call; scalars or arrays)."""
    for name, x, strict in _scalars(numbers, v_max, omega_max, d_m):
        try:
            arr = np.asarray(x, np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a real number, got {x!r}") from None
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0 if strict else arr < 0):
            raise ValueError(f"{name} must be finite and {'> 0' if strict else '≥ 0'}, got {x!r}")
