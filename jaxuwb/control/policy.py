"""Trained policies: save, load, and run exactly what would run on the robot.

A checkpoint is one ``.npz`` file: the policy network's parameters plus a JSON header
with what is needed to rebuild and run it (anchor layout, history length, control limits,
hidden sizes). ``load("aul-is")`` / ``load("aul-eq")`` return the policies shipped in the
package; ``load(path)`` any checkpoint written by :func:`save`.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Union

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import configio, fileio
from jaxuwb.control import methods
from jaxuwb.deploy import checkpoint
from jaxuwb.deploy.checkpoint import FORMAT, READS, SHIPPED  # noqa: F401 — the file format is defined there
from jaxuwb.deploy.inference import check_observation, mode_action
from jaxuwb.estimation.tracking import belief, onboard
from jaxuwb.sim.config import EnvConfig


@dataclasses.dataclass(frozen=True)
class PolicySpec:
    """What a checkpoint says about its policy: anchors (layout name or points, m), history H,
    control period t_s (s), v_max (m/s), omega_max (rad/s), hidden layer sizes, ``env``:
    the full :class:`EnvConfig` it was trained in (``None`` for v1 checkpoints), and
    ``command_history``: K, the actor's own last commands it sees after the ranges (0: none);
    ``actor_sees`` and ``phase_steps``: whether the actor also sees the onboard filter's belief
    (``"filter"``) and a phase clock of that period (steps; 0: none), as ``EnvConfig``'s."""

    anchors: Union[str, tuple[tuple[float, float], ...]]
    history: int
    t_s: float
    v_max: float
    omega_max: float
    hidden: tuple[int, ...]
    env: EnvConfig | None = None
    command_history: int = 0
    actor_sees: str = "ranges"
    phase_steps: int = 0

    @classmethod
    def from_env(cls, env: EnvConfig, hidden: tuple[int, ...]) -> "PolicySpec":
        return cls(
            env.anchors,
            env.history,
            env.t_s,
            env.v_max,
            env.omega_max,
            tuple(hidden),
            env,
            env.command_history,
            env.actor_sees,
            env.phase_steps,
        )

    def env_config(self, **overrides: Any) -> EnvConfig:
        """The policy's training :class:`EnvConfig` with ``overrides`` (a v1 checkpoint's is
        rebuilt from the spec's fields, the others default)."""
        if self.env is not None:
            return dataclasses.replace(self.env, **overrides)
        return EnvConfig(
            anchors=self.anchors,
            history=self.history,
            t_s=self.t_s,
            v_max=self.v_max,
            omega_max=self.omega_max,
            command_history=self.command_history,
            **overrides,
        )

    @property
    def actor_size(self) -> int:
        return self.env_config().actor_observation_size


def param_shapes(spec: PolicySpec) -> dict:
    """The policy network's parameter tree, as shapes: Brax's MLP layout (``hidden_0`` …
    ``hidden_L``, each ``kernel`` (in, out) and ``bias`` (out,)), ReLU between layers, the
    last layer giving the tanh-normal's (loc, scale) for the 2 actions."""
    sizes = [spec.actor_size, *spec.hidden, 4]
    return {
        "params": {
            f"hidden_{i}": {"bias": (sizes[i + 1],), "kernel": (sizes[i], sizes[i + 1])} for i in range(len(sizes) - 1)
        }
    }


def lecun_uniform(key: jax.Array, shapes: Any) -> Any:
    """Brax's MLP initialisation as ONE random draw: every ``kernel`` uniform in ±√(3/fan_in)
    (LeCun uniform), every ``bias`` zero. ``shapes``: a tree of shape tuples or arrays."""
    paths, treedef = jax.tree_util.tree_flatten_with_path(shapes, is_leaf=lambda x: isinstance(x, tuple))
    shape = [tuple(np.shape(leaf)) if not isinstance(leaf, tuple) else leaf for _, leaf in paths]
    kinds = [getattr(path[-1], "key", None) for path, _ in paths]
    if any(k not in ("kernel", "bias") for k in kinds) or any(
        len(sh) != (2 if k == "kernel" else 1) for k, sh in zip(kinds, shape)
    ):
        raise ValueError(f"not a plain MLP (kernels and biases only): {[jax.tree_util.keystr(p) for p, _ in paths]}")
    sizes = [int(np.prod(sh)) for sh, k in zip(shape, kinds) if k == "kernel"]
    parts = iter(jnp.split(jax.random.uniform(key, (sum(sizes),), jnp.float32, -1.0, 1.0), np.cumsum(sizes)[:-1]))
    leaves = [
        next(parts).reshape(sh) * np.float32(np.sqrt(3.0 / sh[0])) if k == "kernel" else jnp.zeros(sh, jnp.float32)
        for sh, k in zip(shape, kinds)
    ]
    return jax.tree_util.tree_unflatten(treedef, leaves)


class Policy:
    """A deterministic policy: actor observation (…, N·H + 2K) — ranges in metres, newest first,
    then its last K commands — → action (…, 2) in [−1, 1].

    Calling it is jitted; ``policy.apply(params, obs)`` is the pure function for use inside
    other jitted code (with ``policy.params``). Needs neither brax nor the training code.
    """

    def __init__(self, spec: PolicySpec, params: Any):
        self.spec = spec
        self.params = params
        self._call = jax.jit(self.apply)

    @staticmethod
    def apply(params: Any, actor_obs: jax.Array) -> jax.Array:
        return mode_action(params, actor_obs, jnp)

    def init_params(self, key: jax.Array) -> Any:
        """Fresh parameters (Brax's initialisation) for this spec."""
        return lecun_uniform(key, param_shapes(self.spec))

    def __call__(self, actor_obs) -> jax.Array:
        obs = jnp.asarray(actor_obs, jnp.float32)
        n, spec = self.spec.env_config().n_anchors, self.spec
        extra = belief.extra_inputs(n, spec.actor_sees, spec.phase_steps)
        check_observation(obs.shape, spec.history, n, spec.command_history, extra)
        return self._call(self.params, obs)


