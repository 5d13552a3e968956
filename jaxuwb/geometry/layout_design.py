"""Layout design: where to mount N anchors, chosen by gradient descent.

A :class:`Mount` says where anchors may go on the AnchorBot: on the outline of its footprint or
anywhere inside it (a box, length × width centred on B's origin as in robot files, or a disk of
a given radius), at least ``min_spacing`` apart. :func:`optimise` minimises any differentiable
objective f(anchors (N, 2) m) → scalar over such layouts by projected Adam, from many random
starts at once (one ``lax.scan``, vmapped over the starts): each step moves every anchor along
−∇f (plus a spacing penalty) and projects it back onto the mount.

The regions an objective averages over are here too: :func:`ring` (the static use, every bearing
at 0.7–2 m) and :func:`hold_arc` (the active use, where a controller holds the tag), each as
points with area weights, and the two ways to reduce an error over them (:func:`reduce`). The
errors themselves under a ranging model, analytic and Monte-Carlo, are in
:mod:`jaxuwb.estimation.layout_objectives`; σ·GDOP, the analytic error under the paper's model,
is :func:`gdop_error`. Pure jax and numpy; randomness only in the starts, from an explicit key.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from typing import Callable, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks, configio
from jaxuwb.geometry.anchors import FOOTPRINT
from jaxuwb.geometry.normal import SINGULAR_DET, normal_matrix

#: How a layout may sit on its footprint: on the outline, or anywhere inside it.
PLACEMENTS = ("outline", "inside")
#: How an error is reduced over a region: its (area-weighted) mean, or its worst value.
REDUCTIONS = ("mean", "worst")
#: The generalised mean (Σ w eᵖ / Σ w)^(1/p) that stands in for the worst value while
#: optimising (smooth, and within a few % of the max over a region's grid); reports give the max.
WORST_POWER = 16.0


#: The smallest mount (m across) that holds three anchors apart: below it every layout is a point.
MIN_MOUNT = 0.01


@configio.register()
@dataclasses.dataclass(frozen=True)
class Mount:
    """Where anchors may be mounted (metres): on the ``footprint`` box (length along x, width
    along y, centred on B's origin) or, when ``radius`` is set, on a disk of that radius;
    ``placement`` ``"outline"`` (on the edge, where modules are usually fixed) or ``"inside"``;
    every two anchors at least ``min_spacing`` apart."""

    footprint: tuple[float, float] = FOOTPRINT
    radius: Optional[float] = None
    placement: str = "outline"
    min_spacing: float = 0.10

    def __post_init__(self):
        object.__setattr__(self, "footprint", _checks.footprint(self.footprint, "Mount.footprint"))
        if self.radius is not None:
            object.__setattr__(
                self, "radius", _checks.number("Mount.radius (m)", self.radius, minimum=0.0, maximum=100.0, strict=True)
            )
        if self.placement not in PLACEMENTS:
            raise ValueError(f"unknown placement {self.placement!r}; valid: {', '.join(PLACEMENTS)}")
        if self.size < MIN_MOUNT:
            raise ValueError(f"Mount: at most {self.size:.3g} m across; a mount holds anchors apart from {MIN_MOUNT} m")
        object.__setattr__(
            self, "min_spacing", _checks.number("Mount.min_spacing (m)", self.min_spacing, minimum=0.0, maximum=100.0)
        )

    @property
    def size(self) -> float:
        """The mount's largest extent (m): the box's diagonal or the disk's diameter."""
        return 2 * self.radius if self.radius is not None else math.hypot(*self.footprint)

    def project(self, a: jax.Array) -> jax.Array:
        """The nearest point of the mount to each anchor of ``a`` (..., 2), metres."""
        if self.radius is not None:
            r = jnp.linalg.norm(a, axis=-1, keepdims=True)
            safe = jnp.maximum(r, 1e-9)
            on = jnp.where(r > 1e-9, a * (self.radius / safe), jnp.array([self.radius, 0.0], a.dtype))
            return on if self.placement == "outline" else jnp.where(r > self.radius, on, a)
        half = jnp.asarray(self.footprint, a.dtype) / 2
        inside = jnp.clip(a, -half, half)
        if self.placement == "inside":
            return inside
        gap = half - jnp.abs(inside)  # distance to the nearer side along x and along y
        side = jnp.where(inside >= 0, 1.0, -1.0) * half
        to_x = gap[..., :1] <= gap[..., 1:]
        return jnp.where(
            to_x,
            jnp.concatenate([side[..., :1], inside[..., 1:]], -1),
            jnp.concatenate([inside[..., :1], side[..., 1:]], -1),
        )

    @functools.partial(jax.jit, static_argnums=(0, 2, 3))
    def starts(self, key: jax.Array, n_anchors: int, n_starts: int) -> jax.Array:
        """``n_starts`` random layouts of ``n_anchors`` on the mount, (S, N, 2) m (one program)."""
        if self.radius is not None:
            k1, k2 = jax.random.split(key)
            th = jax.random.uniform(k1, (n_starts, n_anchors), minval=-np.pi, maxval=np.pi)
            r = self.radius * jnp.sqrt(jax.random.uniform(k2, (n_starts, n_anchors)))
            a = jnp.stack([r * jnp.cos(th), r * jnp.sin(th)], -1)
        else:
            half = jnp.asarray(self.footprint, jnp.float32) / 2
            a = jax.random.uniform(key, (n_starts, n_anchors, 2), minval=-half, maxval=half)
        return self.project(a)

    def shortfall(self, a: jax.Array) -> jax.Array:
        """How much closer than ``min_spacing`` each pair of anchors of ``a`` (..., N, 2) is (m;
        0 for a pair far enough apart), (..., N(N − 1)/2)."""
        i, j = np.triu_indices(a.shape[-2], 1)
        return jnp.maximum(self.min_spacing - jnp.linalg.norm(a[..., i, :] - a[..., j, :] + 1e-12, axis=-1), 0.0)

    def violation(self, a) -> float:
        """How far a concrete layout is from the mount (m): the larger of its farthest anchor's
        distance from the mount and its closest pair's shortfall from ``min_spacing``."""
        a = np.asarray(a, np.float32)
        if a.ndim != 2 or a.shape[1] != 2 or not np.all(np.isfinite(a)):
            raise ValueError(f"a layout must be a finite (N, 2) array of metres, got {a.tolist()!r:.120}")
        off, short = _violations(self, jnp.asarray(a))
        return max(float(off), float(short))


@functools.partial(jax.jit, static_argnums=0)
def _violations(mount: Mount, a: jax.Array) -> tuple[jax.Array, jax.Array]:
    """:meth:`Mount.violation`'s two distances (m), in one program."""
    return jnp.max(jnp.linalg.norm(mount.project(a) - a, axis=-1)), jnp.max(mount.shortfall(a))


class Region(NamedTuple):
    """Tag positions an objective averages over: ``points`` (M, 2) m and their area ``weights`` (M,), summing to 1."""

    points: np.ndarray
    weights: np.ndarray


def _polar(radii: np.ndarray, bearings: np.ndarray) -> Region:
    r, th = np.meshgrid(radii, bearings, indexing="ij")
    pts = np.stack([r * np.cos(th), r * np.sin(th)], -1).reshape(-1, 2)
    w = r.reshape(-1) / r.sum()  # equal-area weights: a polar cell's area grows with its radius
    return Region(pts.astype(np.float32), w.astype(np.float32))


def ring(r_min: float = 0.7, r_max: float = 2.0, n_radii: int = 8, n_bearings: int = 48) -> Region:
    """The static use: every bearing at ``r_min``–``r_max`` m from the robot's centre, on a polar grid."""
    r_min = _checks.number("ring r_min (m)", r_min, minimum=0.0, strict=True)
    r_max = _checks.number("ring r_max (m)", r_max, minimum=r_min, maximum=100.0)
    n_radii = _checks.integer("ring n_radii", n_radii, minimum=1)
    n_bearings = _checks.integer("ring n_bearings", n_bearings, minimum=3)
    radii = np.linspace(r_min, r_max, n_radii) if n_radii > 1 else np.array([r_min])
    return _polar(radii, np.linspace(-np.pi, np.pi, n_bearings, endpoint=False))


#: The hold arc's defaults: a controller under the hold-distance rule keeps the tag from the hold
#: distance to this far beyond it (m), within this bearing of its heading (rad).
HOLD_DEPTH, HOLD_HALF_ANGLE = 0.10, math.radians(15.0)


def hold_arc(
    distance: float,
    depth: float = HOLD_DEPTH,
    half_angle: float = HOLD_HALF_ANGLE,
    n_radii: int = 5,
    n_bearings: int = 7,
) -> Region:
    """The active use: where a controller holds the tag — from ``distance`` (the hold distance,
    m) to ``distance + depth`` ahead of the robot, within ``half_angle`` rad of its heading. A
    differential-drive AnchorBot follows a tag it keeps ahead, the direction it can drive."""
    distance = _checks.number("hold distance (m)", distance, minimum=0.0, maximum=100.0, strict=True)
    depth = _checks.number("hold depth (m)", depth, minimum=0.0, maximum=100.0)
    half_angle = _checks.number("hold half angle (rad)", half_angle, minimum=0.0, maximum=math.pi)
    radii = np.linspace(distance, distance + depth, n_radii) if n_radii > 1 else np.array([distance])
    bearings = np.linspace(-half_angle, half_angle, n_bearings) if n_bearings > 1 else np.array([0.0])
    return _polar(radii, bearings)


def reduce(errors: jax.Array, weights: jax.Array, how: str) -> jax.Array:
    """An error over a region → one number: ``"mean"`` (area-weighted) or ``"worst"`` (the
    generalised mean of power :data:`WORST_POWER`, a smooth stand-in for the max)."""
    if how == "mean":
        return jnp.sum(weights * errors)
    if how == "worst":
        top = jax.lax.stop_gradient(jnp.max(errors))
        return top * jnp.sum(weights * (errors / top) ** WORST_POWER) ** (1.0 / WORST_POWER)
    raise ValueError(f"unknown reduction {how!r}; valid: {', '.join(REDUCTIONS)}")


def clamped_normal_matrix(points: jax.Array, anchors: jax.Array):
    """HᵀH at ``points`` (M, 2) for ``anchors`` (N, 2) and its determinant held at the singular
    floor, so that a layout being optimised never divides by zero (a collinear layout is a
    large finite error, not an inf): ``(normal matrix, det)``."""
    m = normal_matrix(points[..., 0], points[..., 1], anchors, xp=jnp)
    return m, jnp.maximum(m.sxx * m.syy - m.sxy * m.sxy, SINGULAR_DET)


def gdop_error(points: jax.Array, anchors: jax.Array, sigma: float | jax.Array) -> jax.Array:
    """σ·GDOP at ``points`` (M, 2): the position RMSE (m) of an unbiased estimator under i.i.d.
    range noise of std ``sigma`` m (the CRLB, design §3), the analytic error under the paper's
    model. Unlike :func:`jaxuwb.gdop` it stays finite for a collinear layout
    (:func:`clamped_normal_matrix`), so a gradient step never meets an inf. Concrete inputs are
    checked (finite points and anchors, σ ≥ 0); traced ones, inside the optimiser, cannot be."""
    points = _checks.point_array(points, "points")
    anchors = _checks.point_array(anchors, "anchors")
    if _checks.is_concrete(sigma):
        sigma = _checks.number("sigma (m)", sigma, minimum=0.0, maximum=100.0)
    m, det = clamped_normal_matrix(points, anchors)
    return sigma * jnp.sqrt((m.sxx + m.syy) / det)


class Design(NamedTuple):
    """What :func:`optimise` found: the best ``anchors`` (N, 2) m and its objective ``value``;
    every start's final ``layouts`` (S, N, 2) and ``values`` (S,), and the best start's
    objective ``curve`` over the steps (steps,)."""

    anchors: np.ndarray
    value: float
    layouts: np.ndarray
    values: np.ndarray
    curve: np.ndarray


#: The penalty per metre² of spacing shortfall, relative to the objective's scale (the starts'
#: median value), so a pair that ends up 1 mm too close costs about 1e-4 of the objective.
SPACING_WEIGHT = 100.0


def optimise(
    objective: Callable[[jax.Array], jax.Array],
    mount: Mount,
    *,
    key: jax.Array,
    n_anchors: int = 3,
    n_starts: int = 64,
    steps: int = 300,
    learning_rate: float = 0.01,
    init: Optional[jax.Array] = None,
) -> Design:
    """Minimise ``objective`` (anchors (N, 2) m → scalar, differentiable) over layouts on ``mount``.

    Projected Adam from ``n_starts`` random layouts (``init`` (S, N, 2) instead, if given), all
    at once: ``steps`` steps, the step size (m) decaying from ``learning_rate`` to 1/1000 of it
    on a cosine, each step followed by :meth:`Mount.project`; spacing is a quadratic penalty.
    Starts that end up too close (> 1 mm short of ``min_spacing``) or with a non-finite value
    are never picked. ``ValueError`` when none is left."""
    check_design(mount, n_anchors)
    n_starts = _checks.integer("n_starts", n_starts, minimum=1, maximum=4096)
    steps = _checks.integer("steps", steps, minimum=1, maximum=100_000)
    learning_rate = _checks.number("learning_rate (m)", learning_rate, minimum=0.0, maximum=1.0, strict=True)
    a0 = mount.starts(key, n_anchors, n_starts) if init is None else mount.project(jnp.asarray(init, jnp.float32))
    if a0.ndim != 3 or a0.shape[-1] != 2 or a0.shape[1] < 3:
        raise ValueError(f"init must have shape (starts, N >= 3, 2), got {a0.shape}")
    layouts, values, curves, short = (np.asarray(x) for x in _run(objective, mount, a0, steps, learning_rate))
    finite, spaced = np.isfinite(values), short <= 1e-3
    ok = finite & spaced
    if not finite.any():
        raise ValueError("the objective is NaN or infinite at every start's final layout: check the objective")
    if not ok.any():
        raise ValueError(f"no start ended on a feasible layout (spacing {mount.min_spacing} m on {mount})")
    best = int(np.flatnonzero(ok)[np.argmin(values[ok])])
    return Design(layouts[best], float(values[best]), layouts, values, curves[best])


def _run(objective, mount: Mount, a0: jax.Array, steps: int, lr: float):
    """Every start's final layout, value, curve and largest spacing shortfall, in one program."""
    return jax.jit(functools.partial(_descend, objective, mount, steps=steps, lr=lr))(a0)


def _descend(objective, mount: Mount, a0: jax.Array, *, steps: int, lr: float):
    scale = jnp.median(jax.vmap(objective)(a0))
    scale = jnp.where(jnp.isfinite(scale) & (scale > 0), scale, 1.0)

    def total(a):
        return objective(a) + SPACING_WEIGHT * scale * jnp.sum(mount.shortfall(a) ** 2) / mount.size**2

    b1, b2, eps = 0.9, 0.999, 1e-12

    def one(a):
        def step(carry, k):
            a, m, v = carry
            value, g = jax.value_and_grad(total)(a)
            g = jnp.where(jnp.isfinite(g), g, 0.0)
            size = lr * (1e-3 + (1 - 1e-3) * 0.5 * (1 + jnp.cos(jnp.pi * k / steps)))
            # the gradient mapping: the move the mount allows, so that Adam's scale is not set by
            # a push against the outline that the projection undoes every step
            h = size / (jnp.max(jnp.abs(g)) + 1e-30)
            g = (a - mount.project(a - h * g)) / h
            m = b1 * m + (1 - b1) * g
            v = b2 * v + (1 - b2) * g * g
            t = k + 1.0
            a = mount.project(a - size * (m / (1 - b1**t)) / (jnp.sqrt(v / (1 - b2**t)) + eps))
            return (a, m, v), value

        z = jnp.zeros_like(a)
        (a, _, _), curve = jax.lax.scan(step, (a, z, z), jnp.arange(steps, dtype=jnp.float32))
        return a, objective(a), curve, jnp.max(mount.shortfall(a))

    return jax.vmap(one)(a0)


def mount_points(mount: Mount, step: float) -> np.ndarray:
    """Candidate anchor positions on ``mount`` about ``step`` m apart, (P, 2): along the outline,
    or on a grid filling the footprint (``placement="inside"``)."""
    step = _checks.number("grid step (m)", step, minimum=1e-3, maximum=100.0)
    if mount.radius is not None:
        if mount.placement == "outline":
            n = max(3, int(round(2 * np.pi * mount.radius / step)))
            th = np.linspace(-np.pi, np.pi, n, endpoint=False)
            return (mount.radius * np.stack([np.cos(th), np.sin(th)], -1)).astype(np.float32)
        ticks = np.arange(-mount.radius, mount.radius + step / 2, step)
        xx, yy = np.meshgrid(ticks, ticks, indexing="ij")
        keep = np.hypot(xx, yy) <= mount.radius + 1e-9
        return np.stack([xx[keep], yy[keep]], -1).astype(np.float32)
    lx, ly = mount.footprint
    if mount.placement == "inside":
        xs = np.linspace(-lx / 2, lx / 2, max(2, int(round(lx / step)) + 1))
        ys = np.linspace(-ly / 2, ly / 2, max(2, int(round(ly / step)) + 1))
        return np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2).astype(np.float32)
    corners = np.array([(lx / 2, ly / 2), (lx / 2, -ly / 2), (-lx / 2, -ly / 2), (-lx / 2, ly / 2)])
    out = []
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        n = max(1, int(round(np.linalg.norm(b - a) / step)))
        out += [a + (b - a) * i / n for i in range(n)]
    return np.asarray(out, np.float32)


