"""Evaluation of localization methods on the paper's scenarios (design §8).

Each realization: the AnchorBot starts at the origin with θ = 0, the TagBot follows the
scenario for 30 s (300 steps), and at every step — including the first reading at t = 0 —
the tag is estimated with the NLLS from that step's noisy ranges. The MLE of a cell is
the mean of ‖p̂ − p‖ over all steps of all realizations (reported with its standard
deviation, in cm). Episodes do not end on collision; the fraction of steps in collision
is reported. All realizations run in one jitted, vmapped ``lax.scan``
(:mod:`jaxuwb.assessment.rollouts`, whose names this module also offers).

:func:`runs` is the one entry point every table goes through: the campaign, the safety table,
the studies, :func:`score` (a table's rows) and :func:`evaluate` (one cell by name).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import NamedTuple, Union

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks
from jaxuwb.assessment.rollouts import (  # the rollouts, the evaluation's own face for users
    DURATION_S,
    Rollout,
    holding,
    reestimate,
    rollout,
    rollout_batch,
    rollout_cells,
    rollout_keyed,
    steps_for,
)
from jaxuwb.control.methods import Controller, controller
from jaxuwb.estimation import estimators
from jaxuwb.estimation.tracking.onboard import sensing
from jaxuwb.safety import barrier, shielding
from jaxuwb.sim.scenarios import HELDOUT_SCENARIOS, SCENARIOS, TagMotion, scenario

__all__ = [
    "CHUNK",
    "DISTANCES_M",
    "DURATION_S",
    "MAX_REALIZATIONS",
    "METHODS",
    "ROBOT_METHODS",
    "CellRuns",
    "CellStats",
    "EvalResult",
    "Rollout",
    "cell_rows",
    "controller",
    "evaluate",
    "holding",
    "reestimate",
    "rollout",
    "rollout_batch",
    "rollout_cells",
    "rollout_keyed",
    "runs",
    "score",
    "sensing",
    "steps_for",
]

#: The methods of the evaluation table (design §1): static (SUL) and learned active (AUL),
#: equilateral or isosceles, plus GEO-IS, the geometric active baseline (not in the paper).
#: Every registered method (:data:`jaxuwb.control.methods.METHODS`) evaluates the same way.
METHODS: tuple[str, ...] = ("SUL-EQ", "SUL-IS", "AUL-EQ", "AUL-IS", "GEO-IS", "AUL-IS-robust")
#: The methods that run on a robot description (:mod:`jaxuwb.sim.robot`).
ROBOT_METHODS: tuple[str, ...] = ("SUL", "GEO")
DISTANCES_M: tuple[float, ...] = (0.70, 0.85, 1.00, 1.50, 2.00)
#: :func:`runs` runs at most this many realizations per program call (bounded memory) …
CHUNK = 2048
#: … and at most this many in all (the per-step errors of every realization are kept).
MAX_REALIZATIONS = 100_000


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


def cell_rows(r: Rollout | CellRuns, labels: list[dict]) -> list[dict]:
    """One row per cell of a :func:`rollout_cells` result or a :class:`CellRuns` (leading axis: the
    cells; what either records of ``error``, ``collision`` and ``converged``): ``labels[i]``
    followed by cell i's :class:`CellStats` fields — what every results table is made of."""
    err, col, conv = np.asarray(r.error), np.asarray(r.collision), np.asarray(r.converged)
    if len(labels) != err.shape[0]:
        raise ValueError(f"{len(labels)} labels for {err.shape[0]} cells")
    return [{**lab, **dataclasses.asdict(CellStats.of(err[i], col[i], conv[i]))} for i, lab in enumerate(labels)]


class CellRuns(NamedTuple):
    """Per cell, realization and step (cells, R, T+1): the error (m), the collision and converged
    flags, and where a collision monitor ran its zone (an index of
    :data:`jaxuwb.safety.monitor.ZONES`) and the tag's distance (m), else ``None``."""

    error: np.ndarray
    collision: np.ndarray
    converged: np.ndarray
    zone: np.ndarray | None = None
    distance: np.ndarray | None = None


