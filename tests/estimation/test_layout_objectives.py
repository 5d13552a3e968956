"""Tests of ``jaxuwb.estimation.layout_objectives``: both forms against each other and the CRLB,
gradients against finite differences, the smooth shadow in the ranging model, bad input."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import spearmanr

import jaxuwb as ju
from jaxuwb.estimation import layout_objectives as O
from jaxuwb.geometry import layout_design as L
from jaxuwb.sensing import ranging
from jaxuwb.sensing.noise import RealisticNoise
from jaxuwb.sim.config import ALIGNED_HOLD_DISTANCE
from tests.helpers import grad_and_central_differences


def test_hold_distance_is_the_aligned_rewards():
    assert O.HOLD_DISTANCE == ALIGNED_HOLD_DISTANCE


def test_analytic_paper_form_is_sigma_gdop():
    ob = O.LayoutObjective(use="static")
    e = np.asarray(O.point_errors(ob, ju.anchors.IS).rmse)
    np.testing.assert_allclose(e, 0.05 * np.asarray(ju.gdop(ob.region().points, ju.anchors.IS)), rtol=1e-5)


@pytest.mark.parametrize("use", O.USES)
def test_monte_carlo_rmse_is_close_to_the_crlb_under_the_paper_model(use):
    """Monte-Carlo RMSE ≈ σ·GDOP (design §3) for IS and EQ, over each use's region."""
    for name in ("IS", "EQ"):
        a = ju.anchors.get(name)
        mc = O.score(O.LayoutObjective(use=use, form="monte_carlo", n_samples=512), a, key=jax.random.key(1))
        analytic = O.score(O.LayoutObjective(use=use), a)
        assert mc["mean"] == pytest.approx(analytic["mean"], rel=0.05)
        assert mc["mle"] < mc["mean"]  # the mean error of a 2-D fix is below its RMSE


def test_realistic_analytic_form_ranks_static_layouts_as_the_monte_carlo_does():
    lay = [x for x in np.asarray(L.Mount().starts(jax.random.key(5), 3, 16)) if ju.anchors.nondegenerate(x)][:12]
    assert len(lay) == 12  # random outline layouts: three on one side are collinear, and left out
    a = [O.score(O.LayoutObjective(noise="realistic"), x)["value"] for x in lay]
    m = [
        O.score(O.LayoutObjective(noise="realistic", form="monte_carlo"), x, key=jax.random.key(2))["mean"] for x in lay
    ]
    assert spearmanr(a, m)[0] > 0.8


def test_soft_shadow_weight_of_0_or_1_gives_the_hard_models_numbers():
    """``perturb_realistic`` with a bool mask and with a weight of exactly 0 / 1: the same bits."""
    rng = np.random.default_rng(0)
    u = jnp.asarray(rng.uniform(size=(6, 500, 3)), jnp.float32)
    ranges = jnp.asarray(rng.uniform(0.3, 3.0, (500, 3)), jnp.float32)
    mask = jnp.asarray(rng.uniform(size=(500, 3)) < 0.5)
    offsets = jnp.asarray(rng.normal(0, 0.05, (500, 3)), jnp.float32)
    noise = RealisticNoise()
    hard, _ = ranging.perturb_realistic(u, ranges, mask, offsets, noise.params())
    soft, _ = ranging.perturb_realistic(u, ranges, mask.astype(jnp.float32), offsets, noise.params())
    np.testing.assert_array_equal(np.asarray(hard), np.asarray(soft))


@pytest.mark.parametrize("noise", ["paper", "realistic"])
def test_analytic_gradients_match_finite_differences(noise):
    f = jax.jit(O.objective_fn(O.LayoutObjective(use="active", noise=noise)))
    a = jnp.asarray(ju.anchors.IS, jnp.float32) + jnp.array([[-0.01, 0.0], [0.0, 0.02], [0.03, -0.04]])
    g, fd = grad_and_central_differences(f, a)
    np.testing.assert_allclose(g, fd, rtol=0.03, atol=5e-4)


