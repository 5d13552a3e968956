"""The tracking filter's motion models over an array namespace ``xp`` (see
:mod:`jaxuwb.estimation.tracking` for the filter): the propagation of the state with the robot's
odometry — constant velocity or acceleration (linear: :func:`transition`), coordinated turn
(:func:`turn_transition`) — and the process noise. This module imports numpy only."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from jaxuwb.estimation.tracking.config import TrackerParams, TrackState

_EYE2 = np.eye(2, dtype=np.float32)


def _rot(dtheta, xp):
    """R(−Δθ) as its entries (c, s): [[c, s], [−s, c]]."""
    return xp.cos(dtheta), xp.sin(dtheta)


def blocks(rows, xp):
    """A block matrix from rows of (…, 2, 2) blocks."""
    return xp.concatenate([xp.concatenate(row, -1) for row in rows], -2)


def motion_shape(size: int) -> tuple[int, bool]:
    """``(order, turn)`` of a motion state of ``size`` entries: 4 (cv), 5 (ct) or 6 (ca)."""
    return (2 if size == 6 else 1), size == 5


def transition(d, dtheta, dt, order: int = 1, xp: Any = np, n_off: int = 0):
    """``(F, b)`` of one propagation: x' = F x + b for a robot displacement ``d`` (…, 2) along B and
    turn ``dtheta`` (…) over ``dt`` seconds (see the module docstring): each derivative block k
    gets R·Δt^(j−k)/(j−k)! of the higher ones j, and the position −R·d; ``n_off`` offset states
    stay as they are."""
    c, s = _rot(dtheta, xp)
    r = xp.stack([xp.stack([c, s], -1), xp.stack([-s, c], -1)], -2)  # (…, 2, 2)
    dt = xp.asarray(dt)[..., None, None]
    zero = xp.zeros_like(r)
    rows = [
        [r * (dt ** (j - i) / math.factorial(j - i)) if j > i else (r if j == i else zero) for j in range(order + 1)]
        for i in range(order + 1)
    ]
    b = xp.concatenate([-mv(r, d)] + [xp.zeros_like(d)] * order, -1)
    f = blocks(rows, xp)
    if n_off:
        f = blockdiag(f, xp.zeros(f.shape[:-2] + (n_off, n_off), f.dtype) + np.eye(n_off, dtype=np.float32), xp)
        b = xp.concatenate([b, xp.zeros(b.shape[:-1] + (n_off,), b.dtype)], -1)
    return f, b


def blockdiag(a, b, xp):
    """[[a, 0], [0, b]] for batches of square blocks."""
    za = xp.zeros(a.shape[:-1] + (b.shape[-1],), a.dtype)
    zb = xp.zeros(b.shape[:-1] + (a.shape[-1],), b.dtype)
    top = xp.concatenate([a, za + xp.zeros_like(b[..., :1, :1])], -1)
    bottom = xp.concatenate([zb + xp.zeros_like(a[..., :1, :1]), b], -1)
    return xp.concatenate([top, bottom], -2)


def _sincs(x, xp):
    """sin(x)/x, (1 − cos x)/x and their derivatives, by series where |x| < 0.1 (float32-safe; the
    series' next terms are below 1e-13 there, so the two branches meet smoothly)."""
    small = xp.abs(x) < 0.1
    xs = xp.where(small, 1.0, x)
    x2 = x * x
    sx, cx = xp.sin(xs), xp.cos(xs)
    sinc = xp.where(small, 1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 - x2 / 5040.0)), sx / xs)
    cosc = xp.where(small, x * (0.5 + x2 * (-1.0 / 24.0 + x2 * (1.0 / 720.0 - x2 / 40320.0))), (1.0 - cx) / xs)
    dsinc = xp.where(
        small, x * (-1.0 / 3.0 + x2 * (1.0 / 30.0 + x2 * (-1.0 / 840.0 + x2 / 45360.0))), (xs * cx - sx) / (xs * xs)
    )
    dcosc = xp.where(
        small, 0.5 + x2 * (-1.0 / 8.0 + x2 * (1.0 / 144.0 - 7.0 * x2 / 40320.0)), (xs * sx - (1.0 - cx)) / (xs * xs)
    )
    return sinc, cosc, dsinc, dcosc


