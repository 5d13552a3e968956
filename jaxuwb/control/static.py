"""SUL: the static methods (design §1). The AnchorBot stands still; only the estimator works."""

from __future__ import annotations

import jax.numpy as jnp

from jaxuwb.control import methods
from jaxuwb.geometry.anchors import LAYOUTS


def still(params, obs):
    """The static methods' act: zero command, whatever the observation."""
    del params
    return jnp.zeros(obs.shape[:-1] + (2,), obs.dtype)


def _static(layout: str | None):
    def build(env_fields: dict, robot) -> methods.Controller:
        where, env = methods.layout_env(layout, env_fields, robot)
        return methods.Controller(f"SUL-{where}", env, still, None)

    return build


for _name in LAYOUTS:
    methods.register(f"SUL-{_name}", _static(_name))
methods.register("SUL", _static(None), for_robot=True)
