"""Kept for code that imports ``experiments._cli``: it is :mod:`jaxuwb.commands._cli`."""

import sys

from jaxuwb.commands import _cli as _module

sys.modules[__name__] = _module
