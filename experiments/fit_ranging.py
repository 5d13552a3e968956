"""``python -m experiments.fit_ranging``, for a checkout: the installed ``jaxuwb fit-ranging``
(:mod:`jaxuwb.commands.fit_ranging`)."""

import sys

from jaxuwb.commands import fit_ranging as _command

if __name__ == "__main__":
    _command.main()
else:
    sys.modules[__name__] = _command
