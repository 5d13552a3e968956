"""Study: a residual on the weave, trained by APG through the smooth step and the onboard filter.

    PYTHONPATH=. python studies/residual_apg.py --out DIR [--horizon 64] [--steps 1000000]
        [--scale 0.5] [--reward error|filter] [--lr 1e-3] [--seed 0] [--actor-sees ranges|filter]

The AnchorBot's command is GEO-IS-tracking's (the weave: GEO with its turn gain tuned for the
filter) plus ``scale`` × a policy's output, clipped to [−1, 1]. The policy's last layer starts at
zero, so training starts on the weave exactly (residual RL: Silver et al. 2018, Johannink et al.
2019). Brax's ``apg.train`` runs as ``jaxuwb.learning.apg`` runs it, on the ``robust`` preset's env
(randomised ranging and TagBot motion), with the gradient through the weave's own law too.
``--reward error`` scores what the evaluation scores: −10·(‖p̂ − p‖ + 10·σ((d_m − ‖p‖)/1 cm)), the
onboard filter's error (m) plus a soft collision penalty, the floor's objective
(``jaxuwb.assessment.trajopt``); ``filter`` is the env's own ``filter`` reward. It then scores the
residual and the weave on the same 200 realizations of line, circle and square at 85 cm under
realistic ranging, filtered MLE, and writes ``DIR/results.csv`` and ``DIR/results.md``.

A study, not a shipped method: the residual needs the weave's law beside it on the robot, which the
deployment paths do not carry (docs/learning.md, "A residual on the weave").
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import jax
import jax.numpy as jnp

from jaxuwb import fileio, tables
from jaxuwb.assessment import evaluation
from jaxuwb.control import geometric, methods
from jaxuwb.estimation.tracking import onboard
from jaxuwb.learning import apg
from jaxuwb.learning.apg import APGConfig
from jaxuwb.learning.env import UWBEnv
from jaxuwb.learning.networks import make_apg_networks
from jaxuwb.sim import dynamics
from jaxuwb.sim.reward import safe_norm, sigmoid
from jaxuwb.sim.scenarios import scenario

MOTIONS = ("line", "circle", "square")
BASE = "GEO-IS-tracking"


class Guided(UWBEnv):
    """The env whose action is the weave's command plus ``scale`` × the agent's, with the
    ``error`` reward where asked."""

    def __init__(self, config, guide: geometric.GeoConfig, scale: float, error_reward: bool):
        super().__init__(config)
        self.law, self.numbers = geometric._law(config, guide.smooth, False), geometric.numbers(guide)
        self.scale, self.error_reward = scale, error_reward

    def step(self, state, action):
        obs = dynamics.actor_observation(state.pipeline_state, self.config)
        out = super().step(state, jnp.clip(self.law(self.numbers, obs) + self.scale * action, -1.0, 1.0))
        if not self.error_reward:
            return out
        es = out.pipeline_state
        err = safe_norm(onboard.estimate(es.track)[0] - es.tag)
        hit = sigmoid((self.config.d_m - safe_norm(es.tag)) / 0.01)
        return out.replace(reward=-10.0 * (err + 10.0 * hit))


def zero_last_layer(factory):
    """``factory``'s networks with the policy's last layer initialised to zero: the residual starts at 0."""

    def make(*args, **kwargs):
        nets = factory(*args, **kwargs)
        init0 = nets.policy_network.init

        def init(key):
            p = init0(key)
            last = sorted(p["params"])[-1]
            p["params"][last] = jax.tree.map(jnp.zeros_like, p["params"][last])
            return p

        policy = nets.policy_network.__class__(init=init, apply=nets.policy_network.apply)
        return nets.__class__(policy_network=policy, parametric_action_distribution=nets.parametric_action_distribution)

    return make


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(prog="python studies/residual_apg.py", description=__doc__)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--horizon", type=int, default=64)
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--scale", type=float, default=0.5)
    ap.add_argument("--reward", choices=("error", "filter"), default="error")
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--actor-sees", choices=("ranges", "filter"), default="ranges")
    ap.add_argument("--realizations", type=int, default=200)
    ap.add_argument(
        "--guide", choices=("tracking", "weave"), default="tracking", help="the GEO variant under the residual"
    )
    ap.add_argument("--hold", type=float, default=None, help="the guide's hold target x (m; default: its own)")
    ap.add_argument("--envs", type=int, default=64, help="APG's envs per update (at most 128)")
    args = ap.parse_args(argv)
    cfg = APGConfig.preset(
        "robust",
        reward="filter",
        horizon_length=args.horizon,
        learning_rate=args.lr,
        num_timesteps=args.steps,
        num_evals=6,
        seed=args.seed,
        num_envs=args.envs,
    )
    cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, actor_sees=args.actor_sees))
    guide = geometric.default_params(cfg.env, args.guide)
    if args.hold is not None:
        guide = dataclasses.replace(guide, target=(args.hold, 0.0))

    def make_env(config):
        return Guided(config, guide, args.scale, args.reward == "error")

    def progress(step, seconds, metrics):
        print(f"{seconds:6.0f} s, step {step}: return {metrics['eval/episode_reward']:.2f}", flush=True)

    result = apg.train(cfg, progress, make_env=make_env, networks=zero_last_layer)
    returns = [m["eval/episode_reward"] for _, _, m in result.history]
    trained, (norm, policy) = result.seconds, result.params
    nets = zero_last_layer(
        lambda *a, **k: make_apg_networks(
            *a, actor_size=cfg.env.actor_observation_size, policy_hidden=cfg.policy_hidden, var_scale=cfg.var_scale
        )
    )(cfg.env.observation_size, 2)
    ref = evaluation.controller(BASE, "realistic")
    sees = dict(onboard_filter=True, actor_sees="filter") if args.actor_sees == "filter" else {}
    law, numbers = geometric._law(ref.env, guide.smooth, False), geometric.numbers(guide)

    def act(p, obs):
        return jnp.clip(
            law(numbers, obs) + args.scale * jnp.tanh(nets.policy_network.apply(norm, p, obs)[..., :2]), -1.0, 1.0
        )

    residual = methods.Controller("residual", dataclasses.replace(ref.env, **sees), act, policy)
    rows = []
    under = (
        []
        if guide == geometric.default_params(ref.env, "tracking")
        else [("guide alone", geometric.controller(ref.env, guide))]
    )
    for name, ctrl in (("residual", residual), *under, (BASE, ref)):
        r = evaluation.rollout_cells(ctrl, [scenario(m, 0.85) for m in MOTIONS], args.realizations, estimator="ekf")
        for i, row in enumerate(evaluation.cell_rows(r, [dict(method=name, scenario=m) for m in MOTIONS])):
            hold, spread = evaluation.holding(r.tag[i], ctrl.env.t_s)
            rows.append({**row, "hold_m": hold, "bearing_sd_deg": spread})
    with fileio.claim_dir(args.out):
        cols = ("method", "scenario", "mu_cm", "collision_fraction", "hold_m", "bearing_sd_deg")
        fileio.write_text(args.out / "results.csv", fileio.csv_text(rows, cols, ".4f"))
        md = [
            f"Residual on {BASE}: {vars(args)}; trained in {trained:.0f} s; training-env evaluation return "
            f"{returns[0]:.2f} at the start (the guide alone), {returns[-1]:.2f} at the end",
            "",
        ]
        head = ["method", "motion", "filtered MLE (cm)", "collisions", "hold (m)", "bearing spread (°)"]
        md += tables.markdown(
            head,
            [
                [r["method"], r["scenario"], f"{r['mu_cm']:.2f}", f"{r['collision_fraction']:.4f}"]
                + [f"{r['hold_m']:.2f}", f"{r['bearing_sd_deg']:.1f}"]
                for r in rows
            ],
            "llrrrr",
        )
        fileio.write_text(args.out / "results.md", "\n".join(md) + "\n")
        print("\n".join(md))
    return args.out


if __name__ == "__main__":
    main()
