"""Environment throughput: env steps/s for 1, 256 and 4096 vmapped envs under jit + lax.scan.

    python -m benchmarks.env_step [--steps 1000] [--envs 1 256 4096]

Times the training-wrapped env (vmap + episode limit + fresh auto-reset, what SAC steps)
and the bare vmapped ``UWBEnv``, with a pre-drawn action sequence (env only, no policy).
Baseline, on the same env: one env stepped from a Python loop with a jitted ``step`` — the
way a gymnasium wrapper (and so Stable-Baselines3) drives it.

Then the onboard tracking filter's cost: the wrapped env under realistic ranging with
``onboard_filter=True`` against the same env without it, as a ratio of steps/s.
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp

from benchmarks.timing import best_time
from jaxuwb.learning.env import UWBEnv, wrap_for_training
from jaxuwb.sim.config import EnvConfig


def scan_rollout(env, n_envs: int, n_steps: int):
    """A jitted function (key) → final state after ``n_steps`` of a vmapped env."""

    def run(key):
        state = env.reset(jax.random.split(key, n_envs))
        t = jnp.arange(n_steps, dtype=jnp.float32)[:, None, None]
        phase = jnp.arange(n_envs, dtype=jnp.float32)[None, :, None] + jnp.array([0.0, 1.3])
        actions = jnp.sin(0.05 * t + phase)  # (T, B, 2), deterministic, covers [−1, 1]

        def body(s, a):
            s = env.step(s, a)
            return s, s.reward.sum()

        state, rewards = jax.lax.scan(body, state, actions)
        return state.obs.sum() + rewards.sum()

    return jax.jit(run)


def python_loop_rate(env: UWBEnv, n_steps: int) -> float:
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    state = reset(jax.random.PRNGKey(0))
    action = jnp.zeros(2)
    jax.block_until_ready(step(state, action))
    t = time.perf_counter()
    for _ in range(n_steps):
        state = step(state, action)
    jax.block_until_ready(state)
    return n_steps / (time.perf_counter() - t)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=1000, help="scan length")
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 256, 4096])
    ap.add_argument("--loop-steps", type=int, default=2000, help="steps for the Python-loop baseline")
    args = ap.parse_args(argv)

    base = UWBEnv()
    print(
        f"jax {jax.__version__}, {len(jax.devices())} {jax.devices()[0].platform} device(s); {args.steps} steps per "
        "scan"
    )
    loop = python_loop_rate(base, args.loop_steps)
    print(f"baseline: 1 env, jitted step from a Python loop: {loop:,.0f} steps/s\n")
    print(f"{'envs':>6}{'wrapped (SAC) steps/s':>24}{'bare vmapped steps/s':>24}{'wrapped vs loop':>18}")
    out = {"python_loop": loop}
    for n in args.envs:
        wrapped = (
            args.steps
            * n
            / best_time(scan_rollout(wrap_for_training(base), n, args.steps), jax.random.PRNGKey(0), warmup=True)
        )
        bare_env = _BareVmap(base)
        bare = args.steps * n / best_time(scan_rollout(bare_env, n, args.steps), jax.random.PRNGKey(0), warmup=True)
        out[n] = {"wrapped": wrapped, "bare": bare}
        print(f"{n:>6}{wrapped:>24,.0f}{bare:>24,.0f}{wrapped / loop:>17.0f}×")
    print(
        f"\nthe onboard filter, realistic ranging\n{'envs':>6}{'without steps/s':>20}{'with steps/s':>20}{'ratio':>10}"
    )
    plain = UWBEnv(EnvConfig(noise="realistic"))
    tracked = UWBEnv(EnvConfig(noise="realistic", onboard_filter=True))
    for n in args.envs:
        rates = [
            args.steps
            * n
            / best_time(scan_rollout(wrap_for_training(e), n, args.steps), jax.random.PRNGKey(0), warmup=True)
            for e in (plain, tracked)
        ]
        out[n].update(realistic=rates[0], onboard_filter=rates[1])
        print(f"{n:>6}{rates[0]:>20,.0f}{rates[1]:>20,.0f}{rates[1] / rates[0]:>9.2f}×")
    return out


class _BareVmap:
    """The bare env vmapped over a batch of keys, no episode limit or auto-reset."""

    def __init__(self, env):
        self.reset = jax.vmap(env.reset)
        self.step = jax.vmap(env.step)


if __name__ == "__main__":
    main()
