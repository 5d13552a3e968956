"""Evaluation of localization methods on the paper's scenarios (design §8).

Each realization: the AnchorBot starts at the origin with θ = 0, the TagBot follows the
scenario for 30 s (300 steps), and at every step — including the first reading at t = 0 —
the tag is estimated with the NLLS from that step's noisy ranges. The MLE of a cell is
the mean of ‖p̂ − p‖ over all steps of all realizations (reported with its standard
deviation, in cm). Episodes do not end on collision; the fraction of steps in collision
is reported. All realizations run in one jitted, vmapped ``lax.scan``.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any, Callable, NamedTuple, Union

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.estimation.nlls import nlls
from jaxuwb.geometry import anchors as _layouts
from jaxuwb.sensing.noise import noise_model
from jaxuwb.sim import dynamics
from jaxuwb.sim.actuation import actuation_model
from jaxuwb.sim.config import EnvConfig
from jaxuwb.sim.params import EnvParams
from jaxuwb.sim.reward import in_collision
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, SCENARIOS, TagMotion, scenario

#: Method names (design §1): static (SUL) or learned active (AUL), equilateral or isosceles;
#: plus GEO-IS, the geometric active baseline of :mod:`jaxuwb.control.geometric` (not in the paper).
METHODS: tuple[str, ...] = ("SUL-EQ", "SUL-IS", "AUL-EQ", "AUL-IS", "GEO-IS", "AUL-IS-robust")
#: The non-learned methods exist for every named layout (``SUL-RT``, ``GEO-SQ``, …), and — given a
#: robot description (:mod:`jaxuwb.sim.robot`) — as plain ``SUL`` and ``GEO`` on that robot.
GENERIC_METHODS: tuple[str, ...] = tuple(f"{k}-{n}" for k in ("SUL", "GEO") for n in _layouts.LAYOUTS)
ROBOT_METHODS: tuple[str, ...] = ("SUL", "GEO")
_BY_UPPER = {m.upper(): m for m in METHODS + GENERIC_METHODS}
DISTANCES_M: tuple[float, ...] = (0.70, 0.85, 1.00, 1.50, 2.00)
#: Length of every evaluation episode (design §8), seconds.
DURATION_S = 30.0
#: :func:`evaluate` runs at most this many realizations per program call (bounded memory) …
CHUNK = 2048
#: … and at most this many in all (their per-step errors are kept: ≈ 120 MB at 30 s).
MAX_REALIZATIONS = 100_000

#: act(params, actor_obs (3H,)) → action (2,)
Act = Callable[[Any, jax.Array], jax.Array]


class Controller(NamedTuple):
    """How a method drives the AnchorBot: its env (anchors, limits), ``act`` and ``act``'s params."""

    name: str
    env: EnvConfig
    act: Act
    params: Any


def still(params, obs):
    """The static methods' act: zero command, whatever the observation."""
    del params
    return jnp.zeros(obs.shape[:-1] + (2,), obs.dtype)


