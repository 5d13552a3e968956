"""``python -m experiments.export``, for a checkout: the installed ``jaxuwb export``
(:mod:`jaxuwb.commands.export`)."""

import sys

from jaxuwb.commands import export as _command

if __name__ == "__main__":
    _command.main()
else:
    sys.modules[__name__] = _command
