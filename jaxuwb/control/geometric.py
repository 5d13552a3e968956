"""GEO: a non-learned active baseline (not in the paper).

It answers the reviewer's question — does the learned policy beat a simple controller? —
using only what the policy sees, the last H range triplets:

1. estimate: the NLLS fix of each of the last ``smooth`` readings, averaged (a 1 s moving
   average at the defaults; the readings' frames differ by the robot's motion over that
   window, which is small at these speeds) — or, for ``GEO-<layout>-filter``, the onboard
   tracking filter's estimate (:mod:`jaxuwb.estimation.tracking.onboard`: the ``ekf`` estimator run online)
   wherever it agrees with that average to :data:`FILTER_FALLBACK_M`;
2. control: drive the estimate to a target p* in front, on the x axis, with a proportional
   unicycle law: γ = atan2(ŷ − y*, x̂), v = k_v·(x̂ − x*)·max(cos γ, 0),
   ω = k_ω·γ, clipped to the same limits as the policy (the action is normalised by v_max
   and ω_max). The cos γ gate turns the robot in place before it drives when the tag is
   behind, instead of reversing into it.

The target is tuned as carefully as the learned policy's objective, and by the same rule
(:func:`jaxuwb.assessment.tuning.tune_target`, never looking at the evaluation scenarios): the closest point in
front that GEO holds while keeping the tag ``margin`` clear of the collision disk over
episodes of the *training* TagBot distribution.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp

from jaxuwb import tuned
from jaxuwb.control import methods
from jaxuwb.estimation.nlls import nlls
from jaxuwb.estimation.tracking import onboard
from jaxuwb.geometry.anchors import LAYOUTS
from jaxuwb.sim.config import ALIGNED_HOLD_DISTANCE, EnvConfig


@dataclasses.dataclass(frozen=True)
class GeoConfig:
    """target (m, in B): where to hold the tag; k_v (1/s), k_w (1/s): gains; smooth: readings
    averaged; by_filter: steer by the onboard tracking filter's estimate instead of the average."""

    target: tuple[float, float]
    k_v: float = 1.5
    k_w: float = 2.5
    smooth: int = 10
    by_filter: bool = False


#: The target distance :func:`~jaxuwb.assessment.tuning.tune_target` chose for IS with the defaults (m): the same rule
#: and the same number as the ``aligned`` reward's minimum, so one constant serves both
#: (the assessment tests re-run the rule).
TUNED_TARGET_X = ALIGNED_HOLD_DISTANCE
#: The same rule's choice for GEO steered by the filter (the assessment tests re-run it).
TUNED_TARGET_X_FILTER = ALIGNED_HOLD_DISTANCE
#: GEO steered by the filter falls back to its moving average where the two disagree by more than
#: this (m): a filter started from a wrong first fix can lock on the tag's mirror image, and a
#: controller that follows it drives away from the tag (docs/tracking.md).
FILTER_FALLBACK_M = 0.30
#: Candidate target distances for :func:`~jaxuwb.assessment.tuning.tune_target`, metres in front.
TARGETS = tuple(round(0.40 + 0.05 * i, 2) for i in range(10))


#: GEO's variants, each registered as ``GEO-<layout>[-variant]``: ``""`` — tuned for the per-step
#: fix; ``"filter"`` — steered by the onboard filter's estimate; ``"tracking"`` — its turn gain
#: tuned for the tracking filter per ranging kind (:data:`TUNED_TURN_GAIN`); ``"weave"`` — its turn
#: gain and hold target tuned together for the filter on a finer, wider grid (:data:`TUNED_WEAVE`):
#: the strongest geometric baseline.
VARIANTS = ("", "filter", "tracking", "weave")
#: Candidate turn gains k_ω (1/s) for :func:`~jaxuwb.assessment.tuning.tune_gain`.
GAINS = (2.5, 5.0, 7.5, 10.0)
#: The turn gain :func:`~jaxuwb.assessment.tuning.tune_gain` chose per ranging kind (the
#: assessment tests re-run the rule). Under biased ranging the high gain pays: with the 1 s moving
#: average's delay it makes GEO weave, and a view of the tag that moves lets the filter calibrate
#: the anchors' offsets (docs/tracking.md); under the paper's white noise it does not.
TUNED_TURN_GAIN: dict[str, float] = tuned.values("geo")["turn_gain"]
#: Candidate turn gains k_ω (1/s) and hold targets x (m) for :func:`~jaxuwb.assessment.tuning.tune_weave`:
#: :data:`GAINS` continued past the end its rule picked, and targets either side of the tuned one.
WEAVE_GAINS = (2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 20.0, 25.0, 30.0)
WEAVE_TARGETS = (0.45, 0.50, 0.55, 0.60, 0.65)
#: The (k_ω, x) :func:`~jaxuwb.assessment.tuning.tune_weave` chose per ranging kind on
#: training-distribution episodes (the assessment tests re-run the rule). Under the paper's noise
#: it keeps GEO's own gain and holds 5 cm closer; under realistic ranging it takes the grid's top
#: gain, but above 15 s⁻¹ the turn command sits at ω_max for nearly any bearing error, so the
#: trials there are a plateau (7.92–7.95 cm against 7.97 at 10 s⁻¹), not a slope
#: (docs/learning.md, "The strongest geometric baseline").
TUNED_WEAVE: dict[str, tuple[float, float]] = {k: tuple(v) for k, v in tuned.values("geo")["weave"].items()}


