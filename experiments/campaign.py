"""``python -m experiments.campaign``, for a checkout: the installed ``jaxuwb campaign``
(:mod:`jaxuwb.commands.campaign`)."""

import sys

from jaxuwb.commands import campaign as _command

if __name__ == "__main__":
    _command.main()
else:
    sys.modules[__name__] = _command
