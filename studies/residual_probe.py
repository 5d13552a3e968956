"""A research probe, not library code: a policy that learns a residual on GEO-IS-tracking's weave.

The action the robot executes is clip(GEO-tracking(observation) + scale · a, −1, 1), with a the
SAC policy's output: the policy starts from the weave (a = 0 is the weave) and may only move
away from it if the reward pays. It reuses ``python -m experiments.train`` unchanged and patches
the training env's step (and, per variant, the reward and the ranging model), so nothing here is
part of the library or its checkpoints: a checkpoint trained here holds the residual network
only, and ``evaluate`` rebuilds the sum. Results: docs/tracking.md ("Started on the weave").

    PYTHONPATH=. python studies/residual_probe.py train A --seeds 0 1 2 --out /tmp/residual-A
    PYTHONPATH=. python studies/residual_probe.py evaluate A /tmp/residual-A
    PYTHONPATH=. python studies/residual_probe.py returns A /tmp/residual-A
    PYTHONPATH=. python studies/residual_probe.py discounted H /tmp/residual-H
"""

from __future__ import annotations

import dataclasses
import functools
import glob
import sys

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.wrappers.training import EvalWrapper
from brax.training import acting
from brax.training.agents.sac import losses as sac_losses

from jaxuwb import evaluation
from jaxuwb.commands import train
from jaxuwb.control import geometric, methods, policy
from jaxuwb.estimation.tracking import onboard
from jaxuwb.learning import learner, presets
from jaxuwb.learning.env import UWBEnv, wrap_for_training
from jaxuwb.learning.training import TrainConfig
from jaxuwb.sensing.noise import RealisticNoise
from jaxuwb.sim import dynamics
from jaxuwb.sim.config import FILTER_ERROR_SCALE, EnvConfig
from jaxuwb.sim.reward import effort, score
from jaxuwb.sim.scenarios import scenario


@dataclasses.dataclass(frozen=True)
class Variant:
    """scale: the residual's authority (normalised action units); residual_effort: the effort
    penalty k_u·r_u scores the residual a, not the whole command; any_bearing: the filter's score
    is paid wherever the tag is (the library pays it only with the tag in front, ±45°);
    realistic: train under the fixed realistic ranging model instead of the robust preset's
    randomised one; start_on_weave: the actor starts with a = 0 and a small spread (its last
    layer's kernel zero, the tanh normal's scale ≈ 0.05) instead of Brax's random initial actor;
    critic_first: for this many gradient steps only the critics learn (the actor and α are held),
    so that the actor first follows a critic of the weave (``--seeds`` runs only, whose trainer is
    :class:`jaxuwb.learning.learner.Learner`); alpha: hold SAC's entropy temperature α at this value
    from the start instead of Brax's α = 1 that its target entropy then tunes (``--seeds`` runs only);
    critic_offsets: the critics also see the onboard filter's offset-state errors (estimate − the
    episode's true offsets, m) and their standard deviations, what the weave calibrates;
    bc: a behaviour-cloning term bc · mean ‖tanh(μ)‖² added to the actor's loss, μ the policy's
    mean: its deterministic residual held towards 0, the weave (TD3+BC's anchor, Fujimoto & Gu 2021)."""

    scale: float = 0.5
    residual_effort: bool = False
    any_bearing: bool = False
    realistic: bool = False
    start_on_weave: bool = False
    critic_first: int = 0
    alpha: float | None = None
    critic_offsets: bool = False
    bc: float = 0.0


VARIANTS = {
    "A": Variant(),
    "B": Variant(scale=0.25),
    "C": Variant(residual_effort=True, any_bearing=True),
    "D": Variant(residual_effort=True, any_bearing=True, realistic=True),
    "E": Variant(scale=0.25, residual_effort=True, any_bearing=True),
    "F": Variant(scale=0.25, residual_effort=True, any_bearing=True, start_on_weave=True),
    "G": Variant(scale=0.25, residual_effort=True, any_bearing=True, start_on_weave=True, critic_first=20_000),
    "H": Variant(scale=0.25, residual_effort=True, any_bearing=True, start_on_weave=True, alpha=0.01),
    "J": Variant(
        scale=0.25, residual_effort=True, any_bearing=True, start_on_weave=True, critic_first=20_000, alpha=0.01
    ),
    "K": Variant(scale=0.25, residual_effort=True, any_bearing=True, start_on_weave=True, critic_offsets=True),
    "L": Variant(scale=0.25, residual_effort=True, any_bearing=True, start_on_weave=True, bc=16.0),
    "M": Variant(scale=0.25, residual_effort=True, any_bearing=True, start_on_weave=True, bc=4.0),
}
#: the pre-softplus scale the actor starts with under ``start_on_weave``: softplus(−3) ≈ 0.05
START_SCALE = -3.0
#: the weave's turn gain: GEO-IS-tracking's under realistic ranging (geometric.TUNED_TURN_GAIN)
GAIN = 10.0


