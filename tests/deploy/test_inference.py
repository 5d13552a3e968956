"""Tests of ``jaxuwb.deploy.inference``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import jaxuwb as ju
from jaxuwb.control import policy
from jaxuwb.deploy import checkpoint, inference
from jaxuwb.estimation import tracking
from tests.helpers import FUZZ, any_float, run_python

SHIPPED = sorted(checkpoint.SHIPPED)


def test_numpy_inference_runs_without_jax():
    """With jax, flax and brax made unimportable, a shipped policy loads, acts and trilaterates."""
    code = (
        "import sys\n"
        "for m in ('jax', 'jaxlib', 'flax', 'brax', 'optax'): sys.modules[m] = None\n"
        "import numpy as np\n"
        "from jaxuwb.deploy.inference import NumpyPolicy, RangeHistory, trilaterate\n"
        "p = NumpyPolicy.load('AUL-IS')\n"
        "h = RangeHistory(p.n_anchors, p.history)\n"
        "h.push([0.8, 0.9, 1.0])\n"
        "v, w = p.command(h.observation())\n"
        "pos, ok = trilaterate(h.latest, p.anchors)\n"
        "assert abs(v) <= p.v_max and abs(w) <= p.omega_max and pos.shape == (2,)\n"
        "print('ok')\n"
    )
    r = run_python("-c", code)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"


@pytest.mark.parametrize("name", SHIPPED)
def test_numpy_policy_matches_jax_policy(name):
    jp, npol = policy.load(name), inference.NumpyPolicy.load(name)
    x = np.random.default_rng(0).uniform(0.0, 3.0, (512, npol.input_size)).astype(np.float32)
    np.testing.assert_allclose(npol(x), np.asarray(jp(x)), atol=1e-5)  # float32, another summation order
    assert npol.anchors.shape == (3, 2) and npol.history == jp.spec.history and npol.t_s == jp.spec.t_s


@settings(max_examples=30, deadline=None)
@given(
    r=st.floats(0.45, 2.5),
    bearing=st.floats(-np.pi, np.pi),
    noise=st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3),
)
def test_numpy_trilateration_matches_nlls(r, bearing, noise):
    """Every drawn tag is ≥ 0.2 m from every anchor (IS's anchors lie within 0.25 m of the centre),
    where the two solvers share their minimum: no example is discarded."""
    a = ju.anchors.IS
    p = r * np.array([np.cos(bearing), np.sin(bearing)])
    d = np.maximum(np.linalg.norm(p - a, axis=-1) + np.array(noise), 0.0)
    ref = ju.nlls(jnp.asarray(d, jnp.float32), a)
    pos, ok = inference.trilaterate(d, a)
    if bool(ref.converged) and ok:
        np.testing.assert_allclose(pos, np.asarray(ref.position), atol=2e-4)


def test_numpy_trilateration_converges_where_nlls_does():
    """The batch companion of the property test above: its comparison is conditional on both
    solvers converging, so check that they do on nearly every problem (and agree there)."""
    rng = np.random.default_rng(0)
    a = ju.anchors.IS
    p = rng.uniform(-2.0, 2.0, (3000, 2))
    p = p[np.min(np.linalg.norm(p[:, None] - a, axis=-1), axis=1) >= 0.2]
    d = np.maximum(np.linalg.norm(p[:, None] - a, axis=-1) + rng.uniform(-0.05, 0.05, (len(p), 3)), 0.0)
    ref = ju.nlls(jnp.asarray(d, jnp.float32), a)
    pos, ok = inference.trilaterate(d, a)
    both = np.asarray(ref.converged) & ok
    assert both.mean() > 0.99
    np.testing.assert_allclose(pos[both], np.asarray(ref.position)[both], atol=2e-4)


def test_trilateration_bad_input():
    a = ju.anchors.IS
    pos, ok = inference.trilaterate(np.array([[0.5, np.nan, 0.7], [0.5, -1.0, 0.7], [0.8, 0.9, 1.0]]), a)
    assert np.all(np.isfinite(pos)) and ok.tolist() == [False, False, True]
    with pytest.raises(ValueError, match="shape"):
        inference.trilaterate(np.ones(4), a)
    with pytest.raises(ValueError, match="anchors"):
        inference.trilaterate(np.ones(2), a[:2])
    with pytest.raises(ValueError, match="collinear"):  # no 2-D fix: it used to report a saddle as converged
        inference.trilaterate(np.ones(3), np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]]))
    for bad in (0, -1, 1.5):
        with pytest.raises(ValueError, match="iterations"):
            inference.trilaterate(np.ones(3), a, iterations=bad)


def test_range_history_holds_lost_ranges_and_flags_them():
    h = inference.RangeHistory(3, 4)
    h.push([1.0, np.nan, 2.0])
    assert not h.ready
    with pytest.raises(ValueError, match="anchor"):
        h.observation()
    flags = h.push([1.1, 1.5, None])
    assert h.ready and flags.tolist() == [False, False, True]
    obs = h.observation().reshape(4, 3)
    np.testing.assert_allclose(obs[0], [1.1, 1.5, 2.0])  # the lost range holds its last valid value
    np.testing.assert_allclose(obs[1], [1.0, 1.5, 2.0])  # the first valid value filled the anchor's slots
    np.testing.assert_allclose(obs[3], [1.0, 1.5, 2.0])
    h.push([-0.1, np.inf, 2.5])
    np.testing.assert_allclose(h.latest, [1.1, 1.5, 2.5])
    with pytest.raises(ValueError, match="3 ranges"):
        h.push([1.0, 2.0])
    with pytest.raises(ValueError):
        inference.RangeHistory(2, 4)


def _commanding_policy(tmp_path, k=3):
    """A random-weight checkpoint of an actor that sees its last ``k`` commands, under realistic
    ranging that loses 10 % of the ranges."""
    from jaxuwb.sensing.noise import RealisticNoise
    from jaxuwb.sim.config import EnvConfig

    env = EnvConfig(noise=RealisticNoise(dropout_prob=0.1), actuation="realistic", command_history=k)
    spec = policy.PolicySpec.from_env(env, (16, 16))
    return env, policy.save(tmp_path / "k.npz", spec, policy.Policy(spec, None).init_params(jax.random.PRNGKey(3)))


@pytest.mark.slow
def test_the_observation_builder_is_the_simulators(tmp_path):
    """Fed an episode's readings (lost ones as NaN) and the commands sent, a policy's RangeHistory
    builds exactly the simulator's actor observation, ranges and commands, step by step, and the
    numpy policy acts on it as the JAX policy does on the simulator's."""
    from jaxuwb.sim import dynamics

    env, path = _commanding_policy(tmp_path)
    jp, npol = policy.load(path), inference.NumpyPolicy.load(path)
    assert npol.commands == 3 and npol.input_size == 36 == jp.spec.actor_size
    step = jax.jit(lambda s, a: dynamics.step(s, a, env)[0])
    s = dynamics.reset(jax.random.PRNGKey(5), env)
    obs = npol.inputs()
    obs.push(np.asarray(s.history[0]))
    lost = 0
    for t in range(40):
        np.testing.assert_array_equal(obs.observation(), np.asarray(dynamics.actor_observation(s, env)))
        a = npol(obs.observation())
        np.testing.assert_allclose(a, np.asarray(jp(dynamics.actor_observation(s, env))), atol=1e-5)
        a = a if t % 7 else np.array([3.0, np.nan], np.float32)  # out of range and NaN: clipped and zeroed alike
        obs.sent(float(a[0]) * npol.v_max, float(a[1]) * npol.omega_max)
        s = step(s, jnp.asarray(a))
        lost += int(np.sum(s.dropped))
        obs.push(np.where(np.asarray(s.dropped), np.nan, np.asarray(s.history[0])))
    assert lost > 0  # the realistic ranging dropped some: the hold was exercised too


def test_sent_commands_are_checked_and_harmless_without_commands():
    h = inference.RangeHistory(3, 2, commands=2, v_max=0.5, omega_max=2.0)
    h.push([1.0, 1.0, 1.0])
    h.sent(0.25, -4.0)
    h.sent(np.nan, np.float32(1.0))
    np.testing.assert_array_equal(h.observation()[6:], [0.0, 0.5, 0.5, -1.0])
    for bad in (("fast", 0.0), (True, 0.0), (0.1, None), (1j, 0.0)):
        with pytest.raises(ValueError, match="real number"):
            h.sent(*bad)
    with pytest.raises(ValueError, match="v_max"):
        inference.RangeHistory(3, 2, commands=1, v_max=0.0)
    plain = inference.NumpyPolicy.load("aul-is").inputs()
    plain.push([1.0, 1.0, 1.0])
    plain.sent(0.1, 0.1)
    assert plain.commands == 0 and plain.observation().shape == (30,)


def test_a_commanding_policy_names_the_commands_in_its_shape_error(tmp_path):
    _, path = _commanding_policy(tmp_path, k=2)
    for pol in (inference.NumpyPolicy.load(path), policy.load(path)):
        with pytest.raises(ValueError, match=r"\(\.\.\., 34\).*2 commands"):
            pol(np.zeros(30, np.float32))


def test_numpy_policy_rejects_bad_observations():
    p = inference.NumpyPolicy.load("aul-is")
    with pytest.raises(ValueError, match="shape"):
        p(np.ones(7))
    with pytest.raises(ValueError, match="NaN"):
        p(np.full(30, np.nan))
    with pytest.raises(ValueError, match="one observation"):
        p.command(np.ones((2, 30)))


def test_numpy_range_bound_is_the_library_bound():
    from jaxuwb.estimation import bounds

    assert inference.MAX_RANGE == bounds.MAX_RANGE == 1e3
    h = inference.RangeHistory(3, 2)
    h.push([1.0, 1.0, 1.0])
    assert h.push([1e40, 2.0, 1.001e3]).tolist() == [True, False, True]
    np.testing.assert_allclose(h.latest, [1.0, 2.0, 1.0])


@FUZZ
@given(readings=st.lists(st.lists(st.one_of(any_float, st.none()), min_size=3, max_size=3), min_size=1, max_size=6))
def test_range_history_never_holds_a_bad_value(readings):
    from jaxuwb.deploy.inference import RangeHistory

    h = RangeHistory(3, 4)
    last = [None] * 3  # each anchor's last valid range: what a lost one must hold
    for r in readings:
        h.push(r)
        good = [v is not None and bool(np.isfinite(v)) and 0 <= v <= inference.MAX_RANGE for v in r]
        for i, v in enumerate(r):
            if good[i]:
                last[i] = np.float32(v)
        assert h.dropped.tolist() == [not g for g in good]
        for i in range(3):
            if last[i] is not None:
                assert h.latest[i] == last[i]
    if h.ready:
        obs = h.observation()
        assert np.all(np.isfinite(obs)) and np.all(obs >= 0)


@pytest.mark.parametrize(
    "reading", [{"a": 1.0}, [1.0, 2.0, 1j], ["1.0", 2.0, 3.0], [True, 2.0, 3.0], [[1.0], 2.0, 3.0], 3.0, "abc"]
)
def test_readings_that_are_not_ranges_are_value_errors(reading):
    for take in (inference.RangeHistory(3, 4).push, inference.TagTracker(ju.anchors.IS).step):
        with pytest.raises(ValueError, match="reading"):
            take(reading)


def test_range_history_sizes_are_integers():
    for bad in ((3.7, 2), (3, 2.5), (True, 2), (2, 4), (3, 0), (3, 1000), (3, 2, -1), (3, 2, 0.5)):
        with pytest.raises(ValueError, match="n_anchors|history|commands"):
            inference.RangeHistory(*bad)


def _seeing_policy(tmp_path, phase_steps=0, **noise):
    """A random-weight checkpoint of an actor that sees the onboard filter (and a phase clock of
    ``phase_steps``), under realistic ranging that loses 10 % of the ranges."""
    from jaxuwb.sensing.noise import RealisticNoise
    from jaxuwb.sim.config import EnvConfig

    env = EnvConfig(
        noise=RealisticNoise(dropout_prob=0.1, **noise),
        onboard_filter=True,
        actor_sees="filter",
        phase_steps=phase_steps,
    )
    spec = policy.PolicySpec.from_env(env, (16, 16))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(4))
    return env, policy.save(tmp_path / "f.npz", spec, params)


