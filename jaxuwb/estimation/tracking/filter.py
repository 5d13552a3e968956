"""A range-domain tracking filter (EKF) over an array namespace ``xp``: one implementation for the
simulator (``jax.numpy``, in :mod:`~jaxuwb.estimation.tracking.runner`) and the robot (``numpy``, in
:mod:`~jaxuwb.estimation.tracking.robot`); its motion models are :mod:`~jaxuwb.estimation.tracking.motion`.
This module imports numpy only.

**State**: the tag relative to the AnchorBot, in its body frame B at the filter's time: its
position p (m), its own (world) velocity u expressed in B (m/s) and — with the constant-
acceleration model — its acceleration (m/s²), each (x, y). The model (``Tracker.motion``) is
"cv" (constant velocity, white acceleration) or "ca" (constant acceleration, white jerk).

**Propagation** uses what the robot knows of its own motion, the commanded (v, ω) of the step
(its odometry): the robot translates by d = v·Δt along its heading and turns by Δθ = ω·Δt (the
simulator's Euler step), so with R = R(−Δθ), for the constant-velocity model,

    p' = R (p + Δt·u − d),    u' = R u,

exact for a constant-velocity tag and ideal actuation (the acceleration model adds the
Δt²/2 and Δt terms). Process noise: white noise on the model's highest derivative
(``process_sigma``, isotropic, so rotation-invariant) plus odometry error proportional to the
commanded displacement (``slip``).

**Measurement**: the ranges themselves, h_i(x) = ‖p − a_i‖, each at its own time when the
ranging is sequential (anchor k at (k + 1)/N of the period: the state is propagated to it
first). A dropped range is skipped. Each range can be gated on its own normalised innovation
(y²/S > ``gate``, a χ²(1) quantile; 0: no gate), and the reading as a whole on its own NLLS fix
(:func:`fix_distance` > ``fix_gate``, a χ²(2) quantile; 0: no check); after ``reset_after``
steps in a row with the reading rejected — every range gated, or its fix far from the filter —
the filter restarts from that step's NLLS fix. Covariances update in
Joseph form (stable in float32).

The filter is initialised from the NLLS fix of the first reading, with the fix's own
covariance σ²(HᵀH)⁻¹ for the position and ``init_speed`` for each velocity component.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jaxuwb.estimation import bounds
from jaxuwb.estimation.tracking.config import (
    FALLBACK_VAR,
    IMM_MODELS,
    TrackerParams,
    TrackState,
    TrackStep,
)
from jaxuwb.estimation.tracking.motion import (
    blocks,
    motion_shape,
    mv,
    predict,
)
from jaxuwb.estimation.trilateration import python_loop, solve_components
from jaxuwb.geometry import shadow
from jaxuwb.geometry.normal import SINGULAR_DET, normal_matrix


def fix(z, anchors, params: TrackerParams, order: int = 1, xp: Any = np, offsets: bool = False, turn: bool = False):
    """The filter's start from one reading ``z`` (…, N): the NLLS fix with its covariance
    σ²(HᵀH)⁻¹ (a fallback where singular), zero velocity (and acceleration) with std
    ``init_speed`` (``init_accel``), with ``turn`` a zero turn rate of std ``init_turn``, and —
    with ``offsets`` — zero offsets of std ``offset_sigma``; the ranges less ``range_bias``."""
    n = anchors.shape[0]
    z = z - params.range_bias
    x, y, _ = solve_components(tuple(z[..., i] for i in range(n)), anchors, xp=xp)
    finite = xp.isfinite(x) & xp.isfinite(y)
    x, y = xp.where(finite, x, 0.0), xp.where(finite, y, 0.0)
    m = normal_matrix(x, y, anchors, xp=xp)
    det = m.sxx * m.syy - m.sxy * m.sxy
    ok = finite & (det > SINGULAR_DET)
    var = params.range_sigma * params.range_sigma / xp.where(ok, det, 1.0)
    pxx = xp.where(ok, m.syy * var, FALLBACK_VAR)
    pyy = xp.where(ok, m.sxx * var, FALLBACK_VAR)
    pxy = xp.where(ok, -m.sxy * var, 0.0)
    zero = xp.zeros_like(x)
    block = lambda a, b, c: xp.stack([xp.stack([a, b], -1), xp.stack([b, c], -1)], -2)  # noqa: E731
    zeros = block(zero, zero, zero)
    sds = [None, params.init_speed, params.init_accel]
    diag = [block(pxx, pxy, pyy)] + [block(zero + sds[k] ** 2, zero, zero + sds[k] ** 2) for k in range(1, order + 1)]
    cov = blocks([[diag[i] if i == j else zeros for j in range(order + 1)] for i in range(order + 1)], xp)
    mean = xp.stack([x, y] + [zero, zero] * order, axis=-1)
    if turn:
        mean, cov = _augment(mean, cov, 1, params.init_turn**2, xp)
    if offsets:
        mean, cov = _augment(mean, cov, n, params.offset_sigma**2, xp)
    return mean, cov


def _augment(mean, cov, n: int, var, xp):
    """``mean``, ``cov`` with ``n`` states of zero mean and variance ``var`` appended (uncorrelated)."""
    k = mean.shape[-1]
    mean = xp.concatenate([mean, xp.zeros(mean.shape[:-1] + (n,), mean.dtype)], -1)
    top = xp.concatenate([cov, xp.zeros(cov.shape[:-1] + (n,), cov.dtype)], -1)
    eye = np.eye(n, dtype=np.float32)
    bottom = xp.concatenate(
        [xp.zeros(cov.shape[:-2] + (n, k), cov.dtype), xp.zeros(cov.shape[:-2] + (n, n), cov.dtype) + var * eye], -1
    )
    return mean, xp.concatenate([top, bottom], -2)


def layout(size: int, n_anchors: int) -> tuple[int, int, bool]:
    """``(order, offset states, turn)`` of a state of ``size`` entries for ``n_anchors`` (≥ 3)
    anchors: the motion part has 4 (cv), 5 (ct: with the turn rate) or 6 (ca) entries."""
    n_off = n_anchors if size > 6 else 0
    order, turn = motion_shape(size - n_off)
    return order, n_off, turn


def initial(
    z, anchors, params: TrackerParams, order: int = 1, xp: Any = np, offsets: bool = False, turn: bool = False
) -> TrackState:
    """The filter's state at the first reading ``z`` (…, N), for a motion model of ``order``
    (with the turn rate when ``turn``, each anchor's offset as a state when ``offsets``)."""
    mean, cov = fix(z, anchors, params, order, xp, offsets, turn)
    return TrackState(mean, cov, xp.zeros(mean.shape[:-1], mean.dtype))


def begin(
    z,
    anchors,
    params: TrackerParams,
    *,
    order: int = 1,
    models: int = 1,
    turn: bool = False,
    offsets: bool = False,
    xp: Any = np,
) -> TrackState:
    """The filter's state at its first reading ``z`` (…, N), for any structure
    (:attr:`Tracker.shape`): one model, or ``models`` interacting ones."""
    if models > 1:
        return initial_imm(z, anchors, params, xp, offsets, models, turn)
    return initial(z, anchors, params, order, xp, offsets, turn)


def update(
    state: TrackState, z, mask, anchors, params: TrackerParams, footprint=None, xp: Any = np, only=None, gate_width=0.0
):
    """The range update with the ranges ``z`` (…, N) where ``mask`` (…, N) is True (the others are
    skipped), each gated on its own normalised innovation. ``footprint`` (length, width m): the
    robot's body, for the shadow model (``None``: none). Returns ``(state, nis, used, loglik)``:
    ``loglik`` is the ranges' log-likelihood under the prior (per range, with its normalised
    innovation capped at the gate so that one outlier does not decide between IMM models).
    ``only``: the one range to update with (an index, possibly traced; ``mask`` must be False
    elsewhere) — the sequential update skips the others' work. ``gate_width`` (structure; 0: the
    hard gate): the gate as a soft weight of this width (:attr:`Tracker.gate_width`)."""
    n = z.shape[-1]
    _, n_off, _ = layout(state.mean.shape[-1], n)
    offsets = state.mean[..., -n_off:] if n_off else None
    eye = np.eye(n, dtype=np.float32)
    if only is not None:  # one range: the work for that anchor alone (``only`` may be traced)
        pick = lambda a: a[..., only][..., None]  # noqa: E731
        z, mask, anchors = pick(z), pick(mask), anchors[only][None]
        offsets = None if offsets is None else pick(offsets)
        eye = xp.asarray(eye)[only][None]
    p = state.mean[..., None, :2]  # (…, 1, 2)
    diff = p - anchors  # (…, M, 2): M = N, or 1 with ``only``
    dist = xp.sqrt(xp.maximum(xp.sum(diff * diff, -1), 1e-12))
    rest = xp.zeros(diff.shape[:-1] + (state.mean.shape[-1] - 2 - n_off,), diff.dtype)
    parts = [diff / dist[..., None], rest] + ([xp.zeros_like(rest[..., :1]) + eye] if n_off else [])
    h = xp.concatenate(parts, -1)  # (…, M, n_state): d‖p − a_i‖/dp, and 1 on anchor i's offset
    y = z - params.range_bias - dist - (offsets if n_off else 0.0)
    r2 = params.range_sigma * params.range_sigma + xp.zeros_like(y)
    if footprint is not None:
        blocked = shadow.line_of_sight_blocked(p + xp.zeros_like(diff), anchors, footprint, xp=xp)
        y = y - xp.where(blocked, params.shadow_bias, 0.0)
        r2 = r2 + xp.where(blocked, params.shadow_sigma * params.shadow_sigma, 0.0)
    cov = state.cov
    ph = mv(cov[..., None, :, :], h)  # P h_i for every range: (…, N, n)
    s_diag = xp.sum(h * ph, -1) + r2  # (…, N)
    # a range that reads long (y > 0) against the one-sided gate where set: multipath only adds
    threshold = xp.where((y > 0) & (params.gate_long > 0), params.gate_long, params.gate)
    gated = (params.gate > 0) & (y * y > threshold * s_diag)
    use = mask & ~gated
    if gate_width > 0:  # the smooth surrogate of the gate: each gain scaled by σ((g − y²/S)/w)
        soft = 0.5 + 0.5 * xp.tanh(0.5 * (threshold - y * y / s_diag) / gate_width)
        soft = xp.where(mask, xp.where(params.gate > 0, soft, 1.0), 0.0)
    cap = xp.where(params.gate > 0, params.gate, np.inf)
    loglik = -0.5 * xp.sum(xp.where(mask, xp.minimum(y * y / s_diag, cap) + xp.log(s_diag), 0.0), -1)
    # the ranges one at a time, every one linearised at the prior: with independent range noise
    # this is the batch EKF update exactly, without inverting S
    mean, nis = state.mean, 0.0
    for i in range(z.shape[-1]):
        hi = h[..., i, :]
        yi = y[..., i] - xp.sum(hi * (mean - state.mean), -1)
        pi = mv(cov, hi)
        si = xp.sum(hi * pi, -1) + r2[..., i]
        if gate_width > 0:
            ki = soft[..., i, None] * (pi / si[..., None])
        else:
            ki = xp.where(use[..., i, None], pi / si[..., None], 0.0)
        mean = mean + ki * yi[..., None]
        # Joseph form (I − k hᵀ) P (I − k hᵀ)ᵀ + r² k kᵀ, expanded: P − k pᵀ − p kᵀ + s k kᵀ
        cov = cov - _outer(ki, pi) - _outer(pi, ki) + si[..., None, None] * _outer(ki, ki)
        nis = nis + xp.where(use[..., i], yi * yi / si, 0.0)
    cov = 0.5 * (cov + xp.swapaxes(cov, -1, -2))
    used = xp.sum(xp.where(use, 1.0, 0.0), -1)
    lost = xp.where(xp.any(mask, -1) & (used == 0), state.lost + 1.0, 0.0)
    return TrackState(mean, cov, lost, state.probs), nis, used, loglik


def fix_distance(mean, cov, fix_mean, fix_cov, xp: Any = np):
    """The squared Mahalanobis distance (…) between the filter's position (``mean`` (…, n),
    ``cov`` (…, n, n)) and a reading's own NLLS fix (``fix_mean``, ``fix_cov``: :func:`fix`'s),
    over their summed position covariances: χ²(2)-distributed where both are right."""
    dx, dy = fix_mean[..., 0] - mean[..., 0], fix_mean[..., 1] - mean[..., 1]
    sxx = cov[..., 0, 0] + fix_cov[..., 0, 0]
    sxy = cov[..., 0, 1] + fix_cov[..., 0, 1]
    syy = cov[..., 1, 1] + fix_cov[..., 1, 1]
    det = xp.maximum(sxx * syy - sxy * sxy, 1e-12)
    return (syy * dx * dx - 2.0 * sxy * dx * dy + sxx * dy * dy) / det


def _outer(u, v):
    return u[..., :, None] * v[..., None, :]


def _period(
    state: TrackState,
    z,
    valid,
    command,
    t_s,
    anchors,
    params,
    sequential,
    footprint,
    xp,
    loop=python_loop,
    gate_width=0.0,
):
    """One control period of one model (or of models stacked on a leading axis): propagate with
    the commanded (v, ω) and update with the period's ranges, each at its own time when
    ``sequential`` (the sub-steps run through ``loop``). Returns ``(state, nis, used, loglik)``."""
    n = anchors.shape[0]
    _, n_off, _ = layout(state.mean.shape[-1], n)
    v, w = command[..., 0], command[..., 1]
    if not sequential:
        d = xp.stack([v * t_s, xp.zeros_like(v)], -1)
        state = predict(state, d, w * t_s, t_s, params, xp, n_off)
        return update(state, z, valid, anchors, params, footprint, xp, gate_width=gate_width)
    dt = t_s / n

    def sub(k, carry):
        state, nis, used, loglik = carry
        # the simulator moves the robot straight along its heading at the step's start while it
        # turns: in the frame already turned by k·ω·dt, that heading is rotated back by it
        back = k * w * dt
        d = (v * dt)[..., None] * xp.stack([xp.cos(back), -xp.sin(back)], -1)
        state = predict(state, d, w * dt, dt, params, xp, n_off)
        only = valid & (np.arange(n) == k)
        state, nis_k, used_k, ll_k = update(
            state, z, only, anchors, params, footprint, xp, only=k, gate_width=gate_width
        )
        return state, nis + nis_k, used + used_k, loglik + ll_k

    zero = xp.zeros(state.mean.shape[:-1], state.mean.dtype)
    return loop(n, sub, (state, zero, zero, zero))


def initial_imm(
    z, anchors, params: TrackerParams, xp: Any = np, offsets: bool = False, models: int = 2, turn: bool = False
) -> TrackState:
    """An IMM's state at the first reading: every one of its ``models`` at the NLLS fix, equally likely."""
    one = initial(z, anchors, params, 1, xp, offsets, turn)
    many = lambda x: xp.stack([x] * models)  # noqa: E731
    probs = xp.full((models,) + one.lost.shape, 1.0 / models, one.mean.dtype)
    return TrackState(many(one.mean), many(one.cov), one.lost, probs)


def combine(state: TrackState, xp: Any = np) -> tuple[Any, Any]:
    """The filter's estimate, mean (…, n) and covariance (…, n, n): an IMM's probability-weighted
    mixture of its models, a single model's own."""
    if state.probs is None:
        return state.mean, state.cov
    mu = state.probs
    mean = xp.sum(mu[..., None] * state.mean, 0)
    dx = state.mean - mean
    cov = xp.sum(mu[..., None, None] * (state.cov + dx[..., :, None] * dx[..., None, :]), 0)
    return mean, cov


def _imm_period(
    state: TrackState, z, valid, command, t_s, anchors, params, sequential, footprint, xp, loop, gate_width
):
    """One period of an IMM (:data:`IMM_MODELS`: the pair, or the triple with a coordinated turn,
    told apart by the state's model count): mix the models by their switching probabilities, run
    each model's period, and weigh the models by the likelihood of the ranges."""
    mu, stay = state.probs, params.imm_stay
    m = mu.shape[0]
    models = IMM_MODELS["imm" if m == 2 else "imm-ct"]
    eye = np.eye(m, dtype=np.float32)
    switch = stay * eye + (1.0 - stay) / (m - 1) * (1.0 - eye)  # Π[i, j]: i → j
    pi = xp.reshape(switch, (m, m) + (1,) * (mu.ndim - 1))
    c = xp.sum(pi * mu[:, None], 0)  # (M_j, …)
    mix = pi * mu[:, None] / c[None]  # μ_{i|j}: (M_i, M_j, …)
    x0 = xp.sum(mix[..., None] * state.mean[:, None], 0)  # (M_j, …, n)
    dx = state.mean[:, None] - x0[None]
    p0 = xp.sum(mix[..., None, None] * (state.cov[:, None] + dx[..., :, None] * dx[..., None, :]), 0)
    sigmas = xp.stack([params.process_sigma if kind == "quiet" else params.maneuver_sigma for kind, _ in models])
    turning = np.array([1.0 if turns else 0.0 for _, turns in models], np.float32)
    per_model = params._replace(
        process_sigma=xp.reshape(sigmas, (m,) + (1,) * (x0.ndim - 2) + (1, 1)),
        turning=xp.reshape(turning, (m,) + (1,) * (x0.ndim - 2)),
    )
    mixed = TrackState(x0, p0, state.lost + xp.zeros_like(c))  # per model: a fixed shape through the sub-steps
    out, nis, used, loglik = _period(
        mixed, z, valid, command, t_s, anchors, per_model, sequential, footprint, xp, loop, gate_width
    )
    w = c * xp.exp(loglik - xp.max(loglik, 0))
    probs = w / xp.sum(w, 0)
    lost = xp.min(out.lost, 0)
    return TrackState(out.mean, out.cov, lost, probs), xp.sum(c * nis, 0), xp.max(used, 0)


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
    loop=python_loop,
    gate_width: float = 0.0,
) -> tuple[TrackState, TrackStep]:
    """One control period: propagate with the step's commanded (v, ω) ``command`` (…, 2) over
    ``t_s`` s and update with its ranges ``z`` (…, N), ``valid`` (…, N) False where a range was
    dropped. ``sequential`` (structure): anchor k ranged at (k + 1)/N of the period; ``resets``
    (structure): whether the restart rule runs at all (``reset_after`` > 0); ``footprint``: the
    robot's body for the shadow model (``None``: no body model); ``loop``: how the sequential
    sub-steps run (``jax.lax.fori_loop`` under JAX); ``gate_width`` (structure): the gate as a soft
    weight (:attr:`Tracker.gate_width`; 0: the hard gate). An IMM state (``probs`` set) runs the IMM;
    its report is the combined estimate and the prior-weighted NIS. A range no radio reports
    (NaN, ±inf, negative, beyond :data:`~jaxuwb.estimation.bounds.MAX_RANGE`) is skipped as a dropped
    one, whatever ``valid`` says, and the filter does not restart from a reading that holds one."""
    usable = bounds.usable(z, xp)
    z, valid = xp.where(usable, z, 0.0), valid & usable
    imm = state.probs is not None
    before = state.lost
    if imm:
        state, nis, used = _imm_period(
            state, z, valid, command, t_s, anchors, params, sequential, footprint, xp, loop, gate_width
        )
    else:
        state, nis, used, _ = _period(
            state, z, valid, command, t_s, anchors, params, sequential, footprint, xp, loop, gate_width
        )
    mean, cov = combine(state, xp)
    if not resets:
        return state, TrackStep(mean, cov, nis, used, xp.zeros_like(nis) > 0)
    order, n_off, turn = layout(state.mean.shape[-1], anchors.shape[0])
    models = state.probs.shape[0] if imm else 1
    fresh = begin(z, anchors, params, order=order, models=models, turn=turn, offsets=n_off > 0, xp=xp)
    far = fix_distance(mean, cov, *((fresh.mean[0], fresh.cov[0]) if imm else (fresh.mean, fresh.cov)), xp)
    far = (params.fix_gate > 0) & (far > params.fix_gate) & xp.all(valid, -1)  # a full reading's fix only
    lost = xp.where(far, before + 1.0, state.lost)
    reset = (params.reset_after > 0) & (lost >= params.reset_after) & xp.all(usable, -1)

    def pick(new, old):  # the fresh start where the filter resets (entries of a model axis too)
        flag = reset[None] if imm else reset
        return xp.where(xp.reshape(flag, flag.shape + (1,) * (new.ndim - flag.ndim)), new, old)

    state = TrackState(
        pick(fresh.mean, state.mean),
        pick(fresh.cov, state.cov),
        xp.where(reset, 0.0, lost),
        pick(fresh.probs, state.probs) if imm else None,
    )
    mean, cov = combine(state, xp)
    return state, TrackStep(mean, cov, nis, used, reset)
