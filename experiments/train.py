"""``python -m experiments.train``, for a checkout: the installed ``jaxuwb train``
(:mod:`jaxuwb.commands.train`)."""

import sys

from jaxuwb.commands import train as _command

if __name__ == "__main__":
    _command.main()
else:
    sys.modules[__name__] = _command
