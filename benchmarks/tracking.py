"""Tracking-filter throughput: jaxuwb's JAX filter vs a vectorised numpy filter vs a filterpy loop
(and dynamax, in its own process, where it is installed), on the same tracks, one process.

    python -m benchmarks.tracking [--tracks 4096] [--filterpy-tracks 32]

The tracks: ``--tracks`` realizations of AUL-IS on the 85 cm ``square`` under the paper's ranging
model (301 readings each, the robot moving). Every filter runs the same constant-velocity EKF
with the same tuning, transition, noise and start (jaxuwb's is ``jaxuwb.estimation.tracking``,
written once over an array namespace: the numpy baseline runs that code with numpy, vectorised
over tracks, looping over time; filterpy's ``ExtendedKalmanFilter`` loops over tracks and time).
Prints filter steps per second (one step = one track's predict + 3-range update), the ratios, and
the cost of a step against one NLLS solve on the same batch — jaxuwb's filter's, and the floor's:
the same EKF written bare in JAX (``bare_filter``, none of the filter's options). filterpy runs ``--filterpy-tracks``
tracks (its rate does not depend on the count); dynamax's ``extended_kalman_filter`` needs
``tfp-nightly`` (the ``[dynamax]`` extra) and changes jax's default matmul precision on import, so
it runs in a separate interpreter (``--dynamax-python``; default this one, if it has dynamax).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxuwb as ju
from benchmarks.timing import best_time
from jaxuwb.assessment import evaluation
from jaxuwb.estimation import estimators, tracking
from jaxuwb.estimation.tracking import runner
from jaxuwb.sim.scenarios import scenario

#: the constant-velocity EKF every library here implements (the shipped tuning's quiet model, alone)
CONFIG = tracking.Tracker(motion="cv", process_sigma=tracking.TUNED["paper"].process_sigma)


def make_tracks(n: int, seed: int = 0):
    r = evaluation.rollout(evaluation.controller("AUL-IS"), scenario("square", 0.85), n, seed)
    return np.asarray(r.ranges, np.float64), np.asarray(r.command, np.float64), np.asarray(r.tag)


def numpy_filter(z: np.ndarray, cmd: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """The filter in numpy, vectorised over tracks, one time step at a time."""
    p = tracking.TrackerParams(*(float(v) for v in CONFIG.params()))
    state = tracking.initial(z[:, 0], anchors, p, 1, np)
    valid = np.ones((z.shape[0], z.shape[2]), bool)
    means = [state.mean]
    for k in range(1, z.shape[1]):
        state, out = tracking.step(state, z[:, k], valid, cmd[:, k], 0.1, anchors, p, sequential=False, resets=False)
        means.append(out.mean)
    return np.stack(means, 1)


@jax.jit
def bare_filter(z: jax.Array, cmd: jax.Array, anchors: jax.Array, m0: jax.Array, p0: jax.Array) -> jax.Array:
    """The floor: the same constant-velocity EKF written bare in JAX — no gate, restart, body
    model, likelihood or covariance output — as one ``lax.scan``; only the positions come out.
    What any EKF of this arithmetic costs on this backend, to set the cost target against."""
    p = CONFIG.params()
    q, r2, dt = p.process_sigma**2, p.range_sigma**2, 0.1
    qm = q * jnp.asarray(np.kron([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]], np.eye(2)), jnp.float32)
    mv = lambda m, v: (m * v[..., None, :]).sum(-1)  # noqa: E731
    mm = lambda a, b: (a[..., :, :, None] * b[..., None, :, :]).sum(-2)  # noqa: E731

    def body(carry, inputs):
        mean, cov = carry
        zk, (v, w) = inputs[0], (inputs[1][:, 0], inputs[1][:, 1])
        c, s = jnp.cos(w * dt), jnp.sin(w * dt)
        r = jnp.stack([jnp.stack([c, s], -1), jnp.stack([-s, c], -1)], -2)
        f = jnp.concatenate([jnp.concatenate([r, r * dt], -1), jnp.concatenate([jnp.zeros_like(r), r], -1)], -2)
        mean = mv(f, mean) - jnp.concatenate([r[..., 0] * (v * dt)[:, None], jnp.zeros_like(r[..., 0])], -1)
        cov = mm(mm(f, cov), jnp.swapaxes(f, -1, -2)) + qm
        prior = mean
        diff = mean[:, None, :2] - anchors
        dist = jnp.sqrt((diff**2).sum(-1))
        h = jnp.concatenate([diff / dist[..., None], jnp.zeros_like(diff)], -1)
        y = zk - dist
        for i in range(anchors.shape[0]):
            hi = h[:, i]
            yi = y[:, i] - (hi * (mean - prior)).sum(-1)
            pi = mv(cov, hi)
            si = (hi * pi).sum(-1) + r2
            ki = pi / si[:, None]
            mean = mean + ki * yi[:, None]
            kp = ki[:, :, None] * pi[:, None, :]
            cov = cov - kp - jnp.swapaxes(kp, -1, -2) + si[:, None, None] * ki[:, :, None] * ki[:, None, :]
        return (mean, cov), mean[:, :2]

    _, out = jax.lax.scan(body, (m0, p0), (jnp.swapaxes(z, 0, 1)[1:], jnp.swapaxes(cmd, 0, 1)[1:]))
    return jnp.concatenate([m0[None, :, :2], out]).swapaxes(0, 1)


def filterpy_filter(z: np.ndarray, cmd: np.ndarray, anchors: np.ndarray) -> np.ndarray:
    """filterpy's ExtendedKalmanFilter, one track after another."""
    from filterpy.kalman import ExtendedKalmanFilter

    p = tracking.TrackerParams(*(float(v) for v in CONFIG.params()))
    out = np.empty(z.shape[:2] + (4,))

    def hx(x):
        return np.linalg.norm(x[:2, 0] - anchors, axis=-1).reshape(-1, 1)

    def jac(x):
        diff = x[:2, 0] - anchors
        return np.concatenate([diff / np.linalg.norm(diff, axis=-1, keepdims=True), np.zeros_like(diff)], -1)

    for i in range(z.shape[0]):
        mean0, cov0 = tracking.fix(z[i, 0], anchors, p, 1, np)
        f = ExtendedKalmanFilter(dim_x=4, dim_z=len(anchors))
        f.x, f.P, f.R, f.B = mean0.reshape(4, 1), cov0, np.eye(len(anchors)) * p.range_sigma**2, np.eye(4)
        out[i, 0] = mean0
        for k in range(1, z.shape[1]):
            v, w = cmd[i, k]
            d = np.array([v * 0.1, 0.0])
            f.F, b = tracking.transition(d, w * 0.1, 0.1, 1, np)
            f.Q = tracking.process_noise(f.F @ f.x[:, 0] + b, d, w * 0.1, 0.1, p, np)
            f.predict(u=b.reshape(4, 1))
            f.update(z[i, k].reshape(-1, 1), jac, hx)
            out[i, k] = f.x[:, 0]
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tracks", type=int, default=4096, help="tracks (default: %(default)s)")
    ap.add_argument("--filterpy-tracks", type=int, default=32, help="tracks for filterpy (default: %(default)s)")
    ap.add_argument(
        "--dynamax-python",
        type=Path,
        default=Path(sys.executable) if importlib.util.find_spec("dynamax") else None,
        help="a python with dynamax 1.0.3 (the [dynamax] extra; default: this one, if it has dynamax)",
    )
    args = ap.parse_args(argv)
    if not 1 <= args.filterpy_tracks <= args.tracks:
        ap.error("--filterpy-tracks must be in [1, --tracks]")
    anchors = np.asarray(ju.anchors.IS, np.float64)
    z, cmd, tag = make_tracks(args.tracks)
    steps = z.shape[0] * (z.shape[1] - 1)
    track = estimators.Track(
        jnp.asarray(z, jnp.float32),
        jnp.ones(z.shape, bool),
        jnp.asarray(cmd, jnp.float32),
        jnp.full(z.shape[0], 0.1, jnp.float32),
    )
    t_compile = time.perf_counter()
    jax.block_until_ready(runner.run(track, anchors, CONFIG).mean)
    t_compile = time.perf_counter() - t_compile
    t_jax = best_time(lambda: runner.run(track, anchors, CONFIG).mean)
    z32 = jnp.asarray(z, jnp.float32)
    t_nlls = best_time(lambda: ju.nlls(z32, anchors).position, warmup=True)
    p64 = tracking.TrackerParams(*(float(v) for v in CONFIG.params()))
    m0, p0 = (jnp.asarray(x, jnp.float32) for x in tracking.fix(z[:, 0], anchors, p64, 1, np))
    bare_args = (z32, jnp.asarray(cmd, jnp.float32), jnp.asarray(anchors, jnp.float32), m0, p0)
    t_bare = best_time(bare_filter, *bare_args, warmup=True)
    bare_mle = 100 * float(np.linalg.norm(np.asarray(bare_filter(*bare_args)) - tag, axis=-1).mean())
    t_np = best_time(lambda: numpy_filter(z, cmd, anchors), repeats=1)
    m = args.filterpy_tracks
    t_fp = best_time(lambda: filterpy_filter(z[:m], cmd[:m], anchors), repeats=1)
    mle = 100 * float(
        np.linalg.norm(np.asarray(runner.run(track, anchors, CONFIG).mean[..., :2]) - tag, axis=-1).mean()
    )
    res = dict(
        tracks=args.tracks,
        steps_per_track=z.shape[1] - 1,
        jax_steps_per_s=steps / t_jax,
        numpy_steps_per_s=steps / t_np,
        filterpy_steps_per_s=m * (z.shape[1] - 1) / t_fp,
        jax_compile_s=t_compile,
        filter_step_over_nlls_solve=t_jax / t_nlls * z.shape[1] / (z.shape[1] - 1),
        bare_filter_step_over_nlls_solve=t_bare / t_nlls * z.shape[1] / (z.shape[1] - 1),
        bare_filter_mle_cm=bare_mle,
        mle_cm=mle,
    )
    if args.dynamax_python is not None:
        res["dynamax_steps_per_s"] = dynamax_rate(args.dynamax_python, z, cmd)
    print(f"tracking filter, {args.tracks} tracks × {z.shape[1] - 1} steps (AUL-IS, square, 85 cm; MLE {mle:.2f} cm)")
    print(f"  jaxuwb (JAX, jit, one lax.scan) {res['jax_steps_per_s']:14,.0f} steps/s   (compile {t_compile:.1f} s)")
    print(f"  numpy, vectorised over tracks   {res['numpy_steps_per_s']:14,.0f} steps/s   jaxuwb ×{t_np / t_jax:.1f}")
    print(
        f"  filterpy EKF loop ({m} tracks)   {res['filterpy_steps_per_s']:14,.0f} steps/s   "
        f"jaxuwb ×{res['jax_steps_per_s'] / res['filterpy_steps_per_s']:.0f}"
    )
    if "dynamax_steps_per_s" in res:
        d = res["dynamax_steps_per_s"]
        print(f"  dynamax extended_kalman_filter  {d:14,.0f} steps/s   jaxuwb ×{res['jax_steps_per_s'] / d:.1f}")
    else:
        print("  dynamax: not run (give --dynamax-python, a venv with dynamax 1.0.3: docs/benchmarks.md)")
    print(f"  one filter step costs {res['filter_step_over_nlls_solve']:.2f}× one NLLS solve on the same batch")
    print(
        f"  the floor, the same EKF written bare (positions out, no options): "
        f"{res['bare_filter_step_over_nlls_solve']:.2f}× one NLLS solve (MLE {bare_mle:.2f} cm)"
    )
    print(json.dumps(res))
    return res


