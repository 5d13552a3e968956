"""The limit of a controller, by trajectory optimisation: the open-loop floor.

For one TagBot motion, known in advance, the AnchorBot's whole action sequence (T actions, open
loop) is optimised by gradient through the simulator and the onboard tracking filter
(:attr:`EnvConfig.smooth`: the differentiable step), over a fixed set of noise realizations; it is
then scored, as every method is, on fresh ones (:func:`score`). A causal controller knows less
(neither the tag's path nor its future), so it can hardly do much better than this sequence: the
floor says how far a target such as 0.9× the weave is from possible.

The objective is the quantity a table reports: the mean over steps and realizations of the
filter's error ‖p̂ − p‖ (m), plus ``collision_weight`` × the mean of a soft collision indicator
σ((d_m + clearance − ‖p‖)/w), w = ``collision_width``: 1 cm, so that the term is negligible from
about 10 cm outside the disk and the floor may hold the tag as close as a collision allows.
The actions are tanh of free parameters, so they stay in [−1, 1]; Adam on those, each gradient's
non-finite entries skipped, and the best iterate on the optimisation realizations is kept (never
the scoring ones). The search starts from a controller's own actions on one realization
(:func:`best_start`: the best of several, by default the weave ``GEO-IS-tracking`` and the
shipped policy ``AUL-IS-robust``), so it refines the best known laws.

An open-loop sequence needs a deterministic robot: with slip (``Actuation.slip``) the same
actions drive different paths, and :func:`optimise` refuses such an env.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.assessment import evaluation
from jaxuwb.control.methods import Controller, controller
from jaxuwb.estimation.tracking import onboard
from jaxuwb.sim import dynamics
from jaxuwb.sim.config import EnvConfig
from jaxuwb.sim.reward import safe_norm, sigmoid
from jaxuwb.sim.scenarios import TagMotion


@dataclasses.dataclass(frozen=True)
class FloorConfig:
    """realizations: noise realizations the sequence is optimised over; iterations: Adam steps;
    learning_rate: Adam's step on the pre-tanh actions; collision_weight: metres of mean error one
    unit of the soft collision fraction costs; clearance (m): the soft indicator is ½ at
    ``d_m + clearance``; collision_width (m): its transition width; chunk: iterations per program
    call (one progress line each); seed: the optimisation realizations' keys
    (``fold_in(PRNGKey(seed), 1)``: never the evaluation's ``PRNGKey(seed)`` split)."""

    realizations: int = 64
    iterations: int = 300
    learning_rate: float = 0.005
    collision_weight: float = 10.0
    clearance: float = 0.0
    collision_width: float = 0.01
    chunk: int = 10
    seed: int = 0

    def __post_init__(self):
        for name in ("realizations", "iterations", "chunk"):
            object.__setattr__(self, name, _checks.integer(f"FloorConfig.{name}", getattr(self, name), minimum=1))
        for name in ("learning_rate", "collision_weight", "clearance", "collision_width"):
            strict = name in ("learning_rate", "collision_width")
            value = _checks.number(f"FloorConfig.{name}", getattr(self, name), minimum=0.0, strict=strict)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "seed", _checks.seed(self.seed))


class Floor(NamedTuple):
    """What :func:`optimise` found: ``actions`` (T, 2) in [−1, 1]; ``history`` (iterations, 3):
    per iteration the objective, the mean filter error (m) and the soft collision fraction on the
    optimisation realizations; ``best``: the iteration whose actions are kept; ``seconds``."""

    actions: np.ndarray
    history: np.ndarray
    best: int
    seconds: float


def open_loop(env: EnvConfig, actions, name: str = "open-loop") -> Controller:
    """A controller that executes ``actions`` (T, 2) in [−1, 1] in turn, whatever it reads
    (:func:`jaxuwb.assessment.evaluation.rollout` runs it for T steps)."""
    actions = np.asarray(actions, np.float32)
    if actions.ndim != 2 or actions.shape[1] != 2 or actions.shape[0] < 1:
        raise ValueError(f"actions must have shape (T, 2), got {actions.shape}")
    if not np.all(np.isfinite(actions)) or np.abs(actions).max() > 1.0:
        raise ValueError("actions must be finite and in [−1, 1]")
    return Controller(name, env, None, jnp.asarray(actions))


