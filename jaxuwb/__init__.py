"""jaxuwb: active, infrastructure-less UWB relative localization in JAX.

Core numerics (pure JAX + numpy; metres throughout)::

    import jaxuwb as ju
    ju.gdop(p, ju.anchors.IS)              # GDOP at tag positions p (..., 2)
    ju.loss(p, ju.anchors.IS)              # localization loss ℓ (design §4)
    ju.scaled_loss(p, ju.anchors.IS)       # ℓ scaled to [0, 1] on the admissible region
    ju.nlls(ranges, ju.anchors.IS)         # batched NLLS trilateration → position, converged
    ju.monte_carlo_gdop(points, ju.anchors.IS, key=jax.random.key(0))

The names load on first use, so ``import jaxuwb.inference`` (a robot running a policy with
numpy alone) never imports JAX.
"""

from __future__ import annotations

import importlib
import sys
import types

__version__ = "0.1.0"

#: public name → the module that defines it
_LAZY = {
    "AdmissibleRegion": "jaxuwb.loss",
    "LossBounds": "jaxuwb.loss",
    "LossParams": "jaxuwb.loss",
    "loss": "jaxuwb.loss",
    "loss_bounds": "jaxuwb.loss",
    "scaled_loss": "jaxuwb.loss",
    "short_range_error": "jaxuwb.loss",
    "gdop": "jaxuwb.gdop",
    "MonteCarloResult": "jaxuwb.montecarlo",
    "monte_carlo_gdop": "jaxuwb.montecarlo",
    "NLLSResult": "jaxuwb.nlls",
    "nlls": "jaxuwb.nlls",
}

__all__ = sorted([*_LAZY, "anchors"])


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    if name == "anchors":
        return importlib.import_module("jaxuwb.anchors")
    raise AttributeError(f"module 'jaxuwb' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """``jaxuwb.gdop``, ``jaxuwb.loss`` and ``jaxuwb.nlls`` name both a submodule and its main
    function; the package attribute is the function (as ``from jaxuwb import nlls`` has always
    given), so importing the submodule must not rebind it to the module."""

    def __setattr__(self, name: str, value) -> None:
        if name in _LAZY and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
