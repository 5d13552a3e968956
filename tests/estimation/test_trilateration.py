"""Tests of ``jaxuwb.estimation.trilateration``: one algorithm, the same answer in numpy and JAX."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb.estimation import trilateration
from jaxuwb.estimation.nlls import solve_components
from tests.helpers import linear_init_numpy, noisy_problem


@pytest.mark.parametrize("name, seed", [("IS", 3), ("RT", 4), ("SQ", 5)])
def test_numpy_and_jax_run_the_same_arithmetic(name, seed):
    a = ju.anchors.LAYOUTS[name]
    _, d = noisy_problem(a, 2000, seed)
    cols = tuple(d[:, i] for i in range(len(a)))
    x64, y64, ok64 = trilateration.solve_components(cols, a, xp=np)  # float64, plain loop
    x32, y32, ok32 = trilateration.solve_components(
        tuple(c.astype(np.float32) for c in cols), a.astype(np.float32), xp=np
    )
    xj, yj, okj = solve_components(tuple(jnp.asarray(c, jnp.float32) for c in cols), jnp.asarray(a, jnp.float32))
    both = ok64 & np.asarray(okj)
    assert both.mean() > 0.99
    assert np.max(np.hypot(x64 - np.asarray(xj), y64 - np.asarray(yj))[both]) < 1e-4
    # numpy in float32 and JAX in float32 differ only by rounding (fused loop, summation order)
    assert np.max(np.hypot(x32 - np.asarray(xj), y32 - np.asarray(yj))[both & ok32]) < 1e-4


def test_linear_start_is_least_squares():
    a = ju.anchors.SQ
    _, d = noisy_problem(a, 50, 9)
    w, c = trilateration.linear_init_weights(a, np)
    np.testing.assert_allclose((d**2) @ w.T + c, linear_init_numpy(d, a), atol=1e-9)
