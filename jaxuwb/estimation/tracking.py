"""A range-domain tracking filter (EKF) over an array namespace ``xp``: one implementation for the
simulator (``jax.numpy``, in :mod:`~jaxuwb.estimation.ekf`) and the robot (``numpy``, in
:mod:`jaxuwb.deploy.inference`). This module imports numpy only.

**State**: the tag relative to the AnchorBot, in its body frame B at the filter's time:
x = (p_x, p_y, u_x, u_y) — position (m) and the tag's own (world) velocity expressed in B
(m/s); the tag moves at constant velocity, perturbed by white acceleration.

**Propagation** uses what the robot knows of its own motion, the commanded (v, ω) of the step
(its odometry): the robot translates by d = v·Δt along its heading and turns by Δθ = ω·Δt (the
simulator's Euler step), so with R = R(−Δθ)

    p' = R (p + Δt·u − d),    u' = R u,

exact for a constant-velocity tag and ideal actuation. Process noise: the tag's white
acceleration (``accel_sigma``, isotropic, so rotation-invariant) plus odometry error
proportional to the commanded displacement (``slip``).

**Measurement**: the ranges themselves, h_i(x) = ‖p − a_i‖, each at its own time when the
ranging is sequential (anchor k at (k + 1)/N of the period: the state is propagated to it
first). A dropped range is skipped. Each range can be gated on its own normalised innovation
(y²/S > ``gate``, a χ²(1) quantile; 0: no gate), and after ``reset_after`` steps in a row with
every range rejected the filter restarts from that step's NLLS fix. Covariances update in
Joseph form (stable in float32).

The filter is initialised from the NLLS fix of the first reading, with the fix's own
covariance σ²(HᵀH)⁻¹ for the position and ``init_speed`` for each velocity component.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from jaxuwb import _checks, configio
from jaxuwb.estimation.trilateration import solve_components
from jaxuwb.geometry import shadow
from jaxuwb.geometry.normal import SINGULAR_DET, normal_matrix

#: state dimension: (p_x, p_y, u_x, u_y)
N_STATE = 4
#: χ²₀.₉₉(1): the usual per-range gate
GATE_99 = 6.635
#: position variance (m²) the filter starts with where the first fix's geometry is singular
FALLBACK_VAR = 1.0
_EYE2 = np.eye(2, dtype=np.float32)
#: the blocks of the constant-velocity process noise: q·(Δt³/3 A_pp + Δt²/2 A_pu + Δt A_uu)
_A_PP = np.kron(np.array([[1, 0], [0, 0]], np.float32), _EYE2)
_A_PU = np.kron(np.array([[0, 1], [1, 0]], np.float32), _EYE2)
_A_UU = np.kron(np.array([[0, 0], [0, 1]], np.float32), _EYE2)


@configio.register()
@dataclasses.dataclass(frozen=True)
class Tracker:
    """The tracking filter's tuning (its numbers: :class:`TrackerParams`, from :meth:`params`).

    accel_sigma (m/s²/√s): the tag's white-acceleration density (q = accel_sigma² m²/s³).
    range_sigma (m): the std of one range.     slip: odometry std per unit of commanded motion.
    gate: χ²(1) threshold on a range's normalised innovation (0: no gating).
    init_speed (m/s): the initial std of each velocity component.
    reset_after: restart from the NLLS fix after this many steps with every range gated (0: never).
    shadow_bias, shadow_sigma (m): for a range whose line of sight crosses the robot's own body
    (judged at the estimate, with the body the robot knows), the expected NLOS excess subtracted
    and the extra std added in quadrature (0, 0: no body model).
    """

    accel_sigma: float = 0.5
    range_sigma: float = 0.05
    slip: float = 0.0
    gate: float = 0.0
    init_speed: float = 0.5
    reset_after: int = 0
    shadow_bias: float = 0.0
    shadow_sigma: float = 0.0

    def __post_init__(self):
        for name in ("accel_sigma", "slip", "gate", "shadow_bias", "shadow_sigma"):
            object.__setattr__(self, name, _checks.number(f"Tracker.{name}", getattr(self, name), minimum=0.0))
        for name in ("range_sigma", "init_speed"):
            object.__setattr__(
                self, name, _checks.number(f"Tracker.{name}", getattr(self, name), minimum=0.0, strict=True)
            )
        object.__setattr__(self, "reset_after", _checks.integer("Tracker.reset_after", self.reset_after, minimum=0))

    def params(self) -> "TrackerParams":
        """The tuning as float32 numbers (``reset_after`` too: a traced count)."""
        f = np.float32
        return TrackerParams(*(f(getattr(self, fl.name)) for fl in dataclasses.fields(self)))


class TrackerParams(NamedTuple):
    """:class:`Tracker`'s numbers (scalars or arrays; traced under ``jit``)."""

    accel_sigma: Any
    range_sigma: Any
    slip: Any
    gate: Any
    init_speed: Any
    reset_after: Any
    shadow_bias: Any
    shadow_sigma: Any


