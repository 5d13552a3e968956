"""Tests of ``experiments._cache``: where the entry points' compilation cache goes, and when not."""

from __future__ import annotations

from jaxuwb.commands import _cache


def test_the_cache_is_keyed_to_the_machine_and_can_be_moved_or_turned_off(tmp_path):
    key = _cache.machine_key()
    assert len(key) == 16 and int(key, 16) >= 0 and key == _cache.machine_key()
    env = {"XDG_CACHE_HOME": str(tmp_path)}
    path = _cache.enable(env)
    assert path == tmp_path / "jaxuwb" / f"xla-{key}" and env["JAX_COMPILATION_CACHE_DIR"] == str(path)
    assert env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] == _cache.MIN_COMPILE_SECONDS
    moved = {"JAXUWB_COMPILE_CACHE": str(tmp_path / "elsewhere")}
    assert _cache.enable(moved) == tmp_path / "elsewhere" / f"xla-{key}"
    for kept in ({"JAX_COMPILATION_CACHE_DIR": "/x"}, {"JAXUWB_COMPILE_CACHE": "OFF"}):
        before = dict(kept)
        assert _cache.enable(kept) is None and kept == before  # a cache the user set, or none, is left alone


def test_importing_the_entry_points_leaves_jax_alone():
    """The package sets the environment only: importing it must not import JAX (a cache set after
    JAX starts would be ignored)."""
    from tests.helpers import run_python

    r = run_python("-c", "import sys, experiments; print('jax' in sys.modules)")
    assert r.returncode == 0 and r.stdout.strip() == "False", r.stderr