def controller(method: Union[str, Path], noise="paper", actuation=None, robot=None) -> Controller:
    """The controller for a method name of :data:`METHODS` (any case) or a policy checkpoint
    path, evaluated under ranging model ``noise`` (``"paper"`` — design §8's evaluation, the
    default whatever a policy trained on — ``"realistic"``, ``"randomized"``, a model, or
    ``None``: the checkpoint's training model) and ``actuation`` (``"ideal"``, ``"realistic"``,
    an :class:`~jaxuwb.sim.actuation.Actuation`, or ``None``: the method's own). Everything else —
    anchors, limits, t_s, history — is the method's (a checkpoint's stored ``EnvConfig``).

    A checkpoint's controller runs in the checkpoint's own :class:`EnvConfig` (with
    collisions not ending the episode). Cached — by name, or by path together with the
    file's size and modification time, so a rewritten checkpoint is read again — and
    repeated evaluations of one method reuse one compiled rollout.

    ``robot`` (a :class:`~jaxuwb.sim.robot.Robot`): evaluate on that robot — ``"SUL"`` and ``"GEO"``
    run on its anchors, footprint, limits and period, and a checkpoint must have been trained
    for it (``ValueError`` otherwise); ``noise=None`` then means the robot's own ranging model.
    """
    if robot is not None:
        noise = robot.noise if noise is None else noise
        actuation = robot.actuation if actuation is None else actuation
    overrides = {} if noise is None else dict(noise=noise_model(noise))
    if actuation is not None:
        overrides["actuation"] = actuation_model(actuation)
    model = tuple(sorted(overrides.items()))
    if robot is not None and isinstance(method, str):
        on_robot = {k: k for k in ROBOT_METHODS} | {f"{k}-{robot.name}".upper(): k for k in ROBOT_METHODS}
        if method.upper() in on_robot:  # "SUL", or the name it reports: "SUL-<robot name>"
            return _controller(on_robot[method.upper()], None, model, robot)
    if isinstance(method, str) and method.upper() in _BY_UPPER:
        if robot is not None:
            raise ValueError(
                f"{method}: with a robot description the methods are {', '.join(ROBOT_METHODS)} "
                "or checkpoints trained for that robot"
            )
        return _controller(_BY_UPPER[method.upper()], None, model, None)
    if isinstance(method, Path) or (isinstance(method, str) and method.endswith(".npz")):
        path = Path(method)
        st = path.stat() if path.is_file() else None
        return _controller(str(method), None if st is None else (st.st_size, st.st_mtime_ns, st.st_ino), model, robot)
    valid = f"{', '.join(ROBOT_METHODS)} (on the robot)" if robot is not None else ", ".join(METHODS + GENERIC_METHODS)
    raise ValueError(f"unknown method {method!r}; valid: {valid} or a checkpoint path (.npz)")


@functools.lru_cache(maxsize=64)
def _controller(method: str, identity, overrides: tuple, robot) -> Controller:
    del identity  # part of the cache key only
    eval_env = dict(terminate_on_collision=False) | dict(overrides)
    if method in ROBOT_METHODS + METHODS + GENERIC_METHODS:
        kind = method.split("-")[0]
        if robot is not None:
            env = robot.env_config(EnvConfig(**eval_env))
            method = f"{kind}-{robot.name}"
        else:
            env = EnvConfig(anchors=method.split("-")[1], **eval_env)
        if kind == "SUL":
            return Controller(method, env, still, None)
        if kind == "GEO":
            from jaxuwb.control import geometric

            return Controller(method, env, geometric.make_act(env, geometric.default_params(env)), None)
        source = method.lower()  # a shipped policy: aul-is, aul-eq, aul-is-robust
    else:
        source = method
    from jaxuwb.control import policy as _policy

    pol = _policy.load(source)
    env = pol.spec.env_config(**eval_env)
    if robot is not None and not robot.matches(env):
        raise ValueError(
            f"{method} was trained for another robot than {robot.name!r} (anchors, footprint, d_m, "
            "limits or t_s differ)"
        )
    return Controller(str(method), env, pol.apply, pol.params)


class Rollout(NamedTuple):
    """Per realization and time step (R, T+1, …): true tag and estimate in B (m), AnchorBot pose in W,
    collision flag, NLLS converged flag."""

    tag: jax.Array
    estimate: jax.Array
    pose: jax.Array
    collision: jax.Array
    converged: jax.Array

    @property
    def error(self) -> jax.Array:
        return jnp.linalg.norm(self.estimate - self.tag, axis=-1)


@functools.partial(jax.jit, static_argnames=("env", "act", "steps", "batched"))
def _rollout(
    params,
    env_params: EnvParams,
    motions: TagMotion,
    keys: jax.Array,
    *,
    env: EnvConfig,
    act: Act,
    steps: int,
    batched: bool,
) -> Rollout:
    """Realizations batched over a leading axis of ``motions`` and ``keys`` (and of
    ``env_params`` where ``batched``). ``env`` is a skeleton: one program per structure."""
    anchors = jnp.asarray(env.anchor_array, jnp.float32)

    def one(motion, key, p):
        s0 = dynamics.reset_with_motion(key, motion, env, p)

        def body(s, _):
            a = act(params, s.history.reshape(-1))
            s, _, col = dynamics.step(s, a, env, p)
            return s, (s.tag, s.history[0], s.pose, col)

        _, (tag, ranges, pose, col) = jax.lax.scan(body, s0, None, length=steps)
        cat = lambda first, rest: jnp.concatenate([first[None], rest])  # noqa: E731
        return (
            cat(s0.tag, tag),
            cat(s0.history[0], ranges),
            cat(s0.pose, pose),
            cat(in_collision(s0.tag, dynamics.numbers(s0, env, p)), col),
        )

    tag, ranges, pose, col = jax.vmap(one, in_axes=(0, 0, 0 if batched else None))(motions, keys, env_params)
    est = nlls(ranges, anchors)
    return Rollout(tag, est.position, pose, col, est.converged)


