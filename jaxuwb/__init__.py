"""jaxuwb: active, infrastructure-less UWB relative localization in JAX.

Core numerics (pure JAX + numpy; metres throughout)::

    import jaxuwb as ju
    ju.gdop(p, ju.anchors.IS)              # GDOP at tag positions p (..., 2)
    ju.loss(p, ju.anchors.IS)              # localization loss ℓ (design §4)
    ju.scaled_loss(p, ju.anchors.IS)       # ℓ scaled to [0, 1] on the admissible region
    ju.nlls(ranges, ju.anchors.IS)         # batched NLLS trilateration → position, converged
    ju.monte_carlo_gdop(points, ju.anchors.IS, key=jax.random.key(0))
"""

from jaxuwb import anchors
from jaxuwb.gdop import gdop
from jaxuwb.loss import AdmissibleRegion, LossBounds, LossParams, loss, loss_bounds, scaled_loss, short_range_error
from jaxuwb.montecarlo import MonteCarloResult, monte_carlo_gdop
from jaxuwb.nlls import NLLSResult, nlls

__version__ = "0.1.0"

__all__ = [
    "AdmissibleRegion",
    "LossBounds",
    "LossParams",
    "MonteCarloResult",
    "NLLSResult",
    "anchors",
    "gdop",
    "loss",
    "loss_bounds",
    "monte_carlo_gdop",
    "nlls",
    "scaled_loss",
    "short_range_error",
]
