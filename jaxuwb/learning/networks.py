"""The networks of the Brax trainers: the asymmetric actor-critic (design §9).

The flat observation is [actor part (N·H ranges) | privileged part (x_t, y_t, θ)]. Brax's
trainers take no dict observations here, so each ``network_factory`` splits it inside the
networks: the policy reads only the actor slice, the critics only the privileged slice.
:func:`make_networks` serves ``sac.train`` (Q networks on the privileged slice and the action),
:func:`make_ppo_networks` ``ppo.train`` (a value network on the privileged slice) and
:func:`make_apg_networks` ``apg.train`` (a policy only: its gradient comes through the
simulator). Every policy is the same plain ReLU MLP with a tanh-normal head, the layout
:func:`jaxuwb.control.policy.load` and the numpy and ONNX runtimes read.
"""

from __future__ import annotations

from typing import Any, Callable, Optional

import jax

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.training import networks, types  # noqa: E402
from brax.training.acme import running_statistics  # noqa: E402
from brax.training.agents.apg import networks as apg_networks  # noqa: E402
from brax.training.agents.ppo import networks as ppo_networks  # noqa: E402
from brax.training.agents.sac import networks as sac_networks  # noqa: E402

from jaxuwb.control.policy import lecun_uniform  # noqa: E402


def _lecun_uniform_init(net: networks.FeedForwardNetwork) -> Callable[[jax.Array], Any]:
    """``net.init`` as ONE jitted random draw (:func:`jaxuwb.control.policy.lecun_uniform`): Brax's
    initialisation of its MLPs (LeCun-uniform kernels, zero biases) without flax's per-layer
    key plumbing.

    On XLA:CPU each random draw and key split compiles to a loop of its own; flax's eager
    init of the two Q networks compiled a dozen of them, one draw compiles one. Same tree,
    same distribution (tested).
    """
    shapes = jax.eval_shape(net.init, jax.random.PRNGKey(0))
    jax.eval_shape(lambda k: lecun_uniform(k, shapes), jax.random.PRNGKey(0))  # validates (a plain MLP), runs nothing
    return jax.jit(lambda key: lecun_uniform(key, shapes))


def _sliced(
    net: networks.FeedForwardNetwork, lo: int, hi: Optional[int], with_action: bool
) -> networks.FeedForwardNetwork:
    """``net`` whose ``apply`` sees only ``obs[..., lo:hi]`` (and whose init is one draw)."""
    if with_action:
        apply = lambda proc, params, obs, act: net.apply(proc, params, obs[..., lo:hi], act)  # noqa: E731
    else:
        apply = lambda proc, params, obs: net.apply(proc, params, obs[..., lo:hi])  # noqa: E731
    return networks.FeedForwardNetwork(init=_lecun_uniform_init(net), apply=apply)


def _check(observation_size: int, actor_size: int, preprocess_observations_fn) -> None:
    if not 0 < actor_size < observation_size:
        raise ValueError(f"actor_size must be in (0, {observation_size}), got {actor_size}")
    if preprocess_observations_fn is running_statistics.normalize:
        # Brax's normalizer spans the full observation, but each network sees a slice of it,
        # and a checkpoint stores no normalizer: reject instead of mis-normalising.
        raise ValueError(
            "normalize_observations=True is not supported by the asymmetric (sliced) networks; "
            "train with normalize_observations=False (the observations are ranges and poses in metres)"
        )


def _policy(dist, actor_size: int, preprocess_observations_fn, hidden: tuple[int, ...], **kwargs):
    """The policy MLP every trainer ships: ReLU, no layer norm, the distribution's (loc, scale) out."""
    return networks.make_policy_network(
        dist.param_size,
        actor_size,
        preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=hidden,
        activation=jax.nn.relu,
        **kwargs,
    )


def make_networks(
    observation_size: int,
    action_size: int,
    preprocess_observations_fn: types.PreprocessObservationFn = types.identity_observation_preprocessor,
    *,
    actor_size: int,
    policy_hidden: tuple[int, ...] = (64, 64),
    q_hidden: tuple[int, ...] = (64, 64),
) -> sac_networks.SACNetworks:
    """SAC networks with the policy on ``obs[:actor_size]`` and the Q networks on ``obs[actor_size:]``.

    Bind ``actor_size`` (and the hidden sizes) with ``functools.partial`` to get a Brax
    ``network_factory``. ReLU MLPs, tanh-normal policy as in Brax's own SAC networks.
    """
    _check(observation_size, actor_size, preprocess_observations_fn)
    dist = sac_networks.distribution.NormalTanhDistribution(event_size=action_size)
    policy = _policy(dist, actor_size, preprocess_observations_fn, policy_hidden)
    q = networks.make_q_network(
        observation_size - actor_size,
        action_size,
        preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=q_hidden,
        activation=jax.nn.relu,
    )
    return sac_networks.SACNetworks(
        policy_network=_sliced(policy, 0, actor_size, with_action=False),
        q_network=_sliced(q, actor_size, None, with_action=True),
        parametric_action_distribution=dist,
    )


def make_ppo_networks(
    observation_size: int,
    action_size: int,
    preprocess_observations_fn: types.PreprocessObservationFn = types.identity_observation_preprocessor,
    *,
    actor_size: int,
    policy_hidden: tuple[int, ...] = (64, 64),
    value_hidden: tuple[int, ...] = (64, 64),
) -> ppo_networks.PPONetworks:
    """PPO networks: the policy on ``obs[:actor_size]``, the value network on the privileged
    ``obs[actor_size:]`` (the asymmetric actor-critic). Bind the keywords with ``functools.partial``.
    ``observation_size``: an int, or the shape ``(size,)`` that ``ppo.train`` passes."""
    if isinstance(observation_size, tuple):
        (observation_size,) = observation_size
    _check(observation_size, actor_size, preprocess_observations_fn)
    dist = ppo_networks.distribution.NormalTanhDistribution(event_size=action_size)
    policy = _policy(dist, actor_size, preprocess_observations_fn, policy_hidden)
    value = networks.make_value_network(
        observation_size - actor_size,
        preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=value_hidden,
        activation=jax.nn.relu,
    )
    return ppo_networks.PPONetworks(
        policy_network=_sliced(policy, 0, actor_size, with_action=False),
        value_network=_sliced(value, actor_size, None, with_action=False),
        parametric_action_distribution=dist,
    )


def make_apg_networks(
    observation_size: int,
    action_size: int,
    preprocess_observations_fn: types.PreprocessObservationFn = types.identity_observation_preprocessor,
    *,
    actor_size: int,
    policy_hidden: tuple[int, ...] = (64, 64),
    var_scale: float = 0.1,
) -> apg_networks.APGNetworks:
    """APG's policy on ``obs[:actor_size]`` (no critic: the return's gradient comes through the
    simulator). The tanh-normal's scale is ``var_scale`` × Brax's (its own APG default, 0.1:
    sampling noise that the gradient carries). Brax's APG networks use ELU and layer norm; these
    keep the shipped ReLU MLP (one policy format for every trainer)."""
    _check(observation_size, actor_size, preprocess_observations_fn)
    dist = apg_networks.distribution.NormalTanhDistribution(event_size=action_size, var_scale=var_scale)
    policy = _policy(dist, actor_size, preprocess_observations_fn, policy_hidden)
    return apg_networks.APGNetworks(
        policy_network=_sliced(policy, 0, actor_size, with_action=False),
        parametric_action_distribution=dist,
    )