def test_monte_carlo_gradient_matches_finite_differences_where_no_fix_jumps():
    """On the static ring the NLLS stays in the true basin, so the pathwise gradient of the
    common-random-number objective is its derivative."""
    f = jax.jit(
        O.objective_fn(O.LayoutObjective(use="static", form="monte_carlo", n_samples=32), key=jax.random.key(0))
    )
    a = jnp.asarray(ju.anchors.IS, jnp.float32) + jnp.array([[-0.01, 0.0], [0.0, 0.02], [0.03, -0.04]])
    g, fd = grad_and_central_differences(f, a)
    np.testing.assert_allclose(g, fd, rtol=0.1, atol=0.03 * np.abs(fd).max())


def test_the_analytic_form_misses_the_ghost_fix_the_monte_carlo_form_sees():
    """All three anchors near the front: the linearised error says better than IS, the NLLS's real
    error is far worse (why the active use is searched in the Monte-Carlo form)."""
    front = np.array([[0.14, 0.175], [0.14, -0.175], [0.06, 0.175]])
    analytic, mc = O.LayoutObjective(use="active"), O.LayoutObjective(use="active", form="monte_carlo", n_samples=512)
    assert O.score(analytic, front)["value"] < O.score(analytic, ju.anchors.IS)["value"]
    assert (
        O.score(mc, front, key=jax.random.key(0))["value"]
        > 1.5 * O.score(mc, ju.anchors.IS, key=jax.random.key(0))["value"]
    )


def test_miluv_model_runs_in_both_forms():
    for form in O.FORMS:
        s = O.score(
            O.LayoutObjective(use="active", noise="miluv", form=form, n_samples=64),
            ju.anchors.IS,
            key=jax.random.key(0),
        )
        assert np.isfinite(s["value"]) and s["value"] > 0


def test_bad_objectives_are_clear_errors():
    for kw, says in (
        (dict(use="dynamic"), "use"),
        (dict(noise="randomized"), "noise"),
        (dict(form="exact"), "form"),
        (dict(reduction="median"), "reduction"),
        (dict(r_min=2.0, r_max=1.0), "r_max"),
        (dict(hold_distance=-0.6), "hold_distance"),
        (dict(n_samples=1), "n_samples"),
    ):
        with pytest.raises(ValueError, match=says):
            O.LayoutObjective(**kw)
    with pytest.raises(ValueError, match="key"):
        O.objective_fn(O.LayoutObjective(form="monte_carlo"))
    with pytest.raises(ValueError, match="key"):
        O.score(O.LayoutObjective(form="monte_carlo"), ju.anchors.IS)


@pytest.mark.parametrize(
    "anchors, footprint, says",
    [
        ([[np.nan, 0.0], [0.0, 1.0], [1.0, 0.0]], (0.28, 0.35), "finite"),
        ([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]], (0.28, 0.35), "collinear"),
        ([[0.0, 0.0], [0.0, 0.0], [0.2, 0.1]], (0.28, 0.35), "duplicate"),
        ([[0.0, 0.0], [0.2, 0.1]], (0.28, 0.35), "shape"),
        (np.zeros((3, 3)), (0.28, 0.35), "shape"),
        (ju.anchors.IS, (0.28,), "footprint"),
        (ju.anchors.IS, (-0.28, 0.35), "footprint"),
        (ju.anchors.IS, (0.28, float("inf")), "footprint"),
    ],
)
def test_a_degenerate_layout_or_footprint_is_a_clear_error_not_a_number(anchors, footprint, says):
    """A layout with no 2-D fix has no error to score: the analytic form's clamped matrix would
    return a finite number for it, so the concrete entry points refuse it first."""
    for form, key in (("analytic", None), ("monte_carlo", jax.random.key(0))):
        ob = O.LayoutObjective(form=form, n_samples=4)
        with pytest.raises(ValueError, match=says):
            O.score(ob, anchors, footprint, key=key)
        with pytest.raises(ValueError, match=says):
            O.point_errors(ob, anchors, footprint, key=key)
    with pytest.raises(ValueError, match="LayoutObjective"):
        O.score("active", ju.anchors.IS)
