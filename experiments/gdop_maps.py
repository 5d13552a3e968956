"""``python -m experiments.gdop_maps``, for a checkout: the installed ``jaxuwb gdop-maps``
(:mod:`jaxuwb.commands.gdop_maps`)."""

import sys

from jaxuwb.commands import gdop_maps as _command

if __name__ == "__main__":
    _command.main()
else:
    sys.modules[__name__] = _command
