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
    - ``bias`` 0: a constant range bias added to every range (m; real uncalibrated units read a
      few cm long, see :data:`MILUV`).
    - ``drift_sigma`` 0, ``drift_tau`` 1: a slowly varying per-anchor error, first-order
      Gauss–Markov (stationary std ``drift_sigma`` m, correlation time ``drift_tau`` s):
      g' = ρ g + √(1 − ρ²)·drift_sigma·w, ρ = exp(−t_s/drift_tau), started from its stationary
      law.
    - ``burst_prob`` 0, ``burst_mean`` 0.3, ``burst_tau`` 0.5: a positive excess that comes in
      bursts (multipath that persists while the geometry holds): a two-state Markov chain per
      anchor, on a fraction ``burst_prob`` of the time with correlation time ``burst_tau`` s;
      on entering the on state it draws an Exponential excess of mean ``burst_mean`` m and holds
      it until it turns off.
    - With neither drift nor bursts (the defaults) the errors are white and the model's random
      stream is what it was before these fields existed.

    :data:`MILUV` is this model fitted to real DW1000 ranges (``python -m experiments.fit_ranging``).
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
    bias: float = 0.0
    drift_sigma: float = 0.0
    drift_tau: float = 1.0
    burst_prob: float = 0.0
    burst_mean: float = 0.3
    burst_tau: float = 0.5

    def __post_init__(self):
        object.__setattr__(
            self, "bias", _checks.number("RealisticNoise.bias (m)", self.bias, minimum=-1.0, maximum=1.0)
        )
        for name in ("drift_tau", "burst_tau"):
            object.__setattr__(
                self, name, _checks.number(f"RealisticNoise.{name} (s)", getattr(self, name), minimum=0.0, strict=True)
            )
        object.__setattr__(
            self, "burst_prob", _checks.number("RealisticNoise.burst_prob", self.burst_prob, minimum=0.0, maximum=0.99)
        )
        for name in (
            "sigma",
            "sigma_short",
            "bias_scale",
            "offset_sigma",
            "shadow_mean",
            "outlier_mean",
            "drift_sigma",
            "burst_mean",
        ):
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

    #: uniforms per range per step: Gaussian, shadow hit, shadow excess, outlier hit, outlier excess,
    #: dropout (and, with correlated errors, :data:`CORRELATED_DRAWS` more: :attr:`step_draws`)
    draws = 6

    @classmethod
    def white(cls, sigma: float, **fields) -> "RealisticNoise":
        """The model with only its white noise ``sigma`` (m) on: no short-range growth, bias,
        offsets, shadowing, outliers or dropped ranges (``fields`` may set any of them again)."""
        off = dict(sigma_short=0.0, bias_scale=0.0, offset_sigma=0.0, shadow_prob=0.0, outlier_prob=0.0)
        return cls(sigma=sigma, **{**off, "dropout_prob": 0.0, **fields})

    @property
    def correlated(self) -> bool:
        """Structure, not a number: whether the errors carry a state from step to step (a drift
        or bursts; :func:`jaxuwb.sensing.ranging.link_error_step`)."""
        return self.drift_sigma > 0 or self.burst_prob > 0

    @property
    def step_draws(self) -> int:
        """Uniforms per range per step: :attr:`draws`, plus :data:`CORRELATED_DRAWS` with correlated errors."""
        return self.draws + (CORRELATED_DRAWS if self.correlated else 0)

    @property
    def extended(self) -> bool:
        """Structure: whether the numbers include :data:`EXTENDED_FIELDS` (a bias or correlated
        errors); a model with neither has the numbers, draws and random stream it had before they existed."""
        return self.correlated or self.bias != 0

    def params(self) -> "RealisticNoiseParams":
        """This model's numbers as traced arrays."""
        extra = [np.float32(getattr(self, f)) if self.extended else None for f in EXTENDED_FIELDS]
        return RealisticNoiseParams(*(np.float32(getattr(self, f)) for f in REALISTIC_FIELDS), *extra)

    def skeleton(self) -> "RealisticNoise":
        """The model's structure alone (``sequential``, correlated or white, a bias or not): equal
        for every model that compiles to one program."""
        return RealisticNoise(
            sequential=self.sequential, drift_sigma=0.01 if self.correlated else 0.0, bias=0.01 if self.bias else 0.0
        )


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
#: The numbers of :class:`RealisticNoise` that :class:`RandomizedNoise` does not draw (its episodes
#: have no constant bias and white errors).
EXTENDED_FIELDS = ("bias", "drift_sigma", "drift_tau", "burst_prob", "burst_mean", "burst_tau")
#: uniforms per range per step for correlated errors: the drift's innovation, the burst chain's switch, a burst's size
CORRELATED_DRAWS = 3


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class RealisticNoiseParams:
    """One episode's :class:`RealisticNoise` numbers as traced arrays (a pytree), drawn at reset
    by :class:`RandomizedNoise`; the fields of :data:`REALISTIC_FIELDS`, and of
    :data:`EXTENDED_FIELDS` for an :attr:`~RealisticNoise.extended` model (``None`` otherwise)."""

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
    bias: jax.Array | None = None
    drift_sigma: jax.Array | None = None
    drift_tau: jax.Array | None = None
    burst_prob: jax.Array | None = None
    burst_mean: jax.Array | None = None
    burst_tau: jax.Array | None = None

    @classmethod
    def from_vector(cls, v: jax.Array) -> "RealisticNoiseParams":
        """The numbers of a :data:`REALISTIC_FIELDS` vector (no bias, no drift)."""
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

    low: RealisticNoise = RealisticNoise.white(0.03)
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


#: :class:`RealisticNoise` fitted to real DW1000 two-way ranges: 1 052 uncalibrated tag-to-tag
#: ranges at 1.4–5.3 m between three flying robots with motion-capture truth (MILUV, MIT licence;
#: the trimmed log is ``data/miluv/``), by :func:`jaxuwb.sensing.fitting.fit`
#: (``python -m experiments.fit_ranging`` prints and checks these numbers). From the data: the
#: constant ``bias``, the per-link ``offset_sigma``, the white ``sigma``, the Gauss–Markov
#: ``drift_sigma``/``drift_tau`` and the positive tail, which comes in bursts
#: (``burst_prob``/``burst_mean``/``burst_tau``; the data have no gross outliers). Not
#: in the data, so kept from :class:`RealisticNoise`: the short-range growth of σ (the log starts
#: at 1.4 m), body shadowing (these robots' bodies did not cross the links), dropped ranges (the
#: log holds only received ranges) and sequential ranging. ``bias_scale`` is 0: the vendor
#: table's short-range bias has the opposite sign to these ranges, and the data support no
#: distance-dependent bias.
MILUV = RealisticNoise(
    sigma=0.038,
    bias_scale=0.0,
    offset_sigma=0.044,
    outlier_prob=0.0,
    bias=0.042,
    drift_sigma=0.059,
    drift_tau=3.3,
    burst_prob=0.24,
    burst_mean=0.26,
    burst_tau=0.41,
)

#: Noise models by name.
NOISE_MODELS = {"paper": RangeNoise(), "realistic": RealisticNoise(), "randomized": RandomizedNoise(), "miluv": MILUV}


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
