"""Running a trained policy on a robot with numpy alone: no JAX, brax, flax or training code.

    from jaxuwb.deploy.inference import NumpyPolicy, trilaterate

    policy = NumpyPolicy.load("aul-is")          # or a checkpoint path
    ranges = policy.inputs()                     # a RangeHistory sized for this policy
    every t_s seconds:
        ranges.push(reading)                     # (N,) metres; NaN / inf / < 0 = lost, held
        v, omega = policy.command(ranges.observation())    # m/s, rad/s
        ranges.sent(v, omega)                    # what the wheels were given (after any safety layer)
        position, ok = trilaterate(ranges.latest, policy.anchors)   # tag in the body frame, m

:class:`RangeHistory` builds the actor's observation: the H newest readings (newest first, the
layout the policy was trained on), doing what the simulator does with a dropped range — hold the
last valid value and flag it — and, for a policy that sees its own commands (K =
``command_history`` > 0), the K newest commands sent, normalised as in training. ``sent`` is
harmless for a ranges-only policy. :func:`trilaterate` is the per-step NLLS fix, the
simulator's own algorithm run in numpy. ``experiments/realtime.py`` runs the loop at 10 Hz and
measures its latency; ``experiments/export.py`` writes the same network as ONNX. This module
imports numpy only.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Union

import numpy as np

from jaxuwb import _checks
from jaxuwb.deploy import checkpoint
from jaxuwb.estimation import bounds, tracking
from jaxuwb.estimation.tracking import belief
from jaxuwb.estimation.tracking.robot import TagTracker, reading_array  # noqa: F401 — TagTracker re-exported
from jaxuwb.estimation.trilateration import DEFAULT_DAMPING, DEFAULT_ITERATIONS, solve_components
from jaxuwb.geometry import anchors as _anchors

#: Largest range accepted (m, :data:`jaxuwb.estimation.bounds.MAX_RANGE`): a reading beyond it is
#: treated as lost, like NaN.
MAX_RANGE = bounds.MAX_RANGE


def mode_action(params: Any, actor_obs: Any, xp: Any = np) -> Any:
    """The deterministic action tanh(loc) of the policy network ``params`` at ``actor_obs``
    (…, N·H + 2K) → (…, 2); ``xp`` = ``numpy`` or ``jax.numpy`` (the same arithmetic, one function
    for both)."""
    layers = params["params"]
    x = actor_obs
    for i in range(len(layers)):
        layer = layers[f"hidden_{i}"]
        x = x @ layer["kernel"] + layer["bias"]
        if i < len(layers) - 1:
            x = xp.maximum(x, 0)
    return xp.tanh(x[..., :2])


def check_observation(shape: tuple[int, ...], history: int, n_anchors: int, commands: int = 0, extra: int = 0) -> None:
    """``ValueError`` unless ``shape`` is (…, N·H + 2K + E): ``history`` readings of ``n_anchors``
    ranges, then ``commands`` (v, ω) commands, then ``extra`` inputs (the filter's belief and the
    phase clock, :func:`jaxuwb.estimation.tracking.belief.extra_inputs`)."""
    size = history * n_anchors + 2 * commands + extra
    if len(shape) < 1 or shape[-1] != size:
        also = f", then {commands} commands (v, ω), newest first" if commands else ""
        also += f", then {extra} filter and phase inputs (ActorInputs)" if extra else ""
        raise ValueError(
            f"actor observation must have shape (..., {size}) "
            f"({history} readings of {n_anchors} ranges, newest first{also}), got {tuple(shape)}"
        )


class NumpyPolicy:
    """A checkpoint's deterministic policy in numpy (float32): ranges (…, N·H) in metres, newest
    triplet first, then — K = :attr:`commands` > 0 — its K last normalised commands → action
    (…, 2) in [−1, 1]; :meth:`command` scales it to (v m/s, ω rad/s), and :meth:`inputs` builds
    the observation."""

    def __init__(self, spec: dict, params: dict):
        self.spec = spec
        self.params = params
        self.history = int(spec["history"])
        self.t_s = float(spec["t_s"])
        self.v_max = float(spec["v_max"])
        self.omega_max = float(spec["omega_max"])
        self.anchors = checkpoint.anchor_array(spec)
        self.n_anchors = self.anchors.shape[0]
        self.commands = checkpoint.commands(spec)
        self.actor_sees, self.phase_steps = checkpoint.sees(spec)
        self.input_size = checkpoint.actor_size(spec)
        self.extra = belief.extra_inputs(self.n_anchors, self.actor_sees, self.phase_steps)

    @classmethod
    def load(cls, name_or_path: Union[str, Path]) -> "NumpyPolicy":
        """A shipped policy (``"aul-is"``, ``"aul-eq"``, ``"aul-is-robust"``, ``"aul-is-drive"``; any case) or a
        checkpoint path."""
        header, leaves = checkpoint.read_raw(name_or_path)
        return cls(header["spec"], checkpoint.params_tree(header["spec"], leaves))

    def __call__(self, actor_obs) -> np.ndarray:
        obs = np.asarray(actor_obs, np.float32)
        check_observation(obs.shape, self.history, self.n_anchors, self.commands, self.extra)
        if not np.all(np.isfinite(obs)):
            raise ValueError("actor observation holds NaN or inf (RangeHistory holds lost readings)")
        return mode_action(self.params, obs)

    def command(self, actor_obs) -> tuple[float, float]:
        """The wheel command for one observation: forward speed v (m/s) and turn rate ω (rad/s)."""
        a = self(actor_obs)
        if a.ndim != 1:
            raise ValueError("command takes one observation; call the policy itself for a batch")
        return float(a[0]) * self.v_max, float(a[1]) * self.omega_max

    def inputs(self, tuning: Union[str, tracking.Tracker, None] = None) -> Union["RangeHistory", "ActorInputs"]:
        """A fresh observation builder sized for this policy: its anchors, H and K, and its
        limits to normalise the commands it is told were sent — a :class:`RangeHistory`, or for
        a policy that sees the filter or a phase clock an :class:`ActorInputs`, whose filter has
        the policy's training tuning unless ``tuning`` names another (a ranging kind of
        :data:`~jaxuwb.estimation.tracking.config.TUNED` or a ``Tracker``)."""
        ranges = RangeHistory(self.n_anchors, self.history, self.commands, self.v_max, self.omega_max)
        if self.actor_sees == "ranges" and not self.phase_steps:
            if tuning is not None:
                raise ValueError("this policy sees no filter: inputs() takes no tuning")
            return ranges
        tracker = None
        if self.actor_sees == "filter":
            trained, sequential, footprint = checkpoint.robot_filter(self.spec)
            tracker = TagTracker(self.anchors, trained if tuning is None else tuning, self.t_s, sequential, footprint)
        return ActorInputs(ranges, tracker, self.phase_steps)


class RangeHistory:
    """The actor's observation from a stream of readings (and, with ``commands`` = K > 0, of the
    commands sent): the ``history`` newest range vectors of ``n_anchors`` ranges (m), newest
    first, then the K newest commands as the policy's normalised actions (v/v_max, ω/ω_max,
    clipped to [−1, 1]; zeros before the first), newest first — the simulator's layout
    (:func:`jaxuwb.sim.dynamics.actor_observation`). A lost range (NaN, ±inf, negative, beyond
    :data:`MAX_RANGE` or ``None``) holds
    that anchor's last valid value, and :attr:`dropped` flags it; until every anchor has given
    one valid range, :attr:`ready` is False (the first valid one fills all of that anchor's
    slots, as an episode's first reading does in training). ``v_max`` (m/s) and ``omega_max``
    (rad/s) normalise the commands; :meth:`NumpyPolicy.inputs` fills them in."""

    def __init__(self, n_anchors: int, history: int, commands: int = 0, v_max: float = 1.0, omega_max: float = 1.0):
        self.n_anchors = _checks.integer("n_anchors", n_anchors, minimum=3, maximum=_checks.MAX_ANCHORS)
        self.history = _checks.integer("history", history, minimum=1, maximum=_checks.MAX_HISTORY)
        self.commands = _checks.integer("commands", commands, minimum=0, maximum=_checks.MAX_HISTORY)
        v_max = _checks.robot_number("v_max", v_max, owner="RangeHistory")
        omega_max = _checks.robot_number("omega_max", omega_max, owner="RangeHistory")
        self.limits = np.array([v_max, omega_max], np.float32)
        self.buffer = np.zeros((self.history, self.n_anchors), np.float32)
        self.sent_buffer = np.zeros((self.commands, 2), np.float32)
        self.seen = np.zeros(self.n_anchors, bool)
        self.dropped = np.zeros(self.n_anchors, bool)
        self.last_sent = np.zeros(2)  # the newest command sent, normalised (float64; zeros before the first)

    @property
    def ready(self) -> bool:
        return bool(self.seen.all())

    @property
    def latest(self) -> np.ndarray:
        """The newest range vector (N,), lost ranges held."""
        return self.buffer[0].copy()

    def push(self, reading) -> np.ndarray:
        """Add one reading (N values, metres; lost ones as NaN/inf/negative/None). Returns the
        dropped flags (N,)."""
        r = reading_array(reading, self.n_anchors)
        valid = bounds.usable(r)
        first = valid & ~self.seen
        self.buffer[:, first] = r[first]
        self.seen |= valid
        self.buffer = np.roll(self.buffer, 1, axis=0)
        self.buffer[0] = np.where(valid, r, self.buffer[1])
        self.dropped = ~valid
        return self.dropped.copy()

    def sent(self, v: float, omega: float) -> None:
        """Record the command the wheels were given this period: ``v`` (m/s) and ``omega``
        (rad/s), after any safety layer. A NaN entry counts as 0, as the simulator executes it;
        ``ValueError`` for anything but two real numbers."""
        for name, x in (("v", v), ("omega", omega)):
            if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
                raise ValueError(f"sent: {name} must be a real number (m/s, rad/s), got {x!r}")
        cmd = np.array([v, omega], np.float64)
        self.last_sent = np.where(np.isnan(cmd), 0.0, np.clip(cmd / self.limits, -1.0, 1.0))
        a = self.last_sent.astype(np.float32)
        if self.commands:
            self.sent_buffer = np.concatenate([a[None], self.sent_buffer[:-1]])

    def observation(self) -> np.ndarray:
        """The flat actor observation (N·H + 2K,): readings newest first, then commands newest first."""
        if not self.ready:
            raise ValueError(f"no valid range yet from anchor(s) {np.flatnonzero(~self.seen).tolist()}")
        return np.concatenate([self.buffer.reshape(-1), self.sent_buffer.reshape(-1)])


class ActorInputs:
    """The observation of an actor that sees more than its readings: a :class:`RangeHistory`
    (``ranges``), then — with a ``tracker`` (:class:`TagTracker`) — the filter's belief
    (:func:`jaxuwb.estimation.tracking.belief.features`), then — with ``phase_steps`` P > 0 — the phase
    clock, (sin, cos) of 2π·k/P at the k-th reading since the observation became ready: the
    simulator's layout (:func:`jaxuwb.sim.dynamics.actor_observation`). :meth:`NumpyPolicy.inputs`
    builds one; the loop is :class:`RangeHistory`'s, the filter stepping at each :meth:`push`:

        inputs = policy.inputs()
        every t_s seconds:
            inputs.push(reading)                  # the filter steps with the last command sent
            v, omega = policy.command(inputs.observation())
            inputs.sent(v, omega)

    The filter propagates with the period's odometry: ``push(reading, odometry=(v, ω))`` where
    the wheels report it, else the last command :meth:`sent` (clipped to the limits, NaN as 0:
    what the simulator's ideal robot executes)."""

    def __init__(self, ranges: RangeHistory, tracker: "TagTracker | None" = None, phase_steps: int = 0):
        self.ranges = ranges
        self.tracker = tracker
        self.phase_steps = _checks.integer("phase_steps", phase_steps, minimum=0, maximum=belief.MAX_PHASE_STEPS)
        self.step = -1  # readings since the observation became ready (−1: not yet)

    @property
    def ready(self) -> bool:
        return self.ranges.ready and (self.tracker is None or self.tracker.ready)

    @property
    def latest(self) -> np.ndarray:
        return self.ranges.latest

    @property
    def dropped(self) -> np.ndarray:
        return self.ranges.dropped

    def push(self, reading, odometry=None) -> np.ndarray:
        """Add one reading (N values, metres; lost ones as NaN/inf/negative/None) and step the
        filter with ``odometry`` (v m/s, ω rad/s) of the period just ended (``None``: the last
        command sent). Returns the dropped flags (N,)."""
        dropped = self.ranges.push(reading)
        if self.tracker is not None:
            odo = self.ranges.last_sent * self.ranges.limits.astype(np.float64) if odometry is None else odometry
            if self.tracker.ready or not dropped.any():  # the filter starts from a complete reading
                self.tracker.step(reading, odo)
        if self.ready:
            self.step += 1
        return dropped

    def sent(self, v: float, omega: float) -> None:
        """Record the command the wheels were given this period (m/s, rad/s), as
        :meth:`RangeHistory.sent`; it is also the filter's next odometry."""
        self.ranges.sent(v, omega)

    def observation(self) -> np.ndarray:
        """The flat actor observation: readings, commands, belief features, phase clock."""
        parts = [self.ranges.observation()]
        if self.tracker is not None:
            if not self.tracker.ready:
                raise ValueError("the filter has not started: it starts from a reading with every range valid")
            parts.append(belief.features(self.tracker.state, self.ranges.n_anchors))
        if self.phase_steps:
            parts.append(belief.phase(self.step, self.phase_steps))
        return np.concatenate(parts).astype(np.float32)


def trilaterate(
    ranges, anchors, iterations: int = DEFAULT_ITERATIONS, damping: float = DEFAULT_DAMPING
) -> tuple[np.ndarray, np.ndarray]:
    """The per-step NLLS fix in numpy, the simulator's own algorithm
    (:func:`jaxuwb.estimation.trilateration.solve_components`, in float64): ranges (…, N) in
    metres to ``anchors`` (N, 2) → position (…, 2) in the anchors' frame and a converged flag
    (…). Invalid ranges (NaN, inf, negative, beyond :data:`MAX_RANGE`) give ``converged=False``
    and a finite position; never NaN. ``ValueError`` for anchors with no 2-D fix (fewer than
    three, duplicate or collinear: :func:`jaxuwb.geometry.anchors.layout`) and for fewer than one
    iteration."""
    a = _anchors.layout(anchors, name="trilaterate")
    iterations = _checks.integer("iterations", iterations, minimum=1)
    damping = _checks.number("damping", damping, minimum=0.0)
    d = np.asarray(ranges, np.float64)
    if d.ndim < 1 or d.shape[-1] != a.shape[0]:
        raise ValueError(f"ranges must have shape (..., {a.shape[0]}), got {d.shape}")
    valid = np.all(bounds.usable(d), axis=-1)
    d = np.where(np.isfinite(d) & (d <= MAX_RANGE), np.maximum(d, 0.0), 0.0)
    with np.errstate(all="ignore"):  # a singular geometry gives inf/NaN, flagged and replaced below
        x, y, ok = solve_components(tuple(d[..., i] for i in range(a.shape[0])), a, iterations, damping, xp=np)
    p = np.stack([x, y], axis=-1)
    finite = np.all(np.isfinite(p), axis=-1)
    return np.where(finite[..., None], p, 0.0), valid & ok & finite
