"""Kept for code that imports ``experiments._cache``: it is :mod:`jaxuwb.commands._cache`."""

import sys

from jaxuwb.commands import _cache as _module

sys.modules[__name__] = _module
