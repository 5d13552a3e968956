"""``python -m experiments.realtime``, for a checkout: the installed ``jaxuwb realtime``
(:mod:`jaxuwb.commands.realtime`)."""

import sys

from jaxuwb.commands import realtime as _command

if __name__ == "__main__":
    _command.main()
else:
    sys.modules[__name__] = _command