def finite(params: Any) -> bool:
    """Whether every number in the parameter tree ``params`` is finite."""
    return all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(jax.device_get(params)))


def save(path: Union[str, Path], spec: PolicySpec, params: Any, extra: dict | None = None) -> Path:
    """Write ``params`` (the policy network's) and ``spec`` to ``path`` (.npz), atomically:
    the file is written beside ``path`` and renamed over it, so a failure leaves any
    existing checkpoint intact. ``ValueError`` if a parameter is NaN or infinite (a diverged
    policy is never written: its own reader would refuse it)."""
    path = Path(path)
    leaves = jax.tree.leaves(jax.device_get(params))
    if not finite(leaves):
        raise ValueError("the policy's parameters hold NaN or inf (training diverged); nothing was written")
    fields = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec) if f.name != "env"}
    env = spec.env if spec.env is not None else spec.env_config()
    if env.actor_sees == "filter":  # the filter the robot must run to build the actor's input
        fields["filter"] = filter_record(env)
    header = {"format": FORMAT, "spec": fields, "env": env.to_dict(), "extra": extra or {}}
    arrays = {f"leaf_{i:03d}": np.asarray(x) for i, x in enumerate(leaves)}
    blob = np.frombuffer(json.dumps(header).encode(), np.uint8)
    return fileio.atomic_write(path, lambda f: np.savez(f, header=blob, **arrays))


def filter_record(env: EnvConfig) -> dict:
    """The checkpoint's record of the onboard filter (:func:`jaxuwb.deploy.checkpoint.robot_filter`
    reads it back): what a robot needs to run the onboard filter of ``env`` (as designed: the hard gate) for a
    policy that sees it: its tuning (configio form), whether ranging is sequential, the body."""
    sensing = onboard.sensing(env)
    return {
        "tuning": configio.to_dict(onboard.tuning(dataclasses.replace(env, smooth=False))),
        "sequential": sensing.sequential,
        "footprint": list(env.footprint),
    }


def _spec_from_dict(d: dict, env: dict | None) -> PolicySpec:
    anchors = d["anchors"] if isinstance(d["anchors"], str) else tuple(tuple(a) for a in d["anchors"])
    env_config = None if env is None else EnvConfig.from_dict(env)
    return PolicySpec(
        anchors,
        int(d["history"]),
        float(d["t_s"]),
        float(d["v_max"]),
        float(d["omega_max"]),
        tuple(int(h) for h in d["hidden"]),
        env_config,
        checkpoint.commands(d),
        d.get("actor_sees", "ranges"),
        int(d.get("phase_steps", 0)),
    )


def read(path: Union[str, Path]) -> tuple[PolicySpec, list[np.ndarray], dict]:
    """Read a checkpoint's spec, parameter leaves and extra metadata; ``ValueError`` if corrupt,
    oversized, or holding anything but finite float parameters (see :func:`jaxuwb.deploy.checkpoint.read_raw`)."""
    header, leaves = checkpoint.read_raw(path)
    try:
        spec = _spec_from_dict(header["spec"], header.get("env"))
    except (KeyError, ValueError, TypeError) as e:
        raise ValueError(f"{path} is not a valid jaxuwb policy checkpoint: {e}") from e
    return spec, leaves, header.get("extra", {})


def load(name_or_path: Union[str, Path]) -> Policy:
    """``"aul-is"``, ``"aul-eq"``, ``"aul-is-robust"``, ``"aul-is-drive"`` (shipped with the package; any case) or a
    checkpoint path → :class:`Policy`. The file is read and checked by the robot's own reader
    (:func:`jaxuwb.deploy.checkpoint.read_raw`), so the simulator runs what the robot would."""
    header, leaves = checkpoint.read_raw(name_or_path)
    try:
        spec = _spec_from_dict(header["spec"], header.get("env"))
    except (KeyError, ValueError, TypeError) as e:
        raise ValueError(f"{name_or_path} is not a valid jaxuwb policy checkpoint: {e}") from e
    return Policy(spec, jax.tree.map(jnp.asarray, checkpoint.params_tree(header["spec"], leaves)))


def controller(name: str, pol: Policy, env_fields: dict, robot=None) -> methods.Controller:
    """A policy's controller, in its own training env with the evaluation's ``env_fields``;
    with a ``robot``, only if the policy was trained for that body."""
    if pol.spec.actor_sees == "filter":  # its actor reads the filter: the robot runs it
        env_fields = env_fields | {"onboard_filter": True}
    env = pol.spec.env_config(**env_fields)
    if robot is not None and not robot.matches(env):
        raise ValueError(
            f"{name} was trained for another robot than {robot.name!r} (anchors, footprint, d_m, limits or t_s differ)"
        )
    return methods.Controller(name, env, pol.apply, pol.params)


def method_name(shipped: str) -> str:
    """The method name of a shipped policy: ``aul-is`` → ``AUL-IS``, ``aul-is-robust`` → ``AUL-IS-robust``."""
    parts = shipped.split("-")
    return "-".join([p.upper() for p in parts[:2]] + parts[2:])


def _shipped(source: str):
    return lambda env_fields, robot: controller(method_name(source), load(source), env_fields, robot)


for _source in SHIPPED:
    methods.register(method_name(_source), _shipped(_source))
methods.register_checkpoints(lambda path, env_fields, robot: controller(str(path), load(path), env_fields, robot))