def _differentiable(env: EnvConfig) -> EnvConfig:
    if env.slipping:
        raise ValueError("an open-loop sequence needs a deterministic robot; this env's actuation slips")
    if env.vary is not None:
        raise ValueError("trajectory optimisation runs on one env's numbers; this env varies them (EnvConfig.vary)")
    return dataclasses.replace(env, smooth=True, onboard_filter=True)


def start_actions(
    method: str, noise, motion: TagMotion, env: EnvConfig, duration: float = evaluation.DURATION_S, seed: int = 0
) -> np.ndarray:
    """``method``'s normalised actions (T, 2) on one realization of ``motion`` under ``noise``:
    where :func:`optimise` starts on ``env``, whose body, period and limits the method must share."""
    ctrl = controller(method, noise)
    for name in ("anchor_array", "t_s", "v_max", "omega_max"):
        if not np.array_equal(np.asarray(getattr(ctrl.env, name)), np.asarray(getattr(env, name))):
            raise ValueError(f"{ctrl.name} drives another body or timing than the floor's env ({name} differs)")
    r = evaluation.rollout(ctrl, motion, 1, seed, duration)
    scale = np.array([env.v_max, env.omega_max], np.float32)
    return np.clip(np.asarray(r.command)[0, 1:] / scale, -1.0, 1.0)


def optimisation_keys(config: FloorConfig) -> jax.Array:
    """The noise keys (R, 2) the sequence is optimised over: ``fold_in(PRNGKey(seed), 1)`` split,
    never the evaluation's ``split(PRNGKey(seed), n)``."""
    return jax.random.split(jax.random.fold_in(jax.random.PRNGKey(config.seed), 1), config.realizations)


def objective_terms(actions: jax.Array, motion: TagMotion, keys: jax.Array, env: EnvConfig, config: FloorConfig):
    """(mean filter error (m), mean soft collision indicator) of ``actions`` (T, 2) over the
    realizations ``keys`` (R, 2), on the differentiable ``env`` (smooth, filter onboard), with
    ``config``'s clearance and collision width."""
    p = env.params()

    def one(key):
        s0 = dynamics.reset_with_motion(key, motion, env)

        def body(s, a):
            s, _, _ = dynamics.step(s, a, env)
            return s, (safe_norm(onboard.estimate(s.track)[0] - s.tag), safe_norm(s.tag))

        _, (err, dist) = jax.lax.scan(body, s0, actions)
        err = jnp.concatenate([safe_norm(onboard.estimate(s0.track)[0] - s0.tag)[None], err])
        dist = jnp.concatenate([safe_norm(s0.tag)[None], dist])
        hit = sigmoid((p.d_m + config.clearance - dist) / config.collision_width)
        return err.mean(), hit.mean()

    err, hit = jax.vmap(one)(keys)
    return err.mean(), hit.mean()


@functools.lru_cache(maxsize=8)
def _adam_chunk(config: FloorConfig, env: EnvConfig, steps: int):
    """``steps`` Adam iterations as one jitted program (cached per config, env and length)."""
    b1, b2, eps = 0.9, 0.999, 1e-8

    def loss(z, motion, keys):
        err, hit = objective_terms(jnp.tanh(z), motion, keys, env, config)
        return err + config.collision_weight * hit, (err, hit)

    grad = jax.value_and_grad(loss, has_aux=True)

    def one(carry, _, motion, keys):
        z, m, v, t, best_z, best_f = carry
        (f, (err, hit)), g = grad(z, motion, keys)
        g = jnp.where(jnp.isfinite(g), g, 0.0)
        t = t + 1
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        better = f < best_f
        best_z, best_f = jnp.where(better, z, best_z), jnp.where(better, f, best_f)
        step = config.learning_rate * (m / (1 - b1**t)) / (jnp.sqrt(v / (1 - b2**t)) + eps)
        return (z - step, m, v, t, best_z, best_f), jnp.stack([f, err, hit])

    @jax.jit
    def run(carry, motion, keys):
        return jax.lax.scan(lambda c, x: one(c, x, motion, keys), carry, None, length=steps)

    return run


