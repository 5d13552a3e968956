"""Brax SAC's learner for one seed as pure functions of its state: :class:`Learner`.

``brax.training.agents.sac.train`` (brax 0.14.2) builds its networks, losses, gradient updates,
replay queue, acting and evaluation inside one Python function and keeps the learner's state in
its loop. :class:`Learner` builds the same pieces with Brax's own constructors and composes them
in the order ``sac.train`` does, with the same random keys, as functions of one seed's state —
so that :mod:`jaxuwb.learning.seeds` can ``vmap`` them over seeds. The pmapped axis of
``sac.train`` is one device per seed here, so its cross-device means (``pmean`` over one device)
are left out, which changes no number.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.envs.wrappers.training import EvalWrapper  # noqa: E402
from brax.training import acting, gradients, replay_buffers  # noqa: E402
from brax.training import types as brax_types  # noqa: E402
from brax.training.acme import running_statistics, specs  # noqa: E402
from brax.training.agents.sac import losses as sac_losses  # noqa: E402
from brax.training.agents.sac import networks as sac_networks  # noqa: E402
from brax.training.agents.sac import train as sac  # noqa: E402

from jaxuwb.learning.env import UWBEnv, wrap_for_training  # noqa: E402
from jaxuwb.learning.presets import TrainConfig  # noqa: E402

#: the key of the env state's ``info`` that carries correlated exploration noise
EXPLORE = "exploration_noise"


@dataclasses.dataclass(frozen=True)
class Learner:
    """Brax SAC's pieces for one config, as ``sac.train`` builds them (one device)."""

    config: TrainConfig

    def __post_init__(self):
        c = self.config
        env = wrap_for_training(UWBEnv(c.env), episode_length=c.env.episode_steps, action_repeat=1)
        eval_env = EvalWrapper(wrap_for_training(UWBEnv(c.env), episode_length=c.env.episode_steps, action_repeat=1))
        net = c.network_factory()(
            observation_size=env.observation_size,
            action_size=env.action_size,
            preprocess_observations_fn=lambda x, y: x,
        )
        obs, act = jnp.zeros((env.observation_size,)), jnp.zeros((env.action_size,))
        dummy = brax_types.Transition(
            observation=obs,
            action=act,
            reward=0.0,
            discount=0.0,
            next_observation=obs,
            extras={"state_extras": {"truncation": 0.0}, "policy_extras": {}},
        )
        buffer = replay_buffers.UniformSamplingQueue(
            max_replay_size=c.max_replay_size,
            dummy_data_sample=dummy,
            sample_batch_size=c.batch_size * c.grad_updates_per_step,
        )
        alpha_loss, critic_loss, actor_loss = sac_losses.make_losses(
            sac_network=net, reward_scaling=c.reward_scaling, discounting=c.discounting, action_size=env.action_size
        )
        # the optimisers Brax SAC builds, from its own optax (jaxuwb uses flax and optax only through brax)
        adam = sac.optax.adam
        alpha_opt, policy_opt, q_opt = (
            adam(learning_rate=3e-4),
            adam(learning_rate=c.learning_rate),
            adam(learning_rate=c.learning_rate),
        )
        parts = dict(
            env=env,
            eval_env=eval_env,
            net=net,
            make_policy=sac_networks.make_inference_fn(net),
            buffer=buffer,
            opts=(alpha_opt, policy_opt, q_opt),
            alpha_update=gradients.gradient_update_fn(alpha_loss, alpha_opt, pmap_axis_name=None),
            critic_update=gradients.gradient_update_fn(critic_loss, q_opt, pmap_axis_name=None),
            actor_update=gradients.gradient_update_fn(actor_loss, policy_opt, pmap_axis_name=None),
        )
        for k, v in parts.items():
            object.__setattr__(self, k, v)

    # --- one seed's functions, as in brax/training/agents/sac/train.py -------------------------

    def init(self, seed_key: jax.Array):
        """``sac.train``'s set-up for ``PRNGKey(seed)``: learner, envs, queue and the loop's keys."""
        rng, _ = jax.random.split(seed_key)  # the second key would seed a domain randomisation
        global_key, local_key = jax.random.split(rng)
        local_key = jax.random.fold_in(local_key, 0)  # Brax folds in the process index; a seed is one process's
        key_policy, key_q = jax.random.split(global_key)
        alpha_opt, policy_opt, q_opt = self.opts
        log_alpha = jnp.asarray(0.0, dtype=jnp.float32)
        policy_params = self.net.policy_network.init(key_policy)
        q_params = self.net.q_network.init(key_q)
        ts = sac.TrainingState(
            policy_optimizer_state=policy_opt.init(policy_params),
            policy_params=policy_params,
            q_optimizer_state=q_opt.init(q_params),
            q_params=q_params,
            target_q_params=q_params,
            gradient_steps=brax_types.UInt64(hi=0, lo=0),
            env_steps=brax_types.UInt64(hi=0, lo=0),
            alpha_optimizer_state=alpha_opt.init(log_alpha),
            alpha_params=log_alpha,
            normalizer_params=running_statistics.init_state(
                specs.Array((self.env.observation_size,), jnp.dtype("float32"))
            ),
        )
        local_key, rb_key, env_key, eval_key = jax.random.split(local_key, 4)
        env_state = self.env.reset(jax.random.split(env_key, self.config.num_envs))
        if self.config.exploration_correlation:
            env_state = env_state.replace(
                info={  # stationary from the start: ε_0 standard normal, off the loop's keys
                    **env_state.info,
                    EXPLORE: jax.random.normal(
                        jax.random.fold_in(env_key, 1), (self.config.num_envs, self.env.action_size)
                    ),
                }
            )
        buffer_state = self.buffer.init(jax.random.split(rb_key, 1)[0])
        prefill_key, local_key = jax.random.split(local_key)
        return ts, env_state, buffer_state, jax.random.split(prefill_key, 1)[0], local_key, eval_key

    def _sgd_step(self, carry, transitions):
        ts, key = carry
        tau = self.config.tau
        key, key_alpha, key_critic, key_actor = jax.random.split(key, 4)
        alpha_loss, alpha_params, alpha_opt_state = self.alpha_update(
            ts.alpha_params,
            ts.policy_params,
            ts.normalizer_params,
            transitions,
            key_alpha,
            optimizer_state=ts.alpha_optimizer_state,
        )
        alpha = jnp.exp(ts.alpha_params)
        critic_loss, q_params, q_opt_state = self.critic_update(
            ts.q_params,
            ts.policy_params,
            ts.normalizer_params,
            ts.target_q_params,
            alpha,
            transitions,
            key_critic,
            optimizer_state=ts.q_optimizer_state,
        )
        actor_loss, policy_params, policy_opt_state = self.actor_update(
            ts.policy_params,
            ts.normalizer_params,
            ts.q_params,
            alpha,
            transitions,
            key_actor,
            optimizer_state=ts.policy_optimizer_state,
        )
        target = jax.tree_util.tree_map(lambda x, y: x * (1 - tau) + y * tau, ts.target_q_params, q_params)
        metrics = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "alpha_loss": alpha_loss,
            "alpha": jnp.exp(alpha_params),
        }
        ts = sac.TrainingState(
            policy_optimizer_state=policy_opt_state,
            policy_params=policy_params,
            q_optimizer_state=q_opt_state,
            q_params=q_params,
            target_q_params=target,
            gradient_steps=ts.gradient_steps + 1,
            env_steps=ts.env_steps,
            alpha_optimizer_state=alpha_opt_state,
            alpha_params=alpha_params,
            normalizer_params=ts.normalizer_params,
        )
        return (ts, key), metrics

    def _experience(self, ts, env_state, buffer_state, key):
        beta = self.config.exploration_correlation
        if beta == 0:
            policy = self.make_policy((ts.normalizer_params, ts.policy_params))
        else:  # correlated exploration: the noise carried per env in the state's info
            noise = beta * env_state.info[EXPLORE] + np.sqrt(1.0 - beta**2) * jax.random.normal(
                key, env_state.info[EXPLORE].shape
            )
            policy = self._correlated_policy(ts, noise)
        env_state, transitions = acting.actor_step(self.env, env_state, policy, key, extra_fields=("truncation",))
        if beta != 0:
            env_state = env_state.replace(info={**env_state.info, EXPLORE: noise})
        normalizer = running_statistics.update(ts.normalizer_params, transitions.observation, pmap_axis_name=None)
        buffer_state = self.buffer.insert(buffer_state, transitions)
        ts = ts.replace(normalizer_params=normalizer, env_steps=ts.env_steps + self.config.num_envs)
        return ts, env_state, buffer_state

    def _correlated_policy(self, ts, noise: jax.Array):
        """The acting policy with the given standard-normal ``noise`` (num_envs, A) in place of
        fresh draws: tanh(loc + scale·noise), Brax's tanh-normal with its own loc and scale."""
        dist = self.net.parametric_action_distribution

        def policy(obs, key):
            del key
            logits = self.net.policy_network.apply(ts.normalizer_params, ts.policy_params, obs)
            d = dist.create_dist(logits)
            return dist.postprocess(d.loc + d.scale * noise), {}

        return policy

    def prefill(self, ts, env_state, buffer_state, key):
        """Fill the queue with ``min_replay_size`` transitions of the initial policy."""

        def f(carry, _):
            ts, es, bs, k = carry
            k, new_key = jax.random.split(k)
            ts, es, bs = self._experience(ts, es, bs, k)
            return (ts, es, bs, new_key), ()

        n = -(-self.config.min_replay_size // self.config.num_envs)
        return jax.lax.scan(f, (ts, env_state, buffer_state, key), (), length=n)[0][:3]

    def epoch(self, ts, env_state, buffer_state, local_key, steps: int):
        """One training epoch (``steps`` env batches, each followed by its gradient updates)."""
        epoch_key, local_key = jax.random.split(local_key)
        g = self.config.grad_updates_per_step

        def training_step(ts, es, bs, key):
            experience_key, training_key = jax.random.split(key)
            ts, es, bs = self._experience(ts, es, bs, experience_key)
            bs, transitions = self.buffer.sample(bs)
            transitions = jax.tree_util.tree_map(lambda x: jnp.reshape(x, (g, -1) + x.shape[1:]), transitions)
            (ts, _), metrics = jax.lax.scan(self._sgd_step, (ts, training_key), transitions)
            metrics["buffer_current_size"] = self.buffer.size(bs)
            return ts, es, bs, metrics

        def f(carry, _):
            ts, es, bs, k = carry
            k, new_key = jax.random.split(k)
            ts, es, bs, metrics = training_step(ts, es, bs, k)
            return (ts, es, bs, new_key), metrics

        key = jax.random.split(epoch_key, 1)[0]
        (ts, env_state, buffer_state, _), metrics = jax.lax.scan(
            f, (ts, env_state, buffer_state, key), (), length=steps
        )
        return ts, env_state, buffer_state, local_key, jax.tree_util.tree_map(jnp.mean, metrics)

    def evaluate(self, normalizer, policy_params, eval_key):
        """Brax's ``Evaluator.run_evaluation`` for one seed: its next key and the eval metrics."""
        eval_key, unroll_key = jax.random.split(eval_key)
        c = self.config
        first = self.eval_env.reset(jax.random.split(unroll_key, c.num_eval_envs))
        policy = self.make_policy((normalizer, policy_params), deterministic=True)
        final, _ = acting.generate_unroll(self.eval_env, first, policy, unroll_key, unroll_length=c.env.episode_steps)
        return eval_key, final.info["eval_metrics"]


def eval_metrics(m, seconds: float, steps_per_unroll: int, training: dict) -> dict:
    """One seed's evaluation metrics as Brax's ``Evaluator`` reports them (numpy ``m``)."""
    lengths = np.maximum(m.episode_steps, 1.0).astype(float)
    out = {}
    for fn, suffix in ((np.mean, ""), (np.std, "_std")):
        for name, value in m.episode_metrics.items():
            out[f"eval/episode_{name}{suffix}"] = fn(value / lengths if name.endswith("per_step") else value)
    out["eval/avg_episode_length"] = np.mean(m.episode_steps)
    out["eval/std_episode_length"] = np.std(m.episode_steps)
    out["eval/epoch_eval_time"] = seconds
    out["eval/sps"] = steps_per_unroll / max(seconds, 1e-9)
    return {**training, **out}
