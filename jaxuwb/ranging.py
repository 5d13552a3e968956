"""Simulated UWB range measurements: the paper's model and a realistic one.

``RangeNoise`` (name ``"paper"``, design §5): d_i = ‖p − a_i‖ + n_i + b_i, clipped at 0, with
n_i ~ N(0, σ²) and, with probability ``nlos_prob`` per range, a positive non-line-of-sight
bias b_i ~ Exponential(mean ``nlos_bias``) (b_i = 0 otherwise). An exponential excess delay
is the usual first model of NLOS ranging error: always positive, mostly small, occasionally
large.

``RealisticNoise`` (name ``"realistic"``): DW1000/DWM1001-class two-way ranging as seen on
real robots — distance-dependent bias and σ, per-anchor offsets constant over an episode,
body-shadowing NLOS, outliers, dropped ranges and ranges taken one after another within a
control step (the fields' docstring gives each value's source).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks


@dataclasses.dataclass(frozen=True)
class RangeNoise:
    """Range-noise model: ``sigma`` and ``nlos_bias`` in metres, ``nlos_prob`` in [0, 1]."""

    sigma: float = 0.05
    nlos_prob: float = 0.0
    nlos_bias: float = 0.3

    def __post_init__(self):
        object.__setattr__(self, "sigma", _checks.number("sigma (m)", self.sigma, minimum=0.0))
        object.__setattr__(self, "nlos_prob", _checks.number("nlos_prob", self.nlos_prob, minimum=0.0, maximum=1.0))
        object.__setattr__(self, "nlos_bias", _checks.number("nlos_bias (m)", self.nlos_bias, minimum=0.0))

    @property
    def nlos(self) -> bool:
        """Structure, not a number: whether ranges draw an NLOS excess at all."""
        return self.nlos_prob > 0 and self.nlos_bias > 0

    def params(self) -> "PaperNoiseParams":
        """This model's numbers as traced arrays."""
        return PaperNoiseParams(*(np.float32(getattr(self, f)) for f in ("sigma", "nlos_prob", "nlos_bias")))

    def skeleton(self) -> "RangeNoise":
        """The model's structure alone: equal for every model that compiles to one program."""
        return RangeNoise(nlos_prob=0.1 if self.nlos else 0.0)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PaperNoiseParams:
    """:class:`RangeNoise`'s numbers as traced arrays (m, probability, m)."""

    sigma: jax.Array
    nlos_prob: jax.Array
    nlos_bias: jax.Array


#: DW1000 range-bias table (64 MHz PRF, channel 5; the vendor's application note on
#: range-bias correction): distance (m) → bias (m), measured − true; flat beyond the ends.
BIAS_TABLE_M = ((0.35, 0.5, 1.0, 2.0, 3.0, 5.0), (-0.17, -0.14, -0.11, -0.08, -0.06, 0.0))
from jaxuwb.anchors import FOOTPRINT  # noqa: E402 — the AnchorBot's body, where ranges are shadowed

#: How far inside the footprint's outline the body that shadows a range begins (m).
SHADOW_MARGIN = 0.03


