"""Training speed: jaxuwb (Brax SAC on device) vs Stable-Baselines3 SAC (the source method's stack).

    pip install -e ".[bench]"   # stable-baselines3, gymnasium, torch (CPU build)
    python -m benchmarks.train_vs_sb3 [--threshold 270] [--seeds 0,1,2,3,4] [--max-minutes 20]

Both train on the same environment (``UWBEnv``, default ``EnvConfig``): jaxuwb with its
default preset's hyperparameters on the paper reward (in runs of ``--jaxuwb-steps`` env steps);
SB3 with the paper's settings (3×256 ReLU, Adam 3e-4, γ 0.99, batch 256,
one update per env step) on ``UWBEnv`` exposed as a gymnasium env (one env, jitted step).
Both use the same asymmetric actor-critic: SB3's policy is given slicing feature
extractors, so its actor reads only the 30 ranges and its critics only the privileged
(x_t, y_t, θ) — as the source method did. Both are scored the same way — mean
deterministic-policy return over fresh random episodes — and the script prints the
wall-clock each needed to reach ``--threshold`` (compile included) for every seed, and the
ratio of the medians. Both are evaluated every ``--eval-every`` (1000) env steps; SB3's
evaluation time is not counted, jaxuwb's (Brax's in-loop evaluations) is.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import multiprocessing
import time

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.learning.env import UWBEnv
from jaxuwb.learning.training import TrainConfig, train


class UWBGymEnv(gym.Env):
    """``UWBEnv`` as a single gymnasium env (numpy in and out), episodes of ``episode_steps``."""

    metadata: dict = {"render_modes": []}

    def __init__(self, env: UWBEnv | None = None, seed: int = 0):
        self.env = env or UWBEnv()
        n = self.env.observation_size
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (n,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._reset = jax.jit(self.env.reset)
        self._step = jax.jit(self.env.step)
        self._key = jax.random.PRNGKey(seed)
        self._state = None
        self._t = 0

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._key = jax.random.PRNGKey(seed)
        self._key, k = jax.random.split(self._key)
        self._state = self._reset(k)
        self._t = 0
        return np.asarray(self._state.obs), {}

    def step(self, action):
        self._state = self._step(self._state, jnp.asarray(action, jnp.float32))
        self._t += 1
        terminated = bool(self._state.done)
        truncated = self._t >= self.env.config.episode_steps
        return np.asarray(self._state.obs), float(self._state.reward), terminated, truncated, {}


def asymmetric_sac_policy(actor_size: int):
    """An SB3 ``SACPolicy`` whose actor sees ``obs[:, :actor_size]`` and critics ``obs[:, actor_size:]``."""
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.sac.policies import SACPolicy

    class Slice(BaseFeaturesExtractor):
        def __init__(self, observation_space, lo: int, hi: int):
            super().__init__(observation_space, hi - lo)
            self.lo, self.hi = lo, hi

        def forward(self, obs):
            return obs[:, self.lo : self.hi]

    class AsymmetricSACPolicy(SACPolicy):
        def make_actor(self, features_extractor=None):
            return super().make_actor(Slice(self.observation_space, 0, actor_size))

        def make_critic(self, features_extractor=None):
            return super().make_critic(Slice(self.observation_space, actor_size, self.observation_space.shape[0]))

    return AsymmetricSACPolicy


def sb3_time_to_threshold(threshold: float, max_seconds: float, eval_every: int, n_eval: int, seed: int):
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    env, eval_env = UWBGymEnv(seed=seed), UWBGymEnv(seed=seed + 1000)
    t0 = time.perf_counter()
    log: list[tuple[int, float, float]] = []
    eval_seconds = [0.0]  # SB3's evaluation time is not counted against it

    def evaluate(model) -> float:
        t_eval = time.perf_counter()
        total = 0.0
        for _ in range(n_eval):
            obs, _ = eval_env.reset()
            done = False
            while not done:
                a, _ = model.predict(obs, deterministic=True)
                obs, r, term, trunc, _ = eval_env.step(a)
                total += r
                done = term or trunc
        eval_seconds[0] += time.perf_counter() - t_eval
        return total / n_eval

    class Stop(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % eval_every:
                return True
            ret = evaluate(self.model)
            log.append((self.num_timesteps, time.perf_counter() - t0 - eval_seconds[0], ret))
            print(f"  SB3  step {self.num_timesteps:>8,}  {log[-1][1]:7.1f} s  eval return {ret:7.1f}", flush=True)
            return ret < threshold and time.perf_counter() - t0 < max_seconds

    policy_cls = asymmetric_sac_policy(env.env.config.actor_observation_size)
    model = SAC(
        policy_cls,
        env,
        learning_rate=3e-4,
        gamma=0.99,
        batch_size=256,
        buffer_size=1_000_000,
        learning_starts=1000,
        policy_kwargs=dict(net_arch=[256, 256, 256], share_features_extractor=False),
        seed=seed,
        verbose=0,
    )
    assert model.actor.features_extractor.hi == env.env.config.actor_observation_size  # the split is in place
    model.learn(total_timesteps=10**9, callback=Stop())
    hit = [(s, t) for s, t, r in log if r >= threshold]
    return (hit[0] if hit else None), log, time.perf_counter() - t0 - eval_seconds[0]


def jaxuwb_time_to_threshold(threshold: float, seed: int, steps: int, eval_every: int):
    # the default preset's hyperparameters on the paper reward (the default EnvConfig SB3 trains on);
    # only the run length and the evaluation interval differ
    cfg = dataclasses.replace(
        TrainConfig.preset("default", reward="paper"), num_timesteps=steps, num_evals=steps // eval_every, seed=seed
    )
    log: list[tuple[int, float, float]] = []

    def progress(step, seconds, m):
        log.append((step, seconds, m["eval/episode_reward"]))
        print(f"  jaxuwb step {step:>8,}  {seconds:7.1f} s  eval return {m['eval/episode_reward']:7.1f}", flush=True)

    res = train(cfg, progress)
    hit = [(s, t) for s, t, r in log if r >= threshold]
    return (hit[0] if hit else None), log, res.seconds


def _fresh_process(fn, *args):
    """``fn(*args)`` in a new (spawned) Python process."""
    with concurrent.futures.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threshold", type=float, default=270.0, help="eval episode return to reach (max ≈ 300)")
    ap.add_argument("--max-minutes", type=float, default=20.0, help="cap on SB3's wall-clock per seed")
    ap.add_argument("--eval-every", type=int, default=1000, help="env steps between evaluations (SB3's not timed)")
    ap.add_argument("--eval-episodes", type=int, default=10, help="SB3 evaluation episodes (jaxuwb: 128 in one batch)")
    ap.add_argument("--jaxuwb-steps", type=int, default=40_000, help="length of each jaxuwb run (env steps)")
    ap.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated seeds; each method runs once per seed")
    args = ap.parse_args(argv)
    import torch

    seeds = [int(s) for s in args.seeds.split(",")]
    print(
        f"threshold: eval return {args.threshold}; torch {torch.__version__} with {torch.get_num_threads()} threads; "
        f"jax {jax.__version__}; seeds {seeds}"
    )
    rows = []
    for seed in seeds:
        # every run in a fresh interpreter: nothing compiled or cached by an earlier run helps it
        print(f"seed {seed}: jaxuwb (Brax SAC, default preset)", flush=True)
        ours, _, ours_total = _fresh_process(
            jaxuwb_time_to_threshold, args.threshold, seed, args.jaxuwb_steps, args.eval_every
        )
        print(f"seed {seed}: Stable-Baselines3 SAC (paper settings)", flush=True)
        theirs, _, theirs_total = _fresh_process(
            sb3_time_to_threshold, args.threshold, 60 * args.max_minutes, args.eval_every, args.eval_episodes, seed
        )
        rows.append((seed, ours, ours_total, theirs, theirs_total))

    def cell(hit, total):
        return f"{hit[0]:>9,} {hit[1]:>8.1f}" if hit else f"{'—':>9} {'> ' + format(total, '.0f'):>8}"

    print(f"\n{'seed':>4}  {'jaxuwb steps':>12} {'s':>8}  {'SB3 steps':>9} {'s':>8}  {'ratio':>6}")
    ratios = []
    for seed, ours, ours_total, theirs, theirs_total in rows:
        ratio = (theirs[1] if theirs else theirs_total) / ours[1] if ours else float("nan")
        ratios.append(ratio)
        mark = "" if theirs else "  (SB3 did not reach it: a lower bound)"
        print(f"{seed:>4}  {cell(ours, ours_total):>21}  {cell(theirs, theirs_total):>18}  {ratio:>5.1f}×{mark}")
    t_ours = [r[1][1] for r in rows if r[1]]
    t_theirs = [r[3][1] if r[3] else r[4] for r in rows]
    if len(t_ours) == len(rows):
        print(
            f"median wall-clock to {args.threshold:g}: jaxuwb {np.median(t_ours):.1f} s, SB3 "
            f"{np.median(t_theirs):.1f} s "
            f"→ jaxuwb is {np.median(t_theirs) / np.median(t_ours):.1f}× faster (per-seed ratios "
            f"{', '.join(f'{r:.1f}' for r in ratios)})"
        )
    else:
        print("jaxuwb did not reach the threshold in every run")
    return {"rows": rows, "ratios": ratios}


if __name__ == "__main__":
    main()
