"""Tests of ``jaxuwb.assessment.evaluation``."""

from __future__ import annotations

import jax
import numpy as np
import pytest

import jaxuwb as ju
from jaxuwb.assessment import evaluation
from jaxuwb.assessment import evaluation as E
from jaxuwb.sensing.noise import RangeNoise, RealisticNoise
from jaxuwb.sim import actuation as A
from jaxuwb.sim import config as C
from jaxuwb.sim import robot
from jaxuwb.sim.scenarios import scenario
from tests.helpers import ROOT


@pytest.mark.slow
def test_static_rows_follow_from_geometry():
    """A static AnchorBot with a static tag: the MLE is the Monte-Carlo MLE of that point."""

    r = E.evaluate("SUL-IS", "front", 1.0, n_realizations=50)
    mc = ju.monte_carlo_gdop(np.array([[1.0, 0.0]]), ju.anchors.IS, key=jax.random.key(0), n_samples=20000)
    assert r.mu_cm == pytest.approx(100 * float(mc.mle[0]), rel=0.03)
    assert r.collision_fraction == 0.0


@pytest.mark.parametrize("scenario", ["line", "circle", "square"])
def test_shipped_aul_is_accuracy(scenario):
    """Issue 4's target, at 200 realizations: MLE ≤ 13 cm at 70, 85, 100 cm."""
    for d in (0.70, 0.85, 1.00):
        r = E.evaluate("AUL-IS", scenario, d, n_realizations=200)
        assert r.mu_cm <= 13.0, (scenario, d, r.mu_cm)
        assert r.collision_fraction == 0.0


def test_aul_is_beats_static_on_line():
    ours = E.evaluate("AUL-IS", "line", 0.85, n_realizations=200)
    static = E.evaluate("SUL-IS", "line", 0.85, n_realizations=200)
    assert ours.mu_cm <= 0.6 * static.mu_cm


def test_evaluation_reproducible_and_checkpoint_path():
    a = E.evaluate("SUL-EQ", "circle", 0.85, n_realizations=20, seed=3)
    b = E.evaluate("SUL-EQ", "circle", 0.85, n_realizations=20, seed=3)
    assert a == b
    from importlib import resources

    with resources.as_file(resources.files("jaxuwb") / "policies" / "aul_is.npz") as p:
        c = E.evaluate(p, "line", 0.85, n_realizations=20)
        d = E.evaluate("AUL-IS", "line", 0.85, n_realizations=20)
    assert c.mu_cm == pytest.approx(d.mu_cm)


def test_cell_rows_label_every_cell():

    r = E.rollout_cells(E.controller("SUL-IS"), [scenario("front", 0.85, 2.0)] * 2, 3, duration=2.0)
    rows = E.cell_rows(r, [{"cell": 0}, {"cell": 1}])
    assert [row["cell"] for row in rows] == [0, 1] and rows[0]["mu_cm"] == rows[1]["mu_cm"] > 0
    assert set(rows[0]) >= {"mu_cm", "sigma_cm", "median_cm", "p95_cm", "collision_fraction", "nonconverged_fraction"}
    with pytest.raises(ValueError, match="labels"):
        E.cell_rows(r, [{"cell": 0}])


def test_cell_stats():
    err = np.array([[0.1, 0.2], [0.3, 0.4]])
    st = evaluation.CellStats.of(err, np.zeros((2, 2), bool), np.array([[True, False], [True, True]]))
    assert st.mu_cm == pytest.approx(25.0) and st.median_cm == pytest.approx(25.0)
    assert st.p95_cm == pytest.approx(np.percentile(100 * err, 95)) and st.nonconverged_fraction == 0.25


def test_evaluation_takes_the_model_by_name():
    paper = evaluation.evaluate("AUL-IS", "line", 0.85, n_realizations=20)
    real = evaluation.evaluate("AUL-IS", "line", 0.85, n_realizations=20, noise="realistic")
    assert real.mu_cm > paper.mu_cm and np.isfinite(real.mu_cm)
    assert evaluation.controller("aul-is", "realistic").env.noise == RealisticNoise()
    assert evaluation.controller("AUL-IS").env.noise == RangeNoise()
    with pytest.raises(ValueError, match="paper, realistic"):
        evaluation.evaluate("AUL-IS", "line", 0.85, n_realizations=2, noise="nope")


def test_actuation_by_name_and_in_evaluation():
    assert C.EnvConfig(actuation="realistic").actuation == A.ACTUATIONS["realistic"]
    with pytest.raises(ValueError, match="ideal, realistic"):
        C.EnvConfig(actuation="wobbly")
    for bad in (dict(latency=2), dict(slip=-0.1), dict(lag=np.inf)):
        with pytest.raises(ValueError):
            A.Actuation(**bad)
    env = C.EnvConfig(actuation="realistic", noise="realistic")
    assert C.EnvConfig.from_dict(env.to_dict()) == env
    r = evaluation.evaluate("AUL-IS", "circle", 0.85, n_realizations=10, actuation="realistic")
    assert np.isfinite(r.mu_cm) and r.collision_fraction == 0.0


