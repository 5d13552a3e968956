"""What a researcher would otherwise use for a Monte-Carlo GDOP: numpy and scipy.

Both implement the same estimator as :mod:`jaxuwb.estimation.nlls` — the linear least-squares
initialisation followed by the same number of damped second-order Gauss–Newton steps —
so the benchmark compares implementations, not algorithms.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares


def linear_init(ranges: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """Linear-LS initial estimate from ranges ``(K, N)`` → ``(K, 2)``."""
    a = np.asarray(anchors, np.float64)
    m = np.linalg.pinv(2.0 * (a[1:] - a[0]))
    rhs = (a[1:] ** 2).sum(1) - (a[0] ** 2).sum() + ranges[:, :1] ** 2 - ranges[:, 1:] ** 2
    return (rhs @ m.T).astype(ranges.dtype)


def numpy_nlls(ranges: np.ndarray, anchors: np.ndarray, iterations: int = 8, damping: float = 1e-4) -> np.ndarray:
    """Vectorized numpy NLLS over ``(K, N)`` ranges → ``(K, 2)`` estimates.

    Written as a careful numpy user would: broadcasting over the K problems, explicit 2×2
    inverse instead of ``np.linalg.solve``, float32 like jaxuwb.
    """
    a = np.asarray(anchors, ranges.dtype)
    p = linear_init(ranges, a)
    for _ in range(iterations):
        diff = p[:, None, :] - a  # (K, N, 2)
        dist = np.sqrt(np.maximum((diff * diff).sum(-1), 1e-12))  # (K, N)
        u = diff / dist[..., None]
        r = dist - ranges
        q = r / dist
        g = (u * r[..., None]).sum(1)  # (K, 2)
        sxx = (u[..., 0] ** 2).sum(1)
        sxy = (u[..., 0] * u[..., 1]).sum(1)
        syy = (u[..., 1] ** 2).sum(1)
        nxx = sxx + (q * u[..., 1] ** 2).sum(1)
        nxy = sxy - (q * u[..., 0] * u[..., 1]).sum(1)
        nyy = syy + (q * u[..., 0] ** 2).sum(1)
        pd = (nxx > 0) & (nxx * nyy - nxy * nxy > 1e-12)
        hxx = np.where(pd, nxx, sxx) + damping
        hxy = np.where(pd, nxy, sxy)
        hyy = np.where(pd, nyy, syy) + damping
        det = hxx * hyy - hxy * hxy
        step = np.stack([hyy * g[:, 0] - hxy * g[:, 1], hxx * g[:, 1] - hxy * g[:, 0]], -1) / det[:, None]
        p = p - step
    return p


def numpy_nlls_components(
    ranges: np.ndarray, anchors: np.ndarray, iterations: int = 8, damping: float = 1e-4
) -> np.ndarray:
    """The same solver hand-scalarised for numpy: one 1-D array per coordinate, no (K, N, 2) temporaries.

    About 7× faster than :func:`numpy_nlls` here: the strongest numpy version we could write.
    """
    a = np.asarray(anchors, ranges.dtype)
    p = linear_init(ranges, a)
    x, y = p[:, 0].copy(), p[:, 1].copy()
    cols = [np.ascontiguousarray(ranges[:, i]) for i in range(len(a))]
    for _ in range(iterations):
        sxx = sxy = syy = gx = gy = hxx = hxy = hyy = 0.0
        for (ax, ay), di in zip(a, cols):
            dx, dy = x - ax, y - ay
            s = np.maximum(dx * dx + dy * dy, 1e-12)
            dist = np.sqrt(s)
            rinv = 1.0 / dist
            ux, uy = dx * rinv, dy * rinv
            r = dist - di
            q = r * rinv
            sxx, sxy, syy = sxx + ux * ux, sxy + ux * uy, syy + uy * uy
            gx, gy = gx + ux * r, gy + uy * r
            hxx, hxy, hyy = hxx + q * uy * uy, hxy - q * ux * uy, hyy + q * ux * ux
        nxx, nxy, nyy = sxx + hxx, sxy + hxy, syy + hyy
        pd = (nxx > 0) & (nxx * nyy - nxy * nxy > 1e-12)
        mxx = np.where(pd, nxx, sxx) + damping
        mxy = np.where(pd, nxy, sxy)
        myy = np.where(pd, nyy, syy) + damping
        det = mxx * myy - mxy * mxy
        x = x - (myy * gx - mxy * gy) / det
        y = y - (mxx * gy - mxy * gx) / det
    return np.stack([x, y], -1)


def numpy_monte_carlo(
    points: np.ndarray,
    anchors: np.ndarray,
    sigma: float,
    n_samples: int,
    solver=numpy_nlls,
    seed: int = 0,
    chunk: int = 65536,
):
    """Monte-Carlo GDOP with numpy: returns ``(gdop, mle, bias)`` per point (chunked over points)."""
    rng = np.random.default_rng(seed)
    a = np.asarray(anchors, np.float32)
    pts = np.asarray(points, np.float32)
    out = np.empty((3, len(pts)), np.float64)
    per = max(1, chunk // n_samples)
    for s in range(0, len(pts), per):
        p = pts[s : s + per]
        true = np.linalg.norm(p[:, None, :] - a, axis=-1)  # (C, N)
        noise = rng.standard_normal((len(p), n_samples, len(a)), dtype=np.float32) * sigma
        d = np.maximum(true[:, None, :] + noise, 0.0).reshape(-1, len(a))
        e = solver(d, a).reshape(len(p), n_samples, 2) - p[:, None, :]
        mean = e.mean(1)
        var = (e * e).sum(-1).mean(1) - (mean * mean).sum(-1)
        out[0, s : s + per] = np.sqrt(np.maximum(var, 0)) / sigma
        out[1, s : s + per] = np.linalg.norm(e, axis=-1).mean(1)
        out[2, s : s + per] = np.linalg.norm(mean, axis=-1)
    return out


def scipy_solve(ranges: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """One ``scipy.optimize.least_squares`` call per range vector (the per-point loop)."""
    a = np.asarray(anchors, np.float64)
    d = np.asarray(ranges, np.float64)
    init = linear_init(d, a)
    out = np.empty_like(init)

    def fun(p, di):
        return np.linalg.norm(p - a, axis=-1) - di

    def jac(p, di):
        diff = p - a
        return diff / np.linalg.norm(diff, axis=-1)[:, None]

    for k in range(len(d)):
        out[k] = least_squares(fun, init[k], jac=jac, args=(d[k],)).x
    return out
