"""The tracking filter's config (:class:`Tracker`) and numbers (:class:`TrackerParams`), its state
and report, and the one tuning per ranging kind the estimator uses (:data:`TUNED`). The filter
itself is :mod:`jaxuwb.estimation.tracking.filter`. This module imports numpy only."""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from jaxuwb import _checks, configio, tuned
from jaxuwb.estimation import bounds

#: motion models by name → order: the highest derivative of the tag's position in the state
#: (cv: velocity, white acceleration; ca: acceleration, white jerk; ct: velocity and the tag's
#: turn rate, a coordinated turn)
MOTIONS = {"cv": 1, "ca": 2, "imm": 1, "ct": 1, "imm-ct": 1}
#: the interacting models of each IMM, as (quiet or manoeuvring, turns): the quiet ones use
#: ``process_sigma``, the manoeuvring one ``maneuver_sigma``; a turning one propagates with the
#: state's turn rate
IMM_MODELS = {
    "imm": (("quiet", False), ("maneuver", False)),
    "imm-ct": (("quiet", False), ("quiet", True), ("maneuver", False)),
}
#: χ²₀.₉₉(1): the usual per-range gate, and χ²₀.₉₅(1): a tighter one
GATE_99 = 6.635
GATE_95 = 3.841
#: χ²₀.₉₉(2) and χ²₀.₉₉₉(2): gates on a reading's own fix against the filter's position (``fix_gate``)
GATE2_99 = 9.210
GATE2_999 = 13.816
#: position variance (m²) the filter starts with where the first fix's geometry is singular
FALLBACK_VAR = 1.0
#: ``Tracker.gate_width`` (χ²(1) units) of a differentiable step (``EnvConfig.smooth``): the gate as a
#: sigmoid of this width instead of a step
SMOOTH_GATE_WIDTH = 0.5


