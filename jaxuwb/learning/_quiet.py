"""Import brax without its optional-backend probe chatter.

Importing brax imports ``mujoco.mjx.warp``, which *prints* "Failed to import warp: …" and
"Failed to import mujoco_warp: …" on every machine without NVIDIA Warp (jaxuwb never uses
it). :func:`import_brax` pre-imports that module with stdout captured and re-prints any
other line, so real messages still show and errors still raise.
"""

from __future__ import annotations

import contextlib
import io
import sys

_PROBE = ("Failed to import warp:", "Failed to import mujoco_warp:")


def import_brax() -> None:
    """Import brax (once); swallow only the warp probe's two lines."""
    if "brax" in sys.modules:
        return
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            try:
                import mujoco.mjx.warp  # noqa: F401
            except ImportError:
                pass
            import brax  # noqa: F401
    finally:
        for line in buf.getvalue().splitlines():
            if not line.startswith(_PROBE):
                print(line)