class TrackState(NamedTuple):
    """The filter's state: ``mean`` (…, 4), ``cov`` (…, 4, 4) and ``lost`` (…): steps in a row
    with every range rejected by the gate."""

    mean: Any
    cov: Any
    lost: Any


class TrackStep(NamedTuple):
    """What one filter step reports: the posterior ``mean`` (…, 4) and ``cov`` (…, 4, 4), the
    normalised innovation squared ``nis`` (…) of the ranges used, their number ``used`` (…), and
    ``reset`` (…): the filter restarted from the NLLS fix."""

    mean: Any
    cov: Any
    nis: Any
    used: Any
    reset: Any


def _rot(dtheta, xp):
    """R(−Δθ) as its entries (c, s): [[c, s], [−s, c]]."""
    return xp.cos(dtheta), xp.sin(dtheta)


def fix(z, anchors, range_sigma, init_speed, xp: Any = np):
    """The filter's start from one reading ``z`` (…, N): the NLLS fix, its covariance
    σ²(HᵀH)⁻¹ (a fallback where singular) and zero velocity with std ``init_speed``."""
    n = anchors.shape[0]
    x, y, _ = solve_components(tuple(z[..., i] for i in range(n)), anchors, xp=xp)
    finite = xp.isfinite(x) & xp.isfinite(y)
    x, y = xp.where(finite, x, 0.0), xp.where(finite, y, 0.0)
    m = normal_matrix(x, y, anchors, xp=xp)
    det = m.sxx * m.syy - m.sxy * m.sxy
    ok = finite & (det > SINGULAR_DET)
    var = range_sigma * range_sigma / xp.where(ok, det, 1.0)
    pxx = xp.where(ok, m.syy * var, FALLBACK_VAR)
    pyy = xp.where(ok, m.sxx * var, FALLBACK_VAR)
    pxy = xp.where(ok, -m.sxy * var, 0.0)
    zero = xp.zeros_like(x)
    su = zero + init_speed * init_speed
    mean = xp.stack([x, y, zero, zero], axis=-1)
    cov = xp.stack(
        [
            xp.stack([pxx, pxy, zero, zero], -1),
            xp.stack([pxy, pyy, zero, zero], -1),
            xp.stack([zero, zero, su, zero], -1),
            xp.stack([zero, zero, zero, su], -1),
        ],
        -2,
    )
    return mean, cov


def initial(z, anchors, params: TrackerParams, xp: Any = np) -> TrackState:
    """The filter's state at the first reading ``z`` (…, N)."""
    mean, cov = fix(z, anchors, params.range_sigma, params.init_speed, xp)
    return TrackState(mean, cov, xp.zeros(mean.shape[:-1], mean.dtype))


def transition(d, dtheta, dt, xp: Any = np):
    """``(F, b)`` of one propagation: x' = F x + b for a robot displacement ``d`` (…, 2) along B and
    turn ``dtheta`` (…) over ``dt`` seconds (see the module docstring)."""
    c, s = _rot(dtheta, xp)
    zero = xp.zeros_like(c)
    r = xp.stack([xp.stack([c, s], -1), xp.stack([-s, c], -1)], -2)  # (…, 2, 2)
    top = xp.concatenate([r, r * xp.asarray(dt)[..., None, None]], -1)
    bottom = xp.concatenate([xp.zeros_like(r), r], -1)
    f = xp.concatenate([top, bottom], -2)
    b = xp.concatenate([-(r @ d[..., None])[..., 0], xp.stack([zero, zero], -1)], -1)
    return f, b


def predict(state: TrackState, d, dtheta, dt, params: TrackerParams, xp: Any = np) -> TrackState:
    """Propagate over ``dt`` s with the robot's displacement ``d`` (…, 2) m and turn ``dtheta`` (…) rad."""
    f, b = transition(d, dtheta, dt, xp)
    mean = (f @ state.mean[..., None])[..., 0] + b
    cov = f @ state.cov @ xp.swapaxes(f, -1, -2)
    return TrackState(mean, cov + process_noise(mean, d, dtheta, dt, params, xp), state.lost)


def process_noise(mean, d, dtheta, dt, params: TrackerParams, xp: Any = np):
    """Q of one propagation, at the propagated ``mean``: the tag's white acceleration (the
    constant-velocity blocks) plus odometry error ∝ the commanded translation ``d`` (isotropic)
    and turn ``dtheta`` (which turns p and u about B's origin)."""
    q = params.accel_sigma * params.accel_sigma
    dt = xp.asarray(dt)[..., None, None]
    qcv = q * (dt**3 / 3.0 * _A_PP + dt**2 / 2.0 * _A_PU + dt * _A_UU)
    st2 = xp.asarray((params.slip * xp.sqrt(xp.sum(d * d, -1))) ** 2)[..., None, None]
    sr2 = xp.asarray((params.slip * xp.abs(dtheta)) ** 2)[..., None, None]
    g = xp.stack([mean[..., 1], -mean[..., 0], mean[..., 3], -mean[..., 2]], -1)
    return qcv + st2 * _A_PP + sr2 * (g[..., :, None] * g[..., None, :])