@pytest.mark.parametrize("phase_steps", [0, 7])
def test_a_filter_seeing_actor_reads_on_the_robot_what_it_trained_on(tmp_path, phase_steps):
    """A policy that sees the filter: fed an episode's readings (lost ones as NaN) and the
    commands sent, ActorInputs runs the numpy filter and builds the simulator's actor
    observation — ranges exactly, the float64 filter's belief features within float32 rounding,
    the phase clock — step by step, and the numpy policy acts on it as the JAX policy does."""
    from jaxuwb.estimation.tracking import belief
    from jaxuwb.sim import dynamics

    env, path = _seeing_policy(tmp_path, phase_steps)
    jp, npol = policy.load(path), inference.NumpyPolicy.load(path)
    n_range = 30
    extra = belief.size(3) + (2 if phase_steps else 0)
    assert npol.input_size == n_range + extra == jp.spec.actor_size == env.actor_observation_size
    step = jax.jit(lambda s, a: dynamics.step(s, a, env)[0])
    see = jax.jit(lambda s: dynamics.actor_observation(s, env))
    s = dynamics.reset(jax.random.PRNGKey(5), env)
    obs = npol.inputs()
    assert isinstance(obs, inference.ActorInputs) and not obs.ready
    obs.push(np.asarray(s.history[0]))
    lost = 0
    for t in range(60):
        sim, robot = np.asarray(see(s)), obs.observation()
        np.testing.assert_array_equal(robot[:n_range], sim[:n_range])
        np.testing.assert_allclose(robot[n_range:], sim[n_range:], atol=2e-3)
        a = npol(robot)
        np.testing.assert_allclose(a, np.asarray(jp(sim)), atol=2e-3)
        a = a if t % 9 else np.array([3.0, np.nan], np.float32)  # clipped and zeroed alike
        obs.sent(float(a[0]) * npol.v_max, float(a[1]) * npol.omega_max)
        s = step(s, jnp.asarray(a))
        lost += int(np.sum(s.dropped))
        obs.push(np.where(np.asarray(s.dropped), np.nan, np.asarray(s.history[0])))
    assert lost > 0 and obs.step == 60


