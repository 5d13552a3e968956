"""Filter consistency (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking
and Navigation*, §5.4): the normalised estimation error squared (NEES) and innovation squared
(NIS), averaged over Monte-Carlo runs, against their two-sided χ² acceptance bounds.

For N runs of a consistent filter with an n-dimensional error, N·ε̄_k ~ χ²(N·n) at every step k,
so ε̄_k lies in [χ²_{N·n}(α/2)/N, χ²_{N·n}(1 − α/2)/N] with probability 1 − α.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


def chi2_quantile(p: float, dof: float) -> float:
    """The ``p`` quantile of χ²(``dof``) by the Wilson–Hilferty cube-root normal approximation
    (relative error < 1e-3 for dof ≥ 50, the Monte-Carlo sizes used here)."""
    if not 0 < p < 1 or dof <= 0:
        raise ValueError(f"need 0 < p < 1 and dof > 0, got p={p}, dof={dof}")
    z = math.sqrt(2.0) * _erfinv(2.0 * p - 1.0)
    c = 2.0 / (9.0 * dof)
    return dof * (1.0 - c + z * math.sqrt(c)) ** 3


def _erfinv(y: float) -> float:
    """erf⁻¹ by Newton steps on math.erf (exact to double precision for |y| < 1)."""
    x = 0.0
    for _ in range(60):
        x -= (math.erf(x) - y) / (2.0 / math.sqrt(math.pi) * math.exp(-x * x))
    return x


def bounds(n_runs: int, dof: int, alpha: float = 0.05) -> tuple[float, float]:
    """The two-sided 1 − ``alpha`` acceptance interval of a run-averaged NEES or NIS of ``dof``."""
    nd = n_runs * dof
    return chi2_quantile(alpha / 2, nd) / n_runs, chi2_quantile(1 - alpha / 2, nd) / n_runs


def nees(error: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """εᵀP⁻¹ε for errors (…, n) and covariances (…, n, n)."""
    e = np.asarray(error, np.float64)
    return np.einsum("...i,...ij,...j", e, np.linalg.inv(np.asarray(cov, np.float64)), e)


class Consistency(NamedTuple):
    """A run-averaged statistic over time: its mean over the steps, the fraction of steps inside
    the 95 % bounds, and the bounds (for ``n_runs`` runs of ``dof``)."""

    mean: float
    inside: float
    low: float
    high: float


def check(per_run_step: np.ndarray, dof: int, skip: int = 0) -> Consistency:
    """``per_run_step`` (N runs, T steps) of NEES or NIS (dof ``dof``), averaged over runs at each
    step (from step ``skip`` on, past the start-up transient) and held to :func:`bounds`."""
    x = np.asarray(per_run_step, np.float64)[:, skip:]
    avg = x.mean(0)
    lo, hi = bounds(x.shape[0], dof)
    return Consistency(float(avg.mean()), float(np.mean((avg >= lo) & (avg <= hi))), lo, hi)