#: the most layouts :func:`grid_layouts` enumerates
MAX_GRID_LAYOUTS = 200_000


def check_design(mount: Mount, n_anchors: int, grid_step: Optional[float] = None) -> np.ndarray | None:
    """What a design of ``n_anchors`` on ``mount`` needs, checked before anything runs:
    ``min_spacing`` that ``n_anchors`` can keep on the mount (below its largest extent and, on an
    outline, with ``n_anchors`` gaps of it fitting round the perimeter, since each gap's chord is
    no longer than its arc) and, given ``grid_step``, a grid of at most :data:`MAX_GRID_LAYOUTS`
    layouts. Returns the grid's points (:func:`mount_points`) or ``None``; ``ValueError`` saying which."""
    n_anchors = _checks.integer("n_anchors", n_anchors, minimum=3, maximum=_checks.MAX_ANCHORS)
    if mount.radius is not None:
        perimeter = 2 * math.pi * mount.radius
    else:
        perimeter = 2 * sum(mount.footprint)
    if mount.min_spacing >= mount.size or (
        mount.placement == "outline" and n_anchors * mount.min_spacing > perimeter + 1e-9
    ):
        raise ValueError(
            f"Mount.min_spacing = {mount.min_spacing:g} m: {n_anchors} anchors that far apart do not fit on the "
            f"mount (largest extent {mount.size:.3f} m, outline {perimeter:.3f} m)"
        )
    if grid_step is None:
        return None
    pts = mount_points(mount, grid_step)
    n_combos = math.comb(len(pts), n_anchors)
    if n_combos > MAX_GRID_LAYOUTS:
        raise ValueError(
            f"{n_combos:,} layouts of {n_anchors} on a {grid_step} m grid; "
            f"at most {MAX_GRID_LAYOUTS:,} (raise the step)"
        )
    return pts