def turn_transition(mean, d, dtheta, dt, turning, xp: Any = np):
    """The coordinated turn over ``dt`` s: the propagated ``(mean, F)`` of the (p, u, ω) part of
    ``mean`` (…, 5) — the tag's velocity turns at ω (``turning`` 0: it does not; ω stays) while
    the robot moves by ``d`` (…, 2) and turns by ``dtheta`` — and F, its Jacobian (…, 5, 5):

        p' = R (p + A(ω) u − d),    u' = R R(ω·Δt) u,    ω' = ω,

    A(ω) = ∫₀^Δt R(ω·t) dt, R = R(−Δθ)."""
    c, s = _rot(dtheta, xp)
    dt = xp.asarray(dt)
    w = mean[..., 4] * turning
    x = w * dt
    sinc, cosc, dsinc, dcosc = _sincs(x, xp)
    cw, sw = xp.cos(x), xp.sin(x)
    mat = lambda a, b, c_, d_: xp.stack([xp.stack([a, b], -1), xp.stack([c_, d_], -1)], -2)  # noqa: E731
    r = mat(c, s, -s, c)
    a = dt[..., None, None] * mat(sinc, -cosc, cosc, sinc)
    rw = mat(cw, -sw, sw, cw)
    g = xp.asarray(turning * dt)[..., None, None]
    da = g * dt[..., None, None] * mat(dsinc, -dcosc, dcosc, dsinc)  # dA/dω
    drw = g * mat(-sw, -cw, cw, -sw)  # dR(ω·Δt)/dω
    p, u = mean[..., :2], mean[..., 2:4]
    ra, rrw = mm(r, a), mm(r, rw)
    p1 = mv(r, p - d) + mv(ra, u)
    u1 = mv(rrw, u)
    col_p = mv(mm(r, da), u)  # ∂p'/∂ω
    col_u = mv(mm(r, drw), u)  # ∂u'/∂ω
    zero2 = xp.zeros_like(ra)
    top = xp.concatenate([zero2 + r, ra, col_p[..., None]], -1)
    mid = xp.concatenate([zero2, rrw, col_u[..., None]], -1)
    bottom = xp.concatenate([xp.zeros_like(top[..., :1, :4]), xp.ones_like(top[..., :1, :1])], -1)
    return xp.concatenate([p1, u1, mean[..., 4:5]], -1), xp.concatenate([top, mid, bottom], -2)


def predict(state: TrackState, d, dtheta, dt, params: TrackerParams, xp: Any = np, n_off: int = 0) -> TrackState:
    """Propagate over ``dt`` s with the robot's displacement ``d`` (…, 2) m and turn ``dtheta`` (…)
    rad; the last ``n_off`` entries of the state are offset states."""
    size = state.mean.shape[-1] - n_off
    order, turn = motion_shape(size)
    if turn:
        motion, f = turn_transition(state.mean[..., :size], d, dtheta, dt, params.turning, xp)
        mean = xp.concatenate([motion, state.mean[..., size:]], -1)
        if n_off:
            f = blockdiag(f, xp.zeros(f.shape[:-2] + (n_off, n_off), f.dtype) + np.eye(n_off, dtype=np.float32), xp)
    else:
        f, b = transition(d, dtheta, dt, order, xp, n_off)
        mean = mv(f, state.mean) + b
    cov = mm(mm(f, state.cov), xp.swapaxes(f, -1, -2))
    q = process_noise(mean[..., : 2 * (order + 1)], d, dtheta, dt, params, xp)
    if turn:
        qw = params.turning * params.turn_sigma * params.turn_sigma * xp.asarray(dt)
        q = blockdiag(q, xp.zeros(q.shape[:-2] + (1, 1), q.dtype) + xp.asarray(qw)[..., None, None], xp)
    if n_off:
        mean, cov, q_off = _drift(mean, cov, dt, params, n_off, xp)
        q = blockdiag(q, q_off, xp)
    return state._replace(mean=mean, cov=cov + q)