@configio.register()
@dataclasses.dataclass(frozen=True)
class Tracker:
    """The tracking filter's tuning (its numbers: :class:`TrackerParams`, from :meth:`params`).
    Every number is at most :data:`~jaxuwb.estimation.bounds.MAX_TUNING` and a std that must be
    positive at least :data:`~jaxuwb.estimation.bounds.MIN_SIGMA`, so that the float32 filter never
    squares one into inf or 0; ``ValueError`` otherwise.

    motion: ``"cv"`` (constant velocity), ``"ca"`` (constant acceleration), ``"ct"``
    (coordinated turn: the state also holds the tag's turn rate, a random walk of density
    ``turn_sigma``), ``"imm"`` (an interacting-multiple-model pair of constant-velocity models, a
    quiet one with ``process_sigma`` and a manoeuvring one with ``maneuver_sigma``, which stays in
    its mode with probability ``imm_stay`` per step) or ``"imm-ct"`` (three models: quiet
    constant velocity, coordinated turn and manoeuvring constant velocity; :data:`IMM_MODELS`):
    structure.
    process_sigma: the white-noise density of the motion model's highest derivative —
    acceleration for cv (m/s²/√s), jerk for ca (m/s³/√s).
    range_sigma (m): the std of one range.     slip: odometry std per unit of commanded motion.
    gate: χ²(1) threshold on a range's normalised innovation (0: no gating).
    gate_long: with gating, the threshold for a range that reads longer than the filter predicts
    (a positive innovation), where multipath's excess, which only ever adds, shows (0: ``gate``).
    init_speed (m/s), init_accel (m/s²): the initial std of each velocity (acceleration) component.
    turn_sigma (rad/s/√s): the white-noise density of the turn rate's random walk (``ct`` models).
    init_turn (rad/s): the turn rate's initial std (it starts at 0).
    reset_after: restart from the NLLS fix after this many steps in a row on which the reading was
    rejected — every range gated, or (with ``fix_gate``) the reading's own fix outside the filter's
    region (0: never).
    fix_gate: χ²(2) threshold on the distance between the reading's own NLLS fix and the filter's
    position, (f − p̂)ᵀ(P̂ + P_f)⁻¹(f − p̂) with the fix's covariance P_f = σ_r²(HᵀH)⁻¹; a reading
    past it counts towards ``reset_after``, so that a filter started on, or drawn onto, a wrong
    solution restarts once the fixes disagree with it for that many steps in a row (0: no check).
    offset_sigma (m): the prior std of each anchor's range offset, estimated as a state of its
    own (self-calibration; 0: no offset states — structure).
    offset_tau (s): the offsets' correlation time: 0 for constant offsets; above 0 each offset is
    a first-order Gauss–Markov error of stationary std ``offset_sigma`` (it decays by
    exp(−Δt/τ) and gains σ²(1 − exp(−2Δt/τ)) of variance per propagation): a slow drift.
    range_bias (m, within ±1): the ranging hardware's known mean excess (its calibration), subtracted from
    every range before the filter uses it (0: none).
    shadow_bias, shadow_sigma (m): for a range whose line of sight crosses the robot's own body
    (judged at the estimate, with the body the robot knows), the expected NLOS excess subtracted
    and the extra std added in quadrature (0, 0: no body model).
    gate_width: the gate as a smooth surrogate, for gradients through the filter (0: the hard
    gate): each range's gain is scaled by σ((g − y²/S)/w), g the gate, w this width in the same
    χ²(1) units, instead of being kept or dropped (``EnvConfig.smooth`` sets it; structure, so
    the hard gate's program is unchanged).
    """

    motion: str = "cv"
    process_sigma: float = 0.05
    range_sigma: float = 0.05
    slip: float = 0.0
    gate: float = 0.0
    init_speed: float = 0.5
    init_accel: float = 0.1
    reset_after: int = 0
    shadow_bias: float = 0.0
    shadow_sigma: float = 0.0
    maneuver_sigma: float = 0.5
    imm_stay: float = 0.95
    offset_sigma: float = 0.0
    turn_sigma: float = 0.05
    init_turn: float = 0.3
    fix_gate: float = 0.0
    offset_tau: float = 0.0
    range_bias: float = 0.0
    gate_long: float = 0.0
    gate_width: float = 0.0

    def __post_init__(self):
        if self.motion not in MOTIONS:
            raise ValueError(f"unknown motion model {self.motion!r}; valid: {', '.join(MOTIONS)}")
        for name in (
            "process_sigma",
            "slip",
            "gate",
            "shadow_bias",
            "shadow_sigma",
            "maneuver_sigma",
            "offset_sigma",
            "turn_sigma",
            "fix_gate",
            "offset_tau",
            "gate_long",
            "gate_width",
        ):
            value = _checks.number(f"Tracker.{name}", getattr(self, name), minimum=0.0, maximum=bounds.MAX_TUNING)
            object.__setattr__(self, name, value)
        for name in ("range_sigma", "init_speed", "init_accel", "init_turn"):
            value = _checks.number(
                f"Tracker.{name}", getattr(self, name), minimum=bounds.MIN_SIGMA, maximum=bounds.MAX_TUNING
            )
            object.__setattr__(self, name, value)
        object.__setattr__(
            self, "range_bias", _checks.number("Tracker.range_bias", self.range_bias, minimum=-1.0, maximum=1.0)
        )
        reset_after = _checks.integer(
            "Tracker.reset_after", self.reset_after, minimum=0, maximum=int(bounds.MAX_TUNING)
        )
        object.__setattr__(self, "reset_after", reset_after)
        stay = _checks.number("Tracker.imm_stay", self.imm_stay, minimum=0.0, maximum=1.0, strict=True)
        if not 0.0 < np.float32(stay) < 1.0:  # what runs: a probability that float32 rounds to 0 or 1 is one
            raise ValueError(f"Tracker.imm_stay must be in (0, 1) in float32, got {self.imm_stay!r}")
        object.__setattr__(self, "imm_stay", stay)

    @property
    def order(self) -> int:
        """Structure: the highest derivative of position in the state (1: velocity, 2: acceleration)."""
        return MOTIONS[self.motion]

    @property
    def offsets(self) -> bool:
        """Structure: whether the state holds each anchor's range offset."""
        return self.offset_sigma > 0

    @property
    def models(self) -> int:
        """Structure: the number of interacting motion models (1 unless an IMM)."""
        return len(IMM_MODELS.get(self.motion, ((),)))

    @property
    def turn(self) -> bool:
        """Structure: whether the state holds the tag's turn rate (``ct``, ``imm-ct``)."""
        return self.motion in ("ct", "imm-ct")

    @property
    def turning(self) -> float:
        """1 where the single model propagates with the turn rate (``ct``), else 0 (an IMM sets
        it per model)."""
        return 1.0 if self.motion == "ct" else 0.0

    @property
    def shape(self) -> dict:
        """The state's structure, the keywords of :func:`jaxuwb.estimation.tracking.begin`."""
        return dict(order=self.order, models=self.models, turn=self.turn, offsets=self.offsets)

    def params(self) -> "TrackerParams":
        """The tuning's numbers as float32 (``reset_after`` too: a traced count)."""
        f = np.float32
        return TrackerParams(*(f(getattr(self, name)) for name in TrackerParams._fields))


