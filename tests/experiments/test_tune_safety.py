"""Tests of ``experiments.tune_safety``: the grid, and that the stored tuning is the rule's
recorded choice (the rule itself runs in tests/assessment; the full run takes 2 minutes)."""

from __future__ import annotations

import re

from experiments import tune_safety
from jaxuwb.deploy import shield
from tests.helpers import ROOT


def test_the_stored_tuning_is_the_grid_member_the_rule_chose():
    assert shield.TUNED in tune_safety.candidates()
    text = (ROOT / "docs" / "safety-tuning" / "tuning.md").read_text()
    chosen = re.search(r"Chosen: `(SafetyLayer\([^`]*\))`", text).group(1)
    assert chosen == repr(shield.TUNED)
    assert text.count("**(chosen)**") == 1
    for method, layer in shield.TUNED_FOR.items():
        assert layer in tune_safety.candidates() and shield.tuned(method) == layer
        own = re.search(rf"- {re.escape(method)}'s own: `(SafetyLayer\([^`]*\))`", text).group(1)
        assert own == repr(layer) and text.count(f"({method}'s own)") == 1
    assert shield.tuned("a policy the rule never saw") == shield.TUNED
