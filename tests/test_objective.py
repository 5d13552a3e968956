"""Issue-9 behaviour: the aligned objective, config round trips, latent-bug regressions."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb import _checks
from jaxuwb.assessment import evaluation, tuning
from jaxuwb.control import geometric, policy
from jaxuwb.geometry.loss import alpha_for_minimum
from jaxuwb.learning.training import TrainConfig
from jaxuwb.sensing.noise import RangeNoise
from jaxuwb.sim import config as C
from jaxuwb.sim import dynamics as D
from jaxuwb.sim import reward as R
from jaxuwb.sim.scenarios import Scenario, TrainingMotion, scenario


@pytest.mark.parametrize("layout", ["IS", "EQ"])
@pytest.mark.parametrize("distance", [0.5, 0.6, 0.85])
def test_alpha_for_minimum_places_the_grid_minimum(layout, distance):
    a = ju.anchors.get(layout)
    alpha = alpha_for_minimum(a, distance)
    b = ju.loss_bounds(a, ju.LossWeights(alpha=alpha))
    assert b.argmin[0] == pytest.approx(distance, abs=0.011) and abs(b.argmin[1]) < 0.011


def test_alpha_for_minimum_matches_the_paper_value():
    # design §4: α = 10 puts the IS minimum at about 0.85 m
    assert alpha_for_minimum(ju.anchors.IS, 0.85) == pytest.approx(10.0, rel=0.02)
    # farther minima need a heavier short-range term
    alphas = [alpha_for_minimum(ju.anchors.IS, x) for x in (0.5, 0.6, 0.7, 0.85)]
    assert alphas == sorted(alphas)
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError):
            alpha_for_minimum(ju.anchors.IS, bad)


def test_aligned_reward_peaks_at_the_hold_distance_and_is_steeper():
    paper, aligned = C.EnvConfig().with_reward("paper"), C.EnvConfig().with_reward("aligned")
    assert paper == C.EnvConfig()  # the design §7 defaults are the paper reward
    assert aligned.loss_bounds().argmin[0] == pytest.approx(C.ALIGNED_HOLD_DISTANCE, abs=0.011)

    def r_l(env, x):
        r, _ = R.reward(jnp.array([x, 0.0]), jnp.zeros(2), env)
        return float(r)

    x0 = C.ALIGNED_HOLD_DISTANCE
    assert r_l(aligned, x0) == pytest.approx(1.0, abs=1e-4)
    # 10 cm off the optimum costs the aligned reward more than twice what 10 cm costs the paper's
    drop_aligned = 1 - r_l(aligned, x0 + 0.1)
    drop_paper = 1 - r_l(paper, 0.85 + 0.1)
    assert drop_aligned > 2 * drop_paper
    with pytest.raises(ValueError, match="aligned, paper"):
        C.EnvConfig().with_reward("fancy")


def test_presets_pick_their_reward():
    assert TrainConfig.preset("default").env == C.EnvConfig().with_reward("aligned")
    assert TrainConfig.preset("paper").env == C.EnvConfig()
    assert TrainConfig.preset("default", reward="paper").env == C.EnvConfig()
    eq = TrainConfig.preset("default", env=C.EnvConfig(anchors="EQ", history=5))
    assert eq.env.anchors == "EQ" and eq.env.history == 5 and eq.env.r_max == C.ALIGNED_R_MAX


def test_eq_argmin_is_in_the_front_sector():
    x, y = ju.loss_bounds(ju.anchors.EQ).argmin
    assert x > 0 and abs(np.arctan2(y, x)) < np.pi / 4
    assert abs(y) < 0.011


def test_region_touching_an_anchor_is_rejected():
    with pytest.raises(ValueError, match="anchor lies inside"):
        C.EnvConfig(d_m=0.1).loss_bounds()
    for bad in (np.nan, np.inf, -1.0):
        with pytest.raises(ValueError):
            ju.AdmissibleRegion(d_min=bad)
        with pytest.raises(ValueError):
            ju.LossWeights(alpha=bad)


def test_effort_gradient_is_finite_at_zero_action():
    env = C.EnvConfig()
    g = jax.grad(lambda a: R.reward(jnp.array([0.6, 0.1]), a, env)[0])(jnp.zeros(2))
    assert np.all(np.isfinite(np.asarray(g)))
    assert float(R.safe_norm(jnp.array([3.0, 4.0]))) == pytest.approx(5.0)


def test_nan_action_is_executed_as_zero():
    env = C.EnvConfig()
    pose = D.unicycle(jnp.zeros(3), jnp.array([jnp.nan, 0.5]), env)
    np.testing.assert_allclose(pose, [0.0, 0.0, 0.1], atol=1e-6)
    s = D.reset(jax.random.PRNGKey(0), env)
    s2, r, _ = D.step(s, jnp.array([jnp.nan, jnp.nan]), env)
    assert np.all(np.isfinite(np.asarray(s2.history))) and np.isfinite(float(r))


def test_envconfig_accepts_numpy_scalars_and_rejects_wrong_kinds():
    env = C.EnvConfig(t_s=np.float64(0.1), v_max=np.float32(0.5), history=np.int64(10), d_m=np.float64(0.35))
    assert type(env.t_s) is float and type(env.history) is int and env == C.EnvConfig()
    for bad in (
        dict(noise=None),
        dict(loss=None),
        dict(motion=None),
        dict(t_s=None),
        dict(t_s="0.1"),
        dict(t_s=np.nan),
        dict(history=2.5),
        dict(history=True),
        dict(k_u=-1.0),
        dict(terminate_on_collision=None),
    ):
        with pytest.raises(ValueError):
            C.EnvConfig(**bad)


def test_number_helper():
    assert _checks.number("x", np.float32(0.5), minimum=0.0, strict=True) == 0.5
    for bad in (None, "1", 1 + 2j, True, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="x must"):
            _checks.number("x", bad)
    with pytest.raises(ValueError, match=r"\(0, inf\)"):
        _checks.number("x", 0.0, minimum=0.0, strict=True)
    assert _checks.integer("n", np.int64(3), minimum=1) == 3


@pytest.mark.parametrize(
    "env",
    [
        C.EnvConfig(),
        C.EnvConfig(anchors="EQ").with_reward("aligned"),
        C.EnvConfig(
            anchors=((0.2, 0.1), (0.2, -0.1), (-0.2, 0.0), (0.0, 0.25)),
            t_s=0.2,
            history=4,
            noise=RangeNoise(0.08, 0.1, 0.4),
            motion=Scenario("circle", 1.2),
            terminate_on_collision=False,
        ),
        C.EnvConfig(motion=TrainingMotion(spawn=(0.5, 1.5))),
    ],
)
def test_envconfig_round_trips_through_json(env):
    import json

    back = C.EnvConfig.from_dict(json.loads(json.dumps(env.to_dict())))
    assert back == env and hash(back) == hash(env)


def test_envconfig_from_dict_rejects_foreign_types():
    d = C.EnvConfig().to_dict()
    for bad in ({**d, "type": "os.system"}, {**d, "noise": {"type": "Popen"}}, {**d, "bogus": 1}, [1, 2]):
        with pytest.raises(ValueError):
            C.EnvConfig.from_dict(bad)


def test_checkpoint_stores_its_env_and_evaluation_uses_it(tmp_path):
    env = C.EnvConfig(t_s=0.2, v_max=0.3, history=5).with_reward("aligned")
    spec = policy.PolicySpec.from_env(env, (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    path = policy.save(tmp_path / "p.npz", spec, params)
    assert policy.load(path).spec.env == env
    ctrl = evaluation.controller(path)
    assert ctrl.env == dataclasses.replace(env, terminate_on_collision=False)
    # the rollout length follows duration / t_s, not episode_steps
    r = evaluation.rollout(ctrl, scenario("front", 0.85), 2)
    assert r.tag.shape[1] == 151
    r = evaluation.rollout(ctrl, scenario("front", 0.85, 12.0), 2, duration=12.0)
    assert r.tag.shape[1] == 61


def test_rewritten_checkpoint_is_read_again(tmp_path):
    env = C.EnvConfig()
    spec = policy.PolicySpec.from_env(env, (8, 8))
    net = policy.Policy(spec, None)
    path = tmp_path / "p.npz"
    policy.save(path, spec, net.init_params(jax.random.PRNGKey(0)))
    a = evaluation.evaluate(path, "line", 0.85, n_realizations=4)
    policy.save(path, spec, jax.tree.map(lambda x: x * 0, net.init_params(jax.random.PRNGKey(1))))
    b = evaluation.evaluate(path, "line", 0.85, n_realizations=4)
    assert a.mu_cm != b.mu_cm
    # zero weights → zero action → the static twin's numbers
    assert b.mu_cm == pytest.approx(evaluation.evaluate("SUL-IS", "line", 0.85, n_realizations=4).mu_cm, rel=1e-5)


def test_v1_checkpoints_still_load(tmp_path):
    import json

    spec = policy.PolicySpec("IS", 10, 0.1, 0.5, 2.0, (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    leaves = {f"leaf_{i:03d}": np.asarray(x) for i, x in enumerate(jax.tree.leaves(params))}
    header = {
        "format": "jaxuwb-policy-v1",
        "spec": {"anchors": "IS", "history": 10, "t_s": 0.1, "v_max": 0.5, "omega_max": 2.0, "hidden": [8, 8]},
    }
    np.savez(tmp_path / "v1.npz", header=np.frombuffer(json.dumps(header).encode(), np.uint8), **leaves)
    pol = policy.load(tmp_path / "v1.npz")
    assert pol.spec.env is None and pol.spec.env_config() == C.EnvConfig()


def test_save_is_atomic(tmp_path):
    spec = policy.PolicySpec.from_env(C.EnvConfig(), (8, 8))
    params = policy.Policy(spec, None).init_params(jax.random.PRNGKey(0))
    path = policy.save(tmp_path / "p.npz", spec, params)
    before = path.read_bytes()
    with pytest.raises(TypeError):
        policy.save(path, spec, params, extra={"bad": object()})
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["p.npz"]


def test_normalized_observations_are_rejected_with_sliced_networks():
    from brax.training.acme import running_statistics

    from jaxuwb.learning.training import make_networks

    with pytest.raises(ValueError, match="normalize_observations"):
        make_networks(33, 2, running_statistics.normalize, actor_size=30)


def test_cell_stats():
    err = np.array([[0.1, 0.2], [0.3, 0.4]])
    st = evaluation.CellStats.of(err, np.zeros((2, 2), bool), np.array([[True, False], [True, True]]))
    assert st.mu_cm == pytest.approx(25.0) and st.median_cm == pytest.approx(25.0)
    assert st.p95_cm == pytest.approx(np.percentile(100 * err, 95)) and st.nonconverged_fraction == 0.25


def test_geo_tuning_rule_reproduces_the_tuned_target():
    """The tuning rule (closest target held ≥ 5 cm clear over training episodes) gives the
    shipped GEO target; the candidate just closer breaks the margin."""
    x, trials = tuning.tune_target(
        C.EnvConfig(), targets=(geometric.TUNED_TARGET_X - 0.05, geometric.TUNED_TARGET_X), n_episodes=256
    )
    assert x == pytest.approx(geometric.TUNED_TARGET_X)
    assert trials[0].closest_m < 0.40 <= trials[1].closest_m
    assert trials[1].collision_fraction == 0.0
