"""What several test modules share: the repository root, a subprocess runner, and the
independent references (numpy, scipy) the numerics are held to."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

#: the repository root (where ``robots/``, ``experiments/`` and ``docs/`` are)
ROOT = Path(__file__).resolve().parents[1]


def run_python(*args, **kw) -> subprocess.CompletedProcess:
    """``python ARGS`` in a fresh interpreter at the repository root (output captured, 5 min limit)."""
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300, **kw)


def gdop_numpy(p, anchors):
    """Independent reference: sqrt(trace(inv(HᵀH))) with numpy in float64."""
    diff = p[:, None, :] - anchors[None]
    h = diff / np.linalg.norm(diff, axis=-1, keepdims=True)
    return np.sqrt(np.trace(np.linalg.inv(np.einsum("kni,knj->kij", h, h)), axis1=1, axis2=2))


def linear_init_numpy(d, a):
    """Independent float64 linear-LS initial estimate (subtract anchor 0's equation)."""
    lhs = 2.0 * (a[1:] - a[0])
    rhs = (a[1:] ** 2).sum(1) - (a[0] ** 2).sum() + d[:, :1] ** 2 - d[:, 1:] ** 2
    return np.linalg.lstsq(lhs, rhs.T, rcond=None)[0].T


def scipy_nlls(d, a, init):
    out, ok = np.empty_like(init), np.empty(len(d), bool)
    for k in range(len(d)):
        res = least_squares(
            lambda q, dk=d[k]: np.linalg.norm(q - a, axis=-1) - dk, init[k], xtol=1e-12, ftol=1e-12, gtol=1e-12
        )
        out[k], ok[k] = res.x, res.success
    return out, ok


def noisy_problem(a, m, seed, r_range=(0.3, 3.0), sigma=0.05):
    rng = np.random.default_rng(seed)
    r = rng.uniform(*r_range, m)
    th = rng.uniform(-np.pi, np.pi, m)
    p = np.stack([r * np.cos(th), r * np.sin(th)], -1)
    d = np.maximum(np.linalg.norm(p[:, None] - a, axis=-1) + rng.normal(0, sigma, (m, len(a))), 0.0)
    return p, d


def brax_rollout(env, key, n_envs, n_steps):
    """``n_steps`` of uniformly random actions in a wrapped Brax env of ``n_envs``: the final state and
    (obs, reward, done, tag-motion origin) per step."""

    def run(key):
        k_reset, k_act = jax.random.split(key)
        state = env.reset(jax.random.split(k_reset, n_envs))
        actions = jax.random.uniform(k_act, (n_steps, n_envs, 2), minval=-1, maxval=1)

        def body(s, a):
            s = env.step(s, a)
            return s, (s.obs, s.reward, s.done, s.pipeline_state.motion.origin)

        return jax.lax.scan(body, state, actions)

    return jax.jit(run)(key)


#: the fuzz tests' settings
FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: floats a user might pass where a number is expected, including the nasty ones
any_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e40, 1e40),
    st.floats(-5, 5),
    st.sampled_from([0.0, -0.0, 1e-30, 1e30, 1e40, np.float32(0.3), np.int64(2)]),
)

#: anything at all where a number is expected
junk = st.one_of(any_float, st.none(), st.text(max_size=3), st.booleans(), st.just(1 + 2j), st.integers(-10, 10))


def mostly(valid, bad=junk):
    """A fuzz strategy that draws from ``valid`` two times in three and from ``bad`` otherwise, so
    a fuzz test's success path is drawn as often as its error paths."""
    return st.one_of(valid, valid, bad)


def names_one_of(error: Exception, *names: str) -> None:
    """A fuzz test's error check: the message names the argument it is about (not any message)."""
    text = str(error)
    assert text and any(n in text for n in names), f"{text!r} names none of {names}"


def grad_and_central_differences(f, a, h: float = 1e-3):
    """``jax.grad(f)(a)`` and the central finite differences of ``f`` at ``a`` (step ``h``, in
    ``a``'s units), both as numpy arrays of ``a``'s shape: a gradient check's two sides."""
    a = jnp.asarray(a)
    fd = np.zeros(a.shape)
    for idx in np.ndindex(*a.shape):
        e = jnp.zeros(a.shape, a.dtype).at[idx].set(h)
        fd[idx] = (float(f(a + e)) - float(f(a - e))) / (2 * h)
    return np.asarray(jax.grad(f)(a)), fd
