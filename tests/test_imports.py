import subprocess
import sys


def test_core_import_does_not_pull_training_stack():
    code = "import sys, jaxuwb; bad = [m for m in ('brax', 'flax', 'optax') if m in sys.modules]; assert not bad, bad"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