def weave(env):
    """GEO-IS-tracking's control law on ``env``'s actor observation (normalised action)."""

    return geometric.make_act(env, geometric.GeoConfig((geometric.TUNED_TARGET_X, 0.0), k_w=GAIN, smooth=env.history))


def patch(v: Variant) -> None:
    """Make the training env execute the weave plus the residual, with ``v``'s reward and ranging."""

    plain = UWBEnv.step

    def step(self, state, action):
        residual = jnp.clip(jnp.nan_to_num(action), -1.0, 1.0)
        base = weave(self.config)(None, dynamics.actor_observation(state.pipeline_state, self.config))
        executed = jnp.clip(base + v.scale * residual, -1.0, 1.0)
        new = plain(self, state, executed)
        if not (v.residual_effort or v.any_bearing):
            return new
        p, hit = self.params, new.metrics["collision"] > 0
        cost = effort(residual if v.residual_effort else executed)
        if v.any_bearing:
            r_f = score(new.metrics["filter_error"] / FILTER_ERROR_SCALE, p.reward_power)
            return new.replace(reward=jnp.where(hit, -p.k_c, r_f - p.k_u * cost))
        fix = p.k_u * (effort(executed) - cost)  # the library's reward, its effort term on the residual
        return new.replace(reward=jnp.where(hit, new.reward, new.reward + fix))

    UWBEnv.step = step
    if v.critic_offsets:
        observe, size = dynamics.observe, EnvConfig.observation_size

        def observe_offsets(state, config):
            mean, cov = onboard.belief(state.track)
            n = state.offsets.shape[0]
            assert mean.shape[0] == 4 + n, "the onboard filter must carry one offset state per anchor"
            error = jnp.clip(mean[-n:] - state.offsets, -1.0, 1.0)
            sd = jnp.minimum(jnp.sqrt(jnp.maximum(jnp.diagonal(cov)[-n:], 0.0)), 1.0)
            return jnp.concatenate([observe(state, config), error, sd])

        dynamics.observe = observe_offsets
        EnvConfig.observation_size = property(lambda self: size.fget(self) + 2 * self.n_anchors)
    if v.realistic:
        presets.RandomizedNoise = RealisticNoise
    if v.start_on_weave:
        make = presets.make_networks

        def make_networks(*args, **kwargs):
            nets = make(*args, **kwargs)
            init = nets.policy_network.init

            def start(key):
                params = init(key)
                layers = params["params"]
                last = sorted(layers, key=lambda k: int(k.split("_")[-1]))[-1]
                kernel, bias = layers[last]["kernel"], layers[last]["bias"]
                bias = jnp.concatenate([jnp.zeros(2), jnp.full((bias.shape[0] - 2,), START_SCALE)]).astype(bias.dtype)
                layers = {**layers, last: {"kernel": jnp.zeros_like(kernel), "bias": bias}}
                return {**params, "params": layers}

            return dataclasses.replace(nets, policy_network=dataclasses.replace(nets.policy_network, init=start))

        presets.make_networks = make_networks
    if v.critic_first:
        sgd = learner.Learner._sgd_step

        def critic_first(self, carry, transitions):
            (ts, key), metrics = sgd(self, carry, transitions)
            old = carry[0]
            held = old.gradient_steps.lo < v.critic_first

            def hold(a, b):
                return jax.tree_util.tree_map(lambda x, y: jnp.where(held, x, y), a, b)

            ts = ts.replace(
                policy_params=hold(old.policy_params, ts.policy_params),
                policy_optimizer_state=hold(old.policy_optimizer_state, ts.policy_optimizer_state),
                alpha_params=hold(old.alpha_params, ts.alpha_params),
                alpha_optimizer_state=hold(old.alpha_optimizer_state, ts.alpha_optimizer_state),
            )
            return (ts, key), metrics

        learner.Learner._sgd_step = critic_first
    if v.bc:
        make_losses = sac_losses.make_losses

        def make_losses_bc(sac_network, reward_scaling, discounting, action_size):
            alpha_loss, critic_loss, actor_loss = make_losses(sac_network, reward_scaling, discounting, action_size)

            def actor_loss_bc(policy_params, normalizer_params, q_params, alpha, transitions, key):
                loss = actor_loss(policy_params, normalizer_params, q_params, alpha, transitions, key)
                mu = sac_network.policy_network.apply(normalizer_params, policy_params, transitions.observation)
                return loss + v.bc * jnp.mean(jnp.sum(jnp.tanh(mu[..., :action_size]) ** 2, axis=-1))

            return alpha_loss, critic_loss, actor_loss_bc

        sac_losses.make_losses = make_losses_bc
    if v.alpha is not None:
        log_alpha = jnp.log(jnp.float32(v.alpha))
        init, sgd_alpha = learner.Learner.init, learner.Learner._sgd_step

        def init_fixed(self, seed_key):
            ts, *rest = init(self, seed_key)
            return (ts.replace(alpha_params=log_alpha), *rest)

        def sgd_fixed(self, carry, transitions):
            (ts, key), metrics = sgd_alpha(self, carry, transitions)
            return (ts.replace(alpha_params=log_alpha), key), metrics

        learner.Learner.init, learner.Learner._sgd_step = init_fixed, sgd_fixed


