"""Tests of ``jaxuwb evaluate``: one cell, the number ``evaluation.evaluate`` gives, and clear errors."""

from __future__ import annotations

import pytest

from jaxuwb import commands
from jaxuwb.assessment import evaluation


def test_evaluate_prints_the_cell_evaluate_gives(capsys):
    r = commands.main(["evaluate", "GEO-IS", "--scenario", "circle", "--realizations", "4"])
    direct = evaluation.evaluate("GEO-IS", "circle", 0.85, n_realizations=4)
    assert r.mu_cm == direct.mu_cm
    said = capsys.readouterr().out
    assert f"MLE {direct.mu_cm:.2f} ± {direct.sigma_cm:.2f} cm" in said and "GEO-IS on circle at 85 cm" in said


@pytest.mark.parametrize(
    "argv, says",
    [
        (["NOT-A-METHOD"], "unknown method"),
        (["GEO-IS", "--realizations", "0"], "n_realizations"),
        (["missing.npz"], "missing.npz"),
        (["GEO-IS", "--scenario", "moon"], "invalid choice: 'moon'"),
    ],
)
def test_bad_input_is_a_usage_error(argv, says, capsys):
    with pytest.raises(SystemExit) as e:
        commands.main(["evaluate", *argv])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "jaxuwb evaluate: error:" in err and says in err and "Traceback" not in err
