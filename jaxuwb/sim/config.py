"""The environment's config (design §7): one frozen dataclass, its numbers and its structure.

:class:`EnvConfig` holds every setting of the environment. Its numbers — limits, t_s, reward
weights, ℓ's bounds, every ranging and actuation parameter — come out of :meth:`EnvConfig.params`
as an :class:`~jaxuwb.sim.params.EnvParams` pytree, which jitted code traces; its structure —
layout, H, episode length, the models' kinds — is :meth:`EnvConfig.skeleton`, the static key
of every compiled program (design §12).
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Union

import jax
import numpy as np

from jaxuwb import _checks, configio, tuned
from jaxuwb.estimation.tracking import belief
from jaxuwb.estimation.tracking.config import SMOOTH_GATE_WIDTH
from jaxuwb.geometry import anchors as _anchors
from jaxuwb.geometry.loss import AdmissibleRegion, LossBounds, LossWeights, alpha_for_minimum, loss_bounds
from jaxuwb.sensing.noise import RandomizedNoise, RangeNoise, RealisticNoise, noise_model
from jaxuwb.sensing.proximity import ProximityRing
from jaxuwb.sim.actuation import ACTUATIONS, Actuation, actuation_model
from jaxuwb.sim.params import EnvParams
from jaxuwb.sim.scenarios import Scenario, TrainingMotion

FOOTPRINT = _anchors.FOOTPRINT

Motion = Union[TrainingMotion, Scenario]

#: Named reward objectives for :meth:`EnvConfig.with_reward`.
REWARDS: tuple[str, ...] = ("aligned", "paper", "filter", "blend")
#: Where the ``aligned`` reward's ℓ has its minimum: metres in front of the AnchorBot.
#: The closest 5 cm grid point that a controller holding the tag there keeps ≥ 5 cm clear of the
#: collision disk over 256 training episodes (studies.choose_objective; ``tunings/geo.json``).
ALIGNED_HOLD_DISTANCE: float = tuned.values("geo")["target_x"]
#: Outer radius (m) of the region the ``aligned`` reward normalises ℓ over.
ALIGNED_R_MAX = 1.5
#: The ``aligned`` reward's p in r_l = max(0, 1 − ℓ_s^p).
ALIGNED_REWARD_POWER = 0.5
#: What r_l scores (structure): ``geometry`` — ℓ at the true tag (design §7, every preset);
#: ``filter`` — the onboard tracking filter's error e = ‖p̂ − p‖, r_l = max(0, 1 − (e/E)^p)
#: with E = :data:`FILTER_ERROR_SCALE`; ``blend`` — the mean of the two.
OBJECTIVES: tuple[str, ...] = ("geometry", "filter", "blend")
#: E (m): the filter error at which the ``filter`` objective's r_l reaches 0.
FILTER_ERROR_SCALE = 0.30


@dataclasses.dataclass(frozen=True)
class SmoothWidths:
    """The transition widths of ``EnvConfig.smooth``'s surrogates. collision (m): the penalty is
    k_c·σ((d_m − ‖p‖)/w) instead of a step at d_m; front (rad): the front-cone weight is
    σ((π/4 − |bearing|)/w); power: x^p becomes (x + ε)^p − ε^p, whose slope at 0 is finite (p < 1
    has an infinite one); gate (χ²(1) units): ``Tracker.gate_width``. Body shadowing uses
    :func:`jaxuwb.geometry.shadow.shadow_weight` (its own ``SHADOW_WIDTH``)."""

    collision: float = 0.02
    front: float = 0.05
    power: float = 1e-3
    gate: float = SMOOTH_GATE_WIDTH


#: The widths ``EnvConfig.smooth`` uses (docs/learning.md, "A differentiable step").
SMOOTH_WIDTHS = SmoothWidths()


@configio.register()
@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Every parameter of the environment; the defaults are design §7.

    anchors: layout name or ((x, y), …) in B, metres.     t_s: control period, s.
    v_max (m/s), omega_max (rad/s): action scales.         history: H range triplets observed.
    command_history: K of the actor's own last commands it also observes (normalised actions
    in [−1, 1], newest first; 0: ranges only — what makes a lagging, late drive train Markov).
    noise: range model ("paper" | "realistic" or one).    k_u, k_c: effort and collision weights.
    d_m: collision distance, m.                            episode_steps: steps per episode.
    motion: the TagBot (training sinusoid or a scenario).  terminate_on_collision: end episodes
    r_max: outer radius of ℓ's admissible region, m.       on collision (off in evaluation).
    loss: weights of ℓ.                                    reward_power: p in r_l = max(0, 1 − ℓ_s^p)
                                                           (1: design §7; < 1 sharpens the optimum).
    actuation: how the robot executes commands ("ideal" | "realistic" or an :class:`Actuation`).
    footprint: the AnchorBot's body (length along x, width along y, m, centred on B's origin):
    what shadows ranges under the realistic models.
    onboard_filter: the robot runs the tuned tracking filter online (the state carries it, and the
    critic sees its error and spread); needed by ``objective`` other than ``"geometry"`` and by
    controllers that steer by the filter.   objective: what r_l scores (:data:`OBJECTIVES`).
    filter_fix_gate: the onboard filter also checks each reading's own fix against its estimate
    at this χ²(2) gate and restarts on the fixes after its tuning's ``reset_after`` readings in a
    row (``Tracker.fix_gate``; 0: the estimator's tuning unchanged); the safety layer sets it
    (``SafetyLayer.fix_gate``): structure.
    smooth: the step as a smooth surrogate, for gradients through it (analytic policy gradients,
    trajectory optimisation; structure): the collision penalty and the front cone are sigmoids of
    the tag's distance and bearing, the power in r_l is smoothed at 0, body shadowing is a soft
    indicator and the onboard filter's gate a soft weight (:data:`SMOOTH_WIDTHS`); ``False``: the
    step as designed, bit for bit. The collision flag and metrics stay exact.
    actor_sees: what the actor observes (``belief.ACTOR_SEES``): ``"ranges"``, its range history
    (and commands); ``"filter"``, also the onboard filter's belief
    (:mod:`jaxuwb.estimation.tracking.belief`: estimate, covariance, offset uncertainties; needs
    ``onboard_filter``). phase_steps: P > 0 adds a phase clock, (sin, cos) of 2π·step/P, to the
    actor's observation (0: none). Both structure. proximity: the robot's proximity ring
    (:class:`~jaxuwb.sensing.proximity.ProximityRing`, structure; ``None``: none, the paper's robot).
    vary: domain randomisation of the numbers — every episode draws each number of
    :meth:`params` independently and uniformly between its value here and in ``vary`` (an
    EnvConfig of the same layout, H, episode length, footprint and ranging-model kind; a number
    unlimited at one end, such as an acceleration limit of 0, is one end or the other with
    probability ½, and so is the 0/1 latency). ``None``: the same numbers every episode.
    """

    anchors: Union[str, tuple[tuple[float, float], ...]] = "IS"
    t_s: float = 0.1
    v_max: float = 0.5
    omega_max: float = 2.0
    history: int = 10
    command_history: int = 0
    noise: Union[RangeNoise, RealisticNoise, RandomizedNoise] = RangeNoise()
    k_u: float = 0.1
    k_c: float = 10.0
    d_m: float = 0.35
    episode_steps: int = 300
    motion: Motion = TrainingMotion()
    terminate_on_collision: bool = True
    r_max: float = 3.0
    loss: LossWeights = LossWeights()
    reward_power: float = 1.0
    actuation: Actuation = Actuation()
    footprint: tuple[float, float] = FOOTPRINT
    onboard_filter: bool = False
    filter_fix_gate: float = 0.0
    objective: str = "geometry"
    vary: Optional["EnvConfig"] = None
    smooth: bool = False
    actor_sees: str = "ranges"
    phase_steps: int = 0
    proximity: Optional[ProximityRing] = None

    def __post_init__(self):
        for name in ("t_s", "v_max", "omega_max", "d_m"):
            object.__setattr__(self, name, _checks.robot_number(name, getattr(self, name)))
        object.__setattr__(self, "r_max", _checks.number("EnvConfig.r_max", self.r_max, minimum=0.0, strict=True))
        object.__setattr__(
            self,
            "reward_power",
            _checks.number("EnvConfig.reward_power", self.reward_power, minimum=0.0, maximum=1.0, strict=False),
        )
        if self.reward_power == 0:
            raise ValueError("EnvConfig.reward_power must be in (0, 1], got 0")
        for name in ("k_u", "k_c"):
            object.__setattr__(self, name, _checks.number(f"EnvConfig.{name}", getattr(self, name), minimum=0.0))
        for name, most in (("history", _checks.MAX_HISTORY), ("episode_steps", None)):
            value = _checks.integer(f"EnvConfig.{name}", getattr(self, name), minimum=1, maximum=most)
            object.__setattr__(self, name, value)
        object.__setattr__(
            self,
            "command_history",
            _checks.integer("EnvConfig.command_history", self.command_history, minimum=0, maximum=_checks.MAX_HISTORY),
        )
        if self.d_m >= self.r_max:
            raise ValueError(f"EnvConfig.d_m ({self.d_m}) must be < r_max ({self.r_max})")
        if isinstance(self.noise, str):
            object.__setattr__(self, "noise", noise_model(self.noise))
        if isinstance(self.actuation, str):
            object.__setattr__(self, "actuation", actuation_model(self.actuation))
        for name, kind in (
            ("noise", (RangeNoise, RealisticNoise, RandomizedNoise)),
            ("loss", LossWeights),
            ("motion", (TrainingMotion, Scenario)),
            ("actuation", Actuation),
            ("proximity", (ProximityRing, type(None))),
        ):
            if not isinstance(getattr(self, name), kind):
                valid = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
                raise ValueError(f"EnvConfig.{name} must be a {valid}, got {getattr(self, name)!r}")
        if not isinstance(self.terminate_on_collision, (bool, np.bool_)):
            raise ValueError(f"EnvConfig.terminate_on_collision must be a bool, got {self.terminate_on_collision!r}")
        object.__setattr__(self, "terminate_on_collision", bool(self.terminate_on_collision))
        if not isinstance(self.onboard_filter, (bool, np.bool_)):
            raise ValueError(f"EnvConfig.onboard_filter must be a bool, got {self.onboard_filter!r}")
        object.__setattr__(self, "onboard_filter", bool(self.onboard_filter))
        if not isinstance(self.smooth, (bool, np.bool_)):
            raise ValueError(f"EnvConfig.smooth must be a bool, got {self.smooth!r}")
        object.__setattr__(self, "smooth", bool(self.smooth))
        if self.actor_sees not in belief.ACTOR_SEES:
            raise ValueError(f"unknown EnvConfig.actor_sees {self.actor_sees!r}; valid: {', '.join(belief.ACTOR_SEES)}")
        if self.actor_sees == "filter" and not self.onboard_filter:
            raise ValueError(
                "EnvConfig.actor_sees='filter' shows the actor the onboard filter: set onboard_filter=True"
            )
        object.__setattr__(
            self,
            "phase_steps",
            _checks.integer("EnvConfig.phase_steps", self.phase_steps, minimum=0, maximum=belief.MAX_PHASE_STEPS),
        )
        object.__setattr__(
            self, "filter_fix_gate", _checks.number("EnvConfig.filter_fix_gate", self.filter_fix_gate, minimum=0.0)
        )
        if self.objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {self.objective!r}; valid: {', '.join(OBJECTIVES)}")
        if self.objective != "geometry" and not self.onboard_filter:
            raise ValueError(f"objective {self.objective!r} scores the onboard filter: set onboard_filter=True")
        object.__setattr__(self, "footprint", _checks.footprint(self.footprint, "EnvConfig.footprint"))
        if isinstance(self.anchors, str):
            object.__setattr__(self, "anchors", _anchors.canonical_name(self.anchors))
        else:
            if not hasattr(self.anchors, "__len__") or len(self.anchors) > _checks.MAX_ANCHORS:
                raise ValueError(f"EnvConfig.anchors: at most {_checks.MAX_ANCHORS} (x, y) points in metres")
            object.__setattr__(self, "anchors", tuple(tuple(float(c) for c in a) for a in self.anchors))
            _anchors.layout(self.anchors)
        _checks.robot_anchors(self.anchor_array, self.d_m)
        if self.vary is not None:
            self._check_vary()

    def _check_vary(self) -> None:
        v = self.vary
        if not isinstance(v, EnvConfig):
            raise ValueError(f"EnvConfig.vary must be an EnvConfig (the other end of each number's range), got {v!r}")
        if v.vary is not None:
            raise ValueError("EnvConfig.vary must not vary itself")
        if v.motion != self.motion:
            raise ValueError(
                "EnvConfig.vary must keep the TagBot: motions are drawn from this config's motion "
                f"({type(self.motion).__name__}) every episode, and vary.motion would be ignored"
            )
        for name in (
            "anchors",
            "history",
            "command_history",
            "episode_steps",
            "footprint",
            "terminate_on_collision",
            "onboard_filter",
            "filter_fix_gate",
            "objective",
            "smooth",
            "actor_sees",
            "phase_steps",
        ):
            if getattr(v, name) != getattr(self, name):
                raise ValueError(
                    f"EnvConfig.vary must keep the structure: its {name} {getattr(v, name)!r} differs "
                    f"from {getattr(self, name)!r}"
                )
        if (self.proximity and self.proximity.skeleton()) != (v.proximity and v.proximity.skeleton()):
            raise ValueError("EnvConfig.vary must keep the proximity ring's structure (poses, dead sensors, latency)")
        if v.noise.skeleton() != self.noise.skeleton():
            raise ValueError(
                "EnvConfig.vary must keep the kind of ranging model (paper with or without NLOS, "
                f"realistic or randomised, sequential or not): {v.noise!r} vs {self.noise!r}"
            )
        if jax.tree.structure(v.params()) != jax.tree.structure(self.params()):
            raise ValueError("EnvConfig.vary's numbers do not match this config's")

    @property
    def actuated(self) -> bool:
        """Structure: whether a step runs the actuation model (lag, limits, slip, latency) at all."""
        return not (self.actuation.ideal and (self.vary is None or self.vary.actuation.ideal))

    @property
    def slipping(self) -> bool:
        """Structure: whether a step draws wheel slip (at either end of ``vary``)."""
        return self.actuation.slip > 0 or (self.vary is not None and self.vary.actuation.slip > 0)

    def with_reward(self, name: str) -> "EnvConfig":
        """This config with the named reward objective (:data:`REWARDS`).

        ``"paper"``: design §7 as published — α = 10 (ℓ's minimum at 0.85 m for IS), ℓ
        normalised over 0.35–3 m, r_l = max(0, 1 − ℓ_s). ``"aligned"``: the same terms with
        α solved so that ℓ's minimum lies at :data:`ALIGNED_HOLD_DISTANCE` in front (where the
        simulated error is lowest with a collision margin), ℓ normalised over
        d_m–:data:`ALIGNED_R_MAX`, and r_l = max(0, 1 − √ℓ_s) (:data:`ALIGNED_REWARD_POWER`):
        ℓ is quadratic at its minimum, so the paper's r_l barely tells holding points apart
        by little; the square root makes it a cusp. docs/training.md, "Choosing the
        objective", gives the measurements. ``"filter"`` and ``"blend"``: the aligned numbers
        with the onboard tracking filter, r_l scoring the filter's error (or the mean of that and
        the aligned r_l; :data:`OBJECTIVES`).
        """
        if name == "paper":
            return dataclasses.replace(self, loss=LossWeights(), r_max=3.0, reward_power=1.0, objective="geometry")
        if name in ("aligned", "filter", "blend"):
            alpha = alpha_for_minimum(self.anchor_array, ALIGNED_HOLD_DISTANCE)
            return dataclasses.replace(
                self,
                loss=LossWeights(alpha=round(alpha, 4)),
                r_max=ALIGNED_R_MAX,
                reward_power=ALIGNED_REWARD_POWER,
                onboard_filter=self.onboard_filter or name != "aligned",
                objective="geometry" if name == "aligned" else name,
            )
        raise ValueError(f"unknown reward {name!r}; valid: {', '.join(REWARDS)}")

    def params(self) -> EnvParams:
        """Every number of this config as float32 arrays (:class:`~jaxuwb.sim.params.EnvParams`):
        what the dynamics read, and what jitted code takes as a traced argument."""
        f = np.float32
        b = self.loss_bounds()
        return EnvParams(
            t_s=f(self.t_s),
            v_max=f(self.v_max),
            omega_max=f(self.omega_max),
            k_u=f(self.k_u),
            k_c=f(self.k_c),
            d_m=f(self.d_m),
            reward_power=f(self.reward_power),
            loss=self.loss.params(),
            ell_min=f(b.min),
            ell_max=f(b.max),
            noise=self.noise.params(),
            actuation=self.actuation.params(self.t_s),
            proximity=None if self.proximity is None else self.proximity.params(),
        )

    def skeleton(self, with_motion: bool = True) -> "EnvConfig":
        """This config's structure alone — layout, H, episode length, the ranging and actuation
        models' kinds, the training motion (dropped with ``with_motion=False``) — with every number
        of :meth:`params` set to ``None``. Configs that differ only in numbers have equal
        skeletons, so a program jitted on ``(skeleton, params)`` compiles once for all of them.
        Reading a number off a skeleton raises ``AttributeError``."""
        sk = object.__new__(EnvSkeleton)
        for f in dataclasses.fields(self):
            object.__setattr__(sk, f.name, getattr(self, f.name))
        for name in NUMBER_FIELDS:
            object.__setattr__(sk, name, None)
        object.__setattr__(sk, "noise", self.noise.skeleton())
        object.__setattr__(sk, "proximity", None if self.proximity is None else self.proximity.skeleton())
        if self.actuated:
            canonical = ACTUATIONS["realistic"]
            object.__setattr__(
                sk, "actuation", dataclasses.replace(canonical, slip=canonical.slip if self.slipping else 0.0)
            )
        else:
            object.__setattr__(sk, "actuation", Actuation())
        if not with_motion:
            object.__setattr__(sk, "motion", TrainingMotion())
        return sk

    def to_dict(self) -> dict:
        """JSON-ready form (see :mod:`jaxuwb.configio`)."""
        return configio.to_dict(self)

    @staticmethod
    def from_dict(data: dict) -> "EnvConfig":
        """Inverse of :meth:`to_dict`; ``ValueError`` for anything that is not a valid EnvConfig."""
        return configio.from_dict(data, expect="EnvConfig")

    @property
    def anchor_array(self) -> np.ndarray:
        """The ``(N, 2)`` anchor layout, metres."""
        return _anchors.get(self.anchors) if isinstance(self.anchors, str) else _anchors.layout(self.anchors)

    @property
    def n_anchors(self) -> int:
        return self.anchor_array.shape[0]

    @property
    def observation_size(self) -> int:
        return self.actor_observation_size + 3 + (4 if self.onboard_filter else 0)

    @property
    def actor_observation_size(self) -> int:
        """What the actor sees: N·H ranges, 2K command entries, with ``actor_sees="filter"`` the
        filter's 7 + N belief features and with ``phase_steps`` the 2 of the phase clock."""
        n = self.n_anchors
        return n * self.history + 2 * self.command_history + belief.extra_inputs(n, self.actor_sees, self.phase_steps)

    def loss_bounds(self) -> LossBounds:
        """ℓ_min, ℓ_max over d_m ≤ ‖p‖ ≤ r_max (cached per layout)."""
        return loss_bounds(self.anchor_array, self.loss, AdmissibleRegion(self.d_m, self.r_max))


#: The numbers of an :class:`EnvConfig` that its skeleton does not hold.
NUMBER_FIELDS = ("t_s", "v_max", "omega_max", "k_u", "k_c", "d_m", "r_max", "loss", "reward_power")


class EnvSkeleton(EnvConfig):
    """An :class:`EnvConfig`'s structure alone (:meth:`EnvConfig.skeleton`): reading one of its
    :data:`NUMBER_FIELDS` is an error — the numbers are in the ``EnvParams`` beside it."""

    def __getattribute__(self, name: str):
        if name in NUMBER_FIELDS:
            raise AttributeError(
                f"EnvSkeleton.{name}: a skeleton holds the structure only; read the number from EnvParams"
            )
        return object.__getattribute__(self, name)

    def _key(self) -> tuple:
        return tuple(object.__getattribute__(self, f.name) for f in dataclasses.fields(self))

    def __eq__(self, other) -> bool:
        return type(other) is EnvSkeleton and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        kept = ", ".join(
            f"{f.name}={v!r}" for f, v in zip(dataclasses.fields(self), self._key()) if f.name not in NUMBER_FIELDS
        )
        return f"EnvSkeleton({kept})"
