"""SBX SAC (SB3's API with jitted flax updates) in the race.

SBX takes its actor and critic classes as policy arguments; :func:`asymmetric_classes` wraps
SBX's own ``SquashedGaussianActor`` and ``VectorCritic`` so the actor reads only the 30 ranges
and the critics only the privileged state. ``train_freq``/``gradient_steps`` above 1 let SBX run
its updates as one jitted scan (its fast path).
"""

from __future__ import annotations

import numpy as np

from benchmarks.peers.sb3 import start, stopper
from benchmarks.peers.scoring import FinishLine, Trace, brax_layout

#: the sweep's candidates (docs/benchmarks.md); ``every``: train_freq = gradient_steps
SETTINGS = {
    "2x64": dict(hidden=(64, 64), learning_rate=1e-3, batch_size=256, every=1),
    "2x64-every8": dict(hidden=(64, 64), learning_rate=1e-3, batch_size=256, every=8),
    "2x256": dict(hidden=(256, 256), learning_rate=1e-3, batch_size=256, every=1),
    "3x256-paper": dict(hidden=(256, 256, 256), learning_rate=3e-4, batch_size=256, every=1),
}


def asymmetric_classes(actor_size: int):
    """(actor class, critic class) for SBX's ``SACPolicy``: its own modules behind a slice."""
    import flax.linen as nn
    import jax.numpy as jnp
    from sbx.common.policies import SquashedGaussianActor, VectorCritic

    class RangesActor(nn.Module):
        net_arch: tuple
        action_dim: int
        log_std_min: float = -20
        log_std_max: float = 2
        activation_fn: object = nn.relu

        def get_std(self):
            return jnp.array(0.0)

        @nn.compact
        def __call__(self, x):
            inner = SquashedGaussianActor(
                self.net_arch, self.action_dim, self.log_std_min, self.log_std_max, self.activation_fn, name="inner"
            )
            return inner(x[..., :actor_size])

    class PrivilegedCritic(nn.Module):
        net_arch: tuple
        use_layer_norm: bool = False
        dropout_rate: float | None = None
        n_critics: int = 2
        activation_fn: object = nn.relu
        output_dim: int = 1

        @nn.compact
        def __call__(self, obs, action):
            inner = VectorCritic(
                self.net_arch,
                self.use_layer_norm,
                self.dropout_rate,
                self.n_critics,
                self.activation_fn,
                self.output_dim,
                name="inner",
            )
            return inner(obs[..., actor_size:], action)

    return RangesActor, PrivilegedCritic


def actor_params(params: dict, n_hidden: int) -> dict:
    """SBX's actor parameters (``Dense_0`` … hidden, then the mean and log-std heads) in jaxuwb's layout."""
    p = params["params"]["inner"]

    def kb(name):
        return np.asarray(p[name]["kernel"]), np.asarray(p[name]["bias"])

    hidden = [kb(f"Dense_{i}") for i in range(n_hidden)]
    return brax_layout(hidden, (kb(f"Dense_{n_hidden}"), kb(f"Dense_{n_hidden + 1}")))


def run(settings: dict, line: FinishLine, seed: int, max_seconds: float) -> Trace:
    from sbx import SAC

    clock, env, shared = start("SBX", SETTINGS, settings, line, seed)
    actor_class, critic_class = asymmetric_classes(env.env.config.actor_observation_size)
    n_hidden = len(settings["hidden"])
    model = SAC(
        "MlpPolicy",
        env,
        train_freq=settings["every"],
        gradient_steps=settings["every"],
        policy_kwargs=dict(
            net_arch=list(settings["hidden"]), actor_class=actor_class, vector_critic_class=critic_class
        ),
        **shared,
    )
    stop = stopper(clock, line, max_seconds, lambda m: actor_params(m.policy.actor_state.params, n_hidden))
    model.learn(total_timesteps=10**9, callback=stop)
    return clock.finish()
