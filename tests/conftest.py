import importlib.util
import os

os.environ.setdefault("MPLBACKEND", "Agg")
# JAX's persistent compilation cache, shared by this run's processes (the in-process tests, the
# experiments they start as subprocesses, and pytest-xdist workers): the suite compiles the same
# programs many times over, and compiling dominates its time. Keyed by the program, the jax
# version and the flags, so a hit runs the very program a fresh compile would give.
# Keyed to this machine too (the commands' key, jaxuwb.commands._cache.machine_key, read from its
# file so that the package's own cache setting does not run first): a checkout moved to another
# processor never loads code compiled for this one.
_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_spec = importlib.util.spec_from_file_location(
    "_jaxuwb_cache_key", os.path.join(_ROOT, "jaxuwb", "commands", "_cache.py")
)
_key = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_key)
_CACHE = os.path.join(_ROOT, ".pytest_cache", f"jax-{_key.machine_key()}")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _CACHE)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.3")

from hypothesis import settings  # noqa: E402 — after the environment it reads

settings.register_profile("ci", max_examples=40, deadline=None)
settings.load_profile("ci")
