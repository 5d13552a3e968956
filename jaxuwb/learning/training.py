"""Brax SAC with an asymmetric actor-critic (design §9).

The flat observation is [actor part (3H ranges) | privileged part (x_t, y_t, θ)]. Brax SAC
has no dict observations, so :func:`make_networks` — a ``network_factory`` for
``brax.training.agents.sac.train`` — splits it inside the networks: the policy reads only
the actor slice, the Q networks only the privileged slice (plus the action).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import json
import sys
import time
import types as _pytypes
import zipfile
from typing import Any, Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np

from jaxuwb.learning._quiet import import_brax

import_brax()

from brax.training import (  # noqa: E402
    acting,
    networks,
    replay_buffers,
    types,
)
from brax.training.acme import running_statistics  # noqa: E402
from brax.training.agents.sac import networks as sac_networks  # noqa: E402
from brax.training.agents.sac import train as sac  # noqa: E402

from jaxuwb import _checks, configio, fileio  # noqa: E402
from jaxuwb.control.policy import lecun_uniform  # noqa: E402
from jaxuwb.learning.env import UWBEnv, wrap_for_training  # noqa: E402
from jaxuwb.sensing.noise import RandomizedNoise  # noqa: E402
from jaxuwb.sim.config import EnvConfig  # noqa: E402
from jaxuwb.sim.scenarios import TrainingMotion  # noqa: E402


def _lecun_uniform_init(net: networks.FeedForwardNetwork) -> Callable[[jax.Array], Any]:
    """``net.init`` as ONE jitted random draw (:func:`jaxuwb.control.policy.lecun_uniform`): Brax's
    initialisation of its MLPs (LeCun-uniform kernels, zero biases) without flax's per-layer
    key plumbing.

    On XLA:CPU each random draw and key split compiles to a loop of its own; flax's eager
    init of the two Q networks compiled a dozen of them (≈ 1.5 s for both networks, against
    ≈ 0.3 s now). Same tree, same distribution (tested).
    """
    shapes = jax.eval_shape(net.init, jax.random.PRNGKey(0))
    lecun_uniform(jax.random.PRNGKey(0), shapes)  # validates: a plain MLP
    return jax.jit(lambda key: lecun_uniform(key, shapes))


def _sliced(
    net: networks.FeedForwardNetwork, lo: int, hi: Optional[int], with_action: bool
) -> networks.FeedForwardNetwork:
    """``net`` whose ``apply`` sees only ``obs[..., lo:hi]`` (and whose init is one draw)."""
    if with_action:
        apply = lambda proc, params, obs, act: net.apply(proc, params, obs[..., lo:hi], act)  # noqa: E731
    else:
        apply = lambda proc, params, obs: net.apply(proc, params, obs[..., lo:hi])  # noqa: E731
    return networks.FeedForwardNetwork(init=_lecun_uniform_init(net), apply=apply)


def make_networks(
    observation_size: int,
    action_size: int,
    preprocess_observations_fn: types.PreprocessObservationFn = types.identity_observation_preprocessor,
    *,
    actor_size: int,
    policy_hidden: tuple[int, ...] = (64, 64),
    q_hidden: tuple[int, ...] = (64, 64),
) -> sac_networks.SACNetworks:
    """SAC networks with the policy on ``obs[:actor_size]`` and the Q networks on ``obs[actor_size:]``.

    Bind ``actor_size`` (and the hidden sizes) with ``functools.partial`` to get a Brax
    ``network_factory``. ReLU MLPs, tanh-normal policy as in Brax's own SAC networks.
    """
    if not 0 < actor_size < observation_size:
        raise ValueError(f"actor_size must be in (0, {observation_size}), got {actor_size}")
    if preprocess_observations_fn is running_statistics.normalize:
        # Brax's normalizer spans the full observation, but each network sees a slice of it,
        # and a checkpoint stores no normalizer: reject instead of mis-normalising.
        raise ValueError(
            "normalize_observations=True is not supported by the asymmetric (sliced) networks; "
            "train with normalize_observations=False (the observations are ranges and poses in metres)"
        )
    dist = sac_networks.distribution.NormalTanhDistribution(event_size=action_size)
    policy = networks.make_policy_network(
        dist.param_size,
        actor_size,
        preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=policy_hidden,
        activation=jax.nn.relu,
    )
    q = networks.make_q_network(
        observation_size - actor_size,
        action_size,
        preprocess_observations_fn=preprocess_observations_fn,
        hidden_layer_sizes=q_hidden,
        activation=jax.nn.relu,
    )
    return sac_networks.SACNetworks(
        policy_network=_sliced(policy, 0, actor_size, with_action=False),
        q_network=_sliced(q, actor_size, None, with_action=True),
        parametric_action_distribution=dist,
    )


#: The robust preset's training TagBot: spawns 0.6–2.5 m away; sinusoids up to 2π·0.02·2.5 =
#: 0.31 m/s per axis (0.44 m/s together) — random smooth paths, none of the evaluation scenarios.
ROBUST_MOTION = TrainingMotion(spawn=(0.6, 2.5), frequency=(0.008, 0.02))


@configio.register()
@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Everything one training run needs. Build presets with :meth:`preset`.

    Sizes are counts; ``num_timesteps`` counts env steps (over all envs); learning rate
    and γ as in Brax SAC.
    """

    env: EnvConfig = EnvConfig()
    num_timesteps: int = 400_000
    num_envs: int = 64
    policy_hidden: tuple[int, ...] = (64, 64)
    q_hidden: tuple[int, ...] = (64, 64)
    learning_rate: float = 1e-3
    discounting: float = 0.99
    batch_size: int = 128
    grad_updates_per_step: int = 32
    min_replay_size: int = 2048
    max_replay_size: int = 1_000_000
    reward_scaling: float = 10.0
    tau: float = 0.005
    num_evals: int = 16
    num_eval_envs: int = 128
    seed: int = 0

    PRESETS = ("default", "paper", "robust")
    #: the reward objective (``EnvConfig.with_reward``) each preset trains on unless told otherwise
    PRESET_REWARDS = {"default": "aligned", "paper": "paper", "robust": "aligned"}

    def __post_init__(self):
        for name in ("num_timesteps", "num_envs", "batch_size", "grad_updates_per_step", "num_evals", "num_eval_envs"):
            object.__setattr__(self, name, _checks.integer(f"TrainConfig.{name}", getattr(self, name), minimum=1))
        for name in ("min_replay_size", "max_replay_size", "seed"):
            object.__setattr__(self, name, _checks.integer(f"TrainConfig.{name}", getattr(self, name), minimum=0))
        if self.seed >= 2**32:
            raise ValueError(f"TrainConfig.seed must be < 2**32, got {self.seed}")
        object.__setattr__(
            self,
            "learning_rate",
            _checks.number("TrainConfig.learning_rate", self.learning_rate, minimum=0.0, strict=True),
        )
        object.__setattr__(
            self, "discounting", _checks.number("TrainConfig.discounting", self.discounting, minimum=0.0, maximum=1.0)
        )
        object.__setattr__(
            self,
            "reward_scaling",
            _checks.number("TrainConfig.reward_scaling", self.reward_scaling, minimum=0.0, strict=True),
        )
        object.__setattr__(self, "tau", _checks.number("TrainConfig.tau", self.tau, minimum=0.0, maximum=1.0))
        if self.discounting == 0:
            raise ValueError("TrainConfig needs 0 < discounting <= 1")
        if not isinstance(self.env, EnvConfig):
            raise ValueError(f"TrainConfig.env must be an EnvConfig, got {self.env!r}")
        if not self.policy_hidden or not self.q_hidden:
            raise ValueError("hidden layer sizes must not be empty")

    @classmethod
    def preset(cls, name: str = "default", reward: Optional[str] = None, **overrides: Any) -> "TrainConfig":
        """``default``: sized for a 2-core CPU by measurement — 2×64 ReLU, Adam 1e-3, batch 128,
        rewards scaled ×10, 64 envs, 32 updates per 64 env steps, 400 k env steps
        (benchmarks/train_vs_sb3.py, README), on the ``aligned`` reward. ``paper``: the source
        method's 3×256 ReLU networks, Adam 3e-4, γ 0.99, batch 256, unscaled rewards, on the
        ``paper`` reward.

        ``robust``: the default preset's hyperparameters on an environment that randomises the
        ranging model per episode between the paper's and a harsher-than-realistic one
        (:class:`~jaxuwb.sensing.ranging.RandomizedNoise`), with a TagBot spawned 0.6–2.5 m away moving
        up to 0.45 m/s (:data:`ROBUST_MOTION`). The robot's actuation stays ideal: trained with
        the realistic one (lag, limits, slip, latency) the same 400 k steps reached a return of
        69 instead of 241 and an MLE 15–25 % worse (seed 0, measured).

        ``reward`` (``"aligned"`` | ``"paper"``) overrides the preset's objective; it is
        applied to ``overrides["env"]`` when one is given (its layout, noise, … are kept, except
        what the robust preset sets).
        """
        if name not in cls.PRESETS:
            raise ValueError(f"unknown preset {name!r}; valid: {', '.join(cls.PRESETS)}")
        env = overrides.pop("env", EnvConfig())
        if name == "robust":
            env = dataclasses.replace(env, noise=RandomizedNoise(), motion=ROBUST_MOTION)
        overrides["env"] = env.with_reward(reward or cls.PRESET_REWARDS[name])
        if name in ("default", "robust"):
            base = cls()
        elif name == "paper":
            base = cls(
                policy_hidden=(256, 256, 256),
                q_hidden=(256, 256, 256),
                learning_rate=3e-4,
                discounting=0.99,
                batch_size=256,
                num_envs=16,
                grad_updates_per_step=4,
                min_replay_size=8192,
                reward_scaling=1.0,
            )
        return dataclasses.replace(base, **overrides)

    def network_factory(self) -> Callable[..., sac_networks.SACNetworks]:
        return functools.partial(
            make_networks,
            actor_size=self.env.actor_observation_size,
            policy_hidden=tuple(self.policy_hidden),
            q_hidden=tuple(self.q_hidden),
        )


