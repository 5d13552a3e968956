"""A parameter sweep: one compiled program with the numbers traced, against a program per value.

    python -m benchmarks.sweep [--values 8] [--realizations 256] [--seconds 30]

The sweep: AUL-IS on the 85 cm ``line`` under the paper's model with σ from 2 to 16 cm,
``--realizations`` noisy realizations per value. Both columns run the same rollout code
(``jaxuwb.assessment.rollouts._rollout``'s function) on the same keys, and each starts from nothing
compiled, so compile time counts:

- **jaxuwb** — the numbers as a traced ``EnvParams`` pytree: every σ batched into one call of
  one program (``evaluation.rollout_batch(..., env_params=params.stack(...))``).
- **baseline** — what the code did before the numbers became a pytree, and what a config
  hashed into ``jit``'s static arguments does: each σ's numbers closed over as constants, so
  every value compiles a program of its own (once: the second pass reuses them), 256
  realizations per call.

Prints the wall-clock of each (compile included) and of a second, warm pass, and checks that the
two agree (the same per-value MLE to float32 rounding).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.assessment import evaluation, rollouts
from jaxuwb.sensing.noise import RangeNoise
from jaxuwb.sim import params
from jaxuwb.sim.scenarios import scenario


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--values", type=int, default=8, help="σ values in the sweep (default: %(default)s)")
    ap.add_argument("--realizations", type=int, default=256, help="realizations per value (default: %(default)s)")
    ap.add_argument("--seconds", type=float, default=30.0, help="episode length, s (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.values < 1 or args.realizations < 1 or not 0 < args.seconds <= 300:
        ap.error("--values and --realizations must be >= 1, --seconds in (0, 300]")

    ctrl = evaluation.controller("AUL-IS")
    sigmas = np.linspace(0.02, 0.16, args.values)
    configs = [dataclasses.replace(ctrl.env, noise=RangeNoise(sigma=float(s))) for s in sigmas]
    r = args.realizations
    keys = jax.random.split(jax.random.PRNGKey(0), r)
    one = jax.tree.map(lambda x: jnp.repeat(x[None], r, axis=0), scenario("line", 0.85, args.seconds))
    steps = evaluation.steps_for(args.seconds, ctrl.env.t_s)
    skeleton = ctrl.env.skeleton(with_motion=False)
    rollout = rollouts._rollout.__wrapped__  # the function both columns run

    def ours():
        batch = params.stack([c.params() for c in configs], repeat=r)
        motions = jax.tree.map(lambda x: jnp.tile(x, (len(configs),) + (1,) * (x.ndim - 1)), one)
        out = evaluation.rollout_batch(ctrl, motions, jnp.tile(keys, (len(configs), 1)), args.seconds, env_params=batch)
        return np.asarray(out.error).reshape(len(configs), r, -1).mean(axis=(1, 2))

    # the baseline's programs, one per value: each σ's numbers closed over as constants (compiled at
    # the first call and cached, as jit caches a static config)
    def constant_program(p):
        return jax.jit(
            lambda m, k: rollout(
                ctrl.params, p, m, k, env=skeleton, act=ctrl.act, steps=steps, batched=False
            ).error.mean()
        )

    programs = [constant_program(c.params()) for c in configs]

    def baseline():
        return np.asarray([float(program(one, keys)) for program in programs])

    timings = {}
    for name, fn in (("jaxuwb: one program, numbers traced", ours), ("baseline: a program per value", baseline)):
        jax.clear_caches()
        t = time.perf_counter()
        result = fn()
        cold = time.perf_counter() - t
        t = time.perf_counter()
        fn()
        warm = time.perf_counter() - t
        timings[name] = (cold, warm, result)
    (a_cold, a_warm, a), (b_cold, b_warm, b) = timings.values()
    gap = float(np.max(np.abs(a - b)) * 100)
    print(
        f"jax {jax.__version__}, {len(jax.devices())} {jax.devices()[0].platform} device(s); {args.values} σ values × "
        f"{r} realizations × {steps} steps"
    )
    print(f"{'method':<40}{'first pass (compile incl.)':>28}{'second pass':>14}")
    for name, (cold, warm, _) in timings.items():
        print(f"{name:<40}{cold:>26.1f} s{warm:>12.2f} s")
    print(
        f"jaxuwb is {b_cold / a_cold:.1f}× faster on the first pass (the baseline compiles {args.values} programs), "
        f"{b_warm / a_warm:.1f}× on the second; the two agree to {gap:.4f} cm of MLE per value"
    )
    print("MLE (cm) by σ (cm): " + ", ".join(f"{100 * s:.0f}: {100 * m:.1f}" for s, m in zip(sigmas, a)))
    return {"ours": (a_cold, a_warm), "baseline": (b_cold, b_warm), "gap_cm": gap}


if __name__ == "__main__":
    main()