def offset_decay(dt, params: TrackerParams, xp: Any = np):
    """ρ = exp(−Δt/τ) of the offset states over ``dt`` s: their Gauss–Markov correlation
    (``offset_tau`` τ s; 1 where τ is 0: constant offsets)."""
    tau = params.offset_tau
    return xp.where(tau > 0, xp.exp(-xp.asarray(dt) / xp.where(tau > 0, tau, 1.0)), 1.0)


def _drift(mean, cov, dt, params: TrackerParams, n_off: int, xp):
    """The last ``n_off`` entries (offset states) of a propagated ``mean`` (…, n) and ``cov`` (…,
    n, n) decayed by ρ (:func:`offset_decay`), and their process noise (…, n_off, n_off),
    σ²(1 − ρ²)·I with σ = ``offset_sigma``: a first-order Gauss–Markov error of stationary std σ,
    which holds its prior's variance; constant offsets (ρ = 1) get none."""
    rho = offset_decay(dt, params, xp) + xp.zeros(mean.shape[:-1], mean.dtype)  # (…)
    n = mean.shape[-1]
    scale = xp.where(np.arange(n) >= n - n_off, rho[..., None], 1.0)  # (…, n): 1 on the motion states
    var = params.offset_sigma * params.offset_sigma * (1.0 - rho * rho)
    q_off = var[..., None, None] * np.eye(n_off, dtype=np.float32)
    return mean * scale, cov * scale[..., :, None] * scale[..., None, :], q_off


def process_noise(mean, d, dtheta, dt, params: TrackerParams, xp: Any = np):
    """Q of one propagation, at the propagated ``mean``: white noise of density
    ``process_sigma``² on the highest derivative (block (i, j): q·Δt^p/(p·(m−i)!·(m−j)!), p =
    2m + 1 − i − j) plus odometry error ∝ the commanded translation ``d`` (isotropic, on the
    position) and turn ``dtheta`` (which turns every block about B's origin)."""
    m = mean.shape[-1] // 2 - 1
    q = params.process_sigma * params.process_sigma
    dt = xp.asarray(dt)[..., None, None]
    dd = xp.sum(d * d, -1)
    # ‖d‖ with a finite gradient at d = 0 (the robot at rest), the same value everywhere
    st2 = xp.asarray((params.slip * xp.where(dd > 0, xp.sqrt(xp.where(dd > 0, dd, 1.0)), 0.0)) ** 2)[..., None, None]
    eye = xp.zeros_like(dt + st2) + _EYE2  # every block on the batch's shape

    def coef(i, j):
        p = 2 * m + 1 - i - j
        return q * dt**p / (p * math.factorial(m - i) * math.factorial(m - j))

    rows = [[(coef(i, j) + (st2 if i == j == 0 else 0.0)) * eye for j in range(m + 1)] for i in range(m + 1)]
    sr2 = xp.asarray((params.slip * xp.abs(dtheta)) ** 2)[..., None, None]
    g = xp.stack([x for k in range(m + 1) for x in (mean[..., 2 * k + 1], -mean[..., 2 * k])], -1)
    return blocks(rows, xp) + sr2 * (g[..., :, None] * g[..., None, :])


def mv(m, v):
    """``m @ v`` for batches of small matrices (…, a, b) and vectors (…, b), as one fused multiply-sum
    (XLA:CPU runs batches of tiny matmuls far slower than elementwise work)."""
    return (m * v[..., None, :]).sum(-1)


def mm(a, b):
    """``a @ b`` for batches of small matrices, as one fused multiply-sum."""
    return (a[..., :, :, None] * b[..., None, :, :]).sum(-2)
