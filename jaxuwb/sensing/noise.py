"""Ranging models as configs and their numbers (design §5, §11).

``RangeNoise`` (name ``"paper"``, design §5): d_i = ‖p − a_i‖ + n_i + b_i, clipped at 0, with
n_i ~ N(0, σ²) and, with probability ``nlos_prob`` per range, a positive non-line-of-sight
bias b_i ~ Exponential(mean ``nlos_bias``) (b_i = 0 otherwise). An exponential excess delay
is the usual first model of NLOS ranging error: always positive, mostly small, occasionally
large.

``RealisticNoise`` (name ``"realistic"``): DW1000/DWM1001-class two-way ranging as seen on
real robots — distance-dependent bias and σ, per-anchor offsets constant over an episode,
body-shadowing NLOS, outliers, dropped ranges and ranges taken one after another within a
control step (the fields' docstring gives each value's source). ``RandomizedNoise``: every
episode draws its own realistic numbers between two such models.

Each config ``Foo`` (static, validated) has its numbers ``FooParams`` (a pytree of float32
arrays, what jitted code traces), made by ``Foo.params()`` (design §12). The draws themselves
are in :mod:`jaxuwb.sensing.ranging`.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import _checks, configio


@configio.register()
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

    def params(self) -> "RangeNoiseParams":
        """This model's numbers as traced arrays."""
        return RangeNoiseParams(*(np.float32(getattr(self, f)) for f in ("sigma", "nlos_prob", "nlos_bias")))

    def skeleton(self) -> "RangeNoise":
        """The model's structure alone: equal for every model that compiles to one program."""
        return RangeNoise(nlos_prob=0.1 if self.nlos else 0.0)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class RangeNoiseParams:
    """:class:`RangeNoise`'s numbers as traced arrays (m, probability, m)."""

    sigma: jax.Array
    nlos_prob: jax.Array
    nlos_bias: jax.Array


#: DW1000 range-bias table (64 MHz PRF, channel 5; the vendor's application note on
#: range-bias correction): distance (m) → bias (m), measured − true; flat beyond the ends.
BIAS_TABLE_M = ((0.35, 0.5, 1.0, 2.0, 3.0, 5.0), (-0.17, -0.14, -0.11, -0.08, -0.06, 0.0))


@configio.register()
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

    def params(self) -> "RealisticNoiseParams":
        """This model's numbers as traced arrays."""
        return RealisticNoiseParams(*(np.float32(getattr(self, f)) for f in REALISTIC_FIELDS))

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
class RealisticNoiseParams:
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
    def from_vector(cls, v: jax.Array) -> "RealisticNoiseParams":
        return cls(*(v[i] for i in range(len(REALISTIC_FIELDS))))

    def vector(self) -> jax.Array:
        """The numbers in :data:`REALISTIC_FIELDS` order, (10,)."""
        return jnp.stack([getattr(self, f) for f in REALISTIC_FIELDS])


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class RandomizedNoiseParams:
    """:class:`RandomizedNoise`'s numbers as traced arrays: the ``low`` and ``high`` ends."""

    low: RealisticNoiseParams
    high: RealisticNoiseParams


@configio.register()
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

    def params(self) -> RandomizedNoiseParams:
        """This model's numbers as traced arrays."""
        return RandomizedNoiseParams(self.low.params(), self.high.params())

    def skeleton(self) -> "RandomizedNoise":
        """The model's structure alone (``sequential``): equal for every model that compiles to one program."""
        return RandomizedNoise(sequential=self.sequential)

    @staticmethod
    def episode(u: jax.Array, params: RandomizedNoiseParams) -> jax.Array:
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