def optimise(
    env: EnvConfig,
    motion: TagMotion,
    start,
    config: FloorConfig = FloorConfig(),
    progress: Optional[Callable[[str], None]] = print,
) -> Floor:
    """The open-loop action sequence for ``motion`` on ``env`` (the evaluation env of the body it
    drives) from ``start`` (T, 2) in [−1, 1] (:func:`start_actions`), by ``config``; ``progress``
    gets a line per chunk with the objective and an ETA (``None``: silent)."""
    start = np.asarray(open_loop(env, start).params)
    smooth = _differentiable(env)
    keys = optimisation_keys(config)
    z = jnp.arctanh(jnp.clip(jnp.asarray(start), -0.995, 0.995))
    zeros = jnp.zeros_like(z)
    carry = (z, zeros, zeros, jnp.int32(0), z, jnp.float32(jnp.inf))
    t0, rows, done = time.perf_counter(), [], 0
    while done < config.iterations:
        n = min(config.chunk, config.iterations - done)
        carry, hist = _adam_chunk(config, smooth, n)(carry, motion, keys)
        rows.append(np.asarray(hist))
        done += n
        if progress is not None:
            elapsed = time.perf_counter() - t0
            f, err, hit = rows[-1][-1]
            eta = elapsed / done * (config.iterations - done)
            progress(
                f"  iteration {done}/{config.iterations}: objective {f:.4f} (error {100 * err:.2f} cm, "
                f"soft collisions {hit:.4f})  {elapsed:.0f} s, ETA {eta:.0f} s"
            )
    history = np.concatenate(rows)
    # the last iterate's value is known only after one more evaluation: keep the best one seen
    best_z = carry[4]
    best = int(np.argmin(history[:, 0]))
    return Floor(np.asarray(jnp.tanh(best_z)), history, best, time.perf_counter() - t0)


def best_start(
    env: EnvConfig,
    motion: TagMotion,
    starts: dict,
    config: FloorConfig = FloorConfig(),
    progress: Optional[Callable[[str], None]] = print,
) -> tuple[str, dict]:
    """:func:`optimise` from each of ``starts`` (name → actions (T, 2)): the name whose result has
    the lowest objective on the optimisation realizations (never the scoring ones), and every
    result by name. A descent finds a local optimum near where it starts, so the floor is the
    best of several starts."""
    if not starts:
        raise ValueError("best_start needs at least one start")
    floors = {}
    for name, actions in starts.items():
        if progress is not None:
            progress(f" from {name}'s actions")
        floors[name] = optimise(env, motion, actions, config, progress)
    return min(floors, key=lambda n: floors[n].history[floors[n].best, 0]), floors


class Score(NamedTuple):
    """One sequence (or method) on a cell: :class:`~jaxuwb.assessment.evaluation.CellStats` of the
    filtered error, and how it holds the tag from 5 s on (mean distance m, bearing spread °)."""

    stats: evaluation.CellStats
    distance_m: float
    bearing_sd_deg: float
    rollout: evaluation.Rollout


def score(
    ctrl: Controller,
    motion: TagMotion,
    n_realizations: int = 200,
    seed: int = 0,
    estimator: str = "ekf",
    duration: float = evaluation.DURATION_S,
    hold_after: float = 5.0,
) -> Score:
    """``ctrl`` (an :func:`open_loop` sequence or any method's controller) on ``n_realizations``
    realizations of ``motion`` over ``duration`` s (the evaluation's keys,
    ``split(PRNGKey(seed), n)``: the same realizations every method is scored on) with
    ``estimator``; the hold is measured from ``hold_after`` s on
    (:func:`~jaxuwb.assessment.evaluation.holding`)."""
    r = evaluation.rollout(ctrl, motion, n_realizations, seed, duration, estimator)
    d, sd = evaluation.holding(r.tag, ctrl.env.t_s, hold_after)
    return Score(evaluation.CellStats.of(r.error, r.collision, r.converged), d, sd, r)