@dataclasses.dataclass(frozen=True)
class RealisticNoise:
    """A realistic UWB ranging model (metres and probabilities). Defaults and their sources:

    - ``sigma`` 0.05: base σ, the paper's and the DWM1001 datasheet's order (±5 cm).
    - ``sigma_short`` 0.10, ``short_range`` 0.25: σ grows to sigma + sigma_short as the range
      → 0, decaying over ``short_range`` — the paper's "larger errors and variance between
      10 and 25 cm".
    - ``bias_scale`` 0.3: bias = bias_scale × :data:`BIAS_TABLE_M` (−17 cm at ≤ 0.35 m to 0 at
      5 m, fastest change at short range); 1 is an uncorrected unit, 0.3 the residual of a few
      cm left after the usual calibration.
    - ``offset_sigma`` 0.05: a per-anchor constant offset ~ N(0, offset_sigma²) drawn per
      episode (antenna orientation and delay calibration: ±5–10 cm).
    - ``shadow_prob`` 0.5, ``shadow_mean`` 0.3: when the anchor–tag line of sight crosses the
      AnchorBot's footprint, with this probability an Exponential excess of this mean (body
      NLOS: positive, heavy-tailed, tens of cm).
    - ``outlier_prob`` 0.02, ``outlier_mean`` 1.0: any range, an Exponential excess of 1 m mean
      (published simulators' 2 % outliers with 1 m mean).
    - ``dropout_prob`` 0.005: a range is lost (0.5 % at 10 Hz, ibid.); the robot holds the
      last valid value and flags it.
    - ``sequential`` True: the N ranges of a step are taken one after another, at 1/N, 2/N, …,
      1 of the control period (two-way ranging polls the anchors in turn).
    """

    sigma: float = 0.05
    sigma_short: float = 0.10
    short_range: float = 0.25
    bias_scale: float = 0.3
    offset_sigma: float = 0.05
    shadow_prob: float = 0.5
    shadow_mean: float = 0.3
    outlier_prob: float = 0.02
    outlier_mean: float = 1.0
    dropout_prob: float = 0.005
    sequential: bool = True

    def __post_init__(self):
        for name in ("sigma", "sigma_short", "bias_scale", "offset_sigma", "shadow_mean", "outlier_mean"):
            object.__setattr__(
                self, name, _checks.number(f"RealisticNoise.{name} (m)", getattr(self, name), minimum=0.0)
            )
        object.__setattr__(
            self,
            "short_range",
            _checks.number("RealisticNoise.short_range (m)", self.short_range, minimum=0.0, strict=True),
        )
        for name in ("shadow_prob", "outlier_prob", "dropout_prob"):
            object.__setattr__(
                self, name, _checks.number(f"RealisticNoise.{name}", getattr(self, name), minimum=0.0, maximum=1.0)
            )
        if not isinstance(self.sequential, (bool, np.bool_)):
            raise ValueError(f"RealisticNoise.sequential must be a bool, got {self.sequential!r}")
        object.__setattr__(self, "sequential", bool(self.sequential))

    #: uniforms per range per step: Gaussian, shadow hit, shadow excess, outlier hit, outlier excess, dropout
    draws = 6

    def params(self) -> "EpisodeNoise":
        """This model's numbers as traced arrays."""
        return EpisodeNoise(*(np.float32(getattr(self, f)) for f in REALISTIC_FIELDS))

    def skeleton(self) -> "RealisticNoise":
        """The model's structure alone (``sequential``): equal for every model that compiles to one program."""
        return RealisticNoise(sequential=self.sequential)


#: The numeric fields of :class:`RealisticNoise`, in the order of an episode's parameter vector.
REALISTIC_FIELDS = (
    "sigma",
    "sigma_short",
    "short_range",
    "bias_scale",
    "offset_sigma",
    "shadow_prob",
    "shadow_mean",
    "outlier_prob",
    "outlier_mean",
    "dropout_prob",
)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class EpisodeNoise:
    """One episode's :class:`RealisticNoise` numbers as traced arrays (a pytree), drawn at reset
    by :class:`RandomizedNoise`; the fields of :data:`REALISTIC_FIELDS`."""

    sigma: jax.Array
    sigma_short: jax.Array
    short_range: jax.Array
    bias_scale: jax.Array
    offset_sigma: jax.Array
    shadow_prob: jax.Array
    shadow_mean: jax.Array
    outlier_prob: jax.Array
    outlier_mean: jax.Array
    dropout_prob: jax.Array

    @classmethod
    def from_vector(cls, v: jax.Array) -> "EpisodeNoise":
        return cls(*(v[i] for i in range(len(REALISTIC_FIELDS))))

    def vector(self) -> jax.Array:
        """The numbers in :data:`REALISTIC_FIELDS` order, (10,)."""
        return jnp.stack([getattr(self, f) for f in REALISTIC_FIELDS])


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class RandomizedParams:
    """:class:`RandomizedNoise`'s numbers as traced arrays: the ``low`` and ``high`` ends."""

    low: EpisodeNoise
    high: EpisodeNoise