def evaluate(v: Variant, out: str, n_realizations: int = 200) -> None:
    """Filtered MLE (cm), collision fraction and mean hold distance on the 85 cm line, circle and
    square, for each seed's residual policy in ``out`` beside GEO-IS, GEO-IS-tracking and AUL-IS."""

    def residual(path, noise):
        c = evaluation.controller(path, noise)
        base = weave(c.env)

        def act(params, obs, *_):
            return jnp.clip(base(None, obs) + v.scale * c.act(params, obs), -1.0, 1.0)

        return methods.Controller("residual", c.env, act, c.params)

    for noise in ("realistic", "paper"):
        ctrls = {m: evaluation.controller(m, noise) for m in ("GEO-IS", "GEO-IS-tracking", "AUL-IS")}
        for path in sorted(glob.glob(f"{out}/s*/policy.npz")):
            ctrls[f"residual {path.split('/')[-2]}"] = residual(path, noise)
        for name, c in ctrls.items():
            cells = []
            for s in ("line", "circle", "square"):
                r = evaluation.rollout(c, scenario(s, 0.85), n_realizations, estimator="ekf")
                d = float(np.linalg.norm(np.asarray(r.tag), axis=-1)[:, 50:].mean())
                cells.append(f"{100 * float(np.mean(r.error)):6.2f} ({float(np.mean(r.collision)):.4f}, {d:.2f} m)")
            print(f"{noise:9s} {name:16s} " + "  ".join(cells), flush=True)


def _unrolls(v: Variant, out: str, n_episodes: int):
    """Under ``v``'s reward, on the same ``n_episodes`` training episodes: (name, the unroll's final
    state, its rewards (steps, episodes), the training config) for the weave alone (a = 0) and for
    each seed's deterministic residual policy in ``out``."""
    patch(v)
    c = TrainConfig.preset("robust", reward="filter")
    env = EvalWrapper(wrap_for_training(UWBEnv(c.env), episode_length=c.env.episode_steps, action_repeat=1))
    n_actor = c.env.actor_observation_size
    key = jax.random.PRNGKey(123)
    acts = [("the weave alone (a = 0)", lambda o: jnp.zeros(o.shape[:-1] + (2,)))] + [
        (f"residual {path.split('/')[-2]}", functools.partial(policy.Policy.apply, policy.load(path).params))
        for path in sorted(glob.glob(f"{out}/s*/policy.npz"))
    ]
    for name, act in acts:
        first = env.reset(jax.random.split(key, n_episodes))
        final, data = acting.generate_unroll(
            env, first, lambda obs, _, act=act: (act(obs[..., :n_actor]), {}), key, unroll_length=c.env.episode_steps
        )
        yield name, final, np.asarray(data.reward), c


def returns(v: Variant, out: str, n_episodes: int = 512) -> None:
    """The training env's mean episode return (the reward SAC maximises, ``v``'s) of the weave
    alone (a = 0) and of each seed's deterministic residual policy in ``out``, on the same episodes."""
    for name, final, _, _ in _unrolls(v, out, n_episodes):
        print(f"{name}: {float(final.info['eval_metrics'].episode_metrics['reward'].mean()):.1f}", flush=True)


def discounted(v: Variant, out: str, n_episodes: int = 256) -> None:
    """Whether the weave's payoff comes too late for SAC's discount: under ``v``'s reward, the
    weave's and each seed's mean reward per step in four windows of the episode, and the return
    discounted from every tenth step (to the episode's end), at three discounts."""
    for name, _, r, c in _unrolls(v, out, n_episodes):
        n = r.shape[0]
        windows = [r[int(a / c.env.t_s) : int(b / c.env.t_s)].mean() for a, b in ((0, 5), (5, 10), (10, 20), (20, 30))]
        ret = []
        for gamma in (0.95, 0.99, 0.997):
            w = gamma ** np.arange(n)
            ret.append(np.mean([(r[t:] * w[: n - t, None]).sum(0).mean() for t in range(0, n, 10)]))
        print(
            f"{name:24s} reward per step 0-5 / 5-10 / 10-20 / 20-30 s: "
            + " / ".join(f"{x:.3f}" for x in windows)
            + "   discounted return at 0.95 / 0.99 / 0.997: "
            + " / ".join(f"{x:.1f}" for x in ret),
            flush=True,
        )


if __name__ == "__main__":
    command, name, *rest = sys.argv[1:]
    variant = VARIANTS[name]
    if command == "train":
        patch(variant)
        train.main(["--preset", "robust", "--reward", "filter", "--overwrite", *rest])
    elif command == "evaluate":
        evaluate(variant, rest[0])
    elif command == "returns":
        returns(variant, rest[0])
    elif command == "discounted":
        discounted(variant, rest[0])
    else:
        raise SystemExit(f"unknown command {command!r}; valid: train, evaluate, returns, discounted")