DYNAMAX = """
import json, sys, time
import numpy as np
import jax, jax.numpy as jnp
from dynamax.nonlinear_gaussian_ssm import ParamsNLGSSM, extended_kalman_filter
data = np.load(sys.argv[1])
z, cmd, a = data["z"], data["cmd"], data["anchors"]
q, r2, m0, p0 = float(data["q"]), float(data["r2"]), data["m0"], data["p0"]
dt = 0.1
qm = q * np.kron([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]], np.eye(2)).astype(np.float32)

def dynamics(x, u):
    c, s = jnp.cos(u[1] * dt), jnp.sin(u[1] * dt)
    r = jnp.array([[c, s], [-s, c]])
    p = r @ (x[:2] + dt * x[2:] - jnp.array([u[0] * dt, 0.0]))
    return jnp.concatenate([p, r @ x[2:]])

def emission(x, u):
    return jnp.linalg.norm(x[:2] - a, axis=-1)

def one(z_i, u_i, m_i, p_i):
    params = ParamsNLGSSM(m_i, p_i, dynamics, qm, emission, r2 * jnp.eye(a.shape[0]))
    return extended_kalman_filter(params, z_i, inputs=u_i).filtered_means

run = jax.jit(jax.vmap(one))
args = (jnp.asarray(z), jnp.asarray(cmd), jnp.asarray(m0), jnp.asarray(p0))
jax.block_until_ready(run(*args))
best = float("inf")
for _ in range(3):
    t0 = time.perf_counter()
    jax.block_until_ready(run(*args))
    best = min(best, time.perf_counter() - t0)
print(json.dumps({"steps_per_s": z.shape[0] * (z.shape[1] - 1) / best}))
"""


