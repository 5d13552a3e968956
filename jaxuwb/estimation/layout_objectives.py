"""Layout objectives: the NLLS fix's error over a region of tag positions, as a differentiable
function of the anchor layout, under a ranging model — analytic and Monte-Carlo — and the named
objectives that :func:`jaxuwb.geometry.layout_design.optimise` minimises.

**Analytic form** (the GDOP form): the first-order error of the (unweighted) NLLS fix. Near the
truth the fix moves by K n for range errors n, K = (HᵀH)⁻¹Hᵀ; with per-range error means μ and
variances V, E‖p̂ − p‖² ≈ tr(K V Kᵀ) + ‖K μ‖², and the error is its square root (an RMSE, m).
Under the paper's model (μ = 0, V = σ²I) it is exactly σ·GDOP, the CRLB. Under a realistic model
every term of :class:`~jaxuwb.sensing.noise.RealisticNoise` adds its mean and variance at the true
range: the distance-dependent σ and bias, the per-anchor offset (constant over an episode, so a
variance across episodes), body-shadowing NLOS, outliers, and a fitted model's constant bias,
drift and bursts (an excess that is there with probability q and Exponential of mean m
otherwise has mean q·m and variance q·m²·(2 − q)).

**Monte-Carlo form**: the NLLS itself (:func:`jaxuwb.estimation.nlls.solve_components`) on ranges
drawn by the ranging model's own transforms (:mod:`jaxuwb.sensing.ranging`) from uniforms fixed up
front. Every draw is reparameterised and the uniforms are common to every layout, so the objective
is a deterministic, differentiable function of the layout (a sample-average approximation). Its
value is the MLE (the paper's metric; the RMSE is returned beside it), because the RMSE of a
three-range fix is set by its rare gross errors.

**Why both forms.** In the far field (the static ring) the analytic form ranks layouts as the
Monte-Carlo one does. In the near field of the active use it does not: a layout whose anchors all
sit near the front has a small linearised error but a ghost fix (the NLLS lands on the mirror
solution) that the first-order model cannot see, so its real error is 2–3× IS's. The NLLS's
pathwise gradient cannot see that jump either, so the Monte-Carlo form is searched globally
first (:func:`jaxuwb.geometry.layout_design.grid_layouts`, every layout on a grid of the mount,
scored in one vmapped program) and its gradient polishes the best of them. A still tag never
meets two of the model's effects, which are left out: dropped ranges and sequential ranging.

**Body shadowing** is a step in the layout — a line of sight crosses the body or does not — so it
has no gradient. Both forms weight it by :func:`jaxuwb.geometry.shadow.shadow_weight`, the logistic
of how deep the line of sight reaches into the body over a 5 mm width: the hard test wherever a
line of sight is more than a centimetre inside the body or clear of it, a slope pointing out of the
body in between. The tests hold the weight to the hard test and the two forms to each other.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

from jaxuwb import _checks, configio
from jaxuwb.estimation import tracking
from jaxuwb.estimation.nlls import solve_components
from jaxuwb.geometry import anchors as anchor_checks
from jaxuwb.geometry import layout_design, shadow
from jaxuwb.geometry.anchors import FOOTPRINT
from jaxuwb.sensing import ranging
from jaxuwb.sensing.noise import BIAS_TABLE_M, NOISE_MODELS, RangeNoise, RealisticNoise

#: The two uses a layout is designed for: ``static`` (a low error all around a robot that stands
#: still, over :func:`~jaxuwb.geometry.layout_design.ring`) and ``active`` (the lowest error where
#: the robot holds the tag, over :func:`~jaxuwb.geometry.layout_design.hold_arc`).
USES = ("static", "active")
#: The two forms of every objective.
FORMS = ("analytic", "monte_carlo")
#: The ranging models a layout can be designed under (the randomised one is a training
#: distribution, not a model to design for).
DESIGN_NOISES = tracking.KINDS
#: The ``active`` use's default hold distance (m): the aligned reward's
#: (``jaxuwb.sim.config.ALIGNED_HOLD_DISTANCE``; a test keeps the two equal).
HOLD_DISTANCE = 0.60


@configio.register()
@dataclasses.dataclass(frozen=True)
class LayoutObjective:
    """A named layout objective: the ``use`` (:data:`USES`), the ranging model ``noise``
    (:data:`DESIGN_NOISES`), the ``form`` (:data:`FORMS`) and the ``reduction`` over the region
    (``"mean"`` | ``"worst"``). The static ring spans ``r_min``–``r_max`` m at every bearing; the
    active arc starts at ``hold_distance`` m ahead. ``n_samples``: range vectors per point in
    the Monte-Carlo form."""

    use: str = "static"
    noise: str = "paper"
    form: str = "analytic"
    reduction: str = "mean"
    r_min: float = 0.7
    r_max: float = 2.0
    hold_distance: float = HOLD_DISTANCE
    n_samples: int = 64

    def __post_init__(self):
        for name, valid in (
            ("use", USES),
            ("noise", DESIGN_NOISES),
            ("form", FORMS),
            ("reduction", layout_design.REDUCTIONS),
        ):
            if getattr(self, name) not in valid:
                raise ValueError(f"unknown layout objective {name} {getattr(self, name)!r}; valid: {', '.join(valid)}")
        object.__setattr__(
            self, "r_min", _checks.number("LayoutObjective.r_min (m)", self.r_min, minimum=0.0, strict=True)
        )
        object.__setattr__(
            self, "r_max", _checks.number("LayoutObjective.r_max (m)", self.r_max, minimum=self.r_min, maximum=100.0)
        )
        object.__setattr__(
            self,
            "hold_distance",
            _checks.number(
                "LayoutObjective.hold_distance (m)", self.hold_distance, minimum=0.0, maximum=100.0, strict=True
            ),
        )
        object.__setattr__(
            self, "n_samples", _checks.integer("LayoutObjective.n_samples", self.n_samples, minimum=2, maximum=100_000)
        )

    @property
    def name(self) -> str:
        """``use/noise/form/reduction``, e.g. ``active/realistic/analytic/mean``."""
        return f"{self.use}/{self.noise}/{self.form}/{self.reduction}"

    @property
    def model(self) -> RangeNoise | RealisticNoise:
        """The ranging model."""
        return NOISE_MODELS[self.noise]

    def region(self) -> layout_design.Region:
        """The tag positions this objective averages over."""
        if self.use == "static":
            return layout_design.ring(self.r_min, self.r_max)
        return layout_design.hold_arc(self.hold_distance)


class PointErrors(NamedTuple):
    """Per-point errors (M,), metres: ``rmse`` and, in the Monte-Carlo form, ``mle`` (``None`` in the analytic one)."""

    rmse: jax.Array
    mle: jax.Array | None

    @property
    def minimised(self) -> jax.Array:
        """What the form's objective reduces: the RMSE in the analytic form, the MLE in the Monte-Carlo one."""
        return self.rmse if self.mle is None else self.mle


