import os

os.environ.setdefault("MPLBACKEND", "Agg")
# JAX's persistent compilation cache, shared by this run's processes (the in-process tests, the
# experiments they start as subprocesses, and pytest-xdist workers): the suite compiles the same
# programs many times over, and compiling dominates its time. Keyed by the program, the jax
# version and the flags, so a hit runs the very program a fresh compile would give.
_CACHE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".pytest_cache", "jax")
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", _CACHE)
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.3")

from hypothesis import settings  # noqa: E402 — after the environment it reads

settings.register_profile("ci", max_examples=40, deadline=None)
settings.load_profile("ci")
