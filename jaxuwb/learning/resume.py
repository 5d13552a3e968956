"""Resumable training: Brax SAC's whole learner read out of its train loop, saved, and handed back.

Brax SAC does not expose its state, so :func:`capture` reads it from Brax's train loop at each
evaluation and :func:`restored` hands a saved state to Brax's own loop (its training-state
initialiser and replay queue) on resume.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import sys
import types as _pytypes
import zipfile
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.training import replay_buffers  # noqa: E402
from brax.training.agents.sac import train as sac  # noqa: E402

from jaxuwb import _checks, fileio  # noqa: E402
from jaxuwb.learning.presets import TrainConfig, epoch_steps, prefill_steps  # noqa: E402


@dataclasses.dataclass
class SACState:
    """Brax SAC's learner state at one evaluation, on the host: what :func:`train` needs to go on.

    ``arrays``: name → array, the leaves of Brax's ``TrainingState`` (policy, Q and target-Q
    parameters, the three Adam states, log α, step counters, normalizer), named ``ts/<path>``,
    and — when ``buffer_rows`` > 0 — of its replay buffer (``buf/…``: the filled rows, the
    insert/sample positions and the sampling key). ``step``: env steps done; ``epochs``: the
    training epochs (evaluation intervals) done.
    """

    step: int
    epochs: int
    arrays: dict
    buffer_rows: int = 0
    #: the run it belongs to (:func:`identity`); ``None`` in a state saved before it was recorded
    identity: Optional[dict] = None

    def without_buffer(self) -> "SACState":
        """This state with the learner only (a buffer is large: it is written on interrupt only)."""
        ts = {k: v for k, v in self.arrays.items() if k.startswith("ts/")}
        return SACState(self.step, self.epochs, ts, 0, self.identity)


def _named(prefix: str, tree: Any) -> dict:
    return {
        f"{prefix}/{jax.tree_util.keystr(p)}": np.asarray(v) for p, v in jax.tree_util.tree_flatten_with_path(tree)[0]
    }


def capture(step: int, epochs: int, with_buffer: bool) -> SACState:
    """Copy Brax SAC's state out of its ``train`` frame (up the stack from ``progress_fn``).

    Brax's train loop keeps its state in locals and donates it to the next epoch, so it is read
    while the evaluation's progress callback runs, and copied to the host at once."""
    frame = sys._getframe(1)
    while frame is not None and not ("training_state" in frame.f_locals and "buffer_state" in frame.f_locals):
        frame = frame.f_back
    if frame is None:
        raise RuntimeError("resumable checkpoints need Brax SAC's train loop (brax 0.14.2): its state was not found")
    loc = frame.f_locals
    arrays = _named("ts", jax.device_get(loc["training_state"]))
    rows = 0
    if with_buffer and len(jax.local_devices()) == 1:
        buf = loc["buffer_state"]
        rows = int(np.asarray(buf.insert_position).max())
        arrays |= _named("buf", jax.device_get(buf.replace(data=buf.data[:, :rows])))
    return SACState(step, epochs, arrays, rows)


def _fill(fresh: Any, prefix: str, arrays: dict, adjust: Callable[[str, np.ndarray], np.ndarray]) -> Any:
    """``fresh`` (a tree on device) with every leaf replaced by ``adjust(name, arrays[name])``
    (name = ``prefix/path``), placed as the fresh leaf is; ``ValueError`` if a leaf is missing
    or of another shape or dtype."""
    leaves, treedef = jax.tree_util.tree_flatten_with_path(fresh)
    out = []
    for path, leaf in leaves:
        name = f"{prefix}/{jax.tree_util.keystr(path)}"
        if name not in arrays:
            raise ValueError(f"the saved SAC state has no {name}")
        v = adjust(name, np.asarray(arrays[name]))
        if v.shape != tuple(leaf.shape) or v.dtype != leaf.dtype:
            raise ValueError(f"saved {name} is {v.shape} {v.dtype}, the run needs {tuple(leaf.shape)} {leaf.dtype}")
        out.append(jax.device_put(v, leaf.sharding))
    return jax.tree_util.tree_unflatten(treedef, out)


def _set_steps(name: str, v: np.ndarray, steps: int) -> np.ndarray:
    """Brax's UInt64 env-step counter (``hi``, ``lo`` uint32 leaves) set to ``steps``."""
    if name.endswith(".env_steps.hi"):
        return np.full_like(v, steps >> 32)
    if name.endswith(".env_steps.lo"):
        return np.full_like(v, steps & 0xFFFFFFFF)
    return v