def _excess(q, mean):
    """Mean and variance of an excess that is there with probability ``q``, Exponential(``mean``) then."""
    return q * mean, q * mean * mean * (2.0 - q)


def range_error_moments(ranges: jax.Array, shadowed: jax.Array, noise: RangeNoise | RealisticNoise):
    """Mean and variance (m, m²) of each range's error at true ``ranges`` (..., N) m, with
    ``shadowed`` (..., N) the smooth shadow weight in [0, 1] (unused by the paper's model)."""
    if isinstance(noise, RangeNoise):
        mean, var = _excess(noise.nlos_prob if noise.nlos else 0.0, noise.nlos_bias)
        return jnp.zeros_like(ranges) + mean, jnp.zeros_like(ranges) + noise.sigma**2 + var
    bias = (
        noise.bias_scale * jnp.interp(ranges, jnp.asarray(BIAS_TABLE_M[0]), jnp.asarray(BIAS_TABLE_M[1])) + noise.bias
    )
    sigma = noise.sigma + noise.sigma_short * jnp.exp(-ranges / noise.short_range)
    var = sigma**2 + noise.offset_sigma**2 + noise.drift_sigma**2
    mean = bias
    for q, m in (
        (shadowed * noise.shadow_prob, noise.shadow_mean),
        (noise.burst_prob, noise.burst_mean),
    ):
        em, ev = _excess(q, m)
        mean, var = mean + em, var + ev
    return mean, var


