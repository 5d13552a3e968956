"""``python -m jaxuwb <command> …``: the ``jaxuwb`` command (:mod:`jaxuwb.commands`)."""

from jaxuwb.commands import console

if __name__ == "__main__":
    raise SystemExit(console())
