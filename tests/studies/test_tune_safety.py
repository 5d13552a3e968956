"""Tests of ``studies.tune_safety``: the grid, and that the shipped tunings (the package's
``tunings/safety.json``) are members of it and name the run that chose them, for every ranging kind
(the rule itself runs on a small case in tests/safety; the full run takes 14 minutes)."""

from __future__ import annotations

import pytest

from jaxuwb import tuned
from jaxuwb.safety import barrier
from studies import tune_safety


@pytest.mark.parametrize("kind", barrier.KINDS)
def test_the_stored_tuning_is_a_grid_member_and_names_its_run(kind):
    assert set(barrier.TUNED) == set(barrier.TUNED_FOR) == set(barrier.KINDS)
    record = tuned.record("safety")
    runs = [run for run in record["runs"] if kind in run["kinds"]]
    assert len(runs) == 1 and ".tune_safety " in runs[0]["command"] and runs[0]["commit"]  # as run at its commit
    assert barrier.TUNED[kind] in tune_safety.candidates(kind)
    assert barrier.TUNED[kind] == barrier.SafetyLayer(**record["values"][kind]["any"])
    for method, layer in barrier.TUNED_FOR[kind].items():
        assert layer in tune_safety.candidates(kind) and barrier.tuned(method, kind) == layer
    assert barrier.tuned("a policy the rule never saw", kind) == barrier.TUNED[kind]


def test_an_unknown_ranging_kind_is_an_error():
    with pytest.raises(ValueError, match="unknown ranging kind 'ideal'; valid: paper, realistic, miluv"):
        barrier.tuned("GEO-IS", "ideal")
    with pytest.raises(SystemExit):
        tune_safety.main(["--kinds", "ideal", "--out", "unused"])


def test_the_tuning_page_lists_every_trial_and_marks_the_choices():
    from jaxuwb.safety.tuning import SAFETY_TUNING_METHODS, SafetyTrial

    n = len(SAFETY_TUNING_METHODS)
    layers = tune_safety.candidates("paper")[:2]
    trials = [SafetyTrial(None, (0.01,) * n, (0.02,) * n, (0.3,) * n, (9.0,) * n)]
    trials += [SafetyTrial(lay, (0.0,) * n, (0.0,) * n, (0.45,) * n, (10.0,) * n) for lay in layers]
    own = dict.fromkeys(SAFETY_TUNING_METHODS, layers[1])
    md = tune_safety.markdown("paper", layers[0], own, trials, episodes=8, seconds=1.0)
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert len(rows) == 1 + len(trials) and rows[1].startswith("| none |")
    assert all(row.count("|") == 5 + n + 2 for row in rows)  # 5 layer columns, one per controller, the mean
    assert "**(chosen)**" in rows[2] and "(GEO-IS's own)" in rows[3]
