"""``python -m experiments.safety``, for a checkout: the installed ``jaxuwb safety``
(:mod:`jaxuwb.commands.safety`)."""

import sys

from jaxuwb.commands import safety as _command

if __name__ == "__main__":
    _command.main()
else:
    sys.modules[__name__] = _command