def test_actor_inputs_wait_for_the_filter_and_check_what_they_are_given(tmp_path):
    """Until a complete reading has started the filter, the observation is refused; a policy that
    sees no filter takes no tuning; the filter runs the policy's training tuning by default."""
    _, path = _seeing_policy(tmp_path)
    npol = inference.NumpyPolicy.load(path)
    obs = npol.inputs()
    assert obs.tracker.config == tracking.TUNED["realistic"]
    obs.push([1.0, None, 1.2])
    assert not obs.ready
    with pytest.raises(ValueError, match="anchor|filter"):
        obs.observation()
    obs.push([1.0, 1.1, 1.2])
    assert obs.ready and obs.observation().shape == (npol.input_size,)
    with pytest.raises(ValueError, match="real number"):
        obs.sent("fast", 0.0)
    assert npol.inputs("paper").tracker.config == tracking.TUNED["paper"]
    code = (  # the robot's loop with jax unimportable
        "import sys\n"
        "for m in ('jax', 'jaxlib', 'flax', 'brax', 'optax'): sys.modules[m] = None\n"
        "from jaxuwb.deploy.inference import NumpyPolicy\n"
        f"p = NumpyPolicy.load({str(path)!r})\n"
        "x = p.inputs()\n"
        "for r in ([0.8, 0.9, 1.0], [0.81, None, 1.0], [0.82, 0.9, 1.01]):\n"
        "    x.push(r)\n"
        "    x.sent(*p.command(x.observation()))\n"
        "print('ok')\n"
    )
    r = run_python("-c", code)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr
    with pytest.raises(ValueError, match="takes no tuning"):
        inference.NumpyPolicy.load("aul-is").inputs("paper")
    with pytest.raises(ValueError, match="shape"):
        npol(np.zeros(30, np.float32))