def steps_for(duration: float, t_s: float) -> int:
    """Control steps in ``duration`` seconds at period ``t_s`` (a rollout has this many plus t = 0)."""
    duration = _checks.number("duration", duration, minimum=0.0, strict=True)
    steps = int(round(duration / t_s))
    if steps < 1:
        raise ValueError(f"duration {duration} s is shorter than one control period ({t_s} s)")
    return steps


def rollout_cells(
    ctrl: Controller, motions: list[TagMotion], n_realizations: int, seed: int = 0, duration: float = DURATION_S
) -> Rollout:
    """``n_realizations`` of each motion in one program → fields shaped (len(motions), R, T+1, …),
    T = ``duration`` / the controller's t_s.

    Every cell uses the same noise keys, ``split(PRNGKey(seed), n_realizations)`` (common
    random numbers), so a cell's numbers do not depend on which other cells run with it.
    """
    m = len(motions)
    keys = jax.random.split(jax.random.PRNGKey(seed), n_realizations)
    stacked = jax.tree.map(lambda *xs: jnp.repeat(jnp.stack(xs), n_realizations, axis=0), *motions)
    r = rollout_batch(ctrl, stacked, jnp.tile(keys, (m, 1)), duration)
    return Rollout(*(x.reshape((m, n_realizations) + x.shape[1:]) for x in r))


def rollout_batch(
    ctrl: Controller,
    motions: TagMotion,
    keys: jax.Array,
    duration: float = DURATION_S,
    env_params: EnvParams | None = None,
) -> Rollout:
    """One realization per (motion, key) pair: ``motions`` batched on a leading axis (B, …),
    ``keys`` raw noise keys (B, 2) → fields shaped (B, T+1, …).

    The environment's numbers are ``ctrl.env.params()`` unless ``env_params`` is given: one
    :class:`~jaxuwb.sim.params.EnvParams` for all, or a batch of them (leading axis B, see
    :func:`jaxuwb.sim.params.stack`) of the controller's structure — a sweep in one program. The
    program is compiled once per structure (``ctrl.env.skeleton()``), so changing only numbers
    (σ, NLOS rates, limits, …) reuses it. The duration is counted in ``ctrl.env.t_s``."""
    batched = False
    if env_params is None:
        env_params = ctrl.env.params()
    else:
        if not isinstance(env_params, EnvParams):
            raise ValueError(f"env_params must be an EnvParams (EnvConfig.params()), got {type(env_params).__name__}")
        ref = jax.tree.structure(ctrl.env.params())
        if jax.tree.structure(env_params) != ref:
            raise ValueError(
                "env_params do not match the controller's structure (its ranging model kind); "
                "build them with the same kind of EnvConfig"
            )
        ndim = {np.ndim(x) for x in jax.tree.leaves(env_params)}
        batched = ndim == {1}
        if not (batched or ndim == {0}):
            raise ValueError("env_params must be scalars, or all batched on one leading axis")
        if batched and np.shape(env_params.t_s)[0] != keys.shape[0]:
            raise ValueError(
                f"batched env_params have {np.shape(env_params.t_s)[0]} entries for {keys.shape[0]} realizations"
            )
    return _rollout(
        ctrl.params,
        env_params,
        motions,
        keys,
        env=ctrl.env.skeleton(with_motion=False),
        act=ctrl.act,
        steps=steps_for(duration, ctrl.env.t_s),
        batched=batched,
    )


def rollout(
    ctrl: Controller, motion: TagMotion, n_realizations: int, seed: int = 0, duration: float = DURATION_S
) -> Rollout:
    """Run ``n_realizations`` noisy realizations of one motion under ``ctrl`` for ``duration`` s."""
    return Rollout(*(x[0] for x in rollout_cells(ctrl, [motion], n_realizations, seed, duration)))