@dataclasses.dataclass(frozen=True)
class RandomizedNoise:
    """Domain randomisation: every episode draws each :class:`RealisticNoise` number uniformly
    between ``low`` and ``high`` (independently). The defaults span the paper's ideal ranging
    (σ 3 cm, every other effect off) to a harsher-than-realistic one (about 1.5–2× the
    :class:`RealisticNoise` defaults), so one policy meets both."""

    low: RealisticNoise = RealisticNoise(
        sigma=0.03,
        sigma_short=0.0,
        bias_scale=0.0,
        offset_sigma=0.0,
        shadow_prob=0.0,
        outlier_prob=0.0,
        dropout_prob=0.0,
    )
    high: RealisticNoise = RealisticNoise(
        sigma=0.10,
        sigma_short=0.15,
        bias_scale=0.6,
        offset_sigma=0.08,
        shadow_prob=0.7,
        shadow_mean=0.4,
        outlier_prob=0.04,
        outlier_mean=1.0,
        dropout_prob=0.02,
    )
    sequential: bool = True

    def __post_init__(self):
        if not (isinstance(self.low, RealisticNoise) and isinstance(self.high, RealisticNoise)):
            raise ValueError("RandomizedNoise.low and .high must be RealisticNoise models")
        if any(getattr(self.low, f) > getattr(self.high, f) for f in REALISTIC_FIELDS):
            raise ValueError("RandomizedNoise needs low <= high in every field")
        if not isinstance(self.sequential, (bool, np.bool_)):
            raise ValueError(f"RandomizedNoise.sequential must be a bool, got {self.sequential!r}")

    draws = RealisticNoise.draws
    #: uniforms a reset draws for the episode's numbers
    n_params = len(REALISTIC_FIELDS)

    def params(self) -> RandomizedParams:
        """This model's numbers as traced arrays."""
        return RandomizedParams(self.low.params(), self.high.params())

    def skeleton(self) -> "RandomizedNoise":
        """The model's structure alone (``sequential``): equal for every model that compiles to one program."""
        return RandomizedNoise(sequential=self.sequential)

    @staticmethod
    def episode(u: jax.Array, params: RandomizedParams) -> jax.Array:
        """The episode's parameter vector (:data:`REALISTIC_FIELDS` order) from ``n_params`` uniforms."""
        lo, hi = params.low.vector(), params.high.vector()
        return lo + u * (hi - lo)


#: Noise models by name.
NOISE_MODELS = {"paper": RangeNoise(), "realistic": RealisticNoise(), "randomized": RandomizedNoise()}


def noise_model(noise) -> "RangeNoise | RealisticNoise":
    """A noise model from a name of :data:`NOISE_MODELS` (any case) or a model instance."""
    if isinstance(noise, (RangeNoise, RealisticNoise, RandomizedNoise)):
        return noise
    if isinstance(noise, str) and noise.lower() in NOISE_MODELS:
        return NOISE_MODELS[noise.lower()]
    raise ValueError(
        f"unknown noise model {noise!r}; valid: {', '.join(NOISE_MODELS)} or a "
        "RangeNoise/RealisticNoise/RandomizedNoise"
    )


def _gauss(u: jax.Array) -> jax.Array:
    """N(0, 1) from uniforms in [0, 1) by jax.random.normal's own transform."""
    lo = np.nextafter(np.array(-1.0, u.dtype), np.array(0.0, u.dtype))
    return np.array(np.sqrt(2.0), u.dtype) * jax.lax.erf_inv(jnp.maximum(lo, u * (1.0 - lo) + lo))


def line_of_sight_blocked(
    p: jax.Array, anchors: jax.Array, footprint: tuple[float, float] = FOOTPRINT, margin: float = SHADOW_MARGIN
) -> jax.Array:
    """True where the segment anchor i → tag ``p`` (B, metres; ``p`` (..., N, 2) or (..., 2))
    passes through the AnchorBot's body: its footprint shrunk by ``margin`` on every side, so
    a line that only grazes the outline (an anchor mounted on the edge looking past a corner)
    is not blocked. Slab test on the axis-aligned box."""
    lo = -np.asarray(footprint, np.float32) / 2 + margin
    hi = -lo
    d = p - anchors  # (..., N, 2)
    safe = jnp.where(jnp.abs(d) > 1e-9, d, 1e-9)
    t1, t2 = (lo - anchors) / safe, (hi - anchors) / safe
    inside = (anchors >= lo) & (anchors <= hi)
    tmin = jnp.where(jnp.abs(d) > 1e-9, jnp.minimum(t1, t2), jnp.where(inside, -jnp.inf, jnp.inf))
    tmax = jnp.where(jnp.abs(d) > 1e-9, jnp.maximum(t1, t2), jnp.where(inside, jnp.inf, -jnp.inf))
    enter = jnp.maximum(jnp.max(tmin, axis=-1), 0.0)
    leave = jnp.minimum(jnp.min(tmax, axis=-1), 1.0)
    return enter < leave


