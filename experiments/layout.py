"""``python -m experiments.layout``, for a checkout: the installed ``jaxuwb layout``
(:mod:`jaxuwb.commands.layout`)."""

import sys

from jaxuwb.commands import layout as _command

if __name__ == "__main__":
    _command.main()
else:
    sys.modules[__name__] = _command