def grid_layouts(mount: Mount, n_anchors: int, step: float) -> np.ndarray:
    """Every layout of ``n_anchors`` distinct points of :func:`mount_points` (``step`` m) that
    keeps ``min_spacing`` and is not collinear, (K, N, 2) m: a global search's candidates
    (:func:`check_design` first)."""
    pts = check_design(mount, n_anchors, step)
    idx = np.fromiter(itertools.chain.from_iterable(itertools.combinations(range(len(pts)), n_anchors)), np.int64)
    lay = pts[idx.reshape(-1, n_anchors)]
    i, j = np.triu_indices(n_anchors, 1)
    ok = np.all(np.linalg.norm(lay[:, i] - lay[:, j], axis=-1) >= mount.min_spacing - 1e-6, axis=1)
    spread = np.linalg.svd(lay - lay.mean(1, keepdims=True), compute_uv=False)[:, 1]
    return lay[ok & (spread > 1e-3)]


def scan(objective: Callable[[jax.Array], jax.Array], layouts, chunk: int = 64) -> np.ndarray:
    """``objective`` at every layout of ``layouts`` (K, N, 2), vmapped over chunks of ``chunk``
    (``lax.map``, so memory stays bounded) → (K,) values; non-finite values are +inf."""
    a = np.asarray(layouts, np.float32)
    k = a.shape[0]
    pad = -(-k // chunk) * chunk
    padded = np.concatenate([a, np.broadcast_to(a[:1], (pad - k, *a.shape[1:]))]) if pad > k else a
    out = jax.jit(lambda x: jax.lax.map(jax.vmap(objective), x))(jnp.asarray(padded.reshape(-1, chunk, *a.shape[1:])))
    v = np.asarray(out).reshape(-1)[:k]
    return np.where(np.isfinite(v), v, np.inf)
