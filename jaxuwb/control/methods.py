"""Localization methods by name: how each drives the AnchorBot (design §1).

A method is registered where it is defined — the static methods in :mod:`~jaxuwb.control.static`,
GEO in :mod:`~jaxuwb.control.geometric`, the shipped policies and checkpoint files in
:mod:`~jaxuwb.control.policy` — and :func:`controller` looks it up by name, in any case.
Adding a controller is one :func:`register` call beside its code.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any, Callable, NamedTuple, Union

import jax

from jaxuwb.registry import Registry
from jaxuwb.sensing.noise import noise_model
from jaxuwb.sim.actuation import actuation_model
from jaxuwb.sim.config import EnvConfig

#: act(params, actor_obs (N·H + 2K,)) → action (2,); a controller that ``sees_filter`` takes a third
#: argument, the onboard tracking filter's position estimate (2,) m in B
Act = Callable[..., jax.Array]


class Controller(NamedTuple):
    """How a method drives the AnchorBot: its env (anchors, limits), ``act`` and ``act``'s params
    (``act`` ``None``: open loop, ``params`` the normalised actions (T, 2) it executes in turn,
    :func:`jaxuwb.assessment.trajopt.open_loop`);
    ``sees_filter``: ``act`` also reads the onboard filter's estimate (``env.onboard_filter``);
    ``shield``: the :class:`~jaxuwb.safety.barrier.SafetyLayer` its commands pass through
    (``None``: none; :func:`jaxuwb.safety.shielding.shielded`); ``monitor``: the
    :class:`~jaxuwb.safety.monitor.CollisionMonitor` they pass after it where the robot has a
    proximity ring (``None``: :data:`jaxuwb.safety.shielding.MONITOR`); ``tuned_as``: the registered
    method whose shipped safety tunings it takes, resolved once by :func:`controller` (``None``: a
    checkpoint or a hand-built controller, which take the tunings for any controller)."""

    name: str
    env: EnvConfig
    act: Act
    params: Any
    sees_filter: bool = False
    shield: Any = None
    monitor: Any = None
    tuned_as: str | None = None


@dataclasses.dataclass(frozen=True)
class Method:
    """A registered method. ``build(env_fields, robot)`` → :class:`Controller`, where
    ``env_fields`` are the evaluation's :class:`EnvConfig` settings (ranging and actuation
    models, collisions not ending episodes) and ``robot`` a :class:`~jaxuwb.sim.robot.Robot` or
    ``None``. ``for_robot``: the method runs on a robot description (``SUL``, ``GEO``) rather
    than on a named layout or a trained policy's own body."""

    build: Callable[[dict, Any], Controller]
    for_robot: bool = False


#: the modules that register methods: the static baselines, GEO, the learned policies (shipped and checkpoints)
METHODS: Registry[Method] = Registry(
    "method", providers=("jaxuwb.control.static", "jaxuwb.control.geometric", "jaxuwb.control.policy")
)
#: how a checkpoint file becomes a controller: set by the policy module (:func:`register_checkpoints`)
_CHECKPOINTS: list[Callable[[Path, dict, Any], Controller]] = []


def register(name: str, build: Callable[[dict, Any], Controller], *, for_robot: bool = False) -> Method:
    """Register method ``name`` with its controller factory (see :class:`Method`)."""
    return METHODS.register(name, Method(build, for_robot))


def register_checkpoints(build: Callable[[Path, dict, Any], Controller]) -> None:
    """Register how a policy checkpoint path becomes a controller (one loader)."""
    _CHECKPOINTS[:] = [build]


def is_checkpoint(method) -> bool:
    """True for a method given as a checkpoint path (a ``Path`` or a name ending in ``.npz``)."""
    return isinstance(method, Path) or (isinstance(method, str) and method.endswith(".npz"))


