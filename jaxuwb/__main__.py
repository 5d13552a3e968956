"""``python -m jaxuwb <command> …``: the ``jaxuwb`` command (:mod:`jaxuwb.commands`)."""

from jaxuwb.commands import main

if __name__ == "__main__":
    main()