@dataclasses.dataclass(frozen=True)
class CellStats:
    """Statistics of one cell's localization error over all steps of all realizations (cm),
    the fraction of steps in collision and of NLLS fixes flagged not converged."""

    mu_cm: float
    sigma_cm: float
    median_cm: float
    p95_cm: float
    collision_fraction: float
    nonconverged_fraction: float

    @classmethod
    def of(cls, error, collision, converged) -> "CellStats":
        """From one cell's error (m), collision and converged flags (any matching shapes)."""
        e = 100 * np.asarray(error, np.float64)
        return cls(
            float(e.mean()),
            float(e.std()),
            float(np.median(e)),
            float(np.percentile(e, 95)),
            float(np.mean(np.asarray(collision))),
            float(1.0 - np.mean(np.asarray(converged))),
        )


def cell_rows(r: Rollout, labels: list[dict]) -> list[dict]:
    """One row per cell of a :func:`rollout_cells` result (leading axis: the cells): ``labels[i]``
    followed by cell i's :class:`CellStats` fields — what every results table is made of."""
    err, col, conv = np.asarray(r.error), np.asarray(r.collision), np.asarray(r.converged)
    if len(labels) != err.shape[0]:
        raise ValueError(f"{len(labels)} labels for {err.shape[0]} cells")
    return [{**lab, **dataclasses.asdict(CellStats.of(err[i], col[i], conv[i]))} for i, lab in enumerate(labels)]


@dataclasses.dataclass(frozen=True)
class EvalResult(CellStats):
    """One table cell: :class:`CellStats` of ``method`` on ``scenario`` at ``distance`` m."""

    method: str = ""
    scenario: str = ""
    distance: float = 0.0
    n_realizations: int = 0


def evaluate(
    method: Union[str, Path],
    scenario_name: str,
    distance: float,
    n_realizations: int = 1000,
    seed: int = 0,
    duration: float = DURATION_S,
    noise="paper",
    actuation=None,
    robot=None,
) -> EvalResult:
    """MLE of ``method`` on scenario ``scenario_name`` at spawn ``distance`` metres over
    ``duration`` seconds (design §5, §8), under ranging model ``noise`` (default the paper's) and
    robot model ``actuation`` (default the method's own), on ``robot`` if given (see :func:`controller`)."""
    if scenario_name not in SCENARIOS + HELDOUT_SCENARIOS:
        raise ValueError(f"unknown scenario {scenario_name!r}; valid: {', '.join(SCENARIOS + HELDOUT_SCENARIOS)}")
    n_realizations = _checks.integer("n_realizations", n_realizations, minimum=1)
    if n_realizations > MAX_REALIZATIONS:
        raise ValueError(
            f"n_realizations must be <= {MAX_REALIZATIONS:,} (errors of every step are kept for the "
            f"median and 95th percentile), got {n_realizations:,}"
        )
    ctrl = controller(method, noise, actuation, robot)
    motion = scenario(scenario_name, distance, duration)
    keys = jax.random.split(jax.random.PRNGKey(seed), n_realizations)
    parts = []
    for lo in range(0, n_realizations, CHUNK):  # bounded device memory: CHUNK realizations per program call
        k = keys[lo : lo + CHUNK]
        n = k.shape[0]
        k = jnp.concatenate([k, jnp.repeat(k[-1:], CHUNK - n, axis=0)]) if n_realizations > CHUNK else k
        size = k.shape[0]
        batch = jax.tree.map(lambda x, size=size: jnp.repeat(x[None], size, axis=0), motion)
        r = rollout_batch(ctrl, batch, k, duration)
        parts.append((np.asarray(r.error[:n], np.float32), np.asarray(r.collision[:n]), np.asarray(r.converged[:n])))
    error, collision, converged = (np.concatenate(p) for p in zip(*parts))
    stats = CellStats.of(error, collision, converged)
    return EvalResult(
        **dataclasses.asdict(stats),
        method=ctrl.name,
        scenario=scenario_name,
        distance=float(distance),
        n_realizations=n_realizations,
    )