def controller(method: Union[str, Path], noise="paper", actuation=None, robot=None) -> Controller:
    """The controller for a registered method name (any case) or a policy checkpoint path,
    evaluated under ranging model ``noise`` (``"paper"`` — design §8's evaluation, the default
    whatever a policy trained on — ``"realistic"``, ``"randomized"``, a model, or ``None``: the
    method's own) and ``actuation`` (``"ideal"``, ``"realistic"``, an
    :class:`~jaxuwb.sim.actuation.Actuation`, or ``None``: the method's own). Everything else —
    anchors, limits, t_s, history — is the method's (a checkpoint's stored ``EnvConfig``).

    Cached — by name, or by path together with the file's size, modification time and inode, so
    a rewritten checkpoint is read again — so repeated evaluations reuse one compiled rollout.

    ``robot`` (a :class:`~jaxuwb.sim.robot.Robot`): evaluate on that robot — the robot methods
    (``SUL``, ``GEO``; also by the name they report, ``SUL-<robot>``) run on its anchors,
    footprint, limits and period, and a checkpoint must have been trained for it
    (``ValueError`` otherwise); ``noise=None`` then means the robot's own ranging model.
    """
    if isinstance(method, Controller):
        raise ValueError(
            f"method must be a method name or a checkpoint path, got the controller {method.name!r}; "
            "score a built controller with evaluation.rollout(ctrl, ...) (safety layer: evaluate(..., safety=True))"
        )
    if robot is not None:
        noise = robot.noise if noise is None else noise
        actuation = robot.actuation if actuation is None else actuation
    overrides = {} if noise is None else dict(noise=noise_model(noise))
    if actuation is not None:
        overrides["actuation"] = actuation_model(actuation)
    model = tuple(sorted(overrides.items()))
    if is_checkpoint(method):
        path = Path(method)
        st = path.stat() if path.is_file() else None
        return _controller(str(method), None if st is None else (st.st_size, st.st_mtime_ns, st.st_ino), model, robot)
    robot_names = [n for n in METHODS.names() if METHODS.get(n)[1].for_robot]
    if robot is not None:
        suffix = f"-{robot.name}".upper()
        if isinstance(method, str) and method.upper().endswith(suffix):
            method = method[: -len(suffix)]  # "SUL-<robot>": the name a robot method reports
        found = METHODS.find(method)
        if found is None or not found[1].for_robot:
            raise ValueError(
                f"unknown method {method!r} for robot {robot.name!r}; valid: {', '.join(robot_names)} "
                "or a checkpoint path (.npz) trained for that robot"
            )
        return _controller(found[0], None, model, robot)
    found = METHODS.find(method)
    if found is None or found[1].for_robot:
        valid = ", ".join(n for n in METHODS.names() if n not in robot_names)
        raise ValueError(
            f"unknown method {method!r}; valid: {valid}, a checkpoint path (.npz), or with a robot "
            f"description {', '.join(robot_names)}"
        )
    return _controller(found[0], None, model, None)


@functools.lru_cache(maxsize=64)
def _controller(method: str, identity, overrides: tuple, robot) -> Controller:
    del identity  # part of the cache key only
    # evaluation runs one fixed model: episodes do not end on collision, and a policy trained
    # with domain randomisation (``EnvConfig.vary``) is scored on the nominal numbers
    # and runs the onboard filter only for a controller that steers by it
    env_fields = dict(terminate_on_collision=False, vary=None, onboard_filter=False, objective="geometry")
    env_fields |= dict(overrides)
    if is_checkpoint(method):
        METHODS.names()  # loading the providers registers the checkpoint loader
        if not _CHECKPOINTS:
            raise ValueError("no checkpoint loader is registered")
        return _CHECKPOINTS[0](Path(method), env_fields, robot)
    name, found = METHODS.get(method)
    return found.build(env_fields, robot)._replace(tuned_as=name)


def layout_env(layout: str, env_fields: dict, robot) -> tuple[str, EnvConfig]:
    """The env of a method on a named layout, or — with a robot — on that robot, and the name
    the method reports there (``"IS"``, or the robot's name)."""
    if robot is not None:
        return robot.name, robot.env_config(EnvConfig(**env_fields))
    return layout, EnvConfig(anchors=layout, **env_fields)