@dataclasses.dataclass(frozen=True)
class TrainResult:
    """``params`` = (normalizer params, policy params) as Brax returns them; ``history`` of
    (env steps, wall seconds, metrics) per evaluation."""

    params: Any
    history: list
    seconds: float


class _CommittedEvaluator(acting.Evaluator):
    """Brax's ``Evaluator`` with its first eval state committed to the device.

    Brax builds the first state from uncommitted arrays, and every later one is the
    (committed) output of the eval program, so the program compiled twice (≈ 1.5 s each
    on this CPU). Committing the first state makes every call hit one compiled program.
    """

    #: the (normalizer, policy) params of the latest evaluation (what :func:`train` checkpoints)
    latest_params: Any = None

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._eval_state_to_donate = jax.device_put(self._eval_state_to_donate, jax.local_devices()[0])

    def run_evaluation(self, policy_params, training_metrics, aggregate_episodes: bool = True):
        type(self).latest_params = policy_params
        return super().run_evaluation(policy_params, training_metrics, aggregate_episodes)


@contextlib.contextmanager
def _one_eval_program():
    """Let ``sac.train`` build :class:`_CommittedEvaluator` instead of Brax's (restored after)."""
    saved = acting.Evaluator
    acting.Evaluator = _CommittedEvaluator
    _CommittedEvaluator.latest_params = None
    try:
        yield
    finally:
        acting.Evaluator = saved
        _CommittedEvaluator.latest_params = None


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

    def without_buffer(self) -> "SACState":
        """This state with the learner only (a buffer is large: it is written on interrupt only)."""
        return SACState(self.step, self.epochs, {k: v for k, v in self.arrays.items() if k.startswith("ts/")}, 0)