def dynamax_rate(python: Path, z: np.ndarray, cmd: np.ndarray) -> float:
    """dynamax's extended_kalman_filter (vmapped over tracks) in its own interpreter: steps/s."""
    import tempfile

    anchors = np.asarray(ju.anchors.IS, np.float32)
    p = tracking.TrackerParams(*(float(v) for v in CONFIG.params()))
    m0, p0 = tracking.fix(z[:, 0], anchors.astype(np.float64), p, 1, np)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tracks.npz"
        # dynamax: the input at t + 1 drives the step from t to t + 1, and the first emission is at t = 0
        np.savez(
            path,
            z=z[:, :].astype(np.float32),
            cmd=cmd.astype(np.float32),
            anchors=anchors,
            q=p.process_sigma**2,
            r2=p.range_sigma**2,
            m0=m0.astype(np.float32),
            p0=p0.astype(np.float32),
        )
        out = subprocess.run(
            [str(python), "-c", DYNAMAX, str(path)], capture_output=True, text=True, timeout=1200, check=False
        )
    if out.returncode != 0:
        raise RuntimeError(f"dynamax run failed: {out.stderr[-2000:]}")
    return float(json.loads(out.stdout.strip().splitlines()[-1])["steps_per_s"])


if __name__ == "__main__":
    main(sys.argv[1:])
