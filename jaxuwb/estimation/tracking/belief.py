"""What a policy sees of the tracking filter: its belief as a few bounded numbers.

One function for the simulator (``jax.numpy``) and the robot (``numpy``), so a policy trained
with ``EnvConfig(actor_sees="filter")`` reads on the robot the very numbers it was trained on.
This module imports numpy only.

Features (:data:`SIZE_FIXED` + N values, N anchors; body frame B of the filter's time):

=================  ==========================================================================
entries            meaning
=================  ==========================================================================
``[0:2]``          the tag's estimated position p̂ (m), clipped to ±:data:`POSITION_LIMIT`
``[2:4]``          the tag's estimated velocity û (m/s), clipped to ±:data:`SPEED_LIMIT`
``[4:6]``          log₁₀ of the std of x̂ and ŷ (σ in m, within [:data:`SD_FLOOR`, 1]): −4 … 0
``[6]``            the correlation of x̂ and ŷ, in [−1, 1]
``[7 : 7 + N]``    log₁₀ of the std of each anchor's range-offset estimate (m, within
                   [:data:`SD_FLOOR`, 1]); :data:`SD_FLOOR`'s −4 where the tuning has no offset
                   states (it takes the offsets as known: 0)
=================  ==========================================================================

The phase clock of ``EnvConfig.phase_steps`` is :func:`phase`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from jaxuwb.estimation.tracking.config import TrackState
from jaxuwb.estimation.tracking.filter import combine, layout

#: what an actor may observe (``EnvConfig.actor_sees``): its ranges (and commands), or also the filter's belief
ACTOR_SEES: tuple[str, ...] = ("ranges", "filter")
#: entries before the per-anchor offset uncertainties
SIZE_FIXED = 7
#: the position (m) and speed (m/s) the features clip to
POSITION_LIMIT, SPEED_LIMIT = 5.0, 2.0
#: the longest phase-clock period (control steps) a config or checkpoint may name
MAX_PHASE_STEPS = 100_000
#: the smallest std (m) the features resolve: log₁₀ of it is their floor, −4
SD_FLOOR = 1e-4


def size(n_anchors: int) -> int:
    """The number of features for ``n_anchors`` anchors: 7 + N."""
    return SIZE_FIXED + int(n_anchors)


def extra_inputs(n_anchors: int, actor_sees: str, phase_steps: int) -> int:
    """The actor's inputs after its ranges and commands: the belief features
    (``actor_sees="filter"``) and the phase clock's 2 (``phase_steps`` > 0)."""
    return (size(n_anchors) if actor_sees == "filter" else 0) + (2 if phase_steps else 0)


def features(state: TrackState, n_anchors: int, xp: Any = np) -> Any:
    """The filter ``state``'s belief (an IMM's combined one) as the (7 + N,) features of the
    module table, float32; always finite."""
    mean, cov = combine(state, xp)
    _, n_off, _ = layout(mean.shape[-1], n_anchors)
    var = xp.diagonal(cov, axis1=-2, axis2=-1)
    sd = xp.sqrt(xp.clip(var, SD_FLOOR**2, 1.0))
    rho = cov[..., 0, 1] / (sd[..., 0] * sd[..., 1])
    off = sd[..., -n_off:] if n_off else xp.full(mean.shape[:-1] + (n_anchors,), SD_FLOOR, mean.dtype)
    parts = [
        xp.clip(mean[..., :2], -POSITION_LIMIT, POSITION_LIMIT),
        xp.clip(mean[..., 2:4], -SPEED_LIMIT, SPEED_LIMIT),
        xp.log10(sd[..., :2]),
        xp.clip(rho, -1.0, 1.0)[..., None],
        xp.log10(off),
    ]
    out = xp.concatenate([xp.asarray(p, xp.float32) for p in parts], -1)
    return xp.where(xp.isfinite(out), out, 0.0)


def phase(step: Any, period: int, xp: Any = np) -> Any:
    """The phase clock at control step ``step`` (0 at the first reading) for a period of
    ``period`` steps: (sin, cos) of 2π·step/period, float32 (2,)."""
    angle = (2.0 * np.pi / period) * xp.mod(xp.asarray(step, xp.float32), period)
    return xp.stack([xp.sin(angle), xp.cos(angle)]).astype(xp.float32)
