"""The tracking filter on the robot, in numpy (float64): :class:`TagTracker` steps the simulator's
own algorithm (:mod:`~jaxuwb.estimation.tracking.filter`) once per reading, and
:func:`reading_array` checks a reading as the robot's loop receives it. This module imports numpy
only; :mod:`jaxuwb.deploy.inference` re-exports :class:`TagTracker` beside the policy."""

from __future__ import annotations

from typing import Union

import numpy as np

from jaxuwb import _checks
from jaxuwb.estimation import bounds, tracking
from jaxuwb.geometry import anchors as _anchors


def reading_array(reading, n: int) -> np.ndarray:
    """One reading as (n,) float64 metres: a list, tuple or 1-D array of ``n`` ranges, each a
    real number or ``None`` (lost: NaN). ``ValueError`` for anything else — another length, a
    nested or non-sequence value, a string, a bool or a complex number."""
    if isinstance(reading, np.ndarray):
        if reading.ndim != 1:
            raise ValueError(f"a reading is a 1-D sequence of {n} ranges, got an array of shape {reading.shape}")
        values = list(reading)
    elif isinstance(reading, (list, tuple)):
        values = list(reading)
    else:
        raise ValueError(f"a reading is a sequence of {n} ranges (m), got {type(reading).__name__}")
    if len(values) != n:
        raise ValueError(f"a reading has {n} ranges, got {len(values)}")
    out = np.empty(n, np.float64)
    for i, v in enumerate(values):
        if v is None:
            out[i] = np.nan
        elif isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ValueError(f"range {i} of a reading must be a number of metres or None, got {v!r}")
        else:
            out[i] = float(v)
    return out


class TagTracker:
    """The tracking filter on the robot, in numpy (float64): the simulator's own algorithm
    (:mod:`jaxuwb.estimation.tracking`) stepped once per reading.

    ``anchors`` (N, 2) m; ``tuning``: a ranging kind of :data:`~jaxuwb.estimation.tracking.config.TUNED`
    (``"paper"``, ``"realistic"``, ``"miluv"``) or a :class:`~jaxuwb.estimation.tracking.config.Tracker`; ``t_s`` (s):
    the control period; ``sequential``: the anchors range one after another within a period;
    ``footprint`` (length, width m): the robot's body, for the tuning's shadow model.

        tracker = TagTracker(policy.anchors, "realistic", policy.t_s, sequential=True)
        every t_s seconds:
            position, cov = tracker.step(reading, (v, omega))   # the period just ended's odometry

    ``(v, omega)`` is the robot's odometry over the period just ended: its wheel encoders' (v, ω)
    where it has them (they see the drive train's lag and latency, not the slip), else the command.
    """

    def __init__(
        self,
        anchors,
        tuning: Union[str, tracking.Tracker] = "paper",
        t_s: float = 0.1,
        sequential: bool = False,
        footprint: tuple[float, float] = (0.28, 0.35),
    ):
        self.anchors = np.array(_anchors.layout(anchors, name="TagTracker"))
        tuning = tracking.tuning_of(tuning)
        self.config = tuning
        self.params = tracking.TrackerParams(*(float(v) for v in tuning.params()))
        self.t_s = _checks.robot_number("t_s", t_s, owner="TagTracker")
        footprint = _checks.footprint(footprint)
        body = tuning.shadow_bias > 0 or tuning.shadow_sigma > 0
        if not isinstance(sequential, (bool, np.bool_)):
            raise ValueError(f"TagTracker: sequential must be a bool, got {sequential!r}")
        self._static = dict(
            sequential=bool(sequential),
            resets=tuning.reset_after > 0,
            footprint=tuple(footprint) if body else None,
        )
        self.state: tracking.TrackState | None = None
        self.last: tracking.TrackStep | None = None

    @property
    def ready(self) -> bool:
        return self.state is not None

    @property
    def velocity(self) -> np.ndarray:
        """The tag's estimated velocity (2,) m/s in the body frame (zeros until the filter has
        stepped once): what the safety layer (:mod:`jaxuwb.safety.barrier`) reads with the position."""
        return np.zeros(2) if self.last is None else self.last.mean[2:4].copy()

    def step(self, reading, command=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """One period: ``reading`` (N,) m — lost ranges as NaN, inf, negative or None — and the
        odometry ``command`` (v m/s, ω rad/s) of the period just ended (the wheels' where known,
        else the command). Returns the tag's position
        (2,) m in the body frame and its covariance (2, 2) m². The filter starts at the first
        reading with every range valid; until then ``ValueError``."""
        r = reading_array(reading, self.anchors.shape[0])
        valid = bounds.usable(r)
        z = np.where(valid, r, 0.0)
        cmd = bounds.odometry(command, "command")
        if cmd.shape != (2,):
            raise ValueError(f"command must be one (v m/s, ω rad/s), got shape {cmd.shape}")
        if self.state is None:
            if not valid.all():
                raise ValueError("the filter starts from a reading with every range valid")
            self.state = tracking.begin(z, self.anchors, self.params, **self.config.shape, xp=np)
            mean, cov = tracking.combine(self.state)
            return mean[:2].copy(), cov[:2, :2].copy()
        self.state, self.last = tracking.step(
            self.state, z, valid, cmd, self.t_s, self.anchors, self.params, **self._static
        )
        return self.last.mean[:2].copy(), self.last.cov[:2, :2].copy()