@pytest.mark.slow
def test_evaluate_is_chunked_and_bounded(monkeypatch):
    from jaxuwb.assessment import evaluation as E

    whole = E.evaluate("SUL-IS", "circle", 0.85, n_realizations=10, seed=2)
    monkeypatch.setattr(E, "CHUNK", 4)  # 10 realizations in 3 padded chunks: same numbers
    chunked = E.evaluate("SUL-IS", "circle", 0.85, n_realizations=10, seed=2)
    assert chunked.mu_cm == pytest.approx(whole.mu_cm, rel=1e-6) and chunked.p95_cm == pytest.approx(
        whole.p95_cm, rel=1e-6
    )
    with pytest.raises(ValueError, match="n_realizations must be <="):
        E.evaluate("SUL-IS", "line", 0.85, n_realizations=10**6)
    assert E.evaluate("SUL-IS", "line", 0.85, n_realizations=np.int64(3)).n_realizations == 3


def test_eval_result_names_the_resolved_method():
    square = robot.load(ROOT / "robots" / "square4.toml")
    assert evaluation.evaluate("sul", "front", 0.85, 2, robot=square, duration=1.0).method == "SUL-square-4-anchors"
    assert evaluation.evaluate("aul-is", "front", 0.85, 2, duration=1.0).method == "AUL-IS"


@pytest.mark.parametrize("name", ["figure8", "zigzag", "approach", "fast_circle", "far"])
def test_shipped_policies_never_collide_on_heldout_motions(name):
    from jaxuwb.assessment import evaluation

    for method in ("AUL-IS", "AUL-EQ", "AUL-IS-robust"):
        r = evaluation.evaluate(method, name, 0.85, n_realizations=50)
        assert r.collision_fraction == 0.0, (method, name)
        layout = method.split("-")[1]
        assert r.mu_cm < 0.7 * evaluation.evaluate(f"SUL-{layout}", name, 0.85, n_realizations=50).mu_cm


@pytest.mark.parametrize("seed", [1.5, -1, 2**70, True])
def test_bad_seeds_get_a_clear_error(seed):
    with pytest.raises(ValueError, match="seed must"):
        E.evaluate("SUL-IS", "front", 0.85, n_realizations=2, seed=seed)


def test_one_entry_point_scores_every_estimator_on_the_same_runs(monkeypatch):
    ctrl = E.controller("GEO-IS", "realistic")
    motions = [scenario("line", 0.85, 3.0), scenario("circle", 1.0, 3.0)]
    labels = [dict(scenario="line", estimator=None, d=85), dict(scenario="circle", estimator=None, d=100)]
    rows = E.score(ctrl, motions, labels, 6, seed=3, estimated_by=("nlls", "ekf"), duration=3.0)
    assert [(r["estimator"], r["scenario"]) for r in rows] == [
        ("nlls", "line"),
        ("nlls", "circle"),
        ("ekf", "line"),
        ("ekf", "circle"),
    ]
    assert list(rows[0])[:3] == ["scenario", "estimator", "d"]  # the estimator where the labels put it
    # the same numbers as the rollouts underneath, and chunked into padded programs as well
    r = E.rollout_cells(ctrl, motions, 6, seed=3, duration=3.0)
    assert rows[1]["mu_cm"] == E.CellStats.of(r.error[1], r.collision[1], r.converged[1]).mu_cm
    filtered = E.reestimate(ctrl, r, "ekf")
    assert rows[2]["mu_cm"] == E.CellStats.of(filtered.error[0], filtered.collision[0], filtered.converged[0]).mu_cm
    monkeypatch.setattr(E, "CHUNK", 4)
    chunked = E.runs(ctrl, motions, 6, seed=3, estimated_by=("nlls",), duration=3.0)["nlls"]
    assert chunked.error.shape == (2, 6, 31) and chunked.zone is None
    np.testing.assert_allclose(chunked.error, np.asarray(r.error), atol=1e-6)


def test_the_entry_point_refuses_what_it_cannot_score():
    ctrl = E.controller("SUL-IS")
    motion = scenario("front", 0.85, 1.0)
    with pytest.raises(ValueError, match="1 labels for 2 motions"):
        E.score(ctrl, [motion, motion], [{}], 2, duration=1.0)
    with pytest.raises(ValueError, match="at least one estimator"):
        E.runs(ctrl, [motion], 2, estimated_by=(), duration=1.0)
    with pytest.raises(ValueError, match="unknown estimator"):
        E.runs(ctrl, [motion], 2, estimated_by=("kalman",), duration=1.0)
    with pytest.raises(ValueError, match="at least one TagMotion"):
        E.runs(ctrl, [], 2)
    with pytest.raises(ValueError, match="n_realizations must be <="):
        E.runs(ctrl, [motion], 10**6)


@pytest.mark.slow
def test_cells_seeds_and_estimators_reuse_one_program_per_shape():
    """Brax-style: changing the scenario, the distance or the seed changes only traced inputs, so the
    evaluation compiles one rollout program per (controller structure, batch shape)."""
    from jaxuwb.assessment import rollouts

    ctrl = E.controller("GEO-IS", "realistic")
    cells = lambda name, d: [scenario(name, d, 1.0), scenario(name, d + 0.15, 1.0)]  # noqa: E731
    E.score(ctrl, cells("line", 0.85), [{}, {}], 3, seed=0, estimated_by=("nlls", "ekf"), duration=1.0)
    before = rollouts._rollout._cache_size()
    for name, d, seed in (("circle", 0.70, 1), ("square", 1.0, 2), ("front", 1.5, 3)):
        E.score(ctrl, cells(name, d), [{}, {}], 3, seed=seed, estimated_by=("nlls", "ekf"), duration=1.0)
    assert rollouts._rollout._cache_size() == before
    E.score(ctrl, cells("line", 0.85), [{}, {}], 4, duration=1.0)  # another batch shape: one more program
    assert rollouts._rollout._cache_size() == before + 1
