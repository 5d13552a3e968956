"""UWB Relative Localization Loss (design §4).

ℓ(p) = GDOP(p) + α · Σ_i f_e(‖p − a_i‖),  f_e(d) = c1·exp(k1·d),

and the scaled loss ℓ_s = (ℓ − ℓ_min)/(ℓ_max − ℓ_min), with ℓ_min and ℓ_max taken over
the admissible region (the disk ‖p‖ ≤ r_max minus the collision disk ‖p‖ < d_min) on a
regular grid, computed once per anchor layout and cached.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks, configio
from jaxuwb.geometry import anchors as _anchors
from jaxuwb.geometry.gdop import _gdop


@configio.register("LossParams")  # its name before the Foo / FooParams convention
@dataclasses.dataclass(frozen=True)
class LossWeights:
    """Weights of ℓ. ``alpha`` dimensionless, ``c1`` dimensionless, ``k1`` in 1/m."""

    alpha: float = 10.0
    c1: float = 0.51
    k1: float = -3.152

    def __post_init__(self):
        object.__setattr__(self, "alpha", _checks.number("LossWeights.alpha", self.alpha, minimum=0.0))
        object.__setattr__(self, "c1", _checks.number("LossWeights.c1", self.c1))
        object.__setattr__(self, "k1", _checks.number("LossWeights.k1", self.k1))

    def params(self) -> "LossWeightsParams":
        """The weights as float32 arrays, for traced code."""
        f = np.float32
        return LossWeightsParams(f(self.alpha), f(self.c1), f(self.k1))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LossWeightsParams:
    """:class:`LossWeights` as traced arrays: ``alpha``, ``c1`` (dimensionless), ``k1`` (1/m)."""

    alpha: jax.Array
    c1: jax.Array
    k1: jax.Array


@dataclasses.dataclass(frozen=True)
class AdmissibleRegion:
    """Where ℓ is normalised (design §4, *chosen*): d_min ≤ ‖p‖ ≤ r_max on a ``resolution`` grid (m)."""

    d_min: float = 0.35
    r_max: float = 3.0
    resolution: float = 0.01

    def __post_init__(self):
        for name in ("d_min", "r_max", "resolution"):
            object.__setattr__(
                self, name, _checks.number(f"AdmissibleRegion.{name}", getattr(self, name), minimum=0.0, strict=True)
            )
        if not self.d_min < self.r_max:
            raise ValueError(f"need 0 < d_min < r_max and resolution > 0, got {self}")

    def grid(self) -> np.ndarray:
        """The admissible grid points, ``(M, 2)`` metres."""
        ticks = np.arange(-self.r_max, self.r_max + self.resolution / 2, self.resolution)
        xx, yy = np.meshgrid(ticks, ticks, indexing="ij")
        r = np.hypot(xx, yy)
        keep = (r >= self.d_min) & (r <= self.r_max)
        return np.stack([xx[keep], yy[keep]], axis=-1)


class LossBounds(NamedTuple):
    """ℓ_min, ℓ_max over the admissible region, and ``argmin``: where ℓ is smallest inside the
    reward's front sector (x > 0, |bearing| < π/4), metres. For layouts with several symmetric
    minima (EQ has three) that is the one the reward asks the policy to hold the tag at."""

    min: float
    max: float
    argmin: tuple[float, float]


def alpha_for_minimum(anchors, distance: float, c1: float = 0.51, k1: float = -3.152) -> float:
    """The weight α that puts ℓ's minimum along the robot's x axis at ``distance`` metres.

    Along the ray p = (x, 0), ℓ(x) = GDOP(x) + α·F(x) with F(x) = Σ_i f_e(‖p − a_i‖); the
    minimum sits where GDOP'(x) + α·F'(x) = 0, so α = −GDOP'(x)/F'(x) (derivatives by
    autodiff). Raises ``ValueError`` where no positive α does it (GDOP already decreasing
    there is needed: closer than the GDOP-only minimum).
    """
    d = _checks.number("distance (m)", distance, minimum=0.0, maximum=_checks.MAX_COORDINATE, strict=True)
    a = jnp.asarray(_anchors.checked(anchors), jnp.float64 if jax.config.jax_enable_x64 else jnp.float32)
    alpha = float(_alpha(a, jnp.asarray(d, a.dtype), LossWeights(1.0, float(c1), float(k1))))
    if not (math.isfinite(alpha) and alpha > 0):
        raise ValueError(f"distance {d} m: no positive α puts ℓ's minimum there for these anchors")
    return alpha


@functools.partial(jax.jit, static_argnames="params")
def _alpha(a: jax.Array, d: jax.Array, params: LossWeights) -> jax.Array:
    """−GDOP'(d)/F'(d) along the x axis (:func:`alpha_for_minimum`), in one program."""
    point = lambda x: jnp.stack([x, jnp.zeros_like(x)])[None]  # noqa: E731
    g = jax.grad(lambda x: _gdop(point(x), a)[0])(d)
    f = jax.grad(lambda x: short_range_error(jnp.linalg.norm(point(x) - a, axis=-1), params).sum())(d)
    return -g / f


def short_range_error(d: jax.Array, params: LossWeights = LossWeights()) -> jax.Array:
    """f_e(d) = c1·exp(k1·d): the extra UWB error model at range ``d`` (metres)."""
    return params.c1 * jnp.exp(params.k1 * d)


def loss_value(p: jax.Array, anchors: jax.Array, params) -> jax.Array:
    """ℓ at ``p`` (..., 2) for ``anchors`` (N, 2), metres; ``params``: a :class:`LossWeights` or
    anything with traced ``alpha``, ``c1``, ``k1`` (the environment's :class:`~jaxuwb.sim.params.EnvParams`
    ``.loss``). The one formula of ℓ every caller uses."""
    d = jnp.linalg.norm(p[..., None, :] - anchors, axis=-1)
    return _gdop(p, anchors) + params.alpha * short_range_error(d, params).sum(-1)


_loss = jax.jit(loss_value, static_argnames="params")


def loss(p, anchors, alpha: float = 10.0, c1: float = 0.51, k1: float = -3.152) -> jax.Array:
    """ℓ at tag positions ``p`` of shape ``(..., 2)`` (metres) → ``(...)``; +inf at an anchor."""
    params = LossWeights(float(alpha), float(c1), float(k1))
    return _loss(_checks.point_array(p), _anchors.checked(anchors), params)


@functools.lru_cache(maxsize=64)
def _bounds_cached(anchor_bytes: bytes, n: int, params: LossWeights, region: AdmissibleRegion) -> LossBounds:
    anchors = np.frombuffer(anchor_bytes, np.float64).reshape(n, 2)
    pts = region.grid()
    with jax.ensure_compile_time_eval():  # constants of the layout, even when first asked for inside a trace
        values = np.asarray(_loss(jnp.asarray(pts, jnp.float32), jnp.asarray(anchors, jnp.float32), params))
    if not np.all(np.isfinite(values)):
        raise ValueError(
            f"ℓ is infinite on the admissible region {region} (an anchor lies inside it): "
            f"raise d_min above the anchors' distance from the centre ({np.hypot(*anchors.T).max():.3f} m)"
        )
    front = (pts[:, 0] > 0) & (np.abs(np.arctan2(pts[:, 1], pts[:, 0])) < np.pi / 4)
    i = int(np.flatnonzero(front)[np.argmin(values[front])]) if front.any() else int(np.argmin(values))
    return LossBounds(float(values.min()), float(values.max()), (float(pts[i, 0]), float(pts[i, 1])))


def loss_bounds(
    anchors, params: LossWeights = LossWeights(), region: AdmissibleRegion = AdmissibleRegion()
) -> LossBounds:
    """ℓ_min, ℓ_max and the grid argmin over ``region``; cached per (layout, params, region).

    ``anchors`` must be concrete (the bounds are constants of the layout).
    """
    if not _checks.is_concrete(anchors):
        raise ValueError("loss_bounds needs concrete anchors; compute it outside jit and pass `bounds`")
    a = np.ascontiguousarray(anchors, np.float64)
    _anchors.checked(a)
    return _bounds_cached(a.tobytes(), a.shape[0], params, region)


def scaled_loss(
    p,
    anchors,
    bounds: LossBounds | None = None,
    params: LossWeights = LossWeights(),
    region: AdmissibleRegion = AdmissibleRegion(),
) -> jax.Array:
    """ℓ_s(p) = (ℓ(p) − ℓ_min)/(ℓ_max − ℓ_min): 0 at the optimum, 1 at the worst admissible point.

    ``bounds`` defaults to ``loss_bounds(anchors, params, region)`` (needs concrete anchors);
    pass it explicitly to call this inside ``jit`` with traced anchors.
    """
    if bounds is None:
        bounds = loss_bounds(anchors, params, region)
    value = _loss(_checks.point_array(p), _anchors.checked(anchors), params)
    return (value - bounds.min) / (bounds.max - bounds.min)