def _named(prefix: str, tree: Any) -> dict:
    return {
        f"{prefix}/{jax.tree_util.keystr(p)}": np.asarray(v) for p, v in jax.tree_util.tree_flatten_with_path(tree)[0]
    }


def _capture(step: int, epochs: int, with_buffer: bool) -> SACState:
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


def prefill_steps(config: TrainConfig) -> int:
    """Env steps Brax SAC spends filling the replay buffer before it learns."""
    return -(-config.min_replay_size // config.num_envs) * config.num_envs


def epoch_steps(config: TrainConfig) -> int:
    """Env steps per training epoch (between two evaluations), as Brax SAC computes it."""
    intervals = max(config.num_evals - 1, 1)
    batches = -(-(config.num_timesteps - prefill_steps(config)) // (intervals * config.num_envs))
    return batches * config.num_envs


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
def _restored(state: SACState, config: TrainConfig):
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


def train(
    config: TrainConfig,
    progress: Optional[Callable[[int, float, dict], None]] = None,
    checkpoint: Optional[Callable[[int, Any], None]] = None,
    resume: Optional[SACState] = None,
    on_state: Optional[Callable[[SACState], None]] = None,
    save_buffer: bool = True,
) -> TrainResult:
    """Train a policy with Brax SAC. At each evaluation, ``checkpoint(step, policy_params)``
    (the parameters just evaluated) and ``on_state(SACState)`` (the whole learner, with the
    replay buffer's filled rows unless ``save_buffer`` is False or there are several devices)
    are called first, then ``progress(step, seconds, metrics)``.

    ``resume``: continue from a saved :class:`SACState` — networks, Adam states, α, counters and,
    if saved, the replay buffer; the run does the epochs left of ``config``. Brax refills
    ``min_replay_size`` transitions with the restored policy before it learns again and draws
    new noise (the seed is folded with the step), so a resumed run goes on statistically, not
    bit for bit, from where it stopped.
    """
    env = UWBEnv(config.env)
    history: list = []
    t0 = time.perf_counter()
    epochs = 0 if resume is None else resume.epochs
    num_timesteps, num_evals, seed = config.num_timesteps, config.num_evals, config.seed
    if resume is not None:
        num_timesteps, num_evals = remaining(config, resume)
        if num_evals < 2:
            raise ValueError(f"nothing left to train: the run already did its {resume.epochs} epochs")
        seed = (config.seed * 2654435761 + resume.step) % 2**32

    def progress_fn(step: int, metrics: dict) -> None:
        nonlocal epochs
        if resume is not None and step <= resume.step:
            return  # Brax's evaluation before the first epoch: the resumed policy, already recorded
        m = {k: float(v) for k, v in metrics.items() if jnp.ndim(v) == 0}
        history.append((int(step), time.perf_counter() - t0, m))
        if step > 0:
            epochs += 1
            if on_state is not None:
                on_state(_capture(int(step), epochs, save_buffer))
        if checkpoint is not None and _CommittedEvaluator.latest_params is not None:
            checkpoint(int(step), jax.device_get(_CommittedEvaluator.latest_params[1]))
        if progress is not None:
            progress(int(step), time.perf_counter() - t0, m)

    restoring = _restored(resume, config) if resume is not None else contextlib.nullcontext()
    with _one_eval_program(), restoring:
        _, params, _ = sac.train(
            environment=env,
            num_timesteps=num_timesteps,
            episode_length=config.env.episode_steps,
            wrap_env_fn=wrap_for_training,
            num_envs=config.num_envs,
            num_eval_envs=config.num_eval_envs,
            learning_rate=config.learning_rate,
            discounting=config.discounting,
            seed=seed,
            batch_size=config.batch_size,
            num_evals=num_evals,
            reward_scaling=config.reward_scaling,
            tau=config.tau,
            min_replay_size=config.min_replay_size,
            max_replay_size=config.max_replay_size,
            grad_updates_per_step=config.grad_updates_per_step,
            deterministic_eval=True,
            network_factory=config.network_factory(),
            progress_fn=progress_fn,
        )
    return TrainResult(jax.device_get(params), history, time.perf_counter() - t0)


STATE_FORMAT = "jaxuwb-sac-state-v1"


def save_state(path, state: SACState) -> None:
    """Write ``state`` to ``path`` (.npz, uncompressed) atomically."""
    meta = {"format": STATE_FORMAT, "step": state.step, "epochs": state.epochs, "buffer_rows": state.buffer_rows}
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
    """Read what :func:`save_state` wrote; ``ValueError`` if it is not such a file."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            keys = json.loads(bytes(z["index"]).decode())
            if meta.get("format") != STATE_FORMAT or len(keys) != len(z.files) - 2:
                raise ValueError("not a jaxuwb SAC state")
            arrays = {k: z[f"a{i:04d}"] for i, k in enumerate(keys)}
        return SACState(int(meta["step"]), int(meta["epochs"]), arrays, int(meta["buffer_rows"]))
    except (OSError, KeyError, ValueError, TypeError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"{path} is not a valid jaxuwb SAC state: {e}") from e