def analytic_errors(points: jax.Array, anchors: jax.Array, noise, footprint=FOOTPRINT) -> jax.Array:
    """The linearised NLLS error (RMSE, m) at ``points`` (M, 2) for ``anchors`` (N, 2) under
    ``noise`` (a model); ``footprint`` (length, width m) is the body that shadows ranges."""
    m, det = layout_design.clamped_normal_matrix(points, anchors)
    ux, uy = jnp.stack(m.ux, -1), jnp.stack(m.uy, -1)  # (M, N)
    kx = (m.syy[..., None] * ux - m.sxy[..., None] * uy) / det[..., None]  # rows of K = (HᵀH)⁻¹Hᵀ
    ky = (m.sxx[..., None] * uy - m.sxy[..., None] * ux) / det[..., None]
    shadowed = shadow.shadow_weight(points[:, None, :], anchors, footprint, xp=jnp)
    mean, var = range_error_moments(jnp.stack(m.dist, -1), shadowed, noise)
    mse = jnp.sum((kx * kx + ky * ky) * var, -1) + jnp.sum(kx * mean, -1) ** 2 + jnp.sum(ky * mean, -1) ** 2
    return jnp.sqrt(mse)


def draws(key: jax.Array, noise, n_points: int, n_anchors: int, n_samples: int) -> jax.Array:
    """The Monte-Carlo form's uniforms (K, M, S, N): :func:`monte_carlo_errors` reads them."""
    k = (RealisticNoise.draws + 1 + 3) if isinstance(noise, RealisticNoise) else 3
    return jax.random.uniform(key, (k, n_points, n_samples, n_anchors), jnp.float32)


def monte_carlo_errors(points: jax.Array, anchors: jax.Array, noise, u: jax.Array, footprint=FOOTPRINT) -> PointErrors:
    """The NLLS fix's RMSE and MLE (m) at ``points`` (M, 2), over ranges drawn from uniforms
    ``u`` (:func:`draws`) under ``noise``; differentiable in ``anchors``."""
    true = jnp.linalg.norm(points[:, None, None, :] - anchors, axis=-1)  # (M, 1, N)
    if isinstance(noise, RealisticNoise):
        blocked = shadow.shadow_weight(points[:, None, :], anchors, footprint, xp=jnp)[:, None, :]
        n = RealisticNoise.draws
        offsets = noise.offset_sigma * ranging.gauss(u[n])
        drift = noise.drift_sigma * ranging.gauss(u[n + 1])
        burst = jnp.where(u[n + 2] < noise.burst_prob, -noise.burst_mean * jnp.log1p(-u[n + 3]), 0.0)
        d, _ = ranging.perturb_realistic(u[:n], true, blocked, offsets, noise, drift + burst)
    else:
        d = ranging.perturb(u[: 3 if noise.nlos else 1], true, noise.params())
    x, y, ok = solve_components(tuple(d[..., i] for i in range(anchors.shape[0])), anchors)
    e2 = (x - points[:, None, 0]) ** 2 + (y - points[:, None, 1]) ** 2
    # a solve that has not converged has no meaningful derivative: its error counts, its slope does not
    e2 = jnp.where(ok, e2, jax.lax.stop_gradient(e2))
    return PointErrors(jnp.sqrt(jnp.mean(e2, -1)), jnp.mean(jnp.sqrt(e2 + 1e-20), -1))


def _uniforms(objective: LayoutObjective, n_points: int, n_anchors: int, key: jax.Array | None):
    """The Monte-Carlo form's draws (``None`` in the analytic form, which needs none)."""
    if objective.form == "analytic":
        return None
    if key is None:
        raise ValueError("the Monte-Carlo form needs a key")
    return draws(key, objective.model, n_points, n_anchors, objective.n_samples)


