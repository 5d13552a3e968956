import numpy as np
import pytest

from jaxuwb.assessment import evaluation as E
from jaxuwb.control import policy


def test_shipped_policies_load_and_act():
    for name in ("aul-is", "aul-eq", "AUL-IS-robust"):
        pol = policy.load(name)
        assert pol.spec.anchors == name.split("-")[1].upper()
        a = np.asarray(pol(np.full((4, 30), 0.9)))
        assert a.shape == (4, 2) and np.all(np.abs(a) <= 1)


def test_static_rows_follow_from_geometry():
    """A static AnchorBot with a static tag: the MLE is the Monte-Carlo MLE of that point."""
    import jax

    import jaxuwb as ju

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


def test_bad_names():
    with pytest.raises(ValueError, match="SUL-EQ, SUL-IS, AUL-EQ, AUL-IS"):
        E.evaluate("AUL-XX", "line", 0.85, n_realizations=2)
    with pytest.raises(ValueError, match="front, side"):
        E.evaluate("SUL-IS", "spiral", 0.85, n_realizations=2)
    with pytest.raises(ValueError, match="distance"):
        E.evaluate("SUL-IS", "line", -1.0, n_realizations=2)
    with pytest.raises(ValueError, match="n_realizations"):
        E.evaluate("SUL-IS", "line", 0.85, n_realizations=0)


def test_cell_rows_label_every_cell():
    from jaxuwb.sim.scenarios import scenario

    r = E.rollout_cells(E.controller("SUL-IS"), [scenario("front", 0.85, 2.0)] * 2, 3, duration=2.0)
    rows = E.cell_rows(r, [{"cell": 0}, {"cell": 1}])
    assert [row["cell"] for row in rows] == [0, 1] and rows[0]["mu_cm"] == rows[1]["mu_cm"] > 0
    assert set(rows[0]) >= {"mu_cm", "sigma_cm", "median_cm", "p95_cm", "collision_fraction", "nonconverged_fraction"}
    with pytest.raises(ValueError, match="labels"):
        E.cell_rows(r, [{"cell": 0}])
