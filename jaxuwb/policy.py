"""Trained policies: save, load, and run exactly what would run on the robot.

A checkpoint is one ``.npz`` file: the policy network's parameters plus a JSON header
with what is needed to rebuild and run it (anchor layout, history length, control limits,
hidden sizes). ``load("aul-is")`` / ``load("aul-eq")`` return the policies shipped in the
package; ``load(path)`` any checkpoint written by :func:`save`.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from importlib import resources
from pathlib import Path
from typing import Any, Union

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb import configio, fileio
from jaxuwb.dynamics import EnvConfig

FORMAT = "jaxuwb-policy-v2"
#: older formats still read (v1 stored no EnvConfig: its env is rebuilt from the spec's fields)
READS = ("jaxuwb-policy-v1", FORMAT)
SHIPPED = {"aul-is": "aul_is.npz", "aul-eq": "aul_eq.npz"}


@dataclasses.dataclass(frozen=True)
class PolicySpec:
    """What a checkpoint says about its policy: anchors (layout name or points, m), history H,
    control period t_s (s), v_max (m/s), omega_max (rad/s), hidden layer sizes, and ``env``:
    the full :class:`EnvConfig` it was trained in (``None`` for v1 checkpoints)."""

    anchors: Union[str, tuple[tuple[float, float], ...]]
    history: int
    t_s: float
    v_max: float
    omega_max: float
    hidden: tuple[int, ...]
    env: EnvConfig | None = None

    @classmethod
    def from_env(cls, env: EnvConfig, hidden: tuple[int, ...]) -> "PolicySpec":
        return cls(env.anchors, env.history, env.t_s, env.v_max, env.omega_max, tuple(hidden), env)

    def env_config(self, **overrides: Any) -> EnvConfig:
        """The policy's training :class:`EnvConfig` with ``overrides`` (a v1 checkpoint's is
        rebuilt from the spec's fields, the others default)."""
        if self.env is not None:
            return dataclasses.replace(self.env, **overrides)
        return EnvConfig(anchors=self.anchors, history=self.history, t_s=self.t_s, v_max=self.v_max, omega_max=self.omega_max, **overrides)

    @property
    def actor_size(self) -> int:
        return self.env_config().actor_observation_size


class Policy:
    """A deterministic policy: actor observation (…, 3H) of ranges in metres → action (…, 2) in [−1, 1].

    Calling it is jitted; ``policy.apply(params, obs)`` is the pure function for use inside
    other jitted code (with ``policy.params``).
    """

    def __init__(self, spec: PolicySpec, params: Any):
        from jaxuwb.training import make_networks  # brax/flax only when a policy is used

        self.spec = spec
        self.params = params
        env = spec.env_config()
        nets = make_networks(env.observation_size, 2, actor_size=spec.actor_size, policy_hidden=spec.hidden, q_hidden=spec.hidden)
        self._nets = nets
        self._call = jax.jit(self.apply)

    def apply(self, params: Any, actor_obs: jax.Array) -> jax.Array:
        logits = self._nets.policy_network.apply(None, params, actor_obs)
        return self._nets.parametric_action_distribution.mode(logits)

    def init_params(self, key: jax.Array) -> Any:
        return self._nets.policy_network.init(key)

    def __call__(self, actor_obs) -> jax.Array:
        obs = jnp.asarray(actor_obs, jnp.float32)
        if obs.ndim < 1 or obs.shape[-1] != self.spec.actor_size:
            raise ValueError(
                f"actor observation must have shape (..., {self.spec.actor_size}) "
                f"({self.spec.history} range triplets, newest first), got {obs.shape}"
            )
        return self._call(self.params, obs)


def save(path: Union[str, Path], spec: PolicySpec, params: Any, extra: dict | None = None) -> Path:
    """Write ``params`` (the policy network's) and ``spec`` to ``path`` (.npz), atomically:
    the file is written beside ``path`` and renamed over it, so a failure leaves any
    existing checkpoint intact."""
    path = Path(path)
    leaves = jax.tree.leaves(jax.device_get(params))
    fields = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec) if f.name != "env"}
    env = spec.env if spec.env is not None else spec.env_config()
    header = {"format": FORMAT, "spec": fields, "env": env.to_dict(), "extra": extra or {}}
    arrays = {f"leaf_{i:03d}": np.asarray(x) for i, x in enumerate(leaves)}
    blob = np.frombuffer(json.dumps(header).encode(), np.uint8)
    return fileio.atomic_write(path, lambda f: np.savez(f, header=blob, **arrays))


def _spec_from_dict(d: dict, env: dict | None) -> PolicySpec:
    anchors = d["anchors"] if isinstance(d["anchors"], str) else tuple(tuple(a) for a in d["anchors"])
    env_config = None if env is None else EnvConfig.from_dict(env)
    return PolicySpec(anchors, int(d["history"]), float(d["t_s"]), float(d["v_max"]), float(d["omega_max"]),
                      tuple(int(h) for h in d["hidden"]), env_config)


def read(path: Union[str, Path]) -> tuple[PolicySpec, list[np.ndarray], dict]:
    """Read a checkpoint's spec, parameter leaves and extra metadata; ``ValueError`` if corrupt."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no policy checkpoint at {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(bytes(z["header"]).decode())
            leaves = [z[k] for k in sorted(k for k in z.files if k.startswith("leaf_"))]
        if not isinstance(header, dict) or header.get("format") not in READS:
            raise ValueError(f"unknown format {header.get('format') if isinstance(header, dict) else header!r}")
        spec = _spec_from_dict(header["spec"], header.get("env"))
    except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"{path} is not a valid jaxuwb policy checkpoint: {e}") from e
    return spec, leaves, header.get("extra", {})


def load(name_or_path: Union[str, Path]) -> Policy:
    """``"aul-is"``, ``"aul-eq"`` (shipped with the package) or a checkpoint path → :class:`Policy`."""
    if isinstance(name_or_path, str) and name_or_path.lower() in SHIPPED:
        ref = resources.files("jaxuwb") / "policies" / SHIPPED[name_or_path.lower()]
        with resources.as_file(ref) as p:
            spec, leaves, _ = read(p)
    else:
        spec, leaves, _ = read(name_or_path)
    template = Policy(spec, None)
    skeleton = template.init_params(jax.random.PRNGKey(0))
    ref_leaves, treedef = jax.tree.flatten(skeleton)
    if len(ref_leaves) != len(leaves) or any(np.shape(a) != np.shape(b) for a, b in zip(ref_leaves, leaves)):
        raise ValueError(f"{name_or_path}: checkpoint parameters do not match its network spec {spec}")
    template.params = jax.tree.unflatten(treedef, [jnp.asarray(x) for x in leaves])
    return template
