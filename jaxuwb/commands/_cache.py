"""JAX's persistent compilation cache for every ``python -m experiments.<name>``.

A second run of an entry point loads its compiled programs from disk instead of compiling them
again (training's fixed cost is mostly compilation). The cache directory is keyed to this machine
— its architecture, its CPU's model and instruction-set flags, the Python and jax versions — so
that a home directory shared between machines never hands one processor code XLA compiled for
another's instruction set. It is off where ``JAX_COMPILATION_CACHE_DIR`` is already set (the tests
set their own) or ``JAXUWB_COMPILE_CACHE=off``; ``JAXUWB_COMPILE_CACHE=DIR`` puts it under DIR.
This module imports no JAX: it only sets the environment JAX reads when it starts.
"""

from __future__ import annotations

import hashlib
import os
import platform
import sys
from importlib import metadata
from pathlib import Path

#: programs that compile faster than this (s) are not written to the cache
MIN_COMPILE_SECONDS = "0.5"
#: the ``/proc/cpuinfo`` lines the key hashes: the vendor, family, model (number and name), stepping
#: and flags — XLA tunes its code to the model as well as to the flags (``+prefer-no-gather``), so
#: two processors with the same flags may not share compiled programs
CPUINFO_KEYS = ("vendor_id", "cpu family", "model", "stepping", "flags")


def machine_key() -> str:
    """A short hash of what makes compiled CPU code valid here: the architecture, the CPU's vendor,
    family, model, stepping and flags (``/proc/cpuinfo`` where there is one, :data:`CPUINFO_KEYS`),
    and the Python and jax versions."""
    parts = [platform.machine(), platform.processor(), sys.version.split()[0]]
    try:
        parts.append(metadata.version("jaxlib"))
    except metadata.PackageNotFoundError:
        parts.append("no-jaxlib")
    try:
        info = Path("/proc/cpuinfo").read_text()
        parts += sorted({line for line in info.splitlines() if line.startswith(CPUINFO_KEYS)})
    except OSError:
        pass
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def enable(environ=os.environ) -> Path | None:
    """Point JAX's persistent cache at this machine's directory (see the module docstring);
    returns it, or ``None`` where the cache is left as it was."""
    setting = environ.get("JAXUWB_COMPILE_CACHE", "")
    if environ.get("JAX_COMPILATION_CACHE_DIR") or setting.lower() == "off":
        return None
    root = Path(setting) if setting else Path(environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "jaxuwb"
    path = root / f"xla-{machine_key()}"
    environ["JAX_COMPILATION_CACHE_DIR"] = str(path)
    environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", MIN_COMPILE_SECONDS)
    return path
