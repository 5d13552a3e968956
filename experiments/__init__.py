"""Runnable entry points: ``python -m experiments.<name>``.

Every entry point uses JAX's persistent compilation cache, keyed to this machine
(:mod:`experiments._cache`; ``JAXUWB_COMPILE_CACHE=off`` turns it off)."""

from jaxuwb.commands import _cache

_cache.enable()