def default_params(env: EnvConfig, variant: str = "") -> GeoConfig:
    """Hold the tag at the tuned target distance, straight ahead, as the ``variant`` (:data:`VARIANTS`) does."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown GEO variant {variant!r}; valid: {', '.join(repr(v) for v in VARIANTS)}")
    by_filter = variant == "filter"
    kind = onboard.sensing(env).kind
    k_w = TUNED_TURN_GAIN[kind] if variant == "tracking" else GeoConfig.k_w
    x = TUNED_TARGET_X_FILTER if by_filter else TUNED_TARGET_X
    if variant == "weave":
        k_w, x = TUNED_WEAVE[kind]
    return GeoConfig((x, 0.0), k_w=k_w, smooth=env.history, by_filter=by_filter)


def numbers(config: GeoConfig) -> jax.Array:
    """GEO's numbers as its controller's params (traced, so candidates share one program):
    [target x (m), target y (m), k_v (1/s), k_ω (1/s)]."""
    return jnp.asarray([config.target[0], config.target[1], config.k_v, config.k_w], jnp.float32)


@functools.lru_cache(maxsize=64)
def _law(env: EnvConfig, smooth: int, by_filter: bool):
    """``act(numbers, actor_obs[, filtered]) → action``: GEO's law for one structure (cached, so
    every controller of that structure is the same function and the same compiled program)."""
    anchors = jnp.asarray(env.anchor_array, jnp.float32)
    n = anchors.shape[0]
    k = min(smooth, env.history)

    def act(numbers: jax.Array, obs: jax.Array, filtered: jax.Array | None = None) -> jax.Array:
        target_x, target_y, k_v, k_w = numbers[0], numbers[1], numbers[2], numbers[3]
        ranges = obs[..., : env.history * n].reshape(obs.shape[:-1] + (env.history, n))[..., :k, :]
        est = nlls(ranges, anchors).position.mean(axis=-2)
        if by_filter:  # the filter, unless it has locked on a wrong solution the fixes disagree with
            agree = jnp.linalg.norm(filtered - est, axis=-1, keepdims=True) < FILTER_FALLBACK_M
            est = jnp.where(agree, filtered, est)
        bearing = jnp.arctan2(est[..., 1] - target_y, est[..., 0])
        # drive only while roughly facing the tag: turn in place first when it is behind
        v = k_v * (est[..., 0] - target_x) * jnp.maximum(jnp.cos(bearing), 0.0)
        w = k_w * bearing
        return jnp.clip(jnp.stack([v / env.v_max, w / env.omega_max], -1), -1.0, 1.0)

    return act


def make_act(env: EnvConfig, params: GeoConfig):
    """``act(_, actor_obs[, filtered]) → action`` with ``params``' numbers built in, for a caller
    that holds no params (:func:`controller` passes them as the controller's params instead)."""
    law, fixed = _law(env, params.smooth, params.by_filter), numbers(params)
    return lambda _, obs, filtered=None: law(fixed, obs, filtered)


def controller(env: EnvConfig, config: GeoConfig | None = None, name: str = "GEO") -> methods.Controller:
    """GEO on ``env`` with ``config`` (default :func:`default_params`); steering by the filter runs
    it onboard (``env.onboard_filter``)."""
    config = default_params(env) if config is None else config
    if config.by_filter:
        env = dataclasses.replace(env, onboard_filter=True)
    law = _law(env, config.smooth, config.by_filter)
    return methods.Controller(name, env, law, numbers(config), sees_filter=config.by_filter)


def _geo(layout: str | None, variant: str):
    def build(env_fields: dict, robot) -> methods.Controller:
        where, env = methods.layout_env(layout, env_fields, robot)
        # GEO-IS-filter on a layout; on a robot GEO-filter-<robot> (the robot's name last, as every robot method)
        name = f"GEO-{where}" if not variant else f"GEO-{where}-{variant}" if layout else f"GEO-{variant}-{where}"
        return controller(env, default_params(env, variant), name=name)

    return build


for _variant in VARIANTS:
    _suffix = f"-{_variant}" if _variant else ""
    for _name in LAYOUTS:
        methods.register(f"GEO-{_name}{_suffix}", _geo(_name, _variant))
    methods.register(f"GEO{_suffix}", _geo(None, _variant), for_robot=True)
