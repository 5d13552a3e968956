"""The tracking filter, one concept in one folder.

=====================  =========================================================================
:mod:`.config`         the filter's config (:class:`Tracker`), numbers, state, and its tunings
:mod:`.motion`         the motion models (constant velocity, acceleration, coordinated turn)
:mod:`.filter`         the filter itself, written once over an array namespace ``xp``
:mod:`.runner`         the JAX runner over whole tracks (``lax.scan``, vmapped): estimator ``ekf``
:mod:`.onboard`        the filter inside the simulator's step (``EnvConfig.onboard_filter``)
:mod:`.belief`         the filter's belief as an actor's input
:mod:`.robot`          the filter on the robot, in numpy (:class:`~.robot.TagTracker`)
=====================  =========================================================================

``config``, ``motion``, ``filter`` and ``robot`` import numpy only; ``runner`` and ``onboard`` are
JAX. This package's namespace is the filter's: ``tracking.step``, ``tracking.TUNED``, …
"""

from jaxuwb.estimation.tracking.config import (
    FALLBACK_VAR,
    GATE2_99,
    GATE2_999,
    GATE_95,
    GATE_99,
    IMM_MODELS,
    KINDS,
    MOTIONS,
    SMOOTH_GATE_WIDTH,
    TUNED,
    Tracker,
    TrackerParams,
    TrackState,
    TrackStep,
    tuning_of,
)
from jaxuwb.estimation.tracking.filter import (
    begin,
    combine,
    fix,
    fix_distance,
    initial,
    initial_imm,
    layout,
    step,
    update,
)
from jaxuwb.estimation.tracking.motion import (
    blockdiag,
    blocks,
    mm,
    motion_shape,
    mv,
    predict,
    process_noise,
    transition,
    turn_transition,
)

__all__ = [
    "FALLBACK_VAR",
    "GATE2_99",
    "GATE2_999",
    "GATE_95",
    "GATE_99",
    "IMM_MODELS",
    "KINDS",
    "MOTIONS",
    "SMOOTH_GATE_WIDTH",
    "TUNED",
    "Tracker",
    "TrackerParams",
    "TrackState",
    "TrackStep",
    "tuning_of",
    "begin",
    "combine",
    "fix",
    "fix_distance",
    "initial",
    "initial_imm",
    "layout",
    "step",
    "update",
    "blockdiag",
    "blocks",
    "mm",
    "motion_shape",
    "mv",
    "predict",
    "process_noise",
    "transition",
    "turn_transition",
]