def update(state: TrackState, z, mask, anchors, params: TrackerParams, footprint=None, xp: Any = np):
    """The range update with the ranges ``z`` (…, N) where ``mask`` (…, N) is True (the others are
    skipped), each gated on its own normalised innovation. ``footprint`` (length, width m): the
    robot's body, for the shadow model (``None``: none). Returns ``(state, nis, used)``."""
    p = state.mean[..., None, :2]  # (…, 1, 2)
    diff = p - anchors  # (…, N, 2)
    dist = xp.sqrt(xp.maximum(xp.sum(diff * diff, -1), 1e-12))
    h = xp.concatenate([diff / dist[..., None], xp.zeros_like(diff)], -1)  # (…, N, 4)
    y = z - dist
    r2 = params.range_sigma * params.range_sigma + xp.zeros_like(y)
    if footprint is not None:
        blocked = shadow.line_of_sight_blocked(p + xp.zeros_like(diff), anchors, footprint, xp=xp)
        y = y - xp.where(blocked, params.shadow_bias, 0.0)
        r2 = r2 + xp.where(blocked, params.shadow_sigma * params.shadow_sigma, 0.0)
    ph = state.cov @ xp.swapaxes(h, -1, -2)  # (…, 4, N)
    s_diag = xp.sum(h * xp.swapaxes(ph, -1, -2), -1) + r2  # (…, N)
    gated = (params.gate > 0) & (y * y > params.gate * s_diag)
    use = mask & ~gated
    h = xp.where(use[..., None], h, 0.0)
    y = xp.where(use, y, 0.0)
    n = z.shape[-1]
    ph = state.cov @ xp.swapaxes(h, -1, -2)
    s = h @ ph + r2[..., None] * np.eye(n, dtype=np.float32)
    k = xp.swapaxes(xp.linalg.solve(s, xp.swapaxes(ph, -1, -2)), -1, -2)  # P Hᵀ S⁻¹ (…, 4, N)
    mean = state.mean + (k @ y[..., None])[..., 0]
    ikh = np.eye(N_STATE, dtype=np.float32) - k @ h
    cov = ikh @ state.cov @ xp.swapaxes(ikh, -1, -2) + (k * r2[..., None, :]) @ xp.swapaxes(k, -1, -2)
    cov = 0.5 * (cov + xp.swapaxes(cov, -1, -2))
    nis = xp.sum(y * xp.linalg.solve(s, y[..., None])[..., 0], -1)
    used = xp.sum(use, -1)
    lost = xp.where(xp.any(mask, -1) & (used == 0), state.lost + 1.0, 0.0)
    return TrackState(mean, cov, lost), nis, used


def step(
    state: TrackState,
    z,
    valid,
    command,
    t_s,
    anchors,
    params: TrackerParams,
    *,
    sequential: bool,
    resets: bool = True,
    footprint=None,
    xp: Any = np,
) -> tuple[TrackState, TrackStep]:
    """One control period: propagate with the step's commanded (v, ω) ``command`` (…, 2) over
    ``t_s`` s and update with its ranges ``z`` (…, N), ``valid`` (…, N) False where a range was
    dropped. ``sequential`` (structure): anchor k ranged at (k + 1)/N of the period; ``resets``
    (structure): whether the restart rule runs at all (``reset_after`` > 0); ``footprint``: the
    robot's body for the shadow model (``None``: no body model)."""
    n = anchors.shape[0]
    v, w = command[..., 0], command[..., 1]
    nis = xp.zeros_like(v)
    used = xp.zeros_like(v)
    if sequential:
        dt = t_s / n
        for k in range(n):
            # the simulator moves the robot straight along its heading at the step's start while
            # it turns: in the frame already turned by k·ω·dt, that heading is rotated back by it
            back = k * w * dt
            d = (v * dt)[..., None] * xp.stack([xp.cos(back), -xp.sin(back)], -1)
            state = predict(state, d, w * dt, dt, params, xp)
            only = valid & (np.arange(n) == k)
            state, nis_k, used_k = update(state, z, only, anchors, params, footprint, xp)
            nis, used = nis + nis_k, used + used_k
    else:
        d = xp.stack([v * t_s, xp.zeros_like(v)], -1)
        state = predict(state, d, w * t_s, t_s, params, xp)
        state, nis, used = update(state, z, valid, anchors, params, footprint, xp)
    if not resets:
        return state, TrackStep(state.mean, state.cov, nis, used, xp.zeros_like(nis) > 0)
    reset = (params.reset_after > 0) & (state.lost >= params.reset_after)
    fresh = initial(z, anchors, params, xp)
    state = TrackState(
        xp.where(reset[..., None], fresh.mean, state.mean),
        xp.where(reset[..., None, None], fresh.cov, state.cov),
        xp.where(reset, 0.0, state.lost),
    )
    return state, TrackStep(state.mean, state.cov, nis, used, reset)