def perturb_realistic(
    u: jax.Array, ranges: jax.Array, blocked: jax.Array, offsets: jax.Array, noise: "RealisticNoise | EpisodeNoise"
) -> tuple[jax.Array, jax.Array]:
    """Realistic ranges from uniforms ``u`` (6, N) at true ``ranges`` (N,) with line-of-sight
    ``blocked`` (N,) and the episode's per-anchor ``offsets`` (N,) → (measured (N,) clipped
    at 0, valid (N,): False where the range was dropped). ``noise``: a model (static numbers)
    or an :class:`EpisodeNoise` (traced, per episode)."""
    bias = noise.bias_scale * jnp.interp(
        ranges, jnp.asarray(BIAS_TABLE_M[0], jnp.float32), jnp.asarray(BIAS_TABLE_M[1], jnp.float32)
    )
    sigma = noise.sigma + noise.sigma_short * jnp.exp(-ranges / noise.short_range)
    excess = lambda mean, v: -mean * jnp.log1p(-v)  # noqa: E731 — Exponential(mean) from a uniform
    out = ranges + bias + offsets + sigma * _gauss(u[0])
    out = out + jnp.where(blocked & (u[1] < noise.shadow_prob), excess(noise.shadow_mean, u[2]), 0.0)
    out = out + jnp.where(u[3] < noise.outlier_prob, excess(noise.outlier_mean, u[4]), 0.0)
    return jnp.maximum(out, 0.0), u[5] >= noise.dropout_prob


def true_ranges(p: jax.Array, anchors: jax.Array) -> jax.Array:
    """‖p − a_i‖ for tag positions ``p`` (..., 2) → (..., N), metres."""
    return jnp.linalg.norm(p[..., None, :] - anchors, axis=-1)


def draws_per_range(noise: "RangeNoise | RealisticNoise | RandomizedNoise") -> int:
    """Uniform draws each range needs: paper 1 (Gaussian), 3 with NLOS (Gaussian, hit, bias);
    realistic :attr:`RealisticNoise.draws`."""
    if isinstance(noise, (RealisticNoise, RandomizedNoise)):
        return RealisticNoise.draws
    return 3 if noise.nlos else 1


def perturb(u: jax.Array, ranges: jax.Array, noise: "RangeNoise | PaperNoiseParams") -> jax.Array:
    """Noisy ranges from uniforms ``u`` in [0, 1) of shape ``(draws_per_range(noise), *shape)``
    (1: Gaussian only; 3: with the NLOS excess); ``noise``: a model or its traced numbers.

    ``ranges`` (true, metres) broadcasts to ``shape``. The transforms are jax.random's own:
    N(0, 1) = √2·erfinv(2u − 1), Bernoulli = u < p, Exponential = −log1p(−u).
    """
    want = draws_per_range(noise) if isinstance(noise, RangeNoise) else u.shape[0]
    if u.shape[0] != want or want not in (1, 3):
        raise ValueError(f"perturb needs {want if want in (1, 3) else '1 or 3'} uniforms per range, got {u.shape[0]}")
    out = ranges + noise.sigma * _gauss(u[0])
    if u.shape[0] == 3:
        out = out + jnp.where(u[1] < noise.nlos_prob, -noise.nlos_bias * jnp.log1p(-u[2]), 0.0)
    return jnp.maximum(out, 0.0)


def measure(key: jax.Array, ranges: jax.Array, noise: RangeNoise, shape: tuple[int, ...] | None = None) -> jax.Array:
    """Noisy ranges: ``ranges`` (true, metres) broadcast to ``shape`` plus noise, clipped at 0."""
    shape = jnp.shape(ranges) if shape is None else tuple(shape)
    dtype = jnp.result_type(ranges, jnp.float32)
    return perturb(jax.random.uniform(key, (draws_per_range(noise),) + shape, dtype), ranges, noise)