class TrackerParams(NamedTuple):
    """:class:`Tracker`'s numbers (scalars or arrays; traced under ``jit``)."""

    process_sigma: Any
    range_sigma: Any
    slip: Any
    gate: Any
    init_speed: Any
    init_accel: Any
    reset_after: Any
    shadow_bias: Any
    shadow_sigma: Any
    maneuver_sigma: Any
    imm_stay: Any
    offset_sigma: Any
    turn_sigma: Any
    init_turn: Any
    turning: Any
    fix_gate: Any
    offset_tau: Any
    range_bias: Any
    gate_long: Any


class TrackState(NamedTuple):
    """The filter's state: ``mean`` (…, n), ``cov`` (…, n, n) — position, velocity (and
    acceleration), each (x, y) in B, with a turning model the tag's turn rate (rad/s), then with
    offset states each anchor's range offset (m): n = 2·(order + 1) (+ 1) (+ N) — and ``lost``
    (…): steps in a row on which the reading was rejected (every range gated, or its fix outside
    ``fix_gate``). An IMM holds one state per model on
    a leading axis (M, …) and the models' probabilities ``probs`` (M, …); ``probs`` is ``None`` for a single model."""

    mean: Any
    cov: Any
    lost: Any
    probs: Any = None


class TrackStep(NamedTuple):
    """What one filter step reports: the posterior ``mean`` (…, n) and ``cov`` (…, n, n), the
    normalised innovation squared ``nis`` (…) of the ranges used, their number ``used`` (…), and
    ``reset`` (…): the filter restarted from the NLLS fix."""

    mean: Any
    cov: Any
    nis: Any
    used: Any
    reset: Any


#: The filter's one tuning per ranging kind (:class:`~jaxuwb.estimation.estimators.Sensing`), chosen by
#: :func:`jaxuwb.assessment.tuning.tune_filter` on training-distribution tracks — the lowest mean
#: MLE over a static robot, GEO-IS and AUL-IS-robust — never on the evaluation scenarios
#: (``python -m studies.tune_filter``): the package's ``tunings/filter.json``, with each
#: run's command, commit and inputs. ``miluv`` is realistic ranging whose errors drift and burst (the
#: model fitted to DW1000 ranges): offsets that drift, the 4.2 cm by which those ranges read long
#: (``jaxuwb.sensing.noise.MILUV.bias``), and a tight gate on ranges that read long.
TUNED: dict[str, Tracker] = {kind: Tracker(**fields) for kind, fields in tuned.values("filter").items()}


#: The ranging kinds, one list for every caller: the robot's ranging hardware as its estimators,
#: its safety layer and a layout design know it — white ranges, realistic ones, and realistic ones
#: whose errors drift and burst (``miluv``) — each with the filter's tuning above
KINDS: tuple[str, ...] = tuple(TUNED)


def tuning_of(tuning: "Tracker | str", name: str = "tuning") -> Tracker:
    """``tuning`` as a :class:`Tracker`: a ranging kind's shipped one (:data:`TUNED`, ``"paper"``,
    ``"realistic"``, ``"miluv"``) by name in any case, or a ``Tracker`` as it is; ``ValueError``
    (naming ``name``) otherwise."""
    if isinstance(tuning, str):
        if tuning.lower() not in TUNED:
            raise ValueError(f"unknown filter tuning {tuning!r}; valid: {', '.join(TUNED)} (any case) or a Tracker")
        return TUNED[tuning.lower()]
    if not isinstance(tuning, Tracker):
        raise ValueError(f"{name} must be a Tracker or a ranging kind, got {type(tuning).__name__}")
    return tuning
