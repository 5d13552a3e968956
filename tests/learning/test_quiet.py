"""``jaxuwb.learning._quiet``: brax imports without the warp probe's chatter, and only that is swallowed."""

from __future__ import annotations

import subprocess
import sys

from tests.helpers import ROOT


def test_importing_brax_prints_nothing_of_the_warp_probe():
    code = "from jaxuwb.learning._quiet import import_brax; import_brax(); import_brax(); print('done')"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "Failed to import warp" not in out.stdout and "mujoco_warp" not in out.stdout
    assert out.stdout.strip().splitlines()[-1] == "done"