def _errors(objective: LayoutObjective, points: jax.Array, anchors: jax.Array, u, footprint) -> PointErrors:
    if u is None:
        return PointErrors(analytic_errors(points, anchors, objective.model, footprint), None)
    return monte_carlo_errors(points, anchors, objective.model, u, footprint)


def _arguments(objective, anchors, footprint, key) -> tuple:
    """:func:`point_errors`' and :func:`score`'s arguments, checked: a :class:`LayoutObjective`, a
    valid concrete layout (:func:`jaxuwb.geometry.anchors.layout`: (N ≥ 3, 2), finite, distinct,
    not collinear) and a footprint (the key is checked where the draws are made, :func:`_uniforms`)."""
    if not isinstance(objective, LayoutObjective):
        raise ValueError(f"objective must be a LayoutObjective, got {type(objective).__name__}")
    return objective, _checks.footprint(footprint), anchor_checks.checked(anchors), key


def point_errors(
    objective: LayoutObjective, anchors, footprint=FOOTPRINT, *, key: jax.Array | None = None
) -> PointErrors:
    """Per-point errors of a layout ``anchors`` (N, 2) m over ``objective``'s region (its form and
    model); the Monte-Carlo form needs ``key``. A degenerate layout (collinear, duplicate or
    non-finite anchors) or a bad footprint is a ``ValueError``. Jitted: one program per
    objective, footprint and anchor count."""
    return _point_errors(*_arguments(objective, anchors, footprint, key))


@functools.partial(jax.jit, static_argnames=("objective", "footprint"))
def _point_errors(objective: LayoutObjective, footprint: tuple, anchors: jax.Array, key) -> PointErrors:
    pts = jnp.asarray(objective.region().points)
    return _errors(objective, pts, anchors, _uniforms(objective, pts.shape[0], anchors.shape[0], key), footprint)


def objective_fn(
    objective: LayoutObjective, footprint=FOOTPRINT, *, key: jax.Array | None = None, n_anchors: int = 3
) -> Callable[[jax.Array], jax.Array]:
    """``objective`` as a function anchors (N, 2) m → its value (m), for the optimiser: the
    error reduced over the region: the linearised RMSE in the analytic form, the MLE (the paper's
    metric) in the Monte-Carlo form. In the Monte-Carlo form the
    uniforms for layouts of ``n_anchors`` come from ``key`` once and are shared by every layout
    it is asked about."""
    footprint = _checks.footprint(footprint)
    n_anchors = _checks.integer("n_anchors", n_anchors, minimum=3, maximum=_checks.MAX_ANCHORS)
    region = objective.region()
    pts, w = jnp.asarray(region.points), jnp.asarray(region.weights)
    u = _uniforms(objective, pts.shape[0], n_anchors, key)

    def f(a):
        return layout_design.reduce(_errors(objective, pts, a, u, footprint).minimised, w, objective.reduction)

    return f


def score(objective: LayoutObjective, anchors, footprint=FOOTPRINT, *, key: jax.Array | None = None) -> dict:
    """A concrete layout's numbers under ``objective`` (cm): ``value`` (what the optimiser
    minimises: the analytic RMSE, or the Monte-Carlo MLE, reduced; a worst case is the smooth
    generalised mean), ``mean`` and ``worst`` (the largest) RMSE over the region, and in the
    Monte-Carlo form the MLE's ``mle`` mean and ``mle_worst`` largest (NaN in the analytic one)."""
    e = point_errors(objective, anchors, footprint, key=key)  # checks its arguments
    w = jnp.asarray(objective.region().weights)
    numbers = _summary(e, w, objective.reduction)
    return {k: 100 * float(v) if v is not None else float("nan") for k, v in numbers.items()}


@functools.partial(jax.jit, static_argnames=("reduction",))
def _summary(e: PointErrors, w: jax.Array, reduction: str) -> dict:
    """:func:`score`'s numbers (m), in one program."""
    return dict(
        value=layout_design.reduce(e.minimised, w, reduction),
        mean=jnp.sum(w * e.rmse),
        worst=jnp.max(e.rmse),
        mle=jnp.sum(w * e.mle) if e.mle is not None else None,
        mle_worst=jnp.max(e.mle) if e.mle is not None else None,
    )