def runs(
    ctrl: Controller,
    motions: list[TagMotion],
    n_realizations: int,
    seed: int = 0,
    estimated_by: tuple[str, ...] = ("nlls",),
    duration: float = DURATION_S,
) -> dict[str, CellRuns]:
    """The evaluation's entry point: ``n_realizations`` of each of ``motions`` under ``ctrl`` for
    ``duration`` s, every cell with the same noise keys (``split(PRNGKey(seed), n_realizations)``:
    common random numbers), at most :data:`CHUNK` realizations per program call, and the tag
    estimated by each of ``estimated_by`` on the very same runs (the first in the program, the
    others from what it recorded, :func:`reestimate`). Returns ``{estimator: CellRuns}`` in that
    order. :func:`score`, :func:`evaluate`, the campaign, the safety table and the studies call it."""
    if len(motions) < 1:
        raise ValueError("motions must hold at least one TagMotion")
    n_realizations = _checks.integer("n_realizations", n_realizations, minimum=1)
    if n_realizations > MAX_REALIZATIONS:
        raise ValueError(
            f"n_realizations must be <= {MAX_REALIZATIONS:,} (errors of every step are kept for the "
            f"median and 95th percentile), got {n_realizations:,}"
        )
    names = list(dict.fromkeys(estimators.get(e)[0] for e in estimated_by))
    if not names:
        raise ValueError("estimated_by must name at least one estimator")
    keys = jax.random.split(jax.random.PRNGKey(_checks.seed(seed)), n_realizations)
    parts: dict[str, list[CellRuns]] = {e: [] for e in names}
    for lo in range(0, n_realizations, CHUNK):  # bounded device memory
        k = keys[lo : lo + CHUNK]
        n = k.shape[0]
        k = jnp.concatenate([k, jnp.repeat(k[-1:], CHUNK - n, axis=0)]) if n_realizations > CHUNK else k
        r = rollout_keyed(ctrl, motions, k, duration, names[0])
        zone = None if r.zone is None else np.asarray(r.zone)[:, :n]
        distance = None if r.zone is None else np.linalg.norm(np.asarray(r.tag), axis=-1)[:, :n]
        for e in names:
            got = r if e == names[0] else reestimate(ctrl, r, e)
            error, col, conv = (np.asarray(x)[:, :n] for x in (got.error, got.collision, got.converged))
            parts[e].append(CellRuns(error, col, conv, zone, distance))
    return {
        e: CellRuns(*(None if p[0][i] is None else np.concatenate([q[i] for q in p], axis=1) for i in range(5)))
        for e, p in parts.items()
    }


def score(
    ctrl: Controller,
    motions: list[TagMotion],
    labels: list[dict],
    n_realizations: int,
    seed: int = 0,
    estimated_by: tuple[str, ...] = ("nlls",),
    duration: float = DURATION_S,
) -> list[dict]:
    """A results table's rows from :func:`runs`: for each estimator, one row per motion,
    ``labels[i]`` with its ``estimator`` (kept where ``labels`` place that key) followed by the
    cell's :class:`CellStats` fields."""
    if len(labels) != len(motions):
        raise ValueError(f"{len(labels)} labels for {len(motions)} motions")
    out = []
    for e, c in runs(ctrl, motions, n_realizations, seed, estimated_by, duration).items():
        out += cell_rows(c, [{**lab, "estimator": e} for lab in labels])
    return out


@dataclasses.dataclass(frozen=True)
class EvalResult(CellStats):
    """One table cell: :class:`CellStats` of ``method`` on ``scenario`` at ``distance`` m."""

    method: str = ""
    scenario: str = ""
    distance: float = 0.0
    n_realizations: int = 0
    estimator: str = "nlls"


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
    estimator: str = "nlls",
    safety: barrier.SafetyLayer | bool | None = None,
) -> EvalResult:
    """MLE of ``method`` on scenario ``scenario_name`` at spawn ``distance`` metres over
    ``duration`` seconds (design §5, §8), under ranging model ``noise`` (default the paper's) and
    robot model ``actuation`` (default the method's own), on ``robot`` if given (see :func:`controller`),
    with the tag estimated by ``estimator`` (a name of :data:`jaxuwb.estimation.estimators.ESTIMATORS`;
    ``"nlls"``, the paper's per-step fix, by default), and its commands through the safety layer
    ``safety`` where given (:func:`jaxuwb.safety.shielding.shielded`; ``True``: the method's own
    tuning for the ranging kind of ``noise``, :func:`jaxuwb.safety.barrier.tuned`)."""
    if scenario_name not in SCENARIOS + HELDOUT_SCENARIOS:
        raise ValueError(f"unknown scenario {scenario_name!r}; valid: {', '.join(SCENARIOS + HELDOUT_SCENARIOS)}")
    ctrl = controller(method, noise, actuation, robot)
    if safety is True:
        ctrl = shielding.shielded(ctrl)
    elif safety is not None and safety is not False:
        ctrl = shielding.shielded(ctrl, safety)
    motion = scenario(scenario_name, distance, duration)
    ((estimator, c),) = runs(ctrl, [motion], n_realizations, seed, (estimator,), duration).items()
    stats = CellStats.of(c.error[0], c.collision[0], c.converged[0])
    return EvalResult(
        **dataclasses.asdict(stats),
        method=ctrl.name,
        scenario=scenario_name,
        distance=float(distance),
        n_realizations=int(c.error.shape[1]),
        estimator=estimator,
    )
