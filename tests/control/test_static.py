"""``jaxuwb.control.static``: SUL stands still, on every layout and on a robot file."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxuwb import evaluation
from jaxuwb.control import methods, static
from jaxuwb.geometry.anchors import LAYOUTS


def test_still_commands_zero_for_any_observation_batch():
    obs = jnp.ones((4, 5, 30), jnp.float32)
    out = static.still(None, obs)
    assert out.shape == (4, 5, 2) and out.dtype == obs.dtype and not np.any(np.asarray(out))


def test_every_layout_has_its_static_method_and_it_never_moves():
    for name in LAYOUTS:
        ctrl = methods.controller(f"sul-{name.lower()}")  # names are read in any case
        assert ctrl.name == f"SUL-{name}" and ctrl.act is static.still
        np.testing.assert_array_equal(np.asarray(ctrl.env.anchor_array), LAYOUTS[name])
    r = evaluation.rollout(methods.controller("SUL-IS"), evaluation.scenario("line", 0.85), 2)
    assert not np.any(np.asarray(r.command))
