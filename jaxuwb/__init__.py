"""jaxuwb: active, infrastructure-less UWB relative localization in JAX.

Core numerics (pure JAX + numpy; metres throughout)::

    import jaxuwb as ju
    ju.gdop(p, ju.anchors.IS)              # GDOP at tag positions p (..., 2)
    ju.loss(p, ju.anchors.IS)              # localization loss ℓ (design §4)
    ju.scaled_loss(p, ju.anchors.IS)       # ℓ scaled to [0, 1] on the admissible region
    ju.nlls(ranges, ju.anchors.IS)         # batched NLLS trilateration → position, converged
    ju.monte_carlo_gdop(points, ju.anchors.IS, key=jax.random.key(0))

The package is a stack of layers, one subpackage each (``geometry``, ``sensing``,
``estimation``, ``sim``, ``deploy``, ``control``, ``learning``, ``assessment``; design §12).
Names here load on first use, so ``from jaxuwb import inference`` (a robot running a policy
with numpy alone) never imports JAX; the layers' main modules are reachable here by their
short names too (``from jaxuwb import evaluation, policy, inference``).
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: public name → the module that defines it
_LAZY = {
    "AdmissibleRegion": "jaxuwb.geometry.loss",
    "LossBounds": "jaxuwb.geometry.loss",
    "LossWeights": "jaxuwb.geometry.loss",
    "LossWeightsParams": "jaxuwb.geometry.loss",
    "loss": "jaxuwb.geometry.loss",
    "loss_bounds": "jaxuwb.geometry.loss",
    "scaled_loss": "jaxuwb.geometry.loss",
    "short_range_error": "jaxuwb.geometry.loss",
    "gdop": "jaxuwb.geometry.gdop",
    "MonteCarloResult": "jaxuwb.estimation.montecarlo",
    "monte_carlo_gdop": "jaxuwb.estimation.montecarlo",
    "NLLSResult": "jaxuwb.estimation.nlls",
    "nlls": "jaxuwb.estimation.nlls",
}

#: short module name → the layer's module (``from jaxuwb import evaluation``)
_MODULES = {
    "anchors": "jaxuwb.geometry.anchors",
    "layout_design": "jaxuwb.geometry.layout_design",
    "ranging": "jaxuwb.sensing.ranging",
    "noise": "jaxuwb.sensing.noise",
    "montecarlo": "jaxuwb.estimation.montecarlo",
    "estimators": "jaxuwb.estimation.estimators",
    "layout_objectives": "jaxuwb.estimation.layout_objectives",
    "tracking": "jaxuwb.estimation.tracking",
    "ekf": "jaxuwb.estimation.tracking.runner",
    "config": "jaxuwb.sim.config",
    "dynamics": "jaxuwb.sim.dynamics",
    "params": "jaxuwb.sim.params",
    "scenarios": "jaxuwb.sim.scenarios",
    "robot": "jaxuwb.sim.robot",
    "checkpoint": "jaxuwb.deploy.checkpoint",
    "inference": "jaxuwb.deploy.inference",
    "methods": "jaxuwb.control.methods",
    "policy": "jaxuwb.control.policy",
    "geometric": "jaxuwb.control.geometric",
    "env": "jaxuwb.learning.env",
    "training": "jaxuwb.learning.training",
    "evaluation": "jaxuwb.assessment.evaluation",
    "tuning": "jaxuwb.assessment.tuning",
    "plots": "jaxuwb.assessment.plots",
}

__all__ = sorted([*_LAZY, *_MODULES])


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(_MODULES[name])
    else:
        raise AttributeError(f"module 'jaxuwb' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
