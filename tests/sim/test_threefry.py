"""Tests of ``jaxuwb.sim.threefry``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest


@pytest.mark.slow
def test_threefry_bits_equal_jax_random_bits():
    from jaxuwb.sim.threefry import bits

    for seed in (0, 1, 12345, 2**31 - 1):
        key = jax.random.PRNGKey(seed)
        for n in (1, 2, 5, 16, 33):
            np.testing.assert_array_equal(np.asarray(bits(key, n)), np.asarray(jax.random.bits(key, (n,))))
    np.testing.assert_array_equal(
        jax.jit(jax.vmap(lambda k: bits(k, 7)))(jax.random.split(jax.random.PRNGKey(3), 4)),
        jax.vmap(lambda k: jax.random.bits(k, (7,)))(jax.random.split(jax.random.PRNGKey(3), 4)),
    )
    with pytest.raises(ValueError, match="raw threefry key"):
        bits(jnp.zeros(3, jnp.uint32), 4)


def test_one_key_and_a_bad_key():
    """The quick half of the check above: one key, an odd count, and the refusal of a bad key."""
    from jaxuwb.sim.threefry import bits

    key = jax.random.PRNGKey(7)
    np.testing.assert_array_equal(np.asarray(bits(key, 3)), np.asarray(jax.random.bits(key, (3,))))
    with pytest.raises(ValueError, match="raw threefry key"):
        bits(jnp.zeros(3, jnp.uint32), 4)