class _RestoredQueue(replay_buffers.UniformSamplingQueue):
    """Brax's replay queue whose ``init`` returns the saved buffer (one device: its rows, positions and key)."""

    saved: Optional["SACState"] = None

    def init(self, key):
        fresh = super().init(key)
        state = type(self).saved
        if state is None or not state.buffer_rows:
            return fresh
        a = {k[len("buf/") :]: v[0] for k, v in state.arrays.items() if k.startswith("buf/")}  # [0]: the device axis
        return fresh.replace(
            data=fresh.data.at[: state.buffer_rows].set(jnp.asarray(a[".data"], fresh.data.dtype)),
            insert_position=jnp.asarray(a[".insert_position"], fresh.insert_position.dtype),
            sample_position=jnp.asarray(a[".sample_position"], fresh.sample_position.dtype),
            key=jnp.asarray(a[".key"], fresh.key.dtype),
        )


@contextlib.contextmanager
def restored(state: SACState, config: TrainConfig):
    """Brax SAC starting from ``state``: its initial ``TrainingState`` and, when saved, its replay
    buffer replaced by the saved ones (two names Brax's train module looks up at call time).
    Brax still fills ``min_replay_size`` fresh transitions first, so the counter is set back by
    that much and reaches ``state.step`` when learning resumes."""
    init, queues = sac._init_training_state, sac.replay_buffers
    start = state.step - prefill_steps(config)

    def init_restored(**kwargs):
        return _fill(init(**kwargs), "ts", state.arrays, lambda k, v: _set_steps(k, v, start))

    _RestoredQueue.saved = state
    sac._init_training_state = init_restored
    sac.replay_buffers = _pytypes.SimpleNamespace(UniformSamplingQueue=_RestoredQueue)
    try:
        yield
    finally:
        sac._init_training_state, sac.replay_buffers = init, queues
        _RestoredQueue.saved = None


def remaining(config: TrainConfig, state: SACState) -> tuple[int, int]:
    """``(num_timesteps, num_evals)`` for Brax SAC to run the epochs a run interrupted after
    ``state.epochs`` epochs still owes, each as long as the original's."""
    left = max(config.num_evals - 1, 1) - state.epochs
    return prefill_steps(config) + left * epoch_steps(config), left + 1


STATE_FORMAT = "jaxuwb-sac-state-v1"


def identity(config_record: dict) -> dict:
    """What ties a learner state to its run: the run's seed and a hash of its whole config
    record (the ``config.json`` of the run directory: the training config and the robot)."""
    text = json.dumps(config_record.get("train", config_record), sort_keys=True) + json.dumps(
        config_record.get("robot"), sort_keys=True
    )
    seed = config_record.get("train", {}).get("seed")
    return {"seed": seed, "config_sha256": hashlib.sha256(text.encode()).hexdigest()}


def save_state(path, state: SACState) -> None:
    """Write ``state`` to ``path`` (.npz, uncompressed) atomically."""
    meta = {
        "format": STATE_FORMAT,
        "step": state.step,
        "epochs": state.epochs,
        "buffer_rows": state.buffer_rows,
        "identity": state.identity,
    }
    keys = sorted(state.arrays)
    named = {f"a{i:04d}": state.arrays[k] for i, k in enumerate(keys)}

    def write(f):
        np.savez(
            f,
            meta=np.frombuffer(json.dumps(meta).encode(), np.uint8),
            index=np.frombuffer(json.dumps(keys).encode(), np.uint8),
            **named,
        )

    fileio.atomic_write(path, write)


def load_state(path) -> SACState:
    """Read what :func:`save_state` wrote; ``ValueError`` if it is not such a file, or if any of
    its floating-point numbers is NaN or infinite (a learner that diverged is not resumed)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            keys = json.loads(bytes(z["index"]).decode())
            if meta.get("format") != STATE_FORMAT or len(keys) != len(z.files) - 2:
                raise ValueError("not a jaxuwb SAC state")
            arrays = {k: z[f"a{i:04d}"] for i, k in enumerate(keys)}
        for k, v in arrays.items():
            if np.issubdtype(v.dtype, np.floating) and not np.all(np.isfinite(v)):
                raise ValueError(f"{k} holds NaN or inf")
        ident = meta.get("identity")
        if ident is not None and not isinstance(ident, dict):
            raise ValueError("its identity is not an object")
        step, epochs, rows = (_checks.integer(k, meta[k], minimum=0) for k in ("step", "epochs", "buffer_rows"))
        return SACState(step, epochs, arrays, rows, ident)
    except (OSError, KeyError, ValueError, TypeError, EOFError, OverflowError, zipfile.BadZipFile) as e:
        raise ValueError(f"{path} is not a valid jaxuwb SAC state: {e}") from e
