"""The asymmetric actor-critic networks for Brax SAC (design §9).

The flat observation is [actor part (N·H ranges) | privileged part (x_t, y_t, θ)]. Brax SAC
has no dict observations, so :func:`make_networks` — a ``network_factory`` for
``brax.training.agents.sac.train`` — splits it inside the networks: the policy reads only
the actor slice, the Q networks only the privileged slice (plus the action).
"""

from __future__ import annotations

from typing import Any, Callable, Optional

import jax

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.training import networks, types  # noqa: E402
from brax.training.acme import running_statistics  # noqa: E402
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
    if not 0 < actor_size < observation_size:
        raise ValueError(f"actor_size must be in (0, {observation_size}), got {actor_size}")
    if preprocess_observations_fn is running_statistics.normalize:
        # Brax's normalizer spans the full observation, but each network sees a slice of it,
        # and a checkpoint stores no normalizer: reject instead of mis-normalising.
        raise ValueError(
            "normalize_observations=True is not supported by the asymmetric (sliced) networks; "
            "train with normalize_observations=False (the observations are ranges and poses in metres)"
        )
    dist = sac_networks.distribution.NormalTanhDistribution(event_size=action_size)
    policy = networks.make_policy_network(
        dist.param_size,
        actor_size,
        preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=policy_hidden,
        activation=jax.nn.relu,
    )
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
